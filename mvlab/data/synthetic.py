"""Rendered recognition dataset: each object alone on a turntable, as the Washington RGB-D set.

The object stands on a virtual turntable (the world origin, +Z up, no plate) and is turned to
`azimuths` evenly spaced angles; a Kinect-like camera looks at it from each elevation (degrees
above the turntable plane), zoomed so the object fills the frame. Every view becomes the
object's partial cloud (turntable frame, metres) through the simulator's instance mask.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from mvlab.sim.camera import (
    Camera,
    CameraIntrinsics,
    KinectNoise,
    RGBDFrame,
    enable_renderer,
    look_at,
)
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.world import body_aabb

WASHINGTON_ELEVATIONS_DEG = (30.0, 45.0, 60.0)


@dataclass(frozen=True)
class ViewSample:
    """One turntable view of an object instance.

    points (N, 3) float32 metres in the turntable frame; colors (N, 3) uint8; view_id is
    "<instance>_<elevation>_<azimuth index>"; frame is the rendered RGB-D image it came from.
    """

    points: np.ndarray
    colors: np.ndarray
    category: str | None
    instance_id: str
    view_id: str
    elevation_deg: float
    azimuth_deg: float
    frame: RGBDFrame


@dataclass(frozen=True)
class TurntableSettings:
    """Camera of the turntable rig: square image side (pixels), distance to the object's centre
    (metres, raised to twice the object's radius where smaller), the fraction of the half image
    the object's bounding sphere spans, the depth noise model and the renderer ("tiny"|"egl")."""

    image_size: int = 160
    distance_m: float = 1.0
    fill: float = 0.9
    noise: KinectNoise | None = field(default_factory=KinectNoise)
    renderer: str = "tiny"

    def __post_init__(self) -> None:
        if self.image_size <= 0:
            raise ValueError(f"turntable image_size must be positive, got {self.image_size}")
        if not 0 < self.fill <= 1:
            raise ValueError(f"turntable fill must be in (0, 1], got {self.fill}")
        if self.distance_m <= 0:
            raise ValueError(f"turntable distance_m must be positive, got {self.distance_m}")


class Turntable:
    """A pybullet client (no gravity) reused across instances to render turntable views."""

    def __init__(self, settings: TurntableSettings | None = None) -> None:
        self.settings = settings or TurntableSettings()
        self.client = p.connect(p.DIRECT)
        self._renderer_flag = enable_renderer(self.client, self.settings.renderer)

    def views(self, spec: ObjectSpec, elevations_deg: Sequence[float], azimuths: int,
              rng: np.random.Generator) -> Iterator[ViewSample]:
        """Views of one instance for every elevation (outer loop) and azimuth index (inner)."""
        if azimuths <= 0:
            raise ValueError(f"turntable azimuths must be positive, got {azimuths}")
        if not elevations_deg:
            raise ValueError("turntable elevations_deg is empty")
        c = self.client
        body = p.loadURDF(spec.urdf, globalScaling=float(spec.scale), physicsClientId=c)
        try:
            base, centre, radius = self._fit_on_turntable(body, spec)
            for elevation in elevations_deg:
                camera = self._camera(centre, radius, float(elevation), self.settings.noise)
                for k in range(azimuths):
                    azimuth = 360.0 * k / azimuths
                    frame = self._render_turned(body, base, azimuth, camera, rng)
                    mask = (frame.segmentation == body) & (frame.depth > 0)
                    yield ViewSample(
                        frame.points()[mask].astype(np.float32), frame.rgb[mask],
                        spec.category, spec.instance_id,
                        f"{spec.instance_id}_{elevation:g}_{k}", float(elevation), azimuth, frame)
        finally:
            p.removeBody(body, physicsClientId=c)

    def _render_turned(self, body: int, base: np.ndarray, azimuth_deg: float, camera: Camera,
                       rng: np.random.Generator | None) -> RGBDFrame:
        """Turn the turntable (carrying the body's base offset `base`) and render it."""
        a = np.deg2rad(azimuth_deg)
        rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0, 0, 1]])
        p.resetBasePositionAndOrientation(body, (rot @ base).tolist(),
                                          [0.0, 0.0, np.sin(a / 2), np.cos(a / 2)],
                                          physicsClientId=self.client)
        return camera.render(self.client, rng if camera.noise is not None else None)

    def _fit_on_turntable(self, body: int, spec: ObjectSpec
                          ) -> tuple[np.ndarray, np.ndarray, float]:
        """Base offset standing the body on the turntable centre, and the centre (metres) and
        radius of a sphere holding it at every azimuth.

        pybullet's AABB is conservative (it bounds a rotated local box), so it only frames two
        noise-free probe renders: from straight above (true footprint: centre and reach from
        the axis) and from the side (true bottom and top).
        """
        lo, hi = body_aabb(self.client, body)
        base = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        centre = np.array([0.0, 0.0, (hi[2] - lo[2]) / 2])
        loose = float(np.linalg.norm(hi - lo) / 2) / self.settings.fill
        top = self._probe(body, base, self._camera(centre, loose, 90.0, None), spec)
        base[:2] -= (top[:, :2].min(axis=0) + top[:, :2].max(axis=0)) / 2
        side = self._probe(body, base, self._camera(centre, loose, 0.0, None), spec)
        base[2] -= side[:, 2].min()
        height = float(side[:, 2].max() - side[:, 2].min())
        top = self._probe(body, base, self._camera(centre, loose, 90.0, None), spec)
        reach = float(np.linalg.norm(top[:, :2], axis=1).max())
        return base, np.array([0.0, 0.0, height / 2]), float(np.hypot(reach, height / 2))

    def _probe(self, body: int, base: np.ndarray, camera: Camera, spec: ObjectSpec
               ) -> np.ndarray:
        frame = self._render_turned(body, base, 0.0, camera, None)
        mask = (frame.segmentation == body) & (frame.depth > 0)
        if not np.any(mask):
            raise ValueError(f"turntable: object {spec.instance_id!r} ({spec.urdf}) is invisible")
        return frame.points()[mask]

    def _camera(self, centre: np.ndarray, radius: float, elevation_deg: float,
                noise: KinectNoise | None) -> Camera:
        s = self.settings
        distance = max(s.distance_m, 2.0 * radius)
        e = np.deg2rad(elevation_deg)
        eye = centre + distance * np.array([np.cos(e), 0.0, np.sin(e)])
        focal = s.fill * (s.image_size / 2.0) * np.sqrt(distance**2 - radius**2) / radius
        return Camera(CameraIntrinsics.centred(s.image_size, s.image_size, focal),
                      look_at(eye, centre), near=max(0.05, distance - 2.0 * radius),
                      far=distance + 2.0 * radius, noise=noise,
                      renderer_flag=self._renderer_flag)

    def close(self) -> None:
        if self.client >= 0 and p.isConnected(physicsClientId=self.client):
            p.disconnect(physicsClientId=self.client)
        self.client = -1

    def __enter__(self) -> Turntable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def turntable_views(spec: ObjectSpec, elevations_deg: Sequence[float], azimuths: int,
                    rng: np.random.Generator, image_size: int = 160,
                    turntable: Turntable | None = None) -> Iterator[ViewSample]:
    """len(elevations_deg) * azimuths views of one instance; rng drives the depth noise.

    Pass a `turntable` to reuse its pybullet client (its settings then win over image_size);
    otherwise one is opened for this instance and closed when the iterator ends.
    """
    if turntable is not None:
        yield from turntable.views(spec, elevations_deg, azimuths, rng)
        return
    with Turntable(TurntableSettings(image_size=image_size)) as own:
        yield from own.views(spec, elevations_deg, azimuths, rng)


def turntable_dataset(specs: Iterable[ObjectSpec], rng: np.random.Generator,
                      elevations_deg: Sequence[float] = WASHINGTON_ELEVATIONS_DEG,
                      azimuths: int = 12, settings: TurntableSettings | None = None
                      ) -> Iterator[ViewSample]:
    """Turntable views of every instance in order, through one reused pybullet client."""
    with Turntable(settings) as turntable:
        for spec in specs:
            yield from turntable.views(spec, elevations_deg, azimuths, rng)
