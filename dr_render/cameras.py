"""Camera conventions and the one converter between them.

Conventions (docs/FORMAT.md):
- World: metres, Z up.
- Camera frames are OpenCV: x right, y down, z forward. ``cam2world`` maps camera
  coordinates to world coordinates, ``world2cam`` is its inverse (both 4x4).
- Pixel centres sit at integer coordinates: the centre of the pixel in row ``i`` and
  column ``j`` is ``(x, y) = (j, i)``; the image spans [-0.5, W-0.5] x [-0.5, H-0.5].
  An unshifted pinhole therefore has ``cx = (W - 1) / 2``, ``cy = (H - 1) / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Blender cameras look down their local -Z with +Y up; OpenCV looks down +Z with +Y down.
_OPENCV_TO_BLENDER_AXES = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (square pixels, no skew)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> Intrinsics:
        """A centred pinhole whose horizontal field of view (edge to edge) is ``hfov_deg``."""
        fx = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        return cls(width, height, float(fx), float(fx), (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        return float(np.degrees(2.0 * np.arctan((self.width / 2.0) / self.fx)))


def invert_rigid(transform: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform (rotation + translation)."""
    rot, trans = transform[:3, :3], transform[:3, 3]
    out = np.eye(4)
    out[:3, :3] = rot.T
    out[:3, 3] = -rot.T @ trans
    return out


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """OpenCV cam2world at ``eye`` whose optical axis points at ``target``, image y towards -up."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    norm = np.linalg.norm(x)
    if norm < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to the up vector")
    x /= norm
    y = np.cross(z, x)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, y, z, eye
    return out


def opencv_to_blender(cam2world: np.ndarray) -> np.ndarray:
    """Blender camera object matrix for an OpenCV cam2world (same centre, flipped y and z)."""
    return np.asarray(cam2world) @ _OPENCV_TO_BLENDER_AXES


def to_camera(points_world: np.ndarray, world2cam: np.ndarray) -> np.ndarray:
    """Camera coordinates (..., 3) of world points (..., 3)."""
    return points_world @ world2cam[:3, :3].T + world2cam[:3, 3]


def project(points_world: np.ndarray, K: np.ndarray, world2cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (..., 2) and camera z (...) of world points (..., 3)."""
    pts_cam = to_camera(points_world, world2cam)
    z = pts_cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (pts_cam @ K.T)[..., :2] / z[..., None]
    return uv, z


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(H, W, 2) array of pixel-centre coordinates (x, y) in the convention above."""
    xs, ys = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return np.stack([xs, ys], axis=-1)


def unproject(depth: np.ndarray, K: np.ndarray, cam2world: np.ndarray) -> np.ndarray:
    """World points (H, W, 3) of every pixel centre, given planar depth z (H, W)."""
    height, width = depth.shape
    grid = pixel_grid(width, height)
    rays = np.concatenate([grid, np.ones((height, width, 1))], axis=-1) @ np.linalg.inv(K).T
    pts_cam = rays * depth[..., None]
    return pts_cam @ cam2world[:3, :3].T + cam2world[:3, 3]


@dataclass(frozen=True)
class StereoCameraPath:
    """A rectified stereo rig over time: the right camera sits at +baseline along the left
    camera's x axis with the same orientation and intrinsics.

    ``left_cam2world[k]`` is the left camera of frame ``k - 1``: the path is sampled one
    frame past each end of the sequence so that flow is defined at its first and last frame.
    """

    intrinsics: Intrinsics
    baseline_m: float
    fps: float
    left_cam2world: np.ndarray  # (n_frames + 2, 4, 4)

    def __post_init__(self) -> None:
        if self.left_cam2world.ndim != 3 or self.left_cam2world.shape[1:] != (4, 4):
            raise ValueError(f"left_cam2world must be (N+2, 4, 4), got {self.left_cam2world.shape}")
        if self.left_cam2world.shape[0] < 3:
            raise ValueError("a camera path needs at least one frame plus one on each side")
        if not self.baseline_m > 0:
            raise ValueError(f"baseline must be positive, got {self.baseline_m}")

    @property
    def n_frames(self) -> int:
        return self.left_cam2world.shape[0] - 2

    def cam2world(self, view: str, frame: int) -> np.ndarray:
        """OpenCV cam2world of ``view`` ('left' or 'right') at ``frame`` (-1 .. n_frames)."""
        left = self.left_cam2world[frame + 1]
        if view == "left":
            return left.copy()
        if view == "right":
            offset = np.eye(4)
            offset[0, 3] = self.baseline_m
            return left @ offset
        raise ValueError(f"unknown view {view!r}; expected 'left' or 'right'")


VIEWS = ("left", "right")


def other_view(view: str) -> str:
    """The other camera of the stereo pair."""
    return VIEWS[1 - VIEWS.index(view)]


# PyTorch3D's camera axes are +X left, +Y up, +Z forward: OpenCV's x and y flipped.
_FLIP_XY = np.diag([-1.0, -1.0, 1.0])


def opencv_to_pytorch3d(world2cam: np.ndarray, K: np.ndarray, width: int, height: int) -> dict:
    """PyTorch3D viewpoint (row-vector ``X_cam = X_world @ R + T``) in ``ndc_isotropic``
    intrinsics, as the released Dynamic Replica annotations store it.

    PyTorch3D's NDC spans the image edges, so pixel centres sit at half-integers there: our
    integer-centre ``cx`` is ``cx + 0.5`` in its screen space (a centred camera has
    principal point 0)."""
    s = min(width, height) / 2.0
    R = world2cam[:3, :3].T @ _FLIP_XY
    T = _FLIP_XY @ world2cam[:3, 3]
    return {
        "R": R.tolist(),
        "T": T.tolist(),
        "focal_length": [K[0, 0] / s, K[1, 1] / s],
        "principal_point": [(width / 2.0 - (K[0, 2] + 0.5)) / s, (height / 2.0 - (K[1, 2] + 0.5)) / s],
        "intrinsics_format": "ndc_isotropic",
    }


def pytorch3d_to_opencv(viewpoint: dict, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV ``(world2cam 4x4, K 3x3)`` of a PyTorch3D viewpoint record (the inverse of
    ``opencv_to_pytorch3d``; ``ndc_norm_image_bounds`` intrinsics are read too)."""
    fmt = viewpoint.get("intrinsics_format", "ndc_norm_image_bounds")
    if fmt == "ndc_isotropic":
        sx = sy = min(width, height) / 2.0
    elif fmt == "ndc_norm_image_bounds":
        sx, sy = width / 2.0, height / 2.0
    else:
        raise ValueError(f"unknown intrinsics_format {fmt!r}")
    fx, fy = viewpoint["focal_length"]
    px, py = viewpoint["principal_point"]
    K = np.array([[fx * sx, 0.0, width / 2.0 - px * sx - 0.5], [0.0, fy * sy, height / 2.0 - py * sy - 0.5],
                  [0.0, 0.0, 1.0]])
    world2cam = np.eye(4)
    world2cam[:3, :3] = _FLIP_XY @ np.asarray(viewpoint["R"], float).T
    world2cam[:3, 3] = _FLIP_XY @ np.asarray(viewpoint["T"], float)
    return world2cam, K
