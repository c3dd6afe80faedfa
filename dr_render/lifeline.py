"""A render that a batch started dies with the batch process that started it.

A batch renders each sequence in a child ``dr-render`` process and holds the sequence's lease
in its own process. If that batch process dies (killed, out of memory, its Ray worker or node
lost), the lease is free at once on its host (its pid is gone) or after it expires elsewhere,
and another batch takes the sequence over, resuming from the frames on disk. A child left
running would go on writing the same sequence beside the one that took it over. So the batch
names itself in the child's environment (``PARENT_ENV``) and the child asks Linux to send it
SIGTERM when that parent goes (``prctl(PR_SET_PDEATHSIG)``), and leaves at once if the parent
went before it could ask. Elsewhere (no ``prctl``) the child checks nothing and runs on.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys

PARENT_ENV = "DR_RENDER_PARENT_PID"  # set by a batch in the environment of the renders it starts
PR_SET_PDEATHSIG = 1  # linux/prctl.h


def child_environment() -> dict[str, str]:
    """The environment for a render this process starts and must not outlive."""
    return {**os.environ, PARENT_ENV: str(os.getpid())}


def die_with_parent() -> None:
    """When started by a batch (``PARENT_ENV`` set): end with that process. Called first thing
    by the CLI, before any work."""
    parent = os.environ.pop(PARENT_ENV, "")  # not passed on: a process this one starts has its own parent
    if not parent.isdigit() or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        return  # not allowed here (a sandbox): run on, as without prctl
    if os.getppid() != int(parent):  # the batch died before the request above: it will not be sent
        os.kill(os.getpid(), signal.SIGTERM)
