"""Leases on shared storage: who renders a sequence, for as long as they keep saying so.

A lease is a lock file, created exclusively, that names its holder (host, pid, and the Ray node
and task where there is one) and when it was taken. The worker that holds it renews it every
``RENEW_S`` seconds (a heartbeat: the file's modification time is set again). A lease not renewed
for ``expiry_s`` seconds has expired and is taken over, whatever host holds it: a node that died
mid-sequence (preempted, out of memory, power) frees its sequences after that time. A lease of
this host whose process is gone is taken over at once, and so, inside a Ray task, is a lease held
on a Ray node that the cluster has declared dead: Ray fences such a node (its raylet ends itself
and its workers once it learns it was declared dead, or cannot reach the cluster for a minute),
and the render a worker started ends with the worker (``lifeline``).

Expiry is judged by the storage's own clock, never the local one: "now" is the modification time
of a file just written beside the lease, so hosts whose clocks disagree still agree on a lease's
age. That assumes the storage stamps modification times itself, as local disks and NFS servers do
(an NFS client sets "now" as the server's time); an object-store mount that keeps the writer's
clock needs the hosts' clocks in step (NTP) to within a small part of ``expiry_s``.

Taking over is a rename of the expired file to a name of one's own (only one taker can rename
it) and then an exclusive create; the taker gives the file back if what it renamed was not the
lease it judged expired. Two takers can still both render in a window of milliseconds; what they
write is the same bytes (rendering is deterministic and frames are written atomically), so the
cost of that rare case is time, not data.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
import time
import uuid
from pathlib import Path

RENEW_S = 30.0  # how often a holder renews its lease
EXPIRY_S = 600.0  # how long a lease lasts without renewal (a job's lease_expiry_s, --lease-expiry)


def storage_now(folder: Path) -> float:
    """The storage's clock at ``folder``: the modification time of a file just written there."""
    probe = folder / f".clock.{uuid.uuid4().hex}"
    probe.write_bytes(b"")
    try:
        return probe.stat().st_mtime
    finally:
        probe.unlink(missing_ok=True)


def holder() -> dict:
    """Who this process is: host, pid, and (inside a Ray task) the Ray node and task."""
    me = {"host": socket.gethostname(), "pid": os.getpid(), "taken_at": time.time()}
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        context = ray.get_runtime_context()
        me.update(ray_node=context.get_node_id(), ray_task=context.get_task_id())
    return me


def read_holder(lock: Path) -> dict:
    """The holder a lease names (a lock of the older "host pid" form too); {} when unreadable."""
    try:
        text = lock.read_text()
    except OSError:
        return {}
    try:
        held = json.loads(text)
    except ValueError:
        host, _, pid = text.strip().partition(" ")
        return {"host": host, "pid": int(pid)} if pid.isdigit() else {}
    return held if isinstance(held, dict) else {}


def _dead_ray_node(node: object) -> bool:
    """Whether ``node`` is a Ray node id that the cluster this process belongs to says is dead."""
    ray = sys.modules.get("ray")
    if not isinstance(node, str) or ray is None or not ray.is_initialized():
        return False
    return any(n.get("NodeID") == node and not n.get("Alive", True) for n in ray.nodes())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def age_s(lock: Path) -> float:
    """Seconds since the lease was last renewed, by the storage's clock."""
    return storage_now(lock.parent) - lock.stat().st_mtime


def expired(lock: Path, expiry_s: float) -> bool:
    """Whether the lease at ``lock`` may be taken over: not renewed for ``expiry_s`` seconds, held
    by a process of this host that is gone, or held on a Ray node declared dead."""
    held = read_holder(lock)
    if held.get("host") == socket.gethostname() and isinstance(held.get("pid"), int) and not _alive(held["pid"]):
        return True
    if _dead_ray_node(held.get("ray_node")):
        return True
    try:
        return age_s(lock) > expiry_s
    except FileNotFoundError:  # released meanwhile
        return True


class Lease:
    """A lease held by this process: renewed every ``renew_s`` seconds by a thread while held,
    released (the file removed, if still this lease) when done. Use it as a context manager."""

    def __init__(self, path: Path, text: str, renew_s: float = RENEW_S):
        self.path, self.text, self.renew_s = path, text, renew_s
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._renew, daemon=True, name=f"lease {path.name}")

    def _mine(self) -> bool:
        try:
            return self.path.read_text() == self.text
        except OSError:
            return False

    def _renew(self) -> None:
        while not self._stop.wait(self.renew_s):
            if not self._mine():  # taken over after it expired (this host stalled): nothing more to renew
                return
            os.utime(self.path)  # the storage stamps "now"

    def __enter__(self) -> "Lease":
        self._beat.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._beat.join()
        if self._mine():
            self.path.unlink(missing_ok=True)


def claim(lock: Path, expiry_s: float = EXPIRY_S, renew_s: float = RENEW_S) -> Lease | None:
    """The lease at ``lock``, taken now (over an expired one), or None while another holds it."""
    lock.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(holder())
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                seen = lock.read_text()
            except FileNotFoundError:
                continue
            if not expired(lock, expiry_s):
                return None
            tomb = lock.with_name(f".{lock.name}.expired.{uuid.uuid4().hex}")
            try:
                os.rename(lock, tomb)  # one taker wins the rename
            except FileNotFoundError:
                continue
            if tomb.read_text() != seen:  # a new lease was taken between the look and the rename: give it back
                try:
                    os.link(tomb, lock)
                except FileExistsError:
                    pass
                tomb.unlink(missing_ok=True)
                return None
            tomb.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(text)
        return Lease(lock, text, renew_s)
    return None
