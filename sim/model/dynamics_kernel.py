"""The dynamics kernel: Eq. 6's D(q) and bias in closed form, plain arithmetic on floats or arrays.

`kernel_pose` (one finger, one instant: the plant's path) or `kernel_poses` (a trajectory as
arrays) closes the four-bar and gives the slots' unit vectors and the velocity ratios of
w = W(q) q'; `equations_of_motion` then gives D's six entries and the bias h(q, q'), and
`potential_energy` the gravitational potential. The public functions of `sim.model.dynamics`
are built on these; the plant (`sim.plant.finger`) calls them directly, once per finger and
step, to skip the numpy arrays. How the closed forms come about: `sim.model.dynamics`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Generic, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from sim.model.dynamics_params import FingerDynamics, KernelConstants
from sim.model.kinematics import KinematicsError

__all__ = [
    "FloatArray",
    "KernelPose",
    "Real",
    "equations_of_motion",
    "kernel_pose",
    "kernel_poses",
    "potential_energy",
]

FloatArray = NDArray[np.float64]
# The kernel is plain arithmetic: one finger as floats (the plant) or a trajectory as arrays.
Real = TypeVar("Real", float, FloatArray)


class KernelPose(NamedTuple, Generic[Real]):
    """Unit vectors of the five slots, the loop's vectors and the ratios of w = W q'."""

    c1: Real
    s1: Real
    c2: Real
    s2: Real
    c3: Real
    s3: Real
    c24: Real
    s24: Real
    cpsi: Real
    spsi: Real
    dx: Real  # A->D
    dy: Real
    cx: Real  # A->C
    cy: Real
    dcx: Real  # D->C
    dcy: Real
    bcx: Real  # B->C
    bcy: Real
    inv_det: Real
    a: Real  # theta2' = a theta1' + b theta4'
    b: Real
    c: Real  # psi' = c theta1' + d theta4'
    d: Real


def _cos_cad(k: KernelConstants, c4: Real, s4: Real) -> tuple[Real, Real, Real, Real]:
    """C in the AB frame (triangle A-B-C is rigid at a given theta4), AC, and cos CAD."""
    cr = c4 * k.cos_kbc + s4 * k.sin_kbc  # B->C turns theta4 - KBC from A->B
    sr = s4 * k.cos_kbc - c4 * k.sin_kbc
    vx = k.l4 + k.l3 * cr
    vy = k.l3 * sr
    ac2 = vx * vx + vy * vy
    ac = ac2**0.5
    return vx, vy, ac, (k.l1 * k.l1 + ac2 - k.l2 * k.l2) / (2.0 * k.l1 * ac)


def _pose(
    k: KernelConstants, c1: Real, s1: Real, c3: Real, s3: Real, c4: Real, s4: Real,
    closure: tuple[Real, Real, Real, Real],
) -> KernelPose[Real]:  # fmt: skip
    """Loop closure (Eq. A1) by unit vectors, then the velocity ratios of the four-bar."""
    vx, vy, ac, cos_cad = closure
    sin_cad = k.branch * (1.0 - cos_cad * cos_cad) ** 0.5
    ucx = c1 * cos_cad - s1 * sin_cad  # A->C is CAD (branch side) from A->D
    ucy = s1 * cos_cad + c1 * sin_cad
    c2 = (ucx * vx + ucy * vy) / ac  # AB is A->C turned back by the angle of C in the AB frame
    s2 = (ucy * vx - ucx * vy) / ac
    cx, cy = ac * ucx, ac * ucy
    dx, dy = k.l1 * c1, k.l1 * s1
    dcx, dcy = cx - dx, cy - dy
    bcx, bcy = cx - k.l4 * c2, cy - k.l4 * s2
    # Velocity closure: theta2' C - psi' DC = theta1' D - theta4' BC (all as vectors from A);
    # det vanishes only where A, D, C line up, which the reach check excludes.
    inv_det = 1.0 / (cx * dcy - cy * dcx)
    return KernelPose(
        c1, s1, c2, s2, c3, s3, c2 * c4 - s2 * s4, s2 * c4 + c2 * s4, dcx / k.l2, dcy / k.l2,
        dx, dy, cx, cy, dcx, dcy, bcx, bcy, inv_det,
        (dx * dcy - dy * dcx) * inv_det, (bcy * dcx - bcx * dcy) * inv_det,
        (dx * cy - dy * cx) * inv_det, (bcy * cx - bcx * cy) * inv_det,
    )  # fmt: skip


def _pair(p: float, x: float, ck: Real, sk: Real, cj: Real, sj: Real) -> tuple[Real, Real]:
    """(f, f') of one pair's N entry f(a_k - a_j) = P cos - X sin."""
    cd = ck * cj + sk * sj
    sd = sk * cj - ck * sj
    return p * cd - x * sd, -p * sd - x * cd


def equations_of_motion(
    k: KernelConstants, p: KernelPose[Real], qd1: Real, qd3: Real, qd4: Real
) -> tuple[Real | float, ...]:
    """(D11, D13, D14, D33, D34, D44, h1, h3, h4): tau = D q'' + h (Eq. 6)."""
    a, b, c, d = p.a, p.b, p.c, p.d
    b1 = b + 1.0
    w2 = a * qd1 + b * qd4
    w24 = w2 + qd4
    wpsi = c * qd1 + d * qd4
    # Loop closure differentiated twice with q'' = 0 gives the bias accelerations of theta2, psi.
    qx = qd1 * qd1 * p.dx + wpsi * wpsi * p.dcx - w2 * w2 * (p.cx - p.bcx) - w24 * w24 * p.bcx
    qy = qd1 * qd1 * p.dy + wpsi * wpsi * p.dcy - w2 * w2 * (p.cy - p.bcy) - w24 * w24 * p.bcy
    e2 = -(qy * p.dcy + qx * p.dcx) * p.inv_det
    epsi = -(qy * p.cy + qx * p.cx) * p.inv_det
    f16, g16 = _pair(k.p16, k.x16, p.cpsi, p.spsi, p.c1, p.s1)
    f23, g23 = _pair(k.p23, k.x23, p.c3, p.s3, p.c2, p.s2)
    f25, g25 = _pair(k.p25, k.x25, p.c24, p.s24, p.c2, p.s2)
    f35, g35 = _pair(k.p35, k.x35, p.c24, p.s24, p.c3, p.s3)
    n22, n33, n55 = k.n2 + f25, f23 + f35, f25 + k.n24
    # Generalised forces on the five angles: N times the bias accelerations, Coriolis, gravity.
    f1 = f16 * epsi + g16 * wpsi * wpsi + k.gs1 * p.s1 + k.gc1 * p.c1
    f2 = n22 * e2 + g23 * qd3 * qd3 + g25 * w24 * w24 + k.gs2 * p.s2 + k.gc2 * p.c2
    f3 = n33 * e2 - g23 * w2 * w2 + g35 * w24 * w24 + k.gs3 * p.s3 + k.gc3 * p.c3
    f5 = n55 * e2 - g25 * w2 * w2 - g35 * qd3 * qd3 + k.gs24 * p.s24 + k.gc24 * p.c24
    f6 = k.npsi * epsi - g16 * qd1 * qd1 + k.gspsi * p.spsi + k.gcpsi * p.cpsi
    # D = W^T N W, column by column.
    r2, r5, r6 = n22 * a, n55 * a, f16 + k.npsi * c
    s2, s5, s6 = k.n2 * b + f25 * b1, f25 * b + k.n24 * b1, k.npsi * d
    return (
        k.n1 + f16 * c + a * (r2 + r5) + c * r6,
        n33 * a,
        b * r2 + b1 * r5 + d * r6,
        k.n3,
        b * f23 + b1 * f35,
        b * s2 + b1 * s5 + d * s6,
        f1 + a * (f2 + f5) + c * f6,
        f3,
        b * f2 + b1 * f5 + d * f6,
    )


def potential_energy(k: KernelConstants, p: KernelPose[Real]) -> Real:
    return (
        k.gc1 * p.s1 - k.gs1 * p.c1 + k.gc2 * p.s2 - k.gs2 * p.c2 + k.gc3 * p.s3 - k.gs3 * p.c3
        + k.gc24 * p.s24 - k.gs24 * p.c24 + k.gcpsi * p.spsi - k.gspsi * p.cpsi
    )  # fmt: skip


def kernel_pose(model: FingerDynamics, q: Sequence[float]) -> KernelPose[float]:
    """The kernel's pose at one q = (theta1, theta3, theta4); KinematicsError where the
    four-bar A-D-C-B cannot close. The plant calls it once per finger and step."""
    k = model.constants
    t1, t3, t4 = float(q[0]), float(q[1]), float(q[2])
    c4, s4 = math.cos(t4), math.sin(t4)
    closure = _cos_cad(k, c4, s4)
    if not -1.0 < closure[3] < 1.0:
        raise KinematicsError(
            f"the four-bar A-D-C-B cannot close at theta4 = {math.degrees(t4):.3f} deg"
        )
    return _pose(k, math.cos(t1), math.sin(t1), math.cos(t3), math.sin(t3), c4, s4, closure)


def kernel_poses(k: KernelConstants, q: FloatArray) -> KernelPose[FloatArray]:
    """The kernel's pose at every row of an (N, 3) array of q (a trajectory at once);
    KinematicsError names the first theta4 at which the four-bar cannot close."""
    t4 = q[:, 2]
    c4, s4 = np.cos(t4), np.sin(t4)
    closure = _cos_cad(k, c4, s4)
    bad = ~(np.abs(closure[3]) < 1.0)
    if np.any(bad):
        worst = math.degrees(float(t4[np.flatnonzero(bad)[0]]))
        raise KinematicsError(f"the four-bar A-D-C-B cannot close at theta4 = {worst:.3f} deg")
    t1, t3 = q[:, 0], q[:, 1]
    return _pose(k, np.cos(t1), np.sin(t1), np.cos(t3), np.sin(t3), c4, s4, closure)
