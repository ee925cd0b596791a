"""Contacts with a box (`sim.plant.shapes.Box`): a capsule, a half plane or another box against it.

Each works in the box's own frame, where the box is [-h_x, h_x] x [-h_y, h_y]; normals point
from b into a, as in `sim.plant.contact.contacts`, which dispatches here.
"""

from __future__ import annotations

import math

from sim.plant.shapes import (
    Box,
    Capsule,
    Contact,
    HalfPlane,
    Separation,
    Vec,
    closest_on_segment,
    contact_from,
    flipped,
    vec_along,
    vec_dot,
    vec_lerp,
    vec_sub,
)

__all__ = ["box_box_contacts", "box_plane", "capsule_box", "capsule_box_contacts"]


def _box_frame(box: Box) -> tuple[Vec, Vec]:
    c, s = math.cos(box.angle_rad), math.sin(box.angle_rad)
    return (c, s), (-s, c)


def _to_box(box: Box, p: Vec) -> Vec:
    ex, ey = _box_frame(box)
    d = vec_sub(p, box.center)
    return (vec_dot(d, ex), vec_dot(d, ey))


def _from_box(box: Box, p: Vec) -> Vec:
    ex, ey = _box_frame(box)
    return (
        box.center[0] + p[0] * ex[0] + p[1] * ey[0],
        box.center[1] + p[0] * ex[1] + p[1] * ey[1],
    )


def _box_distance(h: Vec, p: Vec) -> tuple[float, Vec]:
    """Signed distance of a box-frame point to the box, and the outward unit normal there."""
    dx, dy = abs(p[0]) - h[0], abs(p[1]) - h[1]
    sx, sy = math.copysign(1.0, p[0]), math.copysign(1.0, p[1])
    if dx > 0.0 and dy > 0.0:
        corner = math.hypot(dx, dy)
        return corner, (sx * dx / corner, sy * dy / corner)
    if dx > dy:
        return dx, (sx, 0.0)
    return dy, (0.0, sy)


def _line_crossings(p: Vec, q: Vec, axis: int, value: float) -> list[float]:
    """Parameters where segment pq crosses the line coordinate[axis] == value."""
    span = q[axis] - p[axis]
    if span == 0.0:
        return []
    t = (value - p[axis]) / span
    return [t] if 0.0 < t < 1.0 else []


def _diagonal_crossings(p: Vec, q: Vec, slope: float, offset: float) -> list[float]:
    """Parameters where segment pq crosses y = slope x + offset."""
    fp, fq = p[1] - slope * p[0] - offset, q[1] - slope * q[0] - offset
    if fp == fq:
        return []
    t = fp / (fp - fq)
    return [t] if 0.0 < t < 1.0 else []


def _segment_box_candidates(h: Vec, p: Vec, q: Vec) -> list[float]:
    """Where the box distance along pq can be least: it is convex, piecewise smooth.

    Ends; feet of the corners (corner regions); crossings of the edge lines (region borders);
    crossings of the medial axis (the kinks inside the box).
    """
    ts = [0.0, 1.0]
    ts += [closest_on_segment((sx * h[0], sy * h[1]), p, q) for sx in (-1, 1) for sy in (-1, 1)]
    for axis in (0, 1):
        for value in (-h[axis], h[axis]):
            ts += _line_crossings(p, q, axis, value)
    inset = h[0] - h[1]
    for slope in (1.0, -1.0):
        for offset in (inset, -inset):
            ts += _diagonal_crossings(p, q, slope, offset)
    ts += _line_crossings(p, q, 1, 0.0) if inset > 0.0 else _line_crossings(p, q, 0, 0.0)
    return ts


def capsule_box(a: Capsule, b: Box) -> tuple[Separation, Vec]:
    """Separation in world terms, plus the box-frame normal (which face, or a corner)."""
    p, q = _to_box(b, a.start), _to_box(b, a.end)
    best_t, best_d, best_n = 0.0, math.inf, (0.0, 1.0)
    for t in _segment_box_candidates(b.half_extents_m, p, q):
        d, n = _box_distance(b.half_extents_m, vec_lerp(p, q, t))
        if d < best_d:
            best_t, best_d, best_n = t, d, n
    core = vec_lerp(p, q, best_t)
    ex, ey = _box_frame(b)
    normal = (best_n[0] * ex[0] + best_n[1] * ey[0], best_n[0] * ex[1] + best_n[1] * ey[1])
    core_world = _from_box(b, core)
    separation = Separation(
        best_d - a.radius_m,
        normal,
        vec_along(core_world, normal, -a.radius_m),
        vec_along(core_world, normal, -best_d),
    )
    return separation, best_n


def capsule_box_contacts(a: Capsule, b: Box) -> tuple[Contact, ...]:
    sep, n_local = capsule_box(a, b)
    if sep.distance_m >= 0.0:
        return ()
    if n_local[0] != 0.0 and n_local[1] != 0.0:  # a corner: one point
        return (contact_from(sep),)
    # A face: the ends of the core segment clipped to the face's span.
    axis = 0 if n_local[0] != 0.0 else 1
    along = 1 - axis
    h = b.half_extents_m
    p, q = _to_box(b, a.start), _to_box(b, a.end)
    ts = [
        0.0,
        1.0,
        *_line_crossings(p, q, along, -h[along]),
        *_line_crossings(p, q, along, h[along]),
    ]
    inside = [t for t in ts if abs(vec_lerp(p, q, t)[along]) <= h[along] * (1.0 + 1e-12)]
    if len(inside) < 2:
        return (contact_from(sep),)
    face = n_local[axis] * h[axis]
    found = []
    for t in (min(inside), max(inside)):
        point = vec_lerp(p, q, t)
        gap = (point[axis] - face) * n_local[axis]
        depth = a.radius_m - gap
        if depth > 0.0:
            world = _from_box(b, point)
            found.append(
                Contact(vec_along(world, sep.normal, -0.5 * (a.radius_m + gap)), sep.normal, depth)
            )
    return tuple(found) if found else (contact_from(sep),)


def _box_corners(b: Box) -> tuple[Vec, ...]:
    hx, hy = b.half_extents_m
    return tuple(
        _from_box(b, (sx * hx, sy * hy)) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    )


def box_plane(a: Box, b: HalfPlane) -> tuple[Separation, tuple[Contact, ...]]:
    n = b.normal
    corners = _box_corners(a)
    heights = [vec_dot(vec_sub(p, b.point), n) for p in corners]
    lowest = min(range(4), key=heights.__getitem__)
    p, h = corners[lowest], heights[lowest]
    sep = Separation(h, n, p, vec_along(p, n, -h))
    found = tuple(
        Contact(vec_along(pt, n, -0.5 * ht), n, -ht)
        for pt, ht in zip(corners, heights, strict=True)
        if ht < 0.0
    )
    return sep, found


def _corners_in_box(a: Box, b: Box) -> list[Contact]:
    """a's corners inside b, each pushed out through b's nearest face."""
    found = []
    ex, ey = _box_frame(b)
    for corner in _box_corners(a):
        d, n = _box_distance(b.half_extents_m, _to_box(b, corner))
        if d < 0.0:
            normal = (n[0] * ex[0] + n[1] * ey[0], n[0] * ex[1] + n[1] * ey[1])
            found.append(Contact(vec_along(corner, normal, -0.5 * d), normal, -d))
    return found


def box_box_contacts(a: Box, b: Box) -> tuple[Contact, ...]:
    """Corners of either box inside the other: with a penalty method's shallow depths every
    overlap of two rectangles has a corner inside (edges crossing with no corner inside need
    a depth of the order of the boxes' size)."""
    return (*_corners_in_box(a, b), *(flipped(c) for c in _corners_in_box(b, a)))
