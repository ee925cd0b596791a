"""The shapes of planar contact and its records, in world coordinates (metres).

  * `Capsule`: a segment swept by a disc. A finger link of thickness 2r from joint to joint;
    a cylinder seen end-on (start == end, `circle`); a nail lying in the plane (its shank; the
    head is left out).
  * `Box`: an oriented rectangle. A box, and thin plates such as a card or a coin seen
    edge-on (`thin_plate`).
  * `HalfPlane`: a table at any inclination, solid below its surface line (`table`).

A `Contact` is one penetrating point with the normal from body b into body a; a `Separation`
the signed distance of two shapes. The small vector helpers are shared by the pair routines of
`sim.plant.contact` and `sim.plant.contact_box`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from sim.plant import PlantError

__all__ = [
    "Box",
    "Capsule",
    "Contact",
    "ContactPairError",
    "HalfPlane",
    "Separation",
    "Shape",
    "Vec",
    "bounds",
    "circle",
    "closest_on_segment",
    "contact_from",
    "flipped",
    "flipped_separation",
    "table",
    "thin_plate",
    "vec_along",
    "vec_dot",
    "vec_lerp",
    "vec_sub",
]

Vec = tuple[float, float]


class ContactPairError(PlantError, TypeError):
    """No contact model exists for this pair of shapes."""


@dataclass(frozen=True, slots=True)
class Capsule:
    start: Vec
    end: Vec
    radius_m: float


@dataclass(frozen=True, slots=True)
class Box:
    center: Vec
    half_extents_m: Vec
    angle_rad: float


@dataclass(frozen=True, slots=True)
class HalfPlane:
    """Solid below the line through `point`; `normal` is the unit outward (upward) normal."""

    point: Vec
    normal: Vec


Shape = Capsule | Box | HalfPlane


class Contact(NamedTuple):  # built per contact per step: a NamedTuple builds twice as fast
    point: Vec  # midway between the two surfaces
    normal: Vec  # unit, from body b into body a
    depth_m: float  # > 0


@dataclass(frozen=True, slots=True)
class Separation:
    """Signed distance between two shapes (< 0: penetrating), along `normal` (from b to a)."""

    distance_m: float
    normal: Vec
    point_a: Vec  # the deepest (or closest) point of a's surface
    point_b: Vec


def circle(center: Vec, radius_m: float) -> Capsule:
    """A cylinder seen end-on, or a coin seen face-on."""
    return Capsule(center, center, radius_m)


def thin_plate(center: Vec, length_m: float, thickness_m: float, angle_rad: float) -> Box:
    """A card, a coin or any thin plate seen edge-on, its length along `angle_rad`."""
    return Box(center, (0.5 * length_m, 0.5 * thickness_m), angle_rad)


def table(point: Vec, inclination_rad: float) -> HalfPlane:
    """A table surface through `point`, rising at `inclination_rad` toward +x."""
    return HalfPlane(point, (-math.sin(inclination_rad), math.cos(inclination_rad)))


def bounds(shape: Shape) -> tuple[float, float, float, float] | None:
    """(x_min, y_min, x_max, y_max) of a bounded shape; None for a half plane."""
    if isinstance(shape, Capsule):
        r = shape.radius_m
        (x0, y0), (x1, y1) = shape.start, shape.end
        return (min(x0, x1) - r, min(y0, y1) - r, max(x0, x1) + r, max(y0, y1) + r)
    if isinstance(shape, Box):
        c, s = abs(math.cos(shape.angle_rad)), abs(math.sin(shape.angle_rad))
        hx, hy = shape.half_extents_m
        wx, wy = hx * c + hy * s, hx * s + hy * c
        return (
            shape.center[0] - wx,
            shape.center[1] - wy,
            shape.center[0] + wx,
            shape.center[1] + wy,
        )
    return None


def contact_from(sep: Separation) -> Contact:
    middle = vec_lerp(sep.point_a, sep.point_b, 0.5)
    return Contact(middle, sep.normal, -sep.distance_m)


def flipped(c: Contact) -> Contact:
    return Contact(c.point, (-c.normal[0], -c.normal[1]), c.depth_m)


def flipped_separation(s: Separation) -> Separation:
    return Separation(s.distance_m, (-s.normal[0], -s.normal[1]), s.point_b, s.point_a)


def vec_sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1])


def vec_dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1]


def vec_along(p: Vec, n: Vec, s: float) -> Vec:
    return (p[0] + s * n[0], p[1] + s * n[1])


def vec_lerp(a: Vec, b: Vec, t: float) -> Vec:
    return (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))


def closest_on_segment(p: Vec, a: Vec, b: Vec) -> float:
    """Parameter in [0, 1] of the point of segment ab closest to p."""
    ab = vec_sub(b, a)
    length2 = vec_dot(ab, ab)
    if length2 == 0.0:
        return 0.0
    return min(max(vec_dot(vec_sub(p, a), ab) / length2, 0.0), 1.0)
