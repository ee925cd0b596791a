"""The finger's and the gripper's parameters: geometry (Table 1), torsion spring, link inertias.

The shipped `gripper.yaml` is in the paper's units with the unit in every key (`l_ab_mm`,
`phi_kbc_deg`, `preload_nmm`); `load_params` converts once into SI dataclasses. A user's file
is merged over the shipped defaults, so it needs only the keys it changes; unknown keys, wrong
types and impossible values raise `ParamsError` naming the file, the key path and the reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from sim.model.yaml_file import read_yaml_mapping

__all__ = [
    "BODY_NAMES",
    "DEFAULT_PARAMS_PATH",
    "FingerGeometry",
    "FingerParams",
    "GripperParams",
    "LinkInertia",
    "ModelError",
    "ParamsError",
    "TorsionSpring",
    "load_params",
]

DEFAULT_PARAMS_PATH = Path(__file__).with_name("gripper.yaml")

# The nine rigid bodies of one finger. Each body's frame has its origin at the first named
# joint and +x toward the second (BCK: B->C, BFG: B->F, KHI: K->H).
BODY_NAMES: tuple[str, ...] = ("AD", "AE", "AB", "DC", "BCK", "EF", "BFG", "GH", "KHI")

_MM = 1e-3
_DEG = math.pi / 180.0
_NMM = 1e-3


class ModelError(Exception):
    """Base of every error raised by sim.model."""


class ParamsError(ModelError, ValueError):
    """A parameter file or value is unusable; the message names the file, key path and reason."""


@dataclass(frozen=True, slots=True)
class FingerGeometry:
    """Table 1 of the paper in SI units; the angles are Table 1's, joint limits are ours."""

    l_ae_m: float
    l_ad_m: float
    l_ab_m: float
    l_bc_m: float
    l_cd_m: float
    l_ef_m: float
    l_bf_m: float
    l_bg_m: float
    l_bk_m: float
    l_gh_m: float
    l_kh_m: float
    l_ki_m: float
    phi_kbc_rad: float
    phi_fbg_rad: float
    stopper_abk_rad: float  # the stopper keeps angle ABK <= this, i.e. theta4 >= pi - this
    branch: int  # four-bar assembly branch: +1 is the one the paper's figures show
    theta1_min_rad: float
    theta1_max_rad: float
    theta4_max_rad: float  # how far the spring can twist (intermediate folding onto proximal)
    theta3_min_rad: float  # the distal drive's mechanical end stops (ours: homing uses the min)
    theta3_max_rad: float

    @property
    def theta4_min_rad(self) -> float:
        """theta4 at the stopper: the parallel (rigid) mode, Eq. A6 with ABK at the stopper."""
        return math.pi - self.stopper_abk_rad


@dataclass(frozen=True, slots=True)
class TorsionSpring:
    """The spring at theta4 (Sec. 4.1): tau_t = -(k_t (theta_t0 - ABK) + tau_t0)."""

    preload_nm: float
    stiffness_nm_per_rad: float
    rest_abk_rad: float  # theta_t0 of the paper


@dataclass(frozen=True, slots=True)
class LinkInertia:
    """One rigid body: COM (x, y) in its own frame (origin first joint, +x to the second)."""

    mass_kg: float
    com_m: tuple[float, float]
    izz_kg_m2: float  # about the COM, normal to the finger's plane


@dataclass(frozen=True, slots=True)
class FingerParams:
    geometry: FingerGeometry
    spring: TorsionSpring
    links: Mapping[str, LinkInertia]  # keyed by BODY_NAMES
    gravity_m_s2: tuple[float, float]  # in the finger frame; +y is the approach direction


@dataclass(frozen=True, slots=True)
class GripperParams:
    """Two mirrored fingers whose joints A are `palm_spacing_m` apart."""

    finger: FingerParams
    palm_spacing_m: float
    pad_thickness_m: float  # fingertip pad, on the object side of the distal line K-I
    phalanx_thickness_m: float  # the phalanges' thickness in the finger's plane (contact faces)
    pad_edge_radius_m: float  # the fingertip pad's rounded edge (its ends meet a table first)


def load_params(path: str | Path | None = None) -> GripperParams:
    """The shipped defaults, with the YAML file at `path` (if any) merged over them."""
    tree = read_yaml_mapping(DEFAULT_PARAMS_PATH, ParamsError)
    source = str(DEFAULT_PARAMS_PATH)
    if path is not None:
        source = str(path)
        override = read_yaml_mapping(Path(path), ParamsError)
        tree = _merge(tree, override, source, "")
    return _Builder(source).gripper(tree)


def _merge(base: dict[str, Any], over: dict[str, Any], source: str, where: str) -> dict[str, Any]:
    """A deep merge of `over` into `base`, refusing any key `base` does not have."""
    merged = dict(base)
    for key, value in over.items():
        path = f"{where}.{key}" if where else str(key)
        if key not in base:
            known = ", ".join(sorted(str(k) for k in base))
            raise ParamsError(f"{source}: {path}: unknown key (known here: {known})")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ParamsError(f"{source}: {path}: must be a mapping, got {_kind(value)}")
            merged[key] = _merge(base[key], value, source, path)
        else:
            merged[key] = value
    return merged


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _kind(value: object) -> str:
    return "nothing" if value is None else type(value).__name__


class _Builder:
    """Turns the merged YAML tree into dataclasses; every check names `source` and the key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, reason: str) -> ParamsError:
        return ParamsError(f"{self.source}: {path}: {reason}")

    def number(self, tree: Mapping[str, Any], path: str, key: str) -> float:
        value = tree[key]
        # bool is an int to Python, never a length to a user
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(_join(path, key), f"must be a number, got {_kind(value)} {value!r}")
        if not math.isfinite(value):
            raise self.fail(_join(path, key), f"must be finite, got {value!r}")
        return float(value)

    def positive(self, tree: Mapping[str, Any], path: str, key: str) -> float:
        value = self.number(tree, path, key)
        if value <= 0.0:
            raise self.fail(_join(path, key), f"must be > 0, got {value:g}")
        return value

    def non_negative(self, tree: Mapping[str, Any], path: str, key: str) -> float:
        value = self.number(tree, path, key)
        if value < 0.0:
            raise self.fail(_join(path, key), f"must be >= 0, got {value:g}")
        return value

    def pair(self, tree: Mapping[str, Any], path: str, key: str) -> tuple[float, float]:
        value = tree[key]
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(_join(path, key), f"must be a list of two numbers, got {value!r}")
        items = {"x": value[0], "y": value[1]}
        return (
            self.number(items, _join(path, key), "x"),
            self.number(items, _join(path, key), "y"),
        )

    def gripper(self, tree: Mapping[str, Any]) -> GripperParams:
        finger = self.finger(tree["finger"], "finger")
        return GripperParams(
            finger=finger,
            palm_spacing_m=self.non_negative(tree, "", "palm_spacing_mm") * _MM,
            pad_thickness_m=self.non_negative(tree, "", "pad_thickness_mm") * _MM,
            phalanx_thickness_m=self.positive(tree, "", "phalanx_thickness_mm") * _MM,
            pad_edge_radius_m=self.positive(tree, "", "pad_edge_radius_mm") * _MM,
        )

    def finger(self, tree: Mapping[str, Any], path: str) -> FingerParams:
        links = tree["links"]
        return FingerParams(
            geometry=self.geometry(tree["geometry"], f"{path}.geometry"),
            spring=self.spring(tree["spring"], f"{path}.spring"),
            links=MappingProxyType(
                {name: self.link(links[name], f"{path}.links.{name}") for name in BODY_NAMES}
            ),
            gravity_m_s2=self.pair(tree, path, "gravity_m_s2"),
        )

    def geometry(self, tree: Mapping[str, Any], path: str) -> FingerGeometry:
        lengths = {k: self.positive(tree, path, f"l_{k}_mm") * _MM for k in _LENGTH_KEYS}
        branch = tree["branch"]
        if branch not in (1, -1) or isinstance(branch, bool):
            raise self.fail(f"{path}.branch", f"must be 1 or -1, got {branch!r}")
        geom = FingerGeometry(
            **{f"l_{k}_m": v for k, v in lengths.items()},
            phi_kbc_rad=self.angle(tree, path, "phi_kbc_deg", 0.0, 180.0),
            phi_fbg_rad=self.angle(tree, path, "phi_fbg_deg", 0.0, 180.0),
            stopper_abk_rad=self.angle(tree, path, "stopper_abk_deg", 0.0, 180.0),
            branch=int(branch),
            theta1_min_rad=self.number(tree, path, "theta1_min_deg") * _DEG,
            theta1_max_rad=self.number(tree, path, "theta1_max_deg") * _DEG,
            theta4_max_rad=self.angle(tree, path, "theta4_max_deg", 0.0, 180.0),
            theta3_min_rad=self.number(tree, path, "theta3_min_deg") * _DEG,
            theta3_max_rad=self.number(tree, path, "theta3_max_deg") * _DEG,
        )
        self.check_geometry(geom, path)
        return geom

    def angle(self, tree: Mapping[str, Any], path: str, key: str, lo: float, hi: float) -> float:
        value = self.number(tree, path, key)
        if not lo < value < hi:
            raise self.fail(_join(path, key), f"must be in ({lo:g}, {hi:g}) deg, got {value:g}")
        return value * _DEG

    def check_geometry(self, geom: FingerGeometry, path: str) -> None:
        if geom.theta1_max_rad <= geom.theta1_min_rad:
            raise self.fail(f"{path}.theta1_max_deg", "must be greater than theta1_min_deg")
        if geom.theta3_max_rad <= geom.theta3_min_rad:
            raise self.fail(f"{path}.theta3_max_deg", "must be greater than theta3_min_deg")
        if geom.theta4_max_rad < geom.theta4_min_rad:
            raise self.fail(
                f"{path}.theta4_max_deg",
                f"must be >= 180 - stopper_abk_deg = {math.degrees(geom.theta4_min_rad):g}",
            )
        # The double parallelogram only exists if opposite sides are equal.
        for key, twin in (("ef", "ab"), ("bf", "ae"), ("gh", "bk"), ("kh", "bg")):
            mine, other = getattr(geom, f"l_{key}_m"), getattr(geom, f"l_{twin}_m")
            if not math.isclose(mine, other, rel_tol=1e-9):
                raise self.fail(
                    f"{path}.l_{key}_mm",
                    f"must equal l_{twin}_mm ({other / _MM:g}) to form a parallelogram, "
                    f"got {mine / _MM:g}",
                )
        self.check_four_bar(geom, path)

    def check_four_bar(self, geom: FingerGeometry, path: str) -> None:
        """Triangle ACD must close at every theta4 of the range (theta1 only turns it about A)."""
        lo, hi = abs(geom.l_ad_m - geom.l_cd_m), geom.l_ad_m + geom.l_cd_m
        for i in range(65):
            theta4 = geom.theta4_min_rad + (geom.theta4_max_rad - geom.theta4_min_rad) * i / 64
            rel = theta4 - geom.phi_kbc_rad  # direction B->C relative to A->B
            ac = math.hypot(geom.l_ab_m + geom.l_bc_m * math.cos(rel), geom.l_bc_m * math.sin(rel))
            if not lo <= ac <= hi:
                raise self.fail(
                    f"{path}.l_cd_mm",
                    f"the four-bar A-D-C-B cannot close at theta4 = "
                    f"{math.degrees(theta4):.1f} deg: "
                    f"AC = {ac / _MM:.2f} mm is outside [|AD - CD|, AD + CD] = "
                    f"[{lo / _MM:.2f}, {hi / _MM:.2f}] mm",
                )

    def spring(self, tree: Mapping[str, Any], path: str) -> TorsionSpring:
        return TorsionSpring(
            preload_nm=self.non_negative(tree, path, "preload_nmm") * _NMM,
            stiffness_nm_per_rad=self.non_negative(tree, path, "stiffness_nmm_per_deg")
            * _NMM
            / _DEG,
            rest_abk_rad=self.angle(tree, path, "rest_abk_deg", 0.0, 180.0),
        )

    def link(self, tree: Any, path: str) -> LinkInertia:
        if not isinstance(tree, Mapping):
            raise self.fail(path, f"must be a mapping, got {_kind(tree)}")
        x_mm, y_mm = self.pair(tree, path, "com_mm")
        return LinkInertia(
            mass_kg=self.positive(tree, path, "mass_g") * 1e-3,
            com_m=(x_mm * _MM, y_mm * _MM),
            izz_kg_m2=self.positive(tree, path, "izz_g_mm2") * 1e-9,
        )


_LENGTH_KEYS: tuple[str, ...] = (
    "ae", "ad", "ab", "bc", "cd", "ef", "bf", "bg", "bk", "gh", "kh", "ki",
)  # fmt: skip
