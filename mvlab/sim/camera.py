"""Simulated RGB-D sensor: pinhole intrinsics, optical poses, pybullet rendering, Kinect noise.

Conventions: the optical frame has +Z forward, +X right, +Y down (pixels: u to the right,
v downwards, pixel (u, v) centred at coordinates (u, v)). Depth is metric z along the optical
axis in metres; invalid depth (out of range, background) is 0.0, as a Kinect reports it.
"""

from __future__ import annotations

import importlib.util
import warnings
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

#: OpenGL camera axes (x right, y up, z backwards) expressed in the optical frame.
_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of width x height pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera image size must be positive, got {self.width}x{self.height}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(
                f"camera focal lengths must be positive, got fx={self.fx} fy={self.fy}")

    @classmethod
    def kinect_v1(cls) -> CameraIntrinsics:
        """The customary Kinect v1 RGB-D intrinsics at 640x480 (fx = fy = 525 px)."""
        return cls(640, 480, 525.0, 525.0, 319.5, 239.5)

    @classmethod
    def centred(cls, width: int, height: int, focal_px: float) -> CameraIntrinsics:
        """Square pixels and the principal point at the image centre."""
        return cls(width, height, focal_px, focal_px, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("width", "height", "fx", "fy", "cx", "cy")}


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Optical-frame camera pose (4x4 cam_to_world) at `eye` (metres) with +Z towards `target`."""
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=float)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def view_matrix(cam_to_world: np.ndarray) -> list[float]:
    """pybullet (OpenGL, column-major) view matrix of an optical-frame camera pose."""
    world_to_gl = _GL_FROM_OPTICAL @ np.linalg.inv(cam_to_world)
    return world_to_gl.flatten(order="F").tolist()


def projection_matrix(intr: CameraIntrinsics, near: float, far: float) -> list[float]:
    """pybullet (OpenGL, column-major) projection matrix reproducing `intr` exactly."""
    w, h = intr.width, intr.height
    m = np.zeros((4, 4))
    m[0, 0] = 2.0 * intr.fx / w
    m[0, 2] = 1.0 - 2.0 * (intr.cx + 0.5) / w
    m[1, 1] = 2.0 * intr.fy / h
    m[1, 2] = 2.0 * (intr.cy + 0.5) / h - 1.0
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2.0 * far * near / (far - near)
    m[3, 2] = -1.0
    return m.flatten(order="F").tolist()


def linear_depth(depth_buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric z (metres) from an OpenGL depth buffer d in [0, 1]: far*near/(far - (far-near)*d)."""
    d = np.asarray(depth_buffer, dtype=np.float64)
    return (far * near / (far - (far - near) * d)).astype(np.float32)


def depth_to_points(depth: np.ndarray, intr: CameraIntrinsics, cam_to_world: np.ndarray
                    ) -> np.ndarray:
    """Back-project a depth image (H, W) in metres to world points (H, W, 3); depth 0 gives NaN."""
    h, w = depth.shape
    if (w, h) != (intr.width, intr.height):
        raise ValueError(f"depth image is {w}x{h} but intrinsics are {intr.width}x{intr.height}")
    z = np.where(depth > 0, depth, np.nan).astype(np.float64)
    u = np.arange(w, dtype=np.float64)[None, :]
    v = np.arange(h, dtype=np.float64)[:, None]
    cam = np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=-1)
    return cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


@dataclass(frozen=True)
class KinectNoise:
    """Structured-light depth noise after the Kinect v1.

    Axial Gaussian noise sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m (Nguyen et al. 2012), then
    quantisation of disparity b*f/z to 1/8 pixel (baseline 0.075 m, IR focal length 580 px),
    optional lateral jitter (pixels re-sampled at Gaussian offsets), and clipping to
    [min_range, max_range] metres: pixels outside become invalid (0.0).
    """

    baseline_m: float = 0.075
    focal_px: float = 580.0
    disparity_step_px: float = 0.125
    lateral_sigma_px: float = 0.0
    min_range_m: float = 0.5
    max_range_m: float = 4.0

    @staticmethod
    def axial_sigma(z: np.ndarray) -> np.ndarray:
        """Standard deviation (metres) of the axial noise at depth z (metres)."""
        return 0.0012 + 0.0019 * (np.asarray(z) - 0.4) ** 2

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy, quantised, clipped copy of a clean depth image (metres, float32, 0 = invalid)."""
        z = np.asarray(depth, dtype=np.float64)
        if self.lateral_sigma_px > 0:
            h, w = z.shape
            dv = np.rint(rng.normal(0.0, self.lateral_sigma_px, z.shape)).astype(int)
            du = np.rint(rng.normal(0.0, self.lateral_sigma_px, z.shape)).astype(int)
            rows = np.clip(np.arange(h)[:, None] + dv, 0, h - 1)
            cols = np.clip(np.arange(w)[None, :] + du, 0, w - 1)
            z = z[rows, cols]
        valid = z > 0
        noisy = z + rng.normal(0.0, 1.0, z.shape) * self.axial_sigma(z)
        bf = self.baseline_m * self.focal_px
        disparity = np.round(bf / np.where(valid & (noisy > 0), noisy, np.inf)
                             / self.disparity_step_px) * self.disparity_step_px
        with np.errstate(divide="ignore"):
            quantised = np.where(disparity > 0, bf / disparity, 0.0)
        keep = valid & (quantised >= self.min_range_m) & (quantised <= self.max_range_m)
        return np.where(keep, quantised, 0.0).astype(np.float32)


@dataclass
class RGBDFrame:
    """One rendered RGB-D image with everything needed to back-project it.

    rgb (H, W, 3) uint8; depth (H, W) float32 metres, 0 = invalid; segmentation (H, W) int32
    pybullet body ids, -1 = background; cam_to_world 4x4 optical-frame pose.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsics: CameraIntrinsics
    cam_to_world: np.ndarray

    def points(self) -> np.ndarray:
        """World points (H, W, 3) in metres; NaN where depth is invalid."""
        return depth_to_points(self.depth, self.intrinsics, self.cam_to_world)


RENDERERS = ("tiny", "egl")


def enable_renderer(client: int, renderer: str) -> int:
    """Select a renderer for `client` and return the pybullet renderer flag to render with.

    "tiny" is pybullet's CPU TinyRenderer. "egl" loads the eglRenderer plugin (hardware
    OpenGL) and falls back to TinyRenderer with a warning where the plugin does not load.
    """
    if renderer not in RENDERERS:
        raise ValueError(f"unknown renderer {renderer!r}; choose one of {RENDERERS}")
    if renderer == "egl":
        module = importlib.util.find_spec("eglRenderer")
        plugin = -1
        if module is not None and module.origin:
            plugin = p.loadPlugin(module.origin, "_eglRendererPlugin", physicsClientId=client)
        if plugin >= 0:
            return p.ER_BULLET_HARDWARE_OPENGL
        warnings.warn("eglRenderer plugin unavailable; rendering with TinyRenderer", stacklevel=2)
    return p.ER_TINY_RENDERER


@dataclass
class Camera:
    """A posed RGB-D camera rendering one pybullet client, with an optional noise model.

    near/far are the clipping planes in metres; renderer_flag comes from `enable_renderer`.
    """

    intrinsics: CameraIntrinsics
    cam_to_world: np.ndarray
    near: float = 0.1
    far: float = 5.0
    noise: KinectNoise | None = field(default_factory=KinectNoise)
    renderer_flag: int = p.ER_TINY_RENDERER

    def render(self, client: int, rng: np.random.Generator | None = None) -> RGBDFrame:
        """Render the client's scene; noise is applied when a model is set (then rng is required).

        Background pixels (nothing hit before the far plane) get depth 0 and segmentation -1.
        """
        if self.noise is not None and rng is None:
            raise ValueError("Camera.render: a noise model is set, so an rng is required")
        intr = self.intrinsics
        _, _, rgba, depth_buffer, seg = p.getCameraImage(
            intr.width, intr.height,
            viewMatrix=view_matrix(self.cam_to_world),
            projectionMatrix=projection_matrix(intr, self.near, self.far),
            shadow=0, renderer=self.renderer_flag, physicsClientId=client)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)
        depth_buffer = np.asarray(depth_buffer, dtype=np.float32).reshape(intr.height, intr.width)
        seg = np.asarray(seg, dtype=np.int32).reshape(intr.height, intr.width)
        background = (depth_buffer >= 1.0) | (seg < 0)
        depth = np.where(background, 0.0, linear_depth(depth_buffer, self.near, self.far))
        if self.noise is not None:
            depth = self.noise.apply(depth, rng)
        seg = np.where(background, -1, seg & 0xFFFFFF).astype(np.int32)
        return RGBDFrame(rgba[..., :3].copy(), depth.astype(np.float32), seg, intr,
                         np.array(self.cam_to_world, dtype=float))
