"""Virtual viewpoint setups (paper Sec. III-B): where the virtual cameras sit around an object.

Each viewpoint is an azimuth about the object's Z axis and an elevation above its XoY plane; the
camera looks from that direction at the centroid. Setups are given by counts, not angle steps:

* orthographic: three views, from +X, +Y and +Z of the object frame;
* orbit: `azimuths` views evenly spaced around Z (starting at the +X side), all at `elevation_deg`;
* sphere: `azimuths` azimuths at each of `elevations` levels. The levels are the centres of
  `elevations` equal bands of [-90, 90] degrees, -90 + (j + 1/2) * 180 / elevations, so no level
  sits at a pole, where every azimuth would repeat one viewing direction (4 levels: +-22.5, +-67.5).

Camera axes (object frame): +Z is the viewing direction (towards the centroid); +X is the
horizontal tangent (-sin(az), cos(az), 0), so image columns run anticlockwise around Z; +Y = Z x X.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class OrthographicSetup:
    """The three views along the object frame's +X, +Y and +Z axes."""

    name: ClassVar[str] = "orthographic"

    @property
    def view_count(self) -> int:
        return 3

    def angles_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth, elevation) per view in radians, each of shape (3,)."""
        return np.array([0.0, np.pi / 2, 0.0]), np.array([0.0, 0.0, np.pi / 2])


@dataclass(frozen=True)
class OrbitSetup:
    """`azimuths` views evenly spaced around the object's Z axis, elevated by `elevation_deg`."""

    azimuths: int = 20
    elevation_deg: float = 60.0
    name: ClassVar[str] = "orbit"

    def __post_init__(self) -> None:
        _check_count("orbit", "azimuths", self.azimuths)
        if not -90.0 <= self.elevation_deg <= 90.0:
            raise ValueError(
                f"orbit setup: elevation_deg must lie in [-90, 90], got {self.elevation_deg}"
            )

    @property
    def view_count(self) -> int:
        return self.azimuths

    def angles_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth, elevation) per view in radians, each of shape (azimuths,)."""
        azimuth = 2.0 * np.pi * np.arange(self.azimuths) / self.azimuths
        return azimuth, np.full(self.azimuths, np.deg2rad(self.elevation_deg))


@dataclass(frozen=True)
class SphereSetup:
    """`azimuths` evenly spaced azimuths at each of `elevations` levels in (-90, 90) degrees."""

    azimuths: int = 7
    elevations: int = 4
    name: ClassVar[str] = "sphere"

    def __post_init__(self) -> None:
        _check_count("sphere", "azimuths", self.azimuths)
        _check_count("sphere", "elevations", self.elevations)

    @property
    def view_count(self) -> int:
        return self.azimuths * self.elevations

    def elevation_levels_deg(self) -> np.ndarray:
        """Elevation of each level in degrees: the centres of equal bands of [-90, 90]."""
        return -90.0 + (np.arange(self.elevations) + 0.5) * 180.0 / self.elevations

    def angles_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth, elevation) per view in radians, level-major, each of shape (view_count,)."""
        azimuth = 2.0 * np.pi * np.arange(self.azimuths) / self.azimuths
        elevation = np.deg2rad(self.elevation_levels_deg())
        return np.tile(azimuth, self.elevations), np.repeat(elevation, self.azimuths)


ViewpointSetup = OrthographicSetup | OrbitSetup | SphereSetup
SETUPS: dict[str, type[ViewpointSetup]] = {
    setup.name: setup for setup in (OrthographicSetup, OrbitSetup, SphereSetup)
}


def viewpoint_setup(name: str, **params: float) -> ViewpointSetup:
    """Setup by name ('orthographic', 'orbit', 'sphere') with its count/angle parameters."""
    if name not in SETUPS:
        raise ValueError(f"unknown viewpoint setup {name!r}; choose one of {sorted(SETUPS)}")
    try:
        return SETUPS[name](**params)
    except TypeError as error:
        raise ValueError(f"bad parameters for viewpoint setup {name!r}: {error}") from error


@lru_cache(maxsize=64)
def camera_rotations(setup: ViewpointSetup) -> np.ndarray:
    """Camera axes in the object frame, (V, 3, 3) with columns camera X, Y, Z (read-only)."""
    azimuth, elevation = setup.angles_rad()
    ca, sa, ce, se = np.cos(azimuth), np.sin(azimuth), np.cos(elevation), np.sin(elevation)
    towards_camera = np.stack([ce * ca, ce * sa, se], axis=-1)
    cam_z = -towards_camera
    cam_x = np.stack([-sa, ca, np.zeros_like(ca)], axis=-1)
    cam_y = np.cross(cam_z, cam_x)
    rotations = np.stack([cam_x, cam_y, cam_z], axis=-1)
    rotations.flags.writeable = False
    return rotations


def _check_count(setup: str, field: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{setup} setup: {field} must be a positive integer count, got {value!r}")
