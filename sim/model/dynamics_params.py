"""One finger's parameters lumped for the dynamics kernel (`sim.model.dynamics_kernel`).

Every body turns with one of five absolute angles ("slots", see `sim.model.dynamics`) and its
points are constant vectors turned by them; `finger_dynamics` sums every body's mass, centre of
mass and inertia into the constants of the kinetic energy's matrix N and of the potential, once,
so the kernel needs only scalar arithmetic. The layouts say where each body is, for the
moments of point forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from sim.model.params import BODY_NAMES, FingerParams, ModelError

__all__ = [
    "SLOT_PAIRS",
    "SLOT_PSI",
    "SLOT_T1",
    "SLOT_T2",
    "SLOT_T3",
    "SLOT_T24",
    "Body",
    "BodyLayout",
    "DynamicsError",
    "FingerDynamics",
    "KernelConstants",
    "finger_dynamics",
]

SLOT_T1, SLOT_T2, SLOT_T3, SLOT_T24, SLOT_PSI = range(5)  # the five absolute angles ("slots")
SLOT_PAIRS = (
    (SLOT_T1, SLOT_PSI),
    (SLOT_T2, SLOT_T3),
    (SLOT_T2, SLOT_T24),
    (SLOT_T3, SLOT_T24),
)  # the slots that share a body


class DynamicsError(ModelError, ValueError):
    """Dynamics asked of something it cannot describe (a singular mass matrix, a bad array)."""


class Body(IntEnum):
    """The nine rigid bodies, in the order of `sim.model.params.BODY_NAMES`."""

    AD = 0
    AE = 1
    AB = 2
    DC = 3
    BCK = 4
    EF = 5
    BFG = 6
    GH = 7
    KHI = 8


@dataclass(frozen=True, slots=True)
class BodyLayout:
    """Where a body is: its frame origin as (slot, x, y) vectors turned by the slot angles, and
    the slot its +x turns with (plus a constant offset)."""

    origin: tuple[tuple[int, float, float], ...]
    slot: int
    offset_rad: float


class KernelConstants(NamedTuple):
    """The lumped numbers the kernel reads (unpacked at once: faster than attribute access)."""

    l1: float  # AD
    l2: float  # DC
    l3: float  # BC
    l4: float  # AB
    cos_kbc: float
    sin_kbc: float
    branch: float
    n1: float  # diagonal of N
    n2: float
    n3: float
    n24: float
    npsi: float
    p16: float  # (P, X) of each pair in SLOT_PAIRS
    x16: float
    p23: float
    x23: float
    p25: float
    x25: float
    p35: float
    x35: float
    gs1: float  # gravity: dV/da_k = gs_k sin a_k + gc_k cos a_k
    gc1: float
    gs2: float
    gc2: float
    gs3: float
    gc3: float
    gs24: float
    gc24: float
    gspsi: float
    gcpsi: float


@dataclass(frozen=True, slots=True)
class FingerDynamics:
    """One finger's parameters lumped for the kernel; build it with `finger_dynamics`."""

    constants: KernelConstants
    layouts: tuple[BodyLayout, ...]  # indexed by Body
    gravity_m_s2: tuple[float, float]


def _layouts(finger: FingerParams) -> tuple[BodyLayout, ...]:
    g = finger.geometry
    b_on_ab = (SLOT_T2, g.l_ab_m, 0.0)
    g_on_bfg = (SLOT_T3, g.l_bg_m * math.cos(g.phi_fbg_rad), g.l_bg_m * math.sin(g.phi_fbg_rad))
    return (
        BodyLayout((), SLOT_T1, 0.0),  # AD
        BodyLayout((), SLOT_T3, 0.0),  # AE
        BodyLayout((), SLOT_T2, 0.0),  # AB
        BodyLayout(((SLOT_T1, g.l_ad_m, 0.0),), SLOT_PSI, 0.0),  # DC
        BodyLayout((b_on_ab,), SLOT_T24, -g.phi_kbc_rad),  # BCK: B->C is KBC clockwise of B->K
        BodyLayout(((SLOT_T3, g.l_ae_m, 0.0),), SLOT_T2, 0.0),  # EF: parallel to AB
        BodyLayout((b_on_ab,), SLOT_T3, 0.0),  # BFG: B->F parallel to AE
        BodyLayout((b_on_ab, g_on_bfg), SLOT_T24, 0.0),  # GH: parallel to BK
        BodyLayout(
            (b_on_ab, (SLOT_T24, g.l_bk_m, 0.0)), SLOT_T3, g.phi_fbg_rad
        ),  # KHI: K->H parallel to BG
    )


def finger_dynamics(
    finger: FingerParams, *, gravity_m_s2: tuple[float, float] | None = None
) -> FingerDynamics:
    """Lump the finger's masses, centres of mass and inertias (and gravity) for the kernel."""
    gx, gy = finger.gravity_m_s2 if gravity_m_s2 is None else gravity_m_s2
    if not (math.isfinite(gx) and math.isfinite(gy)):
        raise DynamicsError(f"gravity must be finite, got ({gx!r}, {gy!r}) m/s^2")
    layouts = _layouts(finger)
    diag = [0.0] * 5
    pair = {p: [0.0, 0.0] for p in SLOT_PAIRS}
    first = [[0.0, 0.0] for _ in range(5)]  # E_k: mass-weighted vectors per slot
    for name, layout in zip(BODY_NAMES, layouts, strict=True):
        link = finger.links[name]
        terms = _com_terms(layout, link.com_m)
        # The kernel couples only the slot pairs in SLOT_PAIRS; the layouts must not ask for more.
        shared = {(j, k) for j in terms for k in terms if j < k}
        if not shared <= set(SLOT_PAIRS):
            raise DynamicsError(f"body {name} couples slots {sorted(shared)}, beyond {SLOT_PAIRS}")
        diag[layout.slot] += link.izz_kg_m2
        for slot, (x, y) in terms.items():
            diag[slot] += link.mass_kg * (x * x + y * y)
            first[slot][0] += link.mass_kg * x
            first[slot][1] += link.mass_kg * y
        for j, k in SLOT_PAIRS:
            if j in terms and k in terms:
                (xj, yj), (xk, yk) = terms[j], terms[k]
                pair[(j, k)][0] += link.mass_kg * (xj * xk + yj * yk)
                pair[(j, k)][1] += link.mass_kg * (xj * yk - yj * xk)
    grav = []
    for ex, ey in first:
        grav += [gx * ex + gy * ey, gx * ey - gy * ex]
    g = finger.geometry
    constants = KernelConstants(
        g.l_ad_m, g.l_cd_m, g.l_bc_m, g.l_ab_m,
        math.cos(g.phi_kbc_rad), math.sin(g.phi_kbc_rad), float(g.branch),
        *diag, *(v for p in SLOT_PAIRS for v in pair[p]), *grav,
    )  # fmt: skip
    return FingerDynamics(constants, layouts, (float(gx), float(gy)))


def _com_terms(layout: BodyLayout, com_m: tuple[float, float]) -> dict[int, tuple[float, float]]:
    """The body's COM as {slot: constant vector}; the vectors of one slot add up."""
    terms: dict[int, tuple[float, float]] = {}
    c, s = math.cos(layout.offset_rad), math.sin(layout.offset_rad)
    own = (c * com_m[0] - s * com_m[1], s * com_m[0] + c * com_m[1])
    for slot, x, y in (*layout.origin, (layout.slot, *own)):
        px, py = terms.get(slot, (0.0, 0.0))
        terms[slot] = (px + x, py + y)
    return terms
