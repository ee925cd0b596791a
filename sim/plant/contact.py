"""Planar contact: which points of two shapes penetrate, penalty normal force, regularised friction.

The shapes and the contact records are in `sim.plant.shapes`, the pairs with a box in
`sim.plant.contact_box`. `contacts(a, b)` returns the penetrating contacts, each with the normal
pointing from b into a (the way a is pushed) and the depth. A flat face against a link or the
table gives two contacts (the ends of the overlap), so a phalanx pressed flat is not rocked by a
single point jumping from end to end. Depth is that of the deepest point, which is the minimum
translation while the capsule's core segment stays outside the box: the regime of a penalty
method with stiff contacts (depths far below the link thickness).

Force (`contact_force`): Hunt-Crossley normal force f_n = max(0, d (k + c d')), continuous at
first touch, and Coulomb friction regularised as f_t = -mu f_n v_t / sqrt(v_t^2 + v_s^2), which
never exceeds mu f_n and always opposes slip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from sim.plant.contact_box import box_box_contacts, box_plane, capsule_box, capsule_box_contacts
from sim.plant.shapes import (
    Box,
    Capsule,
    Contact,
    ContactPairError,
    HalfPlane,
    Separation,
    Shape,
    Vec,
    closest_on_segment,
    contact_from,
    flipped,
    flipped_separation,
    vec_along,
    vec_dot,
    vec_lerp,
    vec_sub,
)

__all__ = [
    "ContactParams",
    "ContactResponse",
    "contact_force",
    "contact_response",
    "contacts",
    "disc_contacts",
    "point_velocity",
    "response_terms",
    "separation",
]


# Below this core distance two capsules' segments are taken as crossing (deep penetration).
_DEGENERATE_M = 1e-12


@dataclass(frozen=True, slots=True)
class ContactParams:
    stiffness_n_per_m: float
    damping_n_s_per_m2: float  # Hunt-Crossley: the damping force grows with the depth
    friction_coefficient: float
    slip_velocity_m_s: float  # friction reaches 71 % of mu f_n at this slip speed


def _segment_segment(p0: Vec, p1: Vec, q0: Vec, q1: Vec) -> tuple[Vec, Vec]:
    """Closest points of two segments (the minimum is at an endpoint unless they cross)."""
    d1, d2 = vec_sub(p1, p0), vec_sub(q1, q0)
    cross = d1[0] * d2[1] - d1[1] * d2[0]
    if cross != 0.0:
        r = vec_sub(q0, p0)
        s = (r[0] * d2[1] - r[1] * d2[0]) / cross
        t = (r[0] * d1[1] - r[1] * d1[0]) / cross
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            point = vec_lerp(p0, p1, s)
            return point, point
    candidates = (
        (p0, vec_lerp(q0, q1, closest_on_segment(p0, q0, q1))),
        (p1, vec_lerp(q0, q1, closest_on_segment(p1, q0, q1))),
        (vec_lerp(p0, p1, closest_on_segment(q0, p0, p1)), q0),
        (vec_lerp(p0, p1, closest_on_segment(q1, p0, p1)), q1),
    )
    return min(candidates, key=lambda pq: vec_dot(vec_sub(pq[0], pq[1]), vec_sub(pq[0], pq[1])))


def _capsule_capsule(a: Capsule, b: Capsule) -> Separation:
    pa, pb = _segment_segment(a.start, a.end, b.start, b.end)
    gap = vec_sub(pa, pb)
    core = math.hypot(*gap)
    if core > _DEGENERATE_M:
        normal = (gap[0] / core, gap[1] / core)
    else:  # crossing cores: push a off b's axis, toward a's middle
        axis = vec_sub(b.end, b.start)
        length = math.hypot(*axis) or 1.0
        normal = (-axis[1] / length, axis[0] / length)
        middle = vec_sub(vec_lerp(a.start, a.end, 0.5), pb)
        if vec_dot(middle, normal) < 0.0:
            normal = (-normal[0], -normal[1])
    return Separation(
        core - a.radius_m - b.radius_m,
        normal,
        vec_along(pa, normal, -a.radius_m),
        vec_along(pb, normal, b.radius_m),
    )


def _capsule_plane(a: Capsule, b: HalfPlane) -> tuple[Separation, tuple[Contact, ...]]:
    n = b.normal
    ends = (a.start,) if a.start == a.end else (a.start, a.end)
    heights = [vec_dot(vec_sub(p, b.point), n) for p in ends]
    lowest = min(range(len(ends)), key=heights.__getitem__)
    p, h = ends[lowest], heights[lowest]
    sep = Separation(h - a.radius_m, n, vec_along(p, n, -a.radius_m), vec_along(p, n, -h))
    found = tuple(
        Contact(vec_along(pt, n, -0.5 * (a.radius_m + ht)), n, a.radius_m - ht)
        for pt, ht in zip(ends, heights, strict=True)
        if ht < a.radius_m
    )
    return sep, found


def separation(a: Shape, b: Shape) -> Separation:
    """Signed distance between a and b with the normal from b toward a."""
    if isinstance(a, Capsule) and isinstance(b, Capsule):
        return _capsule_capsule(a, b)
    if isinstance(a, Capsule) and isinstance(b, Box):
        return capsule_box(a, b)[0]
    if isinstance(a, Capsule) and isinstance(b, HalfPlane):
        return _capsule_plane(a, b)[0]
    if isinstance(a, Box) and isinstance(b, HalfPlane):
        return box_plane(a, b)[0]
    if isinstance(b, Capsule | Box) and isinstance(a, Box | HalfPlane):
        return flipped_separation(separation(b, a))
    raise ContactPairError(f"no contact model between {type(a).__name__} and {type(b).__name__}")


def disc_contacts(
    start: Vec, end: Vec, core_radius_m: float, center: Vec, radius_m: float
) -> tuple[Contact, ...]:
    """`contacts(Capsule(start, end, core_radius_m), circle(center, radius_m))` in plain
    floats: the closest point of the core to the centre (a phalanx on a cylinder, the plant's
    commonest pair, worth its own path)."""
    (x0, y0), (x1, y1) = start, end
    cx, cy = center
    dx, dy = x1 - x0, y1 - y0
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else ((cx - x0) * dx + (cy - y0) * dy) / length2
    t = min(max(t, 0.0), 1.0)
    gx, gy = x0 + t * dx - cx, y0 + t * dy - cy
    reach = core_radius_m + radius_m
    core2 = gx * gx + gy * gy
    if core2 >= reach * reach:
        return ()
    core = math.sqrt(core2)
    if core <= _DEGENERATE_M:  # the centre on the core: the general path picks the normal
        a = Capsule(start, end, core_radius_m)
        return (contact_from(_capsule_capsule(a, Capsule(center, center, radius_m))),)
    nx, ny = gx / core, gy / core
    middle = radius_m + 0.5 * (core - radius_m - core_radius_m)  # midway between the surfaces
    return (Contact((cx + middle * nx, cy + middle * ny), (nx, ny), reach - core),)


def _far_apart(a: Capsule, b: Capsule) -> bool:
    """Bounding discs about the segments' middles do not meet: no contact, cheaply."""
    ma, mb = vec_lerp(a.start, a.end, 0.5), vec_lerp(b.start, b.end, 0.5)
    reach = (
        0.5 * math.dist(a.start, a.end) + a.radius_m + 0.5 * math.dist(b.start, b.end) + b.radius_m
    )
    return math.dist(ma, mb) > reach


def contacts(a: Shape, b: Shape) -> tuple[Contact, ...]:
    """The penetrating contacts between a and b, normals from b into a (at most two, but for
    two boxes, which give every corner of one inside the other)."""
    if isinstance(a, Capsule) and isinstance(b, Capsule):
        if b.start == b.end:
            return disc_contacts(a.start, a.end, a.radius_m, b.start, b.radius_m)
        if _far_apart(a, b):
            return ()
        sep = _capsule_capsule(a, b)
        return (contact_from(sep),) if sep.distance_m < 0.0 else ()
    if isinstance(a, Capsule) and isinstance(b, Box):
        return capsule_box_contacts(a, b)
    if isinstance(a, Capsule) and isinstance(b, HalfPlane):
        return _capsule_plane(a, b)[1]
    if isinstance(a, Box) and isinstance(b, HalfPlane):
        return box_plane(a, b)[1]
    if isinstance(a, Box) and isinstance(b, Box):
        return box_box_contacts(a, b)
    if isinstance(b, Capsule | Box) and isinstance(a, Box | HalfPlane):
        return tuple(flipped(c) for c in contacts(b, a))
    raise ContactPairError(f"no contact model between {type(a).__name__} and {type(b).__name__}")


def point_velocity(origin: Vec, linear_m_s: Vec, angular_rad_s: float, point: Vec) -> Vec:
    """Velocity of a body's material point: v_origin + w x (point - origin)."""
    rx, ry = point[0] - origin[0], point[1] - origin[1]
    return (linear_m_s[0] - angular_rad_s * ry, linear_m_s[1] + angular_rad_s * rx)


def contact_force(contact: Contact, relative_velocity_m_s: Vec, params: ContactParams) -> Vec:
    """Force on body a at the contact; `relative_velocity_m_s` is v_a - v_b at the point.

    Approach (v . n < 0) deepens the contact: d' = -v . n. Friction acts along the tangent
    against the tangential slip.
    """
    n = contact.normal
    depth_rate = -vec_dot(relative_velocity_m_s, n)
    normal_n = contact.depth_m * (params.stiffness_n_per_m + params.damping_n_s_per_m2 * depth_rate)
    normal_n = max(normal_n, 0.0)
    tangent = (-n[1], n[0])
    slip = vec_dot(relative_velocity_m_s, tangent)
    friction_n = (
        -params.friction_coefficient * normal_n * slip / math.hypot(slip, params.slip_velocity_m_s)
    )
    return (normal_n * n[0] + friction_n * tangent[0], normal_n * n[1] + friction_n * tangent[1])


class ContactResponse(NamedTuple):  # built per contact per step: a NamedTuple builds twice as fast
    """The force on body a at one contact, split along the normal and the tangent (-n_y, n_x),
    and its derivatives, which a linearly implicit integrator needs for stiff contacts."""

    normal_n: float  # >= 0
    tangential_n: float
    stiffness_n_per_m: float  # d normal_n / d depth
    normal_damping_n_s_per_m: float  # d normal_n / d depth rate
    slip_m_s: float  # the tangential relative velocity s
    friction_slope_n_s_per_m: float  # -d tangential_n / d slip, mu f_n v_s^2 / (s^2 + v_s^2)^1.5
    # The friction as a viscous force, -tangential_n / slip = mu f_n / sqrt(s^2 + v_s^2): an
    # implicit step that applies this secant to the new slip brings the slip toward zero
    # without crossing it, at any slip velocity and step (the slope, near zero while sliding,
    # lets friction overshoot into the opposite slip).
    friction_secant_n_s_per_m: float

    def force(self, contact: Contact) -> Vec:
        n = contact.normal
        return (
            self.normal_n * n[0] - self.tangential_n * n[1],
            self.normal_n * n[1] + self.tangential_n * n[0],
        )


def contact_response(
    contact: Contact, relative_velocity_m_s: Vec, params: ContactParams
) -> ContactResponse:
    """`contact_force` with its parts and their derivatives (Hunt-Crossley normal force,
    friction f_t = -mu f_n s / sqrt(s^2 + v_s^2) of the slip s)."""
    return ContactResponse(*response_terms(contact, relative_velocity_m_s, params))


_NO_FORCE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def response_terms(
    contact: Contact, relative_velocity_m_s: Vec, params: ContactParams
) -> tuple[float, float, float, float, float, float, float]:
    """`contact_response`'s fields as a plain tuple, in its order: the plant's per-contact
    path, where building the named record costs as much as the arithmetic."""
    n = contact.normal
    vx, vy = relative_velocity_m_s
    depth_rate = -(vx * n[0] + vy * n[1])
    k, c = params.stiffness_n_per_m, params.damping_n_s_per_m2
    normal_n = contact.depth_m * (k + c * depth_rate)
    if normal_n <= 0.0:  # separating faster than the damping lets the pad follow: no force
        return _NO_FORCE
    slip = -vx * n[1] + vy * n[0]
    vs = params.slip_velocity_m_s
    root = math.sqrt(slip * slip + vs * vs)
    mu_fn = params.friction_coefficient * normal_n
    return (
        normal_n,
        -mu_fn * slip / root,
        k + c * depth_rate,
        c * contact.depth_m,
        slip,
        mu_fn * vs * vs / (root * root * root),
        mu_fn / root,
    )
