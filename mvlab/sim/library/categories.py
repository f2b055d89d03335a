"""Generators for the 51 Washington RGB-D object categories (sizes in metres, real-world scale).

Each generator draws its shape, size and colour parameters from the generator it is given and
returns coloured parts; ``generate`` places them and attaches the category's material.
Neighbours that are hard to tell apart in the real data (lime/lemon, peach/orange,
food_box/cereal_box, marker/glue_stick) get overlapping sizes and colours here too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
import trimesh
from shapely import affinity
from shapely.geometry import Point, Polygon, box
from shapely.ops import unary_union

from mvlab.sim.library import shapes
from mvlab.sim.library.model import ObjectModel, Part, colour, placed, shade

Maker = Callable[[np.random.Generator], list[Part]]


@dataclass(frozen=True)
class Category:
    """A category's generator and material: effective density (kg/m^3), friction, and the
    collision grid (cells along x, y, z) for concave objects, None for convex-hull collision."""

    name: str
    density: float
    cells: tuple[int, int, int] | None
    friction: float
    make: Maker


REGISTRY: dict[str, Category] = {}


def _category(name: str, density: float, cells: tuple[int, int, int] | None = None,
              friction: float = 0.6) -> Callable[[Maker], Maker]:
    def register(make: Maker) -> Maker:
        REGISTRY[name] = Category(name, density, cells, friction, make)
        return make
    return register


def generate(name: str, rng: np.random.Generator) -> ObjectModel:
    """Generate one instance of category ``name`` with parameters drawn from ``rng``."""
    if name not in REGISTRY:
        raise ValueError(f"unknown object category {name!r}; known: {sorted(REGISTRY)}")
    cat = REGISTRY[name]
    return placed(name, cat.make(rng), cat.density, cat.cells, cat.friction)


# Collision grid for hollow vessels: 4 x 4 columns keep a wall piece's chord within about 3 %
# of the radius of the true wall, 3 layers keep the cavity open above the floor.
VESSEL = (4, 4, 3)

# Palettes (RGB in [0, 1]).
METAL = ((0.75, 0.75, 0.78), (0.62, 0.63, 0.66), (0.82, 0.8, 0.74))
BRIGHT = ((0.85, 0.12, 0.1), (0.1, 0.35, 0.8), (0.95, 0.75, 0.1), (0.15, 0.6, 0.25),
          (0.9, 0.45, 0.1), (0.55, 0.2, 0.65), (0.95, 0.95, 0.92), (0.1, 0.1, 0.12))
PASTEL = ((0.95, 0.8, 0.8), (0.8, 0.88, 0.95), (0.85, 0.95, 0.8), (0.95, 0.92, 0.75),
          (0.9, 0.9, 0.9), (0.85, 0.8, 0.92))
DARK = ((0.08, 0.08, 0.09), (0.2, 0.2, 0.22), (0.35, 0.35, 0.38), (0.15, 0.17, 0.3))
STEM = ((0.35, 0.25, 0.12), (0.3, 0.4, 0.12))
LEAF = ((0.2, 0.5, 0.15), (0.35, 0.62, 0.2), (0.5, 0.72, 0.3), (0.15, 0.38, 0.12))


@cache
def _sphere(subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    return shapes.directions(subdivisions)


def _polar(dirs: np.ndarray, axis: tuple = (0, 0, 1)) -> np.ndarray:
    """Angle (radians) between each direction and ``axis``."""
    return np.arccos(np.clip(dirs @ np.asarray(axis, dtype=float), -1.0, 1.0))


def _azimuth(dirs: np.ndarray) -> np.ndarray:
    return np.arctan2(dirs[:, 1], dirs[:, 0])


def _bell(angle: np.ndarray, width: float) -> np.ndarray:
    return np.exp(-((angle / width) ** 2))


def _blob(radii: np.ndarray, scale: tuple, flat: float) -> trimesh.Trimesh:
    """Star solid from relative radii on the unit sphere, scaled per axis, with a flat bottom."""
    dirs, faces = _sphere()
    mesh = shapes.star_solid(radii[:, None] * np.asarray(scale), dirs, faces)
    return shapes.flattened_bottom(mesh, flat)


def _stem(rng: np.random.Generator, top: float, length: float, radius: float) -> Part:
    """A short curved stalk rising from height ``top`` (sunk 3 mm into the fruit)."""
    bend = rng.uniform(0.2, 0.6)
    path = shapes.arc(length / bend, bend, 6, centre=(-length / bend, 0.0, top - 0.003))
    stalk = shapes.tube(path, radius, radius, (0, 1, 0), sides=8)
    return Part("stem", stalk, colour(rng, STEM))


def _side_band(rng: np.random.Generator, body: trimesh.Trimesh, tint: tuple, spread: float,
               name: str = "blush") -> Part:
    """A second colour covering one side of a round body (fruit blush, ball panel)."""
    yaw = rng.uniform(0, 2 * np.pi)
    axis = (np.cos(yaw), np.sin(yaw), rng.uniform(-0.3, 0.3))
    axis = np.asarray(axis) / np.linalg.norm(axis)
    centre = body.bounds.mean(axis=0) @ axis
    reach = float(np.ptp(body.bounds, axis=0).max())
    return Part(name, shapes.band(body, axis, centre + spread * reach / 2, centre + reach),
                colour(rng, [tint], 0.04))


# ---------------------------------------------------------------- fruit and vegetables


@_category("apple", density=830)
def _apple(rng):
    dirs, _ = _sphere()
    theta = _polar(dirs)
    radius = rng.uniform(0.032, 0.042)
    rel = (1 + shapes.bumps(dirs, rng, 4, 0.03, 0.6)
           - rng.uniform(0.12, 0.22) * _bell(theta, 0.45)
           - rng.uniform(0.06, 0.12) * _bell(np.pi - theta, 0.4)
           + rng.uniform(0.0, 0.08) * dirs[:, 2] * np.sin(theta))
    body = _blob(rel, (radius, radius, radius * rng.uniform(0.86, 0.98)), 0.004)
    skin = colour(rng, [(0.75, 0.1, 0.1), (0.55, 0.06, 0.08), (0.55, 0.78, 0.25),
                        (0.9, 0.78, 0.3)])
    parts = [Part("body", body, skin)]
    if rng.random() < 0.5:
        parts.append(_side_band(rng, body, (0.8, 0.15, 0.1), rng.uniform(-0.4, 0.2)))
    top = body.bounds[1, 2] - 0.2 * radius
    parts.append(_stem(rng, top, rng.uniform(0.01, 0.018), rng.uniform(0.0015, 0.0025)))
    return parts


def _citrus(rng, length: tuple, radius: tuple, tip: tuple, palette) -> list[Part]:
    """Prolate fruit lying along x with pointed ends (lemon, lime)."""
    dirs, _ = _sphere()
    tips = rng.uniform(*tip)
    rel = (1 + shapes.bumps(dirs, rng, 5, 0.02, 0.5)
           + tips * _bell(_polar(dirs, (1, 0, 0)), 0.3)
           + tips * rng.uniform(0.5, 1.0) * _bell(_polar(dirs, (-1, 0, 0)), 0.3))
    r = rng.uniform(*radius)
    body = _blob(rel, (rng.uniform(*length) / 2 / (1 + tips), r, r * rng.uniform(0.92, 1.0)),
                 0.003)
    return [Part("peel", body, colour(rng, palette, 0.04))]


@_category("lemon", density=950)
def _lemon(rng):
    return _citrus(rng, (0.062, 0.085), (0.026, 0.033), (0.06, 0.14),
                   [(0.95, 0.85, 0.2), (0.9, 0.82, 0.1), (0.8, 0.82, 0.25)])


@_category("lime", density=980)
def _lime(rng):
    return _citrus(rng, (0.048, 0.066), (0.022, 0.029), (0.02, 0.06),
                   [(0.3, 0.6, 0.15), (0.45, 0.7, 0.2), (0.68, 0.78, 0.22)])


@_category("orange", density=900)
def _orange(rng):
    dirs, _ = _sphere()
    radius = rng.uniform(0.034, 0.046)
    rel = (1 + shapes.bumps(dirs, rng, 4, 0.02, 0.6)
           - rng.uniform(0.02, 0.06) * _bell(_polar(dirs), 0.2))
    body = _blob(rel, (radius, radius, radius * rng.uniform(0.88, 0.98)), 0.004)
    return [Part("peel", body, colour(rng, [(0.95, 0.55, 0.1), (0.92, 0.45, 0.05),
                                             (0.95, 0.62, 0.2)], 0.04))]


@_category("peach", density=950)
def _peach(rng):
    dirs, _ = _sphere()
    radius = rng.uniform(0.03, 0.041)
    crease = np.abs(np.angle(np.exp(1j * (_azimuth(dirs) - rng.uniform(0, 2 * np.pi)))))
    rel = (1 + shapes.bumps(dirs, rng, 3, 0.02, 0.6)
           - rng.uniform(0.03, 0.07) * _bell(crease, 0.18) * np.sin(_polar(dirs))
           + rng.uniform(0.02, 0.06) * _bell(_polar(dirs), 0.3))
    body = _blob(rel, (radius, radius * rng.uniform(0.92, 1.0), radius * rng.uniform(0.92, 1.04)),
                 0.004)
    base = colour(rng, [(0.95, 0.7, 0.3), (0.93, 0.6, 0.25), (0.95, 0.78, 0.45)])
    return [Part("skin", body, base),
            _side_band(rng, body, (0.82, 0.25, 0.15), rng.uniform(-0.5, 0.3))]


@_category("tomato", density=950)
def _tomato(rng):
    dirs, _ = _sphere()
    theta = _polar(dirs)
    radius = rng.uniform(0.025, 0.04)
    lobes = int(rng.integers(4, 7))
    rel = (1 + rng.uniform(0.02, 0.05) * np.cos(lobes * _azimuth(dirs)) * np.sin(theta) ** 2
           - rng.uniform(0.05, 0.12) * _bell(theta, 0.35))
    body = _blob(rel, (radius, radius, radius * rng.uniform(0.72, 0.9)), 0.004)
    star = Polygon([(np.cos(a) * (0.6 if i % 2 else 1.0), np.sin(a) * (0.6 if i % 2 else 1.0))
                    for i, a in enumerate(np.linspace(0, 2 * np.pi, 10, endpoint=False))])
    star = affinity.scale(star, 0.45 * radius, 0.45 * radius, origin=(0, 0))
    top = body.bounds[1, 2] - 0.12 * radius
    calyx = shapes.extruded(star.union(Point(0, 0).buffer(0.15 * radius)), 0.002, top)
    return [Part("skin", body, colour(rng, [(0.85, 0.12, 0.08), (0.9, 0.3, 0.1),
                                             (0.7, 0.08, 0.06)])),
            Part("calyx", calyx, colour(rng, LEAF))]


@_category("bell_pepper", density=450)
def _bell_pepper(rng):
    dirs, _ = _sphere()
    theta = _polar(dirs)
    radius = rng.uniform(0.035, 0.046)
    lobes = int(rng.integers(3, 5))
    rel = (1 + rng.uniform(0.06, 0.11) * np.cos(lobes * _azimuth(dirs)) * np.sin(theta)
           - rng.uniform(0.15, 0.25) * _bell(theta, 0.4)
           - rng.uniform(0.05, 0.1) * _bell(np.pi - theta, 0.5)
           + 0.08 * dirs[:, 2])
    body = _blob(rel, (radius, radius, radius * rng.uniform(1.0, 1.3)), 0.006)
    skin = colour(rng, [(0.8, 0.08, 0.06), (0.95, 0.8, 0.1), (0.2, 0.5, 0.12), (0.95, 0.5, 0.05)])
    top = body.bounds[1, 2] - 0.25 * radius
    stem = shapes.cylinder(rng.uniform(0.004, 0.007), rng.uniform(0.012, 0.02), top)
    return [Part("skin", body, skin), Part("stem", stem, colour(rng, [LEAF[1]]))]


@_category("potato", density=1080)
def _potato(rng):
    dirs, _ = _sphere()
    rel = 1 + shapes.bumps(dirs, rng, 10, 0.07, 0.45)
    axes = (rng.uniform(0.04, 0.056), rng.uniform(0.027, 0.038), rng.uniform(0.022, 0.03))
    body = _blob(rel, axes, 0.004)
    return [Part("skin", body, colour(rng, [(0.7, 0.55, 0.35), (0.62, 0.45, 0.3),
                                             (0.75, 0.35, 0.3), (0.8, 0.68, 0.45)]))]


def _bulb(rng, radius: tuple, tip: tuple, cloves: int) -> trimesh.Trimesh:
    """Onion-like bulb: pointed top, flattened root, optional vertical cloves."""
    dirs, _ = _sphere()
    theta = _polar(dirs)
    r = rng.uniform(*radius)
    rel = (1 + rng.uniform(*tip) * _bell(theta, 0.35)
           - 0.12 * _bell(np.pi - theta, 0.5)
           + shapes.bumps(dirs, rng, 3, 0.02, 0.7))
    if cloves:
        rel -= 0.06 * np.abs(np.sin(cloves * _azimuth(dirs) / 2)) ** 0.5 * np.sin(theta)
    return _blob(rel, (r, r * rng.uniform(0.92, 1.0), r * rng.uniform(0.85, 1.0)), 0.004)


@_category("onion", density=950)
def _onion(rng):
    body = _bulb(rng, (0.03, 0.045), (0.15, 0.35), 0)
    skin = colour(rng, [(0.75, 0.5, 0.25), (0.55, 0.2, 0.3), (0.92, 0.9, 0.82)])
    root = shapes.band(body, (0, 0, 1), body.bounds[0, 2], body.bounds[0, 2] + 0.006)
    return [Part("skin", body, skin), Part("root", root, shade(skin, 0.6))]


@_category("garlic", density=800)
def _garlic(rng):
    body = _bulb(rng, (0.02, 0.03), (0.2, 0.4), int(rng.integers(6, 11)))
    skin = colour(rng, [(0.93, 0.9, 0.84), (0.9, 0.85, 0.78)], 0.03)
    streak = _side_band(rng, body, (0.75, 0.6, 0.7), rng.uniform(0.0, 0.6), "streak")
    return [Part("skin", body, skin), streak]


@_category("pear", density=1000)
def _pear(rng):
    low = rng.uniform(0.028, 0.04)
    high = low * rng.uniform(0.5, 0.68)
    gap = low * rng.uniform(1.0, 1.4)
    z = np.linspace(0.0, low + gap + high, 28)
    r_low = np.sqrt(np.clip(low**2 - (z - low) ** 2, 0, None))
    r_high = np.sqrt(np.clip(high**2 - (z - low - gap) ** 2, 0, None))
    blend = np.interp(z, [low, low + gap], [0.9 * low, high])
    blend[(z < low) | (z > low + gap)] = 0
    r = np.convolve(np.pad(np.maximum.reduce([r_low, r_high, blend]), 2, mode="edge"),
                    np.ones(5) / 5, mode="valid")
    r[[0, -1]] = 0.0
    r[1] = max(r[1], 0.25 * low)
    body = shapes.flattened_bottom(shapes.revolved(np.column_stack([r, z])), 0.15 * low)
    skin = colour(rng, [(0.65, 0.78, 0.25), (0.85, 0.78, 0.3), (0.65, 0.45, 0.2)])
    parts = [Part("skin", body, skin)]
    if rng.random() < 0.5:
        parts.append(_side_band(rng, body, (0.75, 0.3, 0.15), rng.uniform(-0.2, 0.4)))
    parts.append(_stem(rng, z[-1], rng.uniform(0.012, 0.025), rng.uniform(0.0015, 0.0025)))
    return parts


@_category("banana", density=950, cells=(6, 2, 1))
def _banana(rng):
    length = rng.uniform(0.15, 0.22)
    bend = rng.uniform(0.9, 1.5)
    bend_radius = length / bend
    n = 24
    path = shapes.arc(bend_radius, bend, n, start=-np.pi / 2 - bend / 2)
    path = path[:, [0, 2, 1]]
    t = np.linspace(0.0, 1.0, n)
    radius = rng.uniform(0.015, 0.02) * np.clip(np.sin(np.pi * t) ** 0.6, 0.25, None)
    ridges = int(rng.integers(4, 6))
    section = 1 + 0.05 * np.cos(ridges * np.linspace(0, 2 * np.pi, 20, endpoint=False))
    fruit = shapes.tube(path, radius, radius, (0, 0, 1), section, sides=20)
    stalk_dir = path[-1] - path[-2]
    stalk_dir /= np.linalg.norm(stalk_dir)
    stalk_path = path[-1] + np.outer(np.linspace(-0.004, 0.018, 4), stalk_dir)
    stalk = shapes.tube(stalk_path, 0.004, 0.004, (0, 0, 1), sides=8)
    skin = colour(rng, [(0.95, 0.85, 0.2), (0.85, 0.85, 0.25), (0.92, 0.78, 0.15)])
    return [Part("skin", fruit, skin), Part("stalk", stalk, colour(rng, [(0.35, 0.3, 0.12)]))]


@_category("mushroom", density=550)
def _mushroom(rng):
    cap_r = rng.uniform(0.018, 0.035)
    stem_r = cap_r * rng.uniform(0.35, 0.5)
    stem_h = cap_r * rng.uniform(0.6, 1.0)
    dome = cap_r * rng.uniform(0.55, 0.85)
    a = np.linspace(0, np.pi / 2, 12)
    profile = np.vstack([[0, 0], [stem_r * 0.95, 0], [stem_r, stem_h],
                         [cap_r * 0.85, stem_h], [cap_r, stem_h + 0.15 * dome],
                         np.column_stack([cap_r * np.cos(a[1:-1]),
                                          stem_h + 0.15 * dome + dome * np.sin(a[1:-1])]),
                         [0, stem_h + 1.15 * dome]])
    body = shapes.revolved(profile)
    cap = shapes.band(body, (0, 0, 1), stem_h + 0.05 * dome, stem_h + 2 * dome)
    flesh = colour(rng, [(0.92, 0.88, 0.8), (0.85, 0.78, 0.68)], 0.03)
    return [Part("stem", body, flesh),
            Part("cap", cap, colour(rng, [(0.55, 0.4, 0.28), (0.9, 0.86, 0.78),
                                           (0.7, 0.55, 0.38)]))]


@_category("greens", density=400)
def _greens(rng):
    dirs, faces = _sphere(3)
    parts = []
    count = int(rng.integers(4, 8))
    for k in range(count):
        length = rng.uniform(0.05, 0.09)
        axes = (length, rng.uniform(0.45, 0.7) * length / 1.0, rng.uniform(0.003, 0.005))
        rad = shapes.superquadric_radius(dirs, axes, 2.0, 2.0)
        leaf = shapes.star_solid(rad * (1 + shapes.bumps(dirs, rng, 5, 0.12, 0.5)), dirs, faces)
        verts = np.array(leaf.vertices)
        waves = rng.uniform(40, 90, size=2)
        verts[:, 2] += rng.uniform(0.003, 0.007) * np.sin(waves[0] * verts[:, 0]) * np.cos(
            waves[1] * verts[:, 1] + rng.uniform(0, np.pi))
        leaf = trimesh.Trimesh(verts, leaf.faces, process=False)
        leaf.apply_translation([0.8 * length, 0, 0])
        leaf = shapes.rotated(leaf, rng.uniform(-0.5, -0.05), (0, 1, 0))
        leaf = shapes.rotated(leaf, 2 * np.pi * k / count + rng.uniform(-0.3, 0.3), (0, 0, 1))
        parts.append(Part(f"leaf_{k}", leaf, colour(rng, LEAF, 0.06)))
    return parts


# ---------------------------------------------------------------- round things


@_category("ball", density=350, friction=0.8)
def _ball(rng):
    dirs, faces = _sphere()
    radius = rng.uniform(0.03, 0.06)
    body = shapes.flattened_bottom(shapes.star_solid(np.full(len(dirs), radius), dirs, faces),
                                   0.03 * radius)
    main = colour(rng, BRIGHT)
    parts = [Part("shell", body, main)]
    for k in range(int(rng.integers(1, 3))):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        width = rng.uniform(0.15, 0.4) * radius
        offset = rng.uniform(-0.5, 0.5) * radius
        centre = body.bounds.mean(axis=0) @ axis + offset
        stripe = shapes.band(body, axis, centre - width / 2, centre + width / 2)
        parts.append(Part(f"stripe_{k}", stripe, colour(rng, BRIGHT)))
    return parts


# ---------------------------------------------------------------- vessels (hollow, concave)


def _vessel(outer: np.ndarray, inner: np.ndarray) -> trimesh.Trimesh:
    """Hollow solid of revolution: outer profile minus the cavity profile (both axis to axis)."""
    return shapes.difference(shapes.revolved(outer), [shapes.revolved(inner)])


def _handle(radius: float, height: float, wall_x: float, z_mid: float, width: float,
            thickness: float, side: float = 1.0) -> trimesh.Trimesh:
    """C-shaped strap handle in the xz plane whose ends sink into a wall at x = side * wall_x."""
    centre = (side * (wall_x + 0.3 * radius), 0.0, z_mid)
    reach = np.arcsin(np.clip(0.3 + thickness / radius, 0, 0.9))
    if side > 0:
        path = shapes.arc(radius, np.pi + 2 * reach, 16, centre, start=-np.pi / 2 - reach)
    else:
        path = shapes.arc(radius, np.pi + 2 * reach, 16, centre, start=np.pi / 2 - reach)
    path[:, 2] = z_mid + (path[:, 2] - z_mid) * height / (2 * radius)
    return shapes.tube(path, thickness, width, (0, 1, 0), sides=12)


@_category("coffee_mug", density=2300, cells=VESSEL)
def _coffee_mug(rng):
    r = rng.uniform(0.036, 0.045)
    h = rng.uniform(0.08, 0.105)
    wall = rng.uniform(0.004, 0.006)
    top = r * rng.uniform(1.0, 1.12)
    outer = np.array([[0, 0], [r - 0.004, 0], [r, 0.004], [top, h], [0, h]])
    cavity = np.array([[0, 0.007], [r - wall, 0.007], [top - wall, h], [top - wall, h + 0.01],
                       [0, h + 0.01]])
    cup = _vessel(outer, cavity)
    grip = _handle(h * 0.28, h * 0.65, r, h * 0.52, rng.uniform(0.006, 0.009),
                   rng.uniform(0.004, 0.006))
    body = shapes.difference(shapes.union([cup, grip]), [shapes.revolved(cavity)])
    glaze = colour(rng, BRIGHT + PASTEL)
    parts = [Part("body", body, glaze)]
    if rng.random() < 0.6:
        lo = rng.uniform(0.25, 0.5) * h
        hi = lo + rng.uniform(0.15, 0.35) * h
        parts.append(Part("print", shapes.band(cup, (0, 0, 1), lo, hi), colour(rng, BRIGHT)))
    return parts


def _dish(rng, radius: tuple, height: tuple, base: tuple, wall: tuple, power: float):
    """Revolved bowl or plate: base disc, curved wall (power shapes the curve), open top."""
    r = rng.uniform(*radius)
    h = rng.uniform(*height)
    rb = r * rng.uniform(*base)
    w = rng.uniform(*wall)
    t = np.linspace(0, 1, 12)
    curve = np.column_stack([rb + (r - rb) * t, h * t**power])
    outer = np.vstack([[0, 0], curve, [0, h]])
    inner_curve = np.column_stack([np.maximum(rb - w + (r - rb) * t, 0.3 * rb),
                                   w + (h - w) * t**power])
    cavity = np.vstack([[0, w], inner_curve[:-1], [r - w, h], [r - w, h + 0.01], [0, h + 0.01]])
    return _vessel(outer, cavity), r, h


@_category("bowl", density=2300, cells=VESSEL)
def _bowl(rng):
    body, r, h = _dish(rng, (0.06, 0.09), (0.045, 0.08), (0.4, 0.55), (0.004, 0.006), 1.8)
    glaze = colour(rng, BRIGHT + PASTEL)
    rim = shapes.band(body, (0, 0, 1), h - rng.uniform(0.004, 0.012), h + 0.001)
    return [Part("body", body, glaze), Part("rim", rim, colour(rng, BRIGHT + DARK))]


@_category("plate", density=2300, cells=(4, 4, 2))
def _plate(rng):
    body, r, h = _dish(rng, (0.1, 0.135), (0.015, 0.028), (0.55, 0.7), (0.004, 0.005), 2.5)
    glaze = colour(rng, PASTEL + ((0.97, 0.97, 0.95),))
    rim = shapes.band(body, (0, 0, 1), h - rng.uniform(0.002, 0.006), h + 0.001)
    return [Part("body", body, glaze), Part("rim", rim, colour(rng, BRIGHT))]


@_category("pitcher", density=1200, cells=VESSEL)
def _pitcher(rng):
    r = rng.uniform(0.05, 0.07)
    h = rng.uniform(0.15, 0.22)
    neck = r * rng.uniform(0.7, 0.85)
    lip = r * rng.uniform(0.85, 1.0)
    wall = rng.uniform(0.004, 0.006)
    outer = np.array([[0, 0], [r * 0.92, 0], [r, 0.1 * h], [r, 0.5 * h], [neck, 0.82 * h],
                      [lip, h], [0, h]])
    floor = max(1.5 * wall, 0.05 * h)
    cavity = np.array([[0, floor], [r - wall, floor], [r - wall, 0.5 * h],
                       [neck - wall, 0.82 * h], [lip - wall, h], [lip - wall, h + 0.01],
                       [0, h + 0.01]])
    jug = _vessel(outer, cavity)
    grip = _handle(h * 0.22, h * 0.6, r * 0.9, h * 0.55, rng.uniform(0.01, 0.016),
                   rng.uniform(0.005, 0.007), side=-1.0)
    body = shapes.difference(shapes.union([jug, grip]), [shapes.revolved(cavity)])
    parts = [Part("body", body, colour(rng, PASTEL + BRIGHT))]
    if rng.random() < 0.5:
        lo = rng.uniform(0.2, 0.4) * h
        parts.append(Part("stripe", shapes.band(jug, (0, 0, 1), lo, lo + 0.1 * h),
                          colour(rng, BRIGHT)))
    return parts


@_category("cap", density=300, cells=VESSEL, friction=0.9)
def _cap(rng):
    r = rng.uniform(0.085, 0.1)
    h = r * rng.uniform(0.65, 0.85)
    t = rng.uniform(0.003, 0.004)
    a = np.linspace(0, np.pi / 2, 12)
    outer = np.vstack([[0, 0], np.column_stack([r * np.cos(a), h * np.sin(a)])[:-1], [0, h]])
    cavity = np.vstack([[0, -0.01], [r - t, -0.01],
                        np.column_stack([(r - t) * np.cos(a), (h - t) * np.sin(a)])[:-1],
                        [0, h - t]])
    crown = _vessel(outer, cavity)
    visor = Polygon(Point(0, 0).buffer(1.0, 24)).intersection(box(-1, 0, 1, 1))
    reach = rng.uniform(0.06, 0.075)
    visor = affinity.translate(affinity.scale(visor, r * 0.9, 0.45 * r + reach, origin=(0, 0)),
                               0, r * 0.55)
    visor = visor.difference(Point(0, 0).buffer(r - t / 2, 32))
    brim = shapes.extruded(visor, t, 0.0)
    button = shapes.cylinder(0.007, 0.004, h - 0.002)
    fabric = colour(rng, BRIGHT + DARK)
    accent = colour(rng, BRIGHT) if rng.random() < 0.5 else fabric
    return [Part("crown", crown, fabric), Part("brim", brim, accent),
            Part("button", button, accent)]


# ---------------------------------------------------------------- bottles, cans, jars, cups


def _labelled(rng, body: trimesh.Trimesh, base, lo: float, hi: float,
              palette=BRIGHT) -> list[Part]:
    """Body in its base colour plus a label band (z in [lo, hi]) with an optional stripe."""
    label = colour(rng, palette)
    parts = [Part("body", body, base), Part("label", shapes.band(body, (0, 0, 1), lo, hi), label)]
    if rng.random() < 0.6:
        mid = rng.uniform(lo, hi)
        width = rng.uniform(0.1, 0.25) * (hi - lo)
        parts.append(Part("stripe", shapes.band(body, (0, 0, 1), mid - width / 2,
                                                min(mid + width / 2, hi), gap=0.0008),
                          colour(rng, BRIGHT)))
    return parts


def _bottle_profile(r: float, h: float, neck: float, shoulder: float, ridges: int) -> np.ndarray:
    z = np.linspace(0.02 * h, shoulder * h, 12)
    rz = r * (1 - 0.03 * (np.sin(np.linspace(0, ridges * np.pi, 12)) ** 2))
    a = np.linspace(0, np.pi / 2, 8)[1:]
    top = np.column_stack([neck + (r - neck) * np.cos(a),
                           shoulder * h + (0.92 - shoulder) * h * np.sin(a)])
    return np.vstack([[0, 0], [0.9 * r, 0], np.column_stack([rz, z]), top, [neck, h], [0, h]])


@_category("water_bottle", density=300)
def _water_bottle(rng):
    r = rng.uniform(0.031, 0.04)
    h = rng.uniform(0.17, 0.24)
    neck = rng.uniform(0.012, 0.015)
    body = shapes.revolved(_bottle_profile(r, h, neck, rng.uniform(0.65, 0.78),
                                           int(rng.integers(0, 6))))
    cap = shapes.cylinder(neck * 1.15, rng.uniform(0.012, 0.02), h - 0.004)
    plastic = colour(rng, [(0.78, 0.86, 0.93), (0.7, 0.85, 0.8), (0.85, 0.88, 0.9)], 0.04)
    lo = rng.uniform(0.3, 0.45) * h
    parts = _labelled(rng, body, plastic, lo, lo + rng.uniform(0.12, 0.25) * h)
    return [*parts, Part("cap", cap, colour(rng, BRIGHT))]


@_category("shampoo", density=600)
def _shampoo(rng):
    r = rng.uniform(0.028, 0.04)
    h = rng.uniform(0.14, 0.22)
    neck = rng.uniform(0.01, 0.014)
    body = shapes.revolved(_bottle_profile(r, h, neck, rng.uniform(0.75, 0.88), 0))
    body.apply_scale([1.0, rng.uniform(0.45, 0.7), 1.0])
    cap = shapes.rounded_box((2.6 * neck, 2.0 * neck, rng.uniform(0.02, 0.03)), 0.003)
    cap.apply_translation([0, 0, h - 0.003 + cap.extents[2] / 2])
    lo = rng.uniform(0.2, 0.35) * h
    parts = _labelled(rng, body, colour(rng, BRIGHT + PASTEL), lo,
                      lo + rng.uniform(0.2, 0.4) * h, PASTEL + BRIGHT)
    return [*parts, Part("cap", cap, colour(rng, BRIGHT + DARK))]


@_category("soda_can", density=1050)
def _soda_can(rng):
    r = rng.uniform(0.0325, 0.0335)
    h = rng.uniform(0.115, 0.123)
    profile = np.array([[0, 0], [0.8 * r, 0], [r, 0.01], [r, h - 0.014], [0.82 * r, h - 0.002],
                        [0.84 * r, h], [0, h]])
    body = shapes.revolved(profile)
    return _labelled(rng, body, colour(rng, METAL, 0.02), 0.012, h - 0.016)


@_category("food_can", density=1050)
def _food_can(rng):
    r = rng.uniform(0.033, 0.052)
    h = rng.uniform(0.05, 0.125)
    rim = 0.0025
    profile = np.array([[0, 0], [r, 0], [r, rim], [0.985 * r, 2 * rim], [0.985 * r, h - 2 * rim],
                        [r, h - rim], [r, h], [0, h]])
    body = shapes.revolved(profile)
    return _labelled(rng, body, colour(rng, METAL, 0.02), 2.5 * rim, h - 2.5 * rim,
                     BRIGHT + PASTEL)


@_category("food_jar", density=1200)
def _food_jar(rng):
    r = rng.uniform(0.03, 0.048)
    h = rng.uniform(0.07, 0.15)
    neck = r * rng.uniform(0.75, 0.9)
    lid_h = rng.uniform(0.012, 0.02)
    a = np.linspace(0, np.pi / 2, 6)
    profile = np.vstack([[0, 0], [0.85 * r, 0], [r, 0.012], [r, 0.8 * (h - lid_h)],
                         np.column_stack([neck + (r - neck) * np.cos(a[1:]),
                                          0.8 * (h - lid_h) + 0.2 * (h - lid_h) * np.sin(a[1:])]),
                         [0, h - lid_h]])
    body = shapes.revolved(profile)
    lid = shapes.cylinder(neck * 1.06, lid_h + 0.002, h - lid_h - 0.002)
    contents = colour(rng, [(0.55, 0.1, 0.12), (0.6, 0.4, 0.2), (0.45, 0.55, 0.2),
                            (0.9, 0.6, 0.2), (0.85, 0.82, 0.7)])
    lo = rng.uniform(0.2, 0.35) * h
    parts = _labelled(rng, body, contents, lo, lo + rng.uniform(0.2, 0.35) * h, PASTEL + BRIGHT)
    return [*parts, Part("lid", lid, colour(rng, METAL + BRIGHT))]


@_category("food_cup", density=800)
def _food_cup(rng):
    rb = rng.uniform(0.022, 0.034)
    rt = rb * rng.uniform(1.15, 1.4)
    h = rng.uniform(0.045, 0.095)
    profile = np.array([[0, 0], [rb, 0], [rt, h - 0.003], [rt * 1.06, h - 0.003],
                        [rt * 1.06, h], [0, h]])
    body = shapes.revolved(profile)
    parts = _labelled(rng, body, colour(rng, PASTEL + BRIGHT), 0.2 * h, 0.8 * h)
    lid = shapes.band(body, (0, 0, 1), h - 0.0015, h + 0.001)
    return [*parts, Part("lid", lid, colour(rng, METAL + ((0.95, 0.95, 0.95),)))]


@_category("lightbulb", density=200)
def _lightbulb(rng):
    base_r = rng.uniform(0.012, 0.0135)
    base_h = rng.uniform(0.02, 0.026)
    glass_r = rng.uniform(0.026, 0.036)
    centre = base_h + 0.012 + glass_r * 0.85
    a = np.linspace(-np.pi / 2 + 0.6, np.pi / 2, 14)
    profile = np.vstack([[0, 0], [0.005, 0], [0.006, 0.004], [base_r, 0.005], [base_r, base_h],
                         [base_r * 1.05, base_h + 0.006],
                         np.column_stack([glass_r * np.cos(a), centre + glass_r * np.sin(a)])[:-1],
                         [0, centre + glass_r]])
    bulb = shapes.lay_on_side(shapes.revolved(profile))
    glass = colour(rng, [(0.96, 0.96, 0.94), (0.95, 0.93, 0.8), (0.9, 0.92, 0.95)], 0.02)
    metal = colour(rng, METAL + ((0.8, 0.65, 0.35),), 0.03)
    parts = [Part("glass", bulb, glass),
             Part("base", shapes.band(bulb, (1, 0, 0), 0.004, base_h + 0.003), metal),
             Part("contact", shapes.band(bulb, (1, 0, 0), -0.001, 0.004), DARK[0] + (1.0,))]
    return parts


# ---------------------------------------------------------------- sticks and cylinders


@_category("dry_battery", density=2800)
def _dry_battery(rng):
    radius, length = [(0.0072, 0.0505), (0.0052, 0.0445), (0.013, 0.05), (0.0171, 0.0615)][
        int(rng.integers(4))]
    radius *= rng.uniform(0.98, 1.02)
    nub = 0.0015
    profile = np.array([[0, 0], [radius, 0], [radius, length - nub], [0.35 * radius, length - nub],
                        [0.3 * radius, length], [0, length]])
    cell = shapes.lay_on_side(shapes.revolved(profile))
    wrap = colour(rng, BRIGHT)
    top = rng.uniform(0.2, 0.4) * length
    return [Part("wrap", cell, wrap),
            Part("band", shapes.band(cell, (1, 0, 0), length - nub - top, length - nub - 0.001),
                 colour(rng, BRIGHT + ((0.72, 0.45, 0.2),))),
            Part("terminal", shapes.band(cell, (1, 0, 0), length - nub - 0.0005, length + 0.001),
                 colour(rng, METAL, 0.02)),
            Part("base", shapes.band(cell, (1, 0, 0), -0.001, 0.0008), colour(rng, METAL, 0.02))]


def _stick(rng, radius: tuple, length: tuple, cap: tuple, body_palette, cap_palette,
           clip: bool) -> list[Part]:
    """Capped cylinder lying along x (marker, glue stick): body, cap, optional pocket clip."""
    r = rng.uniform(*radius)
    length_m = rng.uniform(*length)
    tip = r * rng.uniform(0.4, 0.8)
    profile = np.array([[0, 0], [0.9 * r, 0], [r, 0.002], [r, length_m - 0.003],
                        [tip, length_m], [0, length_m]])
    rod = shapes.lay_on_side(shapes.revolved(profile))
    cap_len = rng.uniform(*cap) * length_m
    cap_part = shapes.band(rod, (1, 0, 0), length_m - cap_len, length_m + 0.001, grow=0.06)
    cap_colour = colour(rng, cap_palette)
    parts = [Part("body", rod, colour(rng, body_palette)), Part("cap", cap_part, cap_colour)]
    if clip:
        bar = shapes.rounded_box((0.7 * cap_len, 0.25 * r + 0.002, 0.003), 0.001)
        bar.apply_translation([length_m - 0.55 * cap_len, 0, r * 1.05])
        parts.append(Part("clip", bar, cap_colour))
    lo = rng.uniform(0.15, 0.3) * length_m
    parts.append(Part("label", shapes.band(rod, (1, 0, 0), lo, lo + rng.uniform(0.2, 0.35)
                                           * length_m), colour(rng, BRIGHT + PASTEL)))
    return parts


@_category("marker", density=700)
def _marker(rng):
    return _stick(rng, (0.0065, 0.0095), (0.11, 0.14), (0.3, 0.4), BRIGHT + PASTEL, BRIGHT,
                  bool(rng.random() < 0.7))


@_category("glue_stick", density=900)
def _glue_stick(rng):
    return _stick(rng, (0.0085, 0.0145), (0.075, 0.115), (0.25, 0.35), BRIGHT + PASTEL, BRIGHT,
                  False)


@_category("flashlight", density=1000)
def _flashlight(rng):
    r = rng.uniform(0.011, 0.019)
    length = rng.uniform(0.1, 0.2)
    head = r * rng.uniform(1.15, 1.6)
    head_len = rng.uniform(0.2, 0.3) * length
    profile = np.array([[0, 0], [0.9 * r, 0], [r, 0.003], [r, length - head_len],
                        [head, length - 0.3 * head_len], [head, length], [0, length]])
    torch_body = shapes.lay_on_side(shapes.revolved(profile))
    switch = shapes.rounded_box((0.012, 0.008, 0.006), 0.002)
    switch.apply_translation([0.5 * length, 0, r])
    shell = colour(rng, DARK + METAL + ((0.8, 0.1, 0.1), (0.1, 0.3, 0.75),))
    return [Part("body", shapes.union([torch_body, switch]), shell),
            Part("head", shapes.band(torch_body, (1, 0, 0), length - head_len, length - 0.002),
                 colour(rng, METAL + DARK)),
            Part("lens", shapes.band(torch_body, (1, 0, 0), length - 0.002, length + 0.001),
                 colour(rng, [(0.95, 0.95, 0.85)], 0.03))]


@_category("toothpaste", density=1100)
def _toothpaste(rng):
    r = rng.uniform(0.014, 0.02)
    length = rng.uniform(0.12, 0.19)
    t = np.linspace(0, 1, 16)
    path = np.column_stack([t * length, np.zeros_like(t), np.zeros_like(t)])
    half_width = r * (1 + 0.55 * t**1.5)
    half_height = r * np.clip(1 - t**1.3, 0.08, None)
    tube_body = shapes.tube(path, half_width, half_height, (0, 0, 1), sides=20)
    cap_r = r * rng.uniform(0.55, 0.75)
    cap = shapes.lay_on_side(shapes.cylinder(cap_r, rng.uniform(0.01, 0.02)))
    cap.apply_translation([-cap.bounds[1, 0] + 0.002, 0, 0])
    base = colour(rng, [(0.95, 0.95, 0.95), (0.85, 0.1, 0.1), (0.1, 0.3, 0.75)])
    lo = rng.uniform(0.2, 0.35) * length
    return [Part("tube", tube_body, base),
            Part("label", shapes.band(tube_body, (1, 0, 0), lo, lo + rng.uniform(0.2, 0.35)
                                      * length), colour(rng, BRIGHT)),
            Part("crimp", shapes.band(tube_body, (1, 0, 0), length * 0.94, length + 0.001),
                 colour(rng, BRIGHT + METAL)),
            Part("cap", cap, colour(rng, BRIGHT + ((0.95, 0.95, 0.95),)))]


# ---------------------------------------------------------------- boxes and slabs


def _slab_parts(rng, extents: tuple, radius: float, base, bands: int, axis: int) -> list[Part]:
    """Rounded box centred at the origin with ``bands`` coloured stripes across ``axis``."""
    body = shapes.rounded_box(extents, radius)
    parts = [Part("body", body, base)]
    direction = np.eye(3)[axis]
    half = extents[axis] / 2
    for k in range(bands):
        lo = rng.uniform(-half, 0.6 * half)
        hi = min(lo + rng.uniform(0.1, 0.4) * extents[axis], half + 0.001)
        parts.append(Part(f"band_{k}", shapes.band(body, direction, lo, hi, grow=0.003 * (k + 1),
                                                       gap=0.0004 * (k + 1)),
                          colour(rng, BRIGHT + PASTEL)))
    return parts


def _product_box(rng, width: tuple, depth: tuple, height: tuple) -> list[Part]:
    extents = (rng.uniform(*width), rng.uniform(*depth), rng.uniform(*height))
    return _slab_parts(rng, extents, 0.0015, colour(rng, BRIGHT + PASTEL),
                       int(rng.integers(1, 4)), 2)


@_category("cereal_box", density=150)
def _cereal_box(rng):
    return _product_box(rng, (0.14, 0.21), (0.05, 0.085), (0.19, 0.31))


@_category("food_box", density=250)
def _food_box(rng):
    return _product_box(rng, (0.08, 0.17), (0.03, 0.065), (0.1, 0.21))


@_category("kleenex", density=80)
def _kleenex(rng):
    if rng.random() < 0.5:
        extents = (rng.uniform(0.11, 0.125),) * 2 + (rng.uniform(0.12, 0.135),)
    else:
        extents = (rng.uniform(0.22, 0.25), rng.uniform(0.11, 0.125), rng.uniform(0.08, 0.1))
    parts = _slab_parts(rng, extents, 0.003, colour(rng, PASTEL + BRIGHT),
                        int(rng.integers(0, 3)), 0)
    slot = affinity.scale(Point(0, 0).buffer(1.0, 24), 0.3 * extents[0], 0.22 * extents[1])
    opening = shapes.extruded(slot, 0.002, extents[2] / 2 - 0.0015)
    dirs, faces = _sphere(3)
    puff_r = shapes.superquadric_radius(dirs, (0.25 * extents[0], 0.15 * extents[1], 0.025),
                                        2.0, 2.0)
    puff = shapes.star_solid(puff_r * (1 + shapes.bumps(dirs, rng, 6, 0.2, 0.5)), dirs, faces)
    puff.apply_translation([0, 0, extents[2] / 2])
    return [*parts, Part("opening", opening, colour(rng, PASTEL, 0.03)),
            Part("tissue", puff, (0.97, 0.97, 0.97, 1.0))]


@_category("binder", density=200)
def _binder(rng):
    extents = (rng.uniform(0.26, 0.31), rng.uniform(0.24, 0.29), rng.uniform(0.025, 0.07))
    cover = colour(rng, BRIGHT + DARK)
    body = shapes.rounded_box(extents, 0.004)
    spine = shapes.band(body, (1, 0, 0), -extents[0] / 2 - 0.001, -extents[0] / 2 + 0.02)
    label = shapes.band(spine, (0, 1, 0), -0.3 * extents[1], 0.1 * extents[1], grow=0.01)
    return [Part("cover", body, cover), Part("spine", spine, shade(cover, 0.7)),
            Part("label", label, colour(rng, PASTEL))]


@_category("notebook", density=650)
def _notebook(rng):
    extents = (rng.uniform(0.15, 0.28), rng.uniform(0.1, 0.22), rng.uniform(0.005, 0.02))
    pages = shapes.rounded_box(extents, 0.001)
    cover = colour(rng, BRIGHT + PASTEL + DARK)
    half = extents[2] / 2
    parts = [Part("pages", pages, (0.96, 0.95, 0.9, 1.0)),
             Part("front", shapes.band(pages, (0, 0, 1), half - 0.0008, half + 0.001), cover),
             Part("back", shapes.band(pages, (0, 0, 1), -half - 0.001, -half + 0.0008), cover)]
    if rng.random() < 0.6:
        parts.append(Part("spiral", shapes.band(pages, (1, 0, 0), -extents[0] / 2 - 0.001,
                                                -extents[0] / 2 + 0.008, grow=0.02),
                          colour(rng, METAL + DARK)))
    return parts


def _face_panel(extents: tuple, top: float, size: tuple, offset: tuple = (0.0, 0.0),
                thickness: float = 0.0015, radius: float = 0.001) -> trimesh.Trimesh:
    """Thin panel (screen, keypad, display) sitting on a slab's top face at height ``top``."""
    panel = shapes.rounded_box((size[0] * extents[0], size[1] * extents[1], thickness), radius)
    panel.apply_translation([offset[0] * extents[0], offset[1] * extents[1],
                             top + thickness / 2 - 0.0008])
    return panel


@_category("cell_phone", density=1300)
def _cell_phone(rng):
    extents = (rng.uniform(0.05, 0.075), rng.uniform(0.1, 0.145), rng.uniform(0.009, 0.018))
    body = shapes.rounded_box(extents, rng.uniform(0.003, 0.008))
    screen = _face_panel(extents, extents[2] / 2, (0.88, rng.uniform(0.55, 0.82)),
                         (0.0, rng.uniform(0.0, 0.08)))
    return [Part("body", body, colour(rng, DARK + METAL + ((0.8, 0.1, 0.12), (0.95, 0.95, 0.95),))),
            Part("screen", screen, colour(rng, [(0.05, 0.06, 0.1), (0.15, 0.25, 0.3)], 0.03))]


@_category("calculator", density=600)
def _calculator(rng):
    extents = (rng.uniform(0.07, 0.09), rng.uniform(0.13, 0.17), rng.uniform(0.01, 0.02))
    body = shapes.rounded_box(extents, 0.003)
    display = _face_panel(extents, extents[2] / 2, (0.8, 0.2), (0.0, 0.33))
    keys = _face_panel(extents, extents[2] / 2, (0.85, 0.58), (0.0, -0.12), 0.003)
    shell = colour(rng, DARK + METAL)
    return [Part("body", body, shell),
            Part("display", display, colour(rng, [(0.6, 0.68, 0.58), (0.3, 0.35, 0.35)], 0.03)),
            Part("keys", keys, colour(rng, DARK + PASTEL + ((0.85, 0.3, 0.15),)))]


@_category("keyboard", density=450)
def _keyboard(rng):
    extents = (rng.uniform(0.36, 0.46), rng.uniform(0.12, 0.17), rng.uniform(0.018, 0.03))
    body = shapes.rounded_box(extents, 0.004)
    keys = _face_panel(extents, extents[2] / 2, (0.94, 0.82), thickness=0.008)
    key_colour = colour(rng, DARK + ((0.92, 0.92, 0.9),))
    parts = [Part("frame", body, colour(rng, DARK + ((0.85, 0.85, 0.83),))),
             Part("keys", keys, key_colour)]
    rows = 5
    pitch = 0.82 * extents[1] / rows
    for k in range(1, rows):
        y = -0.41 * extents[1] + k * pitch
        parts.append(Part(f"gap_{k}", shapes.band(keys, (0, 1, 0), y - 0.0012, y + 0.0012),
                          shade(key_colour, 0.55 if key_colour[0] > 0.5 else 1.8)))
    return parts


@_category("camera", density=900)
def _camera(rng):
    extents = (rng.uniform(0.09, 0.115), rng.uniform(0.02, 0.035), rng.uniform(0.055, 0.066))
    body = shapes.rounded_box(extents, rng.uniform(0.003, 0.008))
    lens_r = rng.uniform(0.012, 0.018)
    lens_len = rng.uniform(0.006, 0.016)
    lens = shapes.rotated(shapes.cylinder(lens_r, lens_len + 0.002), np.pi / 2, (1, 0, 0))
    lens.apply_translation([rng.uniform(-0.1, 0.15) * extents[0], -extents[1] / 2 + 0.002,
                            0.0])
    button = shapes.cylinder(0.004, 0.003, extents[2] / 2 - 0.001)
    button.apply_translation([0.3 * extents[0], 0, 0])
    glass = shapes.band(lens, (0, -1, 0), extents[1] / 2 + lens_len - 0.0005,
                        extents[1] / 2 + lens_len + 0.002)
    return [Part("body", body, colour(rng, DARK + METAL + ((0.75, 0.1, 0.12),))),
            Part("lens", lens, colour(rng, DARK)), Part("glass", glass, (0.1, 0.12, 0.2, 1.0)),
            Part("button", button, colour(rng, METAL))]


@_category("hand_towel", density=250, friction=0.9)
def _hand_towel(rng):
    dirs, faces = _sphere()
    axes = (rng.uniform(0.075, 0.125), rng.uniform(0.05, 0.08), rng.uniform(0.01, 0.025))
    rad = shapes.superquadric_radius(dirs, axes, 8.0, 5.0)
    body = shapes.star_solid(rad * (1 + shapes.bumps(dirs, rng, 8, 0.03, 0.4)), dirs, faces)
    body = shapes.flattened_bottom(body, 0.002)
    parts = [Part("cloth", body, colour(rng, PASTEL + BRIGHT))]
    stripe = colour(rng, BRIGHT)
    for k, sign in enumerate((-1, 1)):
        x = sign * axes[0] * rng.uniform(0.55, 0.75)
        parts.append(Part(f"stripe_{k}", shapes.band(body, (1, 0, 0), x - 0.008, x + 0.008),
                          stripe))
    return parts


def _pillow(rng, axes: tuple, p: float, q: float) -> trimesh.Trimesh:
    dirs, faces = _sphere()
    rad = shapes.superquadric_radius(dirs, axes, p, q)
    body = shapes.star_solid(rad * (1 + shapes.bumps(dirs, rng, 6, 0.04, 0.4)), dirs, faces)
    return shapes.flattened_bottom(body, 0.15 * axes[2])


@_category("food_bag", density=90)
def _food_bag(rng):
    axes = (rng.uniform(0.075, 0.13), rng.uniform(0.09, 0.15), rng.uniform(0.02, 0.04))
    bag = _pillow(rng, axes, 5.0, 1.6)
    foil = colour(rng, BRIGHT + METAL)
    seal = colour(rng, BRIGHT + DARK)
    return [Part("bag", bag, foil),
            Part("label", shapes.band(bag, (0, 1, 0), -0.4 * axes[1], rng.uniform(0.0, 0.4)
                                      * axes[1]), colour(rng, BRIGHT + PASTEL)),
            Part("seal_0", shapes.band(bag, (0, 1, 0), -axes[1] - 0.001, -0.9 * axes[1]), seal),
            Part("seal_1", shapes.band(bag, (0, 1, 0), 0.9 * axes[1], axes[1] + 0.001), seal)]


@_category("instant_noodles", density=200)
def _instant_noodles(rng):
    axes = (rng.uniform(0.05, 0.065), rng.uniform(0.075, 0.095), rng.uniform(0.012, 0.02))
    pack = _pillow(rng, axes, 8.0, 3.0)
    return [Part("wrapper", pack, colour(rng, [(0.85, 0.1, 0.1), (0.95, 0.6, 0.1),
                                               (0.95, 0.85, 0.2), (0.2, 0.45, 0.8)])),
            Part("label", shapes.band(pack, (0, 1, 0), -0.2 * axes[1], rng.uniform(0.2, 0.6)
                                      * axes[1]), colour(rng, BRIGHT + PASTEL))]


@_category("sponge", density=40, friction=1.0)
def _sponge(rng):
    x, y = rng.uniform(0.07, 0.11), rng.uniform(0.045, 0.07)
    foam_h, pad_h = rng.uniform(0.015, 0.03), rng.uniform(0.004, 0.008)
    foam = shapes.rounded_box((x, y, foam_h), 0.003)
    pad = shapes.rounded_box((x, y, pad_h), 0.0015)
    pad.apply_translation([0, 0, (foam_h + pad_h) / 2 - 0.001])
    return [Part("foam", foam, colour(rng, [(0.95, 0.85, 0.3), (0.95, 0.6, 0.6),
                                            (0.5, 0.7, 0.95)])),
            Part("scour", pad, colour(rng, [(0.1, 0.45, 0.2), (0.2, 0.25, 0.5)]))]


@_category("rubber_eraser", density=1400, friction=1.0)
def _rubber_eraser(rng):
    extents = (rng.uniform(0.035, 0.06), rng.uniform(0.015, 0.025), rng.uniform(0.007, 0.012))
    rubber = colour(rng, [(0.95, 0.7, 0.72), (0.97, 0.97, 0.95), (0.4, 0.55, 0.85)])
    body = shapes.rounded_box(extents, 0.002)
    parts = [Part("rubber", body, rubber)]
    if rng.random() < 0.7:
        lo = rng.uniform(-0.3, 0.0) * extents[0]
        parts.append(Part("sleeve", shapes.band(body, (1, 0, 0), lo, lo + 0.5 * extents[0],
                                                grow=0.04), colour(rng, BRIGHT)))
    return parts


# ---------------------------------------------------------------- flat tools (extruded outlines)


def _flat(outline: Polygon, thickness: float) -> trimesh.Trimesh:
    """Outline (one or several polygons) extruded to ``thickness``, centred on z = 0."""
    pieces = getattr(outline.buffer(0), "geoms", [outline.buffer(0)])
    return shapes.union([shapes.extruded(p, thickness, -thickness / 2) for p in pieces])


@_category("comb", density=1150)
def _comb(rng):
    length = rng.uniform(0.12, 0.2)
    spine = rng.uniform(0.008, 0.012)
    tooth_len = rng.uniform(0.012, 0.025)
    pitch = rng.uniform(0.0018, 0.003)
    count = int(length * 0.9 / pitch)
    xs = -0.45 * length + pitch * np.arange(count)
    teeth = [box(x, -tooth_len, x + 0.55 * pitch, 0.001) for x in xs]
    outline = unary_union([box(-length / 2, 0, length / 2, spine), *teeth]).buffer(0.0002)
    body = _flat(outline.simplify(0.0001), rng.uniform(0.003, 0.005))
    return [Part("comb", body, colour(rng, DARK + BRIGHT + ((0.55, 0.35, 0.2),)))]


@_category("toothbrush", density=1000)
def _toothbrush(rng):
    length = rng.uniform(0.17, 0.2)
    grip_w = rng.uniform(0.011, 0.016)
    head_len = rng.uniform(0.022, 0.03)
    pts = [(0, -grip_w / 2), (0.55 * length, -grip_w / 2), (length - head_len - 0.012, -0.003),
           (length - head_len, -0.0055), (length, -0.005), (length, 0.005),
           (length - head_len, 0.0055), (length - head_len - 0.012, 0.003),
           (0.55 * length, grip_w / 2), (0, grip_w / 2)]
    outline = Polygon(pts).buffer(0.002, 4)
    thick = rng.uniform(0.006, 0.009)
    handle = _flat(outline, thick)
    bristles = shapes.rounded_box((head_len * 0.9, 0.01, rng.uniform(0.009, 0.012)), 0.001)
    bristles.apply_translation([length - head_len / 2, 0,
                                thick / 2 + bristles.extents[2] / 2 - 0.001])
    grip = shapes.band(handle, (1, 0, 0), 0.15 * length, 0.45 * length, grow=0.03)
    return [Part("handle", handle, colour(rng, BRIGHT + PASTEL)),
            Part("grip", grip, colour(rng, BRIGHT)),
            Part("bristles", bristles, colour(rng, [(0.95, 0.95, 0.95), (0.4, 0.7, 0.95)], 0.03))]


@_category("scissors", density=3500, cells=(4, 3, 1))
def _scissors(rng):
    blade_len = rng.uniform(0.06, 0.11)
    blade_w = rng.uniform(0.009, 0.013)
    ring_r = rng.uniform(0.011, 0.016)
    hole_r = ring_r * rng.uniform(0.6, 0.72)
    spread = rng.uniform(0.03, 0.12)
    blades = []
    for sign in (-1, 1):
        blade = Polygon([(-0.008, -blade_w / 2), (blade_len, -0.0008), (blade_len, 0.0008),
                         (-0.008, blade_w / 2)])
        blades.append(affinity.rotate(blade, sign * spread, origin=(0, 0), use_radians=True))
    rings = []
    for sign in (-1, 1):
        c = (-0.02 - ring_r, sign * (ring_r + 0.002))
        ring = Point(c).buffer(ring_r, 24).difference(Point(c).buffer(hole_r, 24))
        shank = Polygon([(-0.01, sign * 0.002), (c[0] + 0.6 * ring_r, c[1] - 0.004),
                         (c[0] + 0.6 * ring_r, c[1] + 0.004), (-0.005, sign * 0.006)]).buffer(
            0.0015)
        rings.append(ring.union(shank))
    blade_t = rng.uniform(0.002, 0.003)
    steel = _flat(unary_union(blades + [Point(0, 0).buffer(0.006)]), blade_t)
    handle = _flat(unary_union(rings), rng.uniform(0.006, 0.009))
    return [Part("blades", steel, colour(rng, METAL, 0.02)),
            Part("handles", handle, colour(rng, BRIGHT + DARK))]


@_category("pliers", density=5000, cells=(4, 3, 1))
def _pliers(rng):
    jaw = rng.uniform(0.035, 0.06)
    grip = rng.uniform(0.1, 0.14)
    spread = rng.uniform(0.12, 0.22)
    jaws = Polygon([(0, -0.008), (jaw, -0.0025), (jaw, 0.0025), (0, 0.008)])
    handles = []
    for sign in (-1, 1):
        arm = Polygon([(0.002, -0.005), (-grip, -0.0045), (-grip, 0.0045), (0.002, 0.005)])
        handles.append(affinity.rotate(arm, sign * spread, origin=(0, 0), use_radians=True))
    steel_t = rng.uniform(0.008, 0.011)
    metal = _flat(unary_union([jaws, *handles, Point(0, 0).buffer(0.011)]), steel_t)
    sleeves = []
    for arm in handles:
        sleeves.append(_flat(arm.intersection(Point(0, 0).buffer(grip).difference(
            Point(0, 0).buffer(0.35 * grip))).buffer(0.0015), steel_t + 0.004))
    rubber = colour(rng, BRIGHT + DARK)
    return [Part("steel", metal, colour(rng, METAL, 0.02)),
            Part("grip_0", sleeves[0], rubber), Part("grip_1", sleeves[1], rubber)]


def _side_extrusion(outline: Polygon, width: float) -> trimesh.Trimesh:
    """Side outline drawn in xz (given as x, y) extruded across y, centred on y = 0."""
    return shapes.rotated(shapes.extruded(outline, width, -width / 2), np.pi / 2, (1, 0, 0))


@_category("stapler", density=1400)
def _stapler(rng):
    length = rng.uniform(0.12, 0.18)
    width = rng.uniform(0.03, 0.045)
    height = rng.uniform(0.04, 0.056)
    base_h = rng.uniform(0.008, 0.012)
    base = Polygon([(0, 0), (length, 0), (length, base_h * 0.6), (length - 0.01, base_h),
                    (0, base_h)]).buffer(0.001)
    arm = Polygon([(0.002, base_h - 0.001), (0.03, base_h + 0.004),
                   (length - 0.002, height - 0.012), (length - 0.006, height),
                   (0.01, height), (0.002, height - 0.008)]).buffer(0.002)
    strip = shapes.band(_side_extrusion(arm, width * 0.7), (1, 0, 0), length - 0.03, length + 0.01,
                        grow=0.02)
    return [Part("base", _side_extrusion(base, width), colour(rng, DARK)),
            Part("arm", _side_extrusion(arm, width * 0.9), colour(rng, BRIGHT + DARK + METAL)),
            Part("plate", strip, colour(rng, METAL, 0.02))]
