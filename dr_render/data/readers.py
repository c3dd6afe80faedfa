"""Frame readers for the three layouts the datasets understand, all returning the same
per-frame dict of numpy arrays (both views stacked on axis 0):

``img`` (2, H, W, 3) uint8 RGB, ``disp`` (2, H, W) float32 positive disparity in pixels
(left matches right at x - d, right matches left at x + d), ``disp_valid`` (2, H, W) bool,
``mask`` (2, H, W) bool foreground (all False where a layout has none), ``K`` (2, 3, 3),
``cam2world`` (2, 4, 4) OpenCV (identity where a layout has none), and on request
``flow_fwd``/``flow_bwd`` (2, H, W, 2) with ``flow_fwd_valid``/``flow_bwd_valid`` (2, H, W),
and the left view's point tracks ``traj_2d`` (N, 2) pixels, ``traj_3d_world`` (N, 3),
``traj_visible`` (N,) and ``traj_instance`` (N,) (the same N points in every frame).
"""

from __future__ import annotations

import gzip
import json
import re
import warnings
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np

from ..cameras import VIEWS, invert_rigid, pytorch3d_to_opencv
from ..errors import DrRenderError
from ..io.sequence import Sequence, SequenceError

MAX_DISPARITY = 512.0  # the released loader's validity bound


class DataError(DrRenderError):
    pass


def _imread(path: Path, flags: int, sequence: str) -> np.ndarray:
    if not path.is_file():
        raise DataError(f"sequence {sequence}: missing file {path}")
    image = cv2.imread(str(path), flags)
    if image is None:
        raise DataError(f"sequence {sequence}: corrupt or unreadable file {path}")
    return image


def _float16_png(path: Path, sequence: str) -> np.ndarray:
    """Released encoding: uint16 PNG whose pixels are the bits of float16 values."""
    raw = _imread(path, cv2.IMREAD_UNCHANGED, sequence)
    if raw.dtype != np.uint16:
        raise DataError(f"sequence {sequence}: {path} is not a 16-bit PNG")
    return raw.view(np.float16).astype(np.float32)


def _no_flow(shape) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(shape + (2,), np.float32), np.zeros(shape, bool)


class SequenceReader:
    """One stereo sequence of some layout."""

    name: str
    n_frames: int
    has_flow: bool

    def frame(self, index: int, with_flow: bool = False, with_tracks: bool = False) -> dict[str, np.ndarray]:
        raise NotImplementedError


def _no_tracks_error(name: str) -> DataError:
    return DataError(f"sequence {name}: point tracks requested but this sequence has none")


IMAGES = ("clean", "camera")  # the clean render (rgb_png) or the phone camera's image (rgb_camera)


class DrRenderReader(SequenceReader):
    def __init__(self, root: Path, images: str = "clean"):
        if images not in IMAGES:
            raise DataError(f"images must be one of {', '.join(IMAGES)}, got {images!r}")
        self.seq, self.image_kind = Sequence(root), "rgb_png" if images == "clean" else "rgb_camera"
        if images == "camera" and not self.seq.has_camera_images:
            raise DataError(f"sequence {self.seq.root.name} has no camera images: render it with --camera phone "
                            "(the default), or read its clean images")
        self.name, self.n_frames = self.seq.root.name, self.seq.n_frames
        self.has_flow = self.seq.stores("flow_fwd") and self.seq.stores("flow_bwd")
        self.fg = sorted(r["id"] for r in self.seq.metadata["instances"] if r["foreground"])
        if self.seq.derives("disparity"):  # the store set left it out: Sequence.load computes it
            warnings.warn(f"sequence {self.name}: disparity is not stored; computed from depth and the baseline",
                          stacklevel=2)

    def frame(self, index: int, with_flow: bool = False, with_tracks: bool = False) -> dict[str, np.ndarray]:
        seq = self.seq
        try:
            out = {"img": np.stack([seq.load(v, self.image_kind, index) for v in VIEWS]),
                   "disp": np.stack([seq.load(v, "disparity", index) for v in VIEWS]),
                   "mask": np.stack([seq.load(v, "mask", index) for v in VIEWS]),
                   "K": np.stack([seq.K, seq.K]), "cam2world": np.stack([seq.cam2world(v, index) for v in VIEWS])}
            out["disp_valid"] = (out["disp"] > 0) & (out["disp"] < MAX_DISPARITY)
            if with_flow:
                if not self.has_flow:
                    raise DataError(f"sequence {self.name}: flow requested but it is not stored (store "
                                    f"{seq.store!r}); render with --store full, dr or flow")
                for kind in ("flow_fwd", "flow_bwd"):
                    flows, valid = [], []
                    for v in VIEWS:
                        if seq.has(v, kind, index):
                            flows.append(seq.load(v, kind, index))
                            valid.append(seq.load(v, "depth", index) > 0)
                        else:  # no flow into frames outside the sequence
                            flow, ok = _no_flow(out["disp"].shape[1:])
                            flows.append(flow)
                            valid.append(ok)
                    out[kind], out[f"{kind}_valid"] = np.stack(flows), np.stack(valid)
            if with_tracks:
                tracks = seq.load("left", "tracks", index)
                out.update(traj_2d=tracks["xy_px"], traj_3d_world=tracks["xyz_world"], traj_visible=tracks["visible"],
                           traj_instance=tracks["instance"])
        except SequenceError as exc:
            raise DataError(f"sequence {self.name}: {exc}") from exc
        return out


class DynamicReplicaReader(SequenceReader):
    """A sequence of the released layout, from its annotation records."""

    def __init__(self, split_dir: Path, name: str, records: dict[str, list[dict]]):
        self.split_dir, self.name, self.records = split_dir, name, records
        if set(records) != set(VIEWS) or len(records["left"]) != len(records["right"]):
            raise DataError(f"sequence {name}: annotations need as many left as right frames")
        self.n_frames = len(records["left"])
        self.has_flow = True

    def frame(self, index: int, with_flow: bool = False, with_tracks: bool = False) -> dict[str, np.ndarray]:
        recs = [self.records[v][index] for v in VIEWS]
        imgs, depths, masks, Ks, c2ws = [], [], [], [], []
        for rec in recs:
            img = _imread(self.split_dir / rec["image"]["path"], cv2.IMREAD_COLOR, self.name)
            imgs.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
            depths.append(_float16_png(self.split_dir / rec["depth"]["path"], self.name))
            masks.append(_imread(self.split_dir / rec["mask"]["path"], cv2.IMREAD_GRAYSCALE, self.name) > 127)
            height, width = rec["image"]["size"]
            world2cam, K = pytorch3d_to_opencv(rec["viewpoint"], width, height)
            Ks.append(K)
            c2ws.append(invert_rigid(world2cam))
        # The released loader's disparity: fx of the left view times the PyTorch3D T offset.
        baseline = recs[1]["viewpoint"]["T"][0] - recs[0]["viewpoint"]["T"][0]
        depth = np.stack(depths)
        valid_depth = depth > 1e-5
        disp = np.where(valid_depth, Ks[0][0, 0] * baseline / np.where(valid_depth, depth, 1.0), 0.0).astype(np.float32)
        out = {"img": np.stack(imgs), "disp": disp, "disp_valid": valid_depth & (disp > 0) & (disp < MAX_DISPARITY),
               "mask": np.stack(masks), "K": np.stack(Ks), "cam2world": np.stack(c2ws)}
        if with_flow:
            for kind, key in (("flow_fwd", "flow_forward"), ("flow_bwd", "flow_backward")):
                flows, valid = [], []
                for rec in recs:
                    path = (rec.get(key) or {}).get("path")
                    if path is None:
                        flow, ok = _no_flow(disp.shape[1:])
                    else:
                        packed = _float16_png(self.split_dir / path, self.name)
                        half = packed.shape[1] // 2
                        flow = np.stack([packed[:, :half], packed[:, half:]], axis=-1)
                        ok = _imread(self.split_dir / rec[f"{key}_mask"]["path"], cv2.IMREAD_GRAYSCALE, self.name) > 0
                        flow = flow * ok[..., None]
                    flows.append(flow)
                    valid.append(ok)
                out[kind], out[f"{kind}_valid"] = np.stack(flows), np.stack(valid)
        if with_tracks:
            out.update(self._tracks(recs[0]))
        return out

    def _tracks(self, record: dict) -> dict[str, np.ndarray]:
        path = (record.get("trajectories") or {}).get("path")
        if path is None:
            raise _no_tracks_error(self.name)
        if not (self.split_dir / path).is_file():
            raise DataError(f"sequence {self.name}: missing file {self.split_dir / path}")
        import torch  # the released layout stores tracks with torch.save

        try:
            data = torch.load(self.split_dir / path, weights_only=True)
        except Exception as exc:  # torch raises many kinds of errors on a damaged file
            raise DataError(f"sequence {self.name}: corrupt or unreadable file {self.split_dir / path} ({exc})") from exc
        return {"traj_2d": data["traj_2d"][:, :2].numpy().astype(np.float32),
                "traj_3d_world": data["traj_3d_world"].numpy().astype(np.float32),
                "traj_visible": data["verts_inds_vis"].numpy().astype(bool),
                "traj_instance": data["instances"].numpy().astype(np.int32)}


def read_pfm(path: Path, sequence: str = "") -> np.ndarray:
    """A PFM image (SceneFlow's disparities and flows): rows stored bottom to top."""
    if not path.is_file():
        raise DataError(f"sequence {sequence}: missing file {path}")
    with open(path, "rb") as fh:
        header = fh.readline().strip()
        if header not in (b"PF", b"Pf"):
            raise DataError(f"sequence {sequence}: {path} is not a PFM file")
        dims = re.match(rb"^(\d+)\s+(\d+)\s*$", fh.readline())
        if not dims:
            raise DataError(f"sequence {sequence}: {path} has a malformed PFM header")
        width, height = int(dims.group(1)), int(dims.group(2))
        scale = float(fh.readline().strip())
        channels = 3 if header == b"PF" else 1
        data = np.fromfile(fh, "<f4" if scale < 0 else ">f4")
    if data.size != width * height * channels:
        raise DataError(f"sequence {sequence}: {path} is truncated")
    shape = (height, width, channels) if channels == 3 else (height, width)
    return np.flipud(data.reshape(shape)).astype(np.float32)


class SceneFlowReader(SequenceReader):
    """One SceneFlow sequence (FlyingThings3D, Monkaa or Driving): PNG frames per view and
    PFM disparities (and flows into the future and past) in the parallel folders."""

    def __init__(self, name: str, images: dict[str, list[Path]], disparities: dict[str, list[Path]],
                 flows: dict[str, dict[str, list[Path]]]):
        self.name, self.images, self.disparities, self.flows = name, images, disparities, flows
        self.n_frames = len(images["left"])
        if any(len(images[v]) != self.n_frames or len(disparities[v]) != self.n_frames for v in VIEWS):
            raise DataError(f"sequence {name}: views have different numbers of frames or disparities")
        self.has_flow = all(len(flows[v][d]) == self.n_frames for v in VIEWS for d in ("into_future", "into_past"))

    def frame(self, index: int, with_flow: bool = False, with_tracks: bool = False) -> dict[str, np.ndarray]:
        if with_tracks:
            raise _no_tracks_error(self.name)
        imgs = [cv2.cvtColor(_imread(self.images[v][index], cv2.IMREAD_COLOR, self.name), cv2.COLOR_BGR2RGB)
                for v in VIEWS]
        disp = np.stack([read_pfm(self.disparities[v][index], self.name) for v in VIEWS])
        h, w = disp.shape[1:]
        out = {"img": np.stack(imgs), "disp": disp, "disp_valid": (disp > 0) & (disp < MAX_DISPARITY),
               "mask": np.zeros(disp.shape, bool), "K": np.zeros((2, 3, 3)), "cam2world": np.stack([np.eye(4)] * 2)}
        if with_flow:
            if not self.has_flow:
                raise DataError(f"sequence {self.name}: flow requested but its optical_flow folders are missing")
            for kind, direction in (("flow_fwd", "into_future"), ("flow_bwd", "into_past")):
                flows = [read_pfm(self.flows[v][direction][index], self.name)[..., :2] for v in VIEWS]
                out[kind] = np.stack(flows)
                out[f"{kind}_valid"] = np.ones((2, h, w), bool)
        return out


def _dynamic_replica(split_dir: Path) -> list[SequenceReader]:
    readers = []
    for ann in sorted(split_dir.glob("frame_annotations_*.jgz")):
        try:
            with gzip.open(ann, "rt", encoding="utf8") as fh:
                records = json.load(fh)
        except (OSError, json.JSONDecodeError) as exc:
            raise DataError(f"{ann}: corrupt annotation file ({exc})") from exc
        grouped: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
        for rec in records:  # file order: each view's frames are already in time order
            grouped[rec["sequence_name"]][rec["camera_name"]].append(rec)
        readers += [DynamicReplicaReader(split_dir, name, dict(views)) for name, views in grouped.items()]
    return readers


def _scene_flow(root: Path, pass_name: str = "frames_cleanpass") -> list[SequenceReader]:
    readers = []
    for left_dir in sorted(root.rglob("left")):
        if pass_name not in left_dir.parts or not left_dir.is_dir():
            continue
        images = {v: sorted((left_dir.parent / v).glob("*.png")) for v in VIEWS}
        if not images["left"]:
            continue
        parts = list(left_dir.parent.parts)
        i = parts.index(pass_name)
        seq_rel = parts[i + 1:]
        base = Path(*parts[:i])
        disparities = {v: sorted((base / "disparity" / Path(*seq_rel) / v).glob("*.pfm")) for v in VIEWS}
        flows = {v: {d: sorted((base / "optical_flow" / Path(*seq_rel) / d / v).glob("*.pfm"))
                     for d in ("into_future", "into_past")} for v in VIEWS}
        readers.append(SceneFlowReader("/".join([base.name, *seq_rel]), images, disparities, flows))
    return readers


def open_sequences(path: str | Path, images: str = "clean") -> list[SequenceReader]:
    """Every stereo sequence found under ``path``, whatever its layout: dr-render sequences
    (``metadata.json``; ``images`` "clean" or "camera" chooses which of its images), Dynamic
    Replica splits (``frame_annotations_*.jgz``) and SceneFlow trees (``frames_cleanpass`` with
    ``disparity`` beside it)."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path} does not exist")
    readers: list[SequenceReader] = []
    if (path / "metadata.json").is_file():
        return [DrRenderReader(path, images)]
    readers += [DrRenderReader(p.parent, images) for p in sorted(path.rglob("metadata.json"))]
    for split_dir in sorted({p.parent for p in path.rglob("frame_annotations_*.jgz")}):
        readers += _dynamic_replica(split_dir)
    readers += _scene_flow(path)
    if not readers:
        raise DataError(f"{path} holds no dr-render, Dynamic Replica or SceneFlow sequences")
    return readers
