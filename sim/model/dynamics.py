"""Lagrangian dynamics of one finger (Eq. 1-7) with q = [theta1, theta3, theta4].

Every body of the finger turns with one of five absolute angles, and its points are sums of
constant vectors turned by those angles:

    slot 0: theta1 (AD)           slot 1: theta2 (AB, EF)       slot 2: theta3 (AE, BFG, KHI)
    slot 3: theta2 + theta4 (BCK, GH)                           slot 4: psi, the coupler D->C

So the kinetic energy of Eq. 2-3 is T = 1/2 w^T N(alpha) w over the five angle rates w, with
constant diagonal entries and, for each pair of slots that share a body, an entry
P cos(a_k - a_j) - X sin(a_k - a_j) whose constants P, X lump every body's masses and centres
of mass; the potential of Eq. 5 is V = -sum_k g . R(a_k) E_k. Lagrange's equations (Eq. 6) in
these angles are short closed forms, and the four-bar A-D-C-B maps them onto q: w = W(q) q'
with theta2' and psi' from the velocity loop closure, so D(q) = W^T N W and the bias terms are
W^T (N W' q' + Coriolis + gravity). `finger_dynamics` lumps the parameters once; the kernel then
needs only scalar arithmetic and one square root (the plant calls it at every step), and the
same arithmetic runs on numpy arrays for a whole trajectory.

Signs: tau = D(q) q'' + bias(q, q'); bias = Coriolis/centrifugal + gravity(q), gravity being dV/dq
with V = -sum m g . p (g is the gravitational acceleration in the finger frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sim.model.dynamics_kernel import (
    FloatArray,
    KernelPose,
    equations_of_motion,
    kernel_pose,
    kernel_poses,
    potential_energy,
)

# Body, DynamicsError, FingerDynamics and finger_dynamics are this module's documented API
# (users import them from here): re-exported.
from sim.model.dynamics_params import (
    SLOT_PSI,
    SLOT_T1,
    SLOT_T2,
    SLOT_T3,
    SLOT_T24,
    Body,
    DynamicsError,
    FingerDynamics,
    finger_dynamics,
)

__all__ = [
    "Body",
    "DynamicsError",
    "FingerDynamics",
    "PointForce",
    "bias",
    "contact_jacobian",
    "energy",
    "finger_dynamics",
    "forward_dynamics",
    "generalized_force",
    "gravity",
    "inverse_dynamics",
    "mass_matrix",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class PointForce:
    """A planar force (N) on a body, applied at a point given in the finger frame (m)."""

    body: Body
    point_m: tuple[float, float]
    force_n: tuple[float, float]


def _solve3(m: tuple[float, ...], r1: float, r3: float, r4: float) -> Vec3:
    """Solve the symmetric 3x3 system D x = r by cofactors (D from `equations_of_motion`)."""
    m11, m13, m14, m33, m34, m44 = m[:6]
    a11 = m33 * m44 - m34 * m34
    a13 = m14 * m34 - m13 * m44
    a14 = m13 * m34 - m14 * m33
    det = m11 * a11 + m13 * a13 + m14 * a14
    if not det > 0.0:
        raise DynamicsError(f"the mass matrix is not positive definite (det {det:.3g})")
    a33 = m11 * m44 - m14 * m14
    a34 = m13 * m14 - m11 * m34
    a44 = m11 * m33 - m13 * m13
    inv = 1.0 / det
    return (
        (a11 * r1 + a13 * r3 + a14 * r4) * inv,
        (a13 * r1 + a33 * r3 + a34 * r4) * inv,
        (a14 * r1 + a34 * r3 + a44 * r4) * inv,
    )


def _moments(model: FingerDynamics, p: KernelPose[float], force: PointForce) -> Vec3:
    """Generalised force of one point force: its moments about the slots, mapped by W^T."""
    units = ((p.c1, p.s1), (p.c2, p.s2), (p.c3, p.s3), (p.c24, p.s24), (p.cpsi, p.spsi))
    layout = model.layouts[force.body]
    fx, fy = force.force_n
    px, py = force.point_m
    t = [0.0] * 5
    for slot, x, y in layout.origin:
        c, s = units[slot]
        rx, ry = c * x - s * y, s * x + c * y
        t[slot] += rx * fy - ry * fx
        px, py = px - rx, py - ry  # leaves the point relative to the body's origin
    t[layout.slot] += px * fy - py * fx
    return (
        t[SLOT_T1] + p.a * (t[SLOT_T2] + t[SLOT_T24]) + p.c * t[SLOT_PSI],
        t[SLOT_T3],
        p.b * t[SLOT_T2] + (p.b + 1.0) * t[SLOT_T24] + p.d * t[SLOT_PSI],
    )


def forward_dynamics(
    model: FingerDynamics,
    q: Sequence[float],
    qd: Sequence[float],
    tau: Sequence[float],
    external: Sequence[PointForce] = (),
) -> Vec3:
    """q'' from D(q) q'' = tau + J^T F - bias(q, q'); tau are the joint torques (N m) at
    theta1, theta3 and theta4 (spring and stopper torques belong in tau[2])."""
    p = kernel_pose(model, q)
    eq = equations_of_motion(model.constants, p, float(qd[0]), float(qd[1]), float(qd[2]))
    r1, r3, r4 = tau[0] - eq[6], tau[1] - eq[7], tau[2] - eq[8]
    for force in external:
        e1, e3, e4 = _moments(model, p, force)
        r1, r3, r4 = r1 + e1, r3 + e3, r4 + e4
    return _solve3(eq, r1, r3, r4)


def generalized_force(
    model: FingerDynamics, q: Sequence[float], forces: Sequence[PointForce]
) -> Vec3:
    """J^T F summed over point forces: what they do to theta1, theta3 and theta4 (N m)."""
    p = kernel_pose(model, q)
    total = (0.0, 0.0, 0.0)
    for force in forces:
        e = _moments(model, p, force)
        total = (total[0] + e[0], total[1] + e[1], total[2] + e[2])
    return total


def contact_jacobian(
    model: FingerDynamics, q: Sequence[float], body: Body, point_m: tuple[float, float]
) -> FloatArray:
    """(2, 3): the velocity of the body's material point at `point_m` is J q'."""
    p = kernel_pose(model, q)
    rows = [_moments(model, p, PointForce(body, point_m, unit)) for unit in ((1, 0), (0, 1))]
    return np.array(rows, dtype=np.float64)


def mass_matrix(model: FingerDynamics, q: Sequence[float]) -> FloatArray:
    """D(q) of Eq. 3, (3, 3), symmetric positive definite."""
    eq = equations_of_motion(model.constants, kernel_pose(model, q), 0.0, 0.0, 0.0)
    m11, m13, m14, m33, m34, m44 = eq[:6]
    return np.array([[m11, m13, m14], [m13, m33, m34], [m14, m34, m44]], dtype=np.float64)


def bias(model: FingerDynamics, q: Sequence[float], qd: Sequence[float]) -> FloatArray:
    """Coriolis/centrifugal plus gravity torques, (3,): tau = D q'' + bias."""
    p = kernel_pose(model, q)
    eq = equations_of_motion(model.constants, p, float(qd[0]), float(qd[1]), float(qd[2]))
    return np.array(eq[6:], dtype=np.float64)


def gravity(model: FingerDynamics, q: Sequence[float]) -> FloatArray:
    """dV/dq, (3,): the torques that hold the finger still against gravity."""
    return bias(model, q, (0.0, 0.0, 0.0))


def energy(model: FingerDynamics, q: Sequence[float], qd: Sequence[float]) -> float:
    """Kinetic plus gravitational potential energy (J); V = 0 with every COM at A."""
    p = kernel_pose(model, q)
    m = mass_matrix(model, q)
    v = np.asarray(qd, dtype=np.float64)
    return float(0.5 * v @ m @ v) + float(potential_energy(model.constants, p))


# ---------------------------------------------------------------------------------------------
# Vectorised inverse dynamics (a trajectory at once).


def inverse_dynamics(
    model: FingerDynamics, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike
) -> FloatArray:
    """tau = D(q) q'' + bias(q, q') for (N, 3) arrays (or one (3,) sample), in N m."""
    arrays = [np.asarray(v, dtype=np.float64) for v in (q, qd, qdd)]
    shape = arrays[0].shape
    if shape[-1:] != (3,) or any(a.shape != shape for a in arrays):
        got = [a.shape for a in arrays]
        raise DynamicsError(f"q, qd, qdd must share a shape (..., 3), got {got}")
    q2, qd2, qdd2 = (a.reshape(-1, 3) for a in arrays)
    k = model.constants
    p = kernel_poses(k, q2)
    m11, m13, m14, m33, m34, m44, h1, h3, h4 = equations_of_motion(
        k, p, qd2[:, 0], qd2[:, 1], qd2[:, 2]
    )
    a1, a3, a4 = qdd2[:, 0], qdd2[:, 1], qdd2[:, 2]
    tau = np.stack(
        (m11 * a1 + m13 * a3 + m14 * a4 + h1, m13 * a1 + m33 * a3 + m34 * a4 + h3,
         m14 * a1 + m34 * a3 + m44 * a4 + h4),
        axis=-1,
    )  # fmt: skip
    return tau.reshape(shape)
