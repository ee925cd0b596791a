"""One finger's terms for a plant step, computed once from the model's closed-form kernel.

A plant step needs, per finger and per step: the mass matrix D(q) and bias h(q, q') of Eq. 6,
D^-1 (the worm chains couple through it), the phalanges' capsules, and the Jacobian of every
contact point. The public entry points of `sim.model.dynamics` each redo the pose (and return
numpy arrays), which cost most of a step; here the model's scalar kernel runs once per finger
and per step, and everything else is plain float arithmetic on its result.

The kernel (`kernel_pose`, `equations_of_motion`) is the public API of `sim.model.dynamics_kernel`;
`point_jacobian` below repeats `sim.model.dynamics`' generalised-moment mapping for both unit
forces at once and is tested against the public `contact_jacobian`, so a change there cannot
drift unnoticed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from sim.model.dynamics_kernel import KernelPose, equations_of_motion, kernel_pose
from sim.model.dynamics_params import Body, FingerDynamics
from sim.model.params import GripperParams

__all__ = ["FingerGeometryCache", "FingerTerms", "finger_terms", "geometry_cache", "point_jacobian"]

Vec = tuple[float, float]
Vec3 = tuple[float, float, float]
# (body, start, end) of each phalanx capsule, the points named as in `FingerPose.points`.
CAPSULE_BODIES: tuple[Body, Body, Body] = (Body.AB, Body.BCK, Body.KHI)


@dataclass(frozen=True, slots=True)
class FingerGeometryCache:
    """The lengths and angles the capsules need, read once from the model parameters."""

    l_ab_m: float
    l_bk_m: float
    l_ki_m: float
    distal_cos: float  # the distal line K->I turns theta3 + FBG + 90 deg
    distal_sin: float
    pad_offset_m: float  # the distal capsule's core, moved toward the object (see `capsules`)


def geometry_cache(gripper: GripperParams, pad_radius_m: float) -> FingerGeometryCache:
    """The distal capsule's inner face is the fingertip pad's face: its core sits
    pad_thickness - pad_radius inside the line K-I (never outside it)."""
    g = gripper.finger.geometry
    turn = g.phi_fbg_rad + math.pi / 2.0
    return FingerGeometryCache(
        g.l_ab_m, g.l_bk_m, g.l_ki_m, math.cos(turn), math.sin(turn),
        max(gripper.pad_thickness_m - pad_radius_m, 0.0),
    )  # fmt: skip


class FingerTerms(NamedTuple):  # built per finger per step: a NamedTuple builds twice as fast
    """D^-1 (symmetric: m11, m13, m14, m33, m34, m44), D44, the generalised forces less the
    bias (tau = 0), and the capsule segments (A-B, B-K, K'-I'), all in the finger's frame."""

    minv: tuple[float, float, float, float, float, float]
    d44: float
    rest: Vec3  # -h(q, q')
    segments: tuple[tuple[Vec, Vec], tuple[Vec, Vec], tuple[Vec, Vec]]
    pose: KernelPose[float]  # the kernel's pose, for point_jacobian
    units: tuple[Vec, Vec, Vec, Vec, Vec]  # (cos, sin) of the kernel's five slot angles


def _inverse(m: tuple[float, ...]) -> tuple[float, float, float, float, float, float]:
    """Cofactor inverse of the symmetric positive definite D (the kernel's six entries)."""
    m11, m13, m14, m33, m34, m44 = m[:6]
    a11 = m33 * m44 - m34 * m34
    a13 = m14 * m34 - m13 * m44
    a14 = m13 * m34 - m14 * m33
    inv = 1.0 / (m11 * a11 + m13 * a13 + m14 * a14)
    return (
        a11 * inv, a13 * inv, a14 * inv,
        (m11 * m44 - m14 * m14) * inv, (m13 * m14 - m11 * m34) * inv, (m11 * m33 - m13 * m13) * inv,
    )  # fmt: skip


def finger_terms(
    model: FingerDynamics, cache: FingerGeometryCache, q: Vec3, qd: Vec3
) -> FingerTerms:
    """Everything of one finger a step needs that depends on q and q' only."""
    p = kernel_pose(model, q)
    eq = equations_of_motion(model.constants, p, qd[0], qd[1], qd[2])
    bx, by = cache.l_ab_m * p.c2, cache.l_ab_m * p.s2
    kx, ky = bx + cache.l_bk_m * p.c24, by + cache.l_bk_m * p.s24
    ux = p.c3 * cache.distal_cos - p.s3 * cache.distal_sin
    uy = p.s3 * cache.distal_cos + p.c3 * cache.distal_sin
    off = cache.pad_offset_m  # toward the object: the distal line turned +90 deg
    ox, oy = -uy * off, ux * off
    ix, iy = kx + cache.l_ki_m * ux, ky + cache.l_ki_m * uy
    segments = (
        ((0.0, 0.0), (bx, by)),
        ((bx, by), (kx, ky)),
        ((kx + ox, ky + oy), (ix + ox, iy + oy)),
    )
    units = ((p.c1, p.s1), (p.c2, p.s2), (p.c3, p.s3), (p.c24, p.s24), (p.cpsi, p.spsi))
    return FingerTerms(_inverse(eq), float(eq[5]), (-eq[6], -eq[7], -eq[8]), segments, p, units)


def point_jacobian(
    model: FingerDynamics, terms: FingerTerms, body: Body, point: Vec
) -> tuple[Vec3, Vec3]:
    """(J_x, J_y): the velocity of `body`'s material point at `point` is (J_x . q', J_y . q'),
    and a force f there does J_x f_x + J_y f_y to (theta1, theta3, theta4)."""
    p, units = terms.pose, terms.units
    layout = model.layouts[body]
    tx = [0.0] * 5  # moments of a unit force along x about each slot's origin: -r_y
    ty = [0.0] * 5  # and along y: r_x
    px, py = point
    for slot, x, y in layout.origin:
        c, s = units[slot]
        rx, ry = c * x - s * y, s * x + c * y
        tx[slot] -= ry
        ty[slot] += rx
        px, py = px - rx, py - ry
    tx[layout.slot] -= py
    ty[layout.slot] += px
    a, b, c_, d = p.a, p.b, p.c, p.d
    return (
        (
            tx[0] + a * (tx[1] + tx[3]) + c_ * tx[4],
            tx[2],
            b * tx[1] + (b + 1.0) * tx[3] + d * tx[4],
        ),
        (
            ty[0] + a * (ty[1] + ty[3]) + c_ * ty[4],
            ty[2],
            b * ty[1] + (b + 1.0) * ty[3] + d * ty[4],
        ),
    )
