"""Simulation scenes: what the gripper meets, read from YAML into frozen SI dataclasses.

A scene places objects (a cylinder seen end-on, a box, a thin plate such as a card or a coin seen
edge-on, a nail lying in the plane), an optional table at any inclination, the arm's script for
the palm (approach, stop, lift at given speeds), the start pose of the fingers, the supply voltage
and fault injections (supply under-voltage windows). Every coordinate is in the palm frame of
`sim.model.kinematics` at time 0 (origin midway between the joints A, +x toward the right finger,
+y the approach direction); the arm then moves the palm along +y, the world stays put.

The YAML is in the paper's units with the unit in every key (`radius_mm`, `angle_deg`,
`mass_g`), converted once here. Unknown keys, wrong types and impossible values raise
`SceneError` naming the file, the key path and the reason. The shipped scenes live in
`sim/scenes/`; `resolve_scene("box_parallel")` finds one by name. The dataclasses are in
`sim.scene_types`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sim.model.kinematics import KinematicsError, check_joint_limits
from sim.model.params import GripperParams, ModelError, load_params
from sim.model.yaml_file import read_yaml_mapping
from sim.scene_types import (
    ArmMove,
    ArmStep,
    GripperStart,
    ObjectShape,
    Scene,
    SceneObject,
    Table,
    UnderVoltage,
)

__all__ = [
    "DEFAULT_SCENE",
    "SCENES_DIR",
    "SceneError",
    "load_scene",
    "resolve_scene",
    "shipped_scenes",
]

SCENES_DIR = Path(__file__).with_name("scenes")
DEFAULT_SCENE = SCENES_DIR / "empty.yaml"

_MM = 1e-3
_DEG = math.pi / 180.0
_G = 1e-3
_G_MM2 = 1e-9


class SceneError(ValueError):
    """A scene file or value is unusable; the message names the file, the key path and why."""


def shipped_scenes() -> tuple[Path, ...]:
    return tuple(sorted(SCENES_DIR.glob("*.yaml")))


def resolve_scene(text: str) -> Path:
    """A scene file's path, or a shipped scene's name (`box_parallel`) to its path."""
    path = Path(text)
    if path.exists() or path.suffix or "/" in text:
        return path
    shipped = SCENES_DIR / f"{text}.yaml"
    if shipped.exists():
        return shipped
    names = ", ".join(p.stem for p in shipped_scenes())
    raise SceneError(f"{text}: no such file, and no shipped scene of that name ({names})")


def load_scene(path: str | Path | None = None) -> Scene:
    """Read and validate a scene file (the shipped empty scene by default)."""
    path = DEFAULT_SCENE if path is None else Path(path)
    return _Reader(path).scene(read_yaml_mapping(path, SceneError))


def _kind(value: object) -> str:
    return "nothing" if value is None else type(value).__name__


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


class _Reader:
    """Turns the YAML tree into dataclasses; every refusal names the file and the key path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, reason: str) -> SceneError:
        return SceneError(f"{self.path}: {where or '(top)'}: {reason}")

    def keys(self, tree: Mapping[str, Any], where: str, allowed: tuple[str, ...]) -> None:
        for key in tree:
            if key not in allowed:
                known = ", ".join(allowed)
                raise self.fail(_join(where, str(key)), f"unknown key (known: {known})")

    def mapping(self, value: object, where: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(where, f"must be a mapping, got {_kind(value)}")
        return value

    def number(self, tree: Mapping[str, Any], where: str, key: str, default: float | None = None,
               low: float = -math.inf, high: float = math.inf, open_low: bool = False) -> float:
        path = _join(where, key)
        if key not in tree:
            if default is None:
                raise self.fail(path, "missing")
            return default
        value = tree[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"must be a number, got {_kind(value)} {value!r}")
        value = float(value)
        too_low = value <= low if open_low else value < low
        if not math.isfinite(value) or too_low or value > high:
            bracket = "(" if open_low else "["
            raise self.fail(path, f"must be in {bracket}{low:g}, {high:g}], got {value!r}")
        return value

    def text(self, tree: Mapping[str, Any], where: str, key: str, default: str) -> str:
        value = tree.get(key, default)
        if not isinstance(value, str):
            raise self.fail(_join(where, key), f"must be text, got {_kind(value)}")
        return value

    def scene(self, tree: Mapping[str, Any]) -> Scene:
        self.keys(tree, "", ("name", "description", "gripper", "supply_v", "ambient_c", "table",
                             "objects", "arm", "faults"))
        params, start = self.gripper(self.mapping(tree.get("gripper", {}), "gripper"))
        supply_v = self.number(tree, "", "supply_v", 12.0, 0.0, 60.0, open_low=True)
        objects = self.listing(tree, "objects")
        names = [self.text(self.mapping(o, f"objects[{i}]"), f"objects[{i}]", "name", f"object{i}")
                 for i, o in enumerate(objects)]
        if len(set(names)) != len(names):
            raise self.fail("objects", f"names must be unique, got {names}")
        return Scene(
            name=self.text(tree, "", "name", self.path.stem),
            description=self.text(tree, "", "description", ""),
            source=str(self.path),
            params=params,
            start=start,
            supply_v=supply_v,
            ambient_c=self.number(tree, "", "ambient_c", 22.0, -40.0, 100.0),
            table=None if tree.get("table") is None else self.table(tree["table"]),
            objects=tuple(self.body(o, f"objects[{i}]", names[i]) for i, o in enumerate(objects)),
            arm=tuple(self.arm_step(s, f"arm[{i}]")
                      for i, s in enumerate(self.listing(tree, "arm"))),
            faults=tuple(self.fault(f, f"faults[{i}]", supply_v)
                         for i, f in enumerate(self.listing(tree, "faults"))),
        )

    def listing(self, tree: Mapping[str, Any], key: str) -> list[Any]:
        value = tree.get(key)
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(key, f"must be a list, got {_kind(value)}")
        return value

    def gripper(self, tree: Mapping[str, Any]) -> tuple[GripperParams, GripperStart]:
        self.keys(tree, "gripper", ("params", "theta1_deg", "theta3_deg"))
        params = self.params(tree)
        geom = params.finger.geometry
        theta1 = self.number(tree, "gripper", "theta1_deg", -30.0) * _DEG
        try:
            check_joint_limits(geom, theta1, geom.theta4_min_rad)
        except KinematicsError as exc:
            raise self.fail("gripper.theta1_deg", str(exc)) from None
        raw = tree.get("theta3_deg", [-45.0, -45.0])
        if not isinstance(raw, list) or len(raw) != 2:
            raise self.fail("gripper.theta3_deg", f"must be [left, right] in deg, got {raw!r}")
        pair = {"left": raw[0], "right": raw[1]}
        low, high = math.degrees(geom.theta3_min_rad), math.degrees(geom.theta3_max_rad)
        left = self.number(pair, "gripper.theta3_deg", "left", None, low, high) * _DEG
        right = self.number(pair, "gripper.theta3_deg", "right", None, low, high) * _DEG
        return params, GripperStart(theta1, left, right)

    def params(self, tree: Mapping[str, Any]) -> GripperParams:
        name = tree.get("params")
        if name is not None and not isinstance(name, str):
            raise self.fail("gripper.params", f"must be a file name, got {_kind(name)}")
        try:
            return load_params(None if name is None else self.path.parent / name)
        except ModelError as exc:
            raise self.fail("gripper.params", str(exc)) from None

    def table(self, raw: object) -> Table:
        tree = self.mapping(raw, "table")
        self.keys(tree, "table", ("surface_mm", "inclination_deg", "friction"))
        return Table(
            surface_m=self.number(tree, "table", "surface_mm", None, 0.0, 1000.0, True) * _MM,
            inclination_rad=self.number(tree, "table", "inclination_deg", 0.0, -60.0, 60.0) * _DEG,
            friction=self.number(tree, "table", "friction", 0.5, 0.0, 5.0),
        )

    def body(self, raw: object, where: str, name: str) -> SceneObject:
        tree = self.mapping(raw, where)
        shape_name = self.text(tree, where, "shape", "")
        dims = _DIMENSIONS.get(shape_name)
        if dims is None:
            raise self.fail(f"{where}.shape", f"must be one of {', '.join(_DIMENSIONS)}, "
                            f"got {shape_name!r}")
        self.keys(tree, where, ("name", "shape", *dims, "x_mm", "y_mm", "angle_deg", "fixed",
                                "mass_g", "inertia_g_mm2", "friction"))
        sizes = [self.number(tree, where, k, None, 0.0, 2000.0, True) * _MM for k in dims]
        shape = ObjectShape[shape_name.upper()]
        width, height = _extent(shape, sizes)
        if shape is ObjectShape.NAIL and height >= width:
            raise self.fail(f"{where}.length_mm", "a nail must be longer than it is thick")
        fixed = tree.get("fixed", False)
        if not isinstance(fixed, bool):
            raise self.fail(f"{where}.fixed", f"must be true or false, got {fixed!r}")
        mass, inertia = self.inertia(tree, where, shape, width, height, fixed)
        return SceneObject(
            name=name, shape=shape, width_m=width, height_m=height,
            x_m=self.number(tree, where, "x_mm", 0.0) * _MM,
            y_m=self.number(tree, where, "y_mm", None) * _MM,
            angle_rad=self.number(tree, where, "angle_deg", 0.0, -360.0, 360.0) * _DEG,
            fixed=fixed, mass_kg=mass, inertia_kg_m2=inertia,
            friction=self.number(tree, where, "friction", 0.5, 0.0, 5.0),
        )

    def inertia(self, tree: Mapping[str, Any], where: str, shape: ObjectShape, width: float,
                height: float, fixed: bool) -> tuple[float, float]:
        if fixed:
            for key in ("mass_g", "inertia_g_mm2"):
                if key in tree:
                    raise self.fail(_join(where, key), "a fixed object has no mass to give")
            return math.inf, math.inf
        mass = self.number(tree, where, "mass_g", None, 0.0, 1e5, True) * _G
        default = _uniform_inertia(shape, mass, width, height) / _G_MM2
        inertia = self.number(tree, where, "inertia_g_mm2", default, 0.0, math.inf, True)
        return mass, inertia * _G_MM2

    def arm_step(self, raw: object, where: str) -> ArmStep:
        tree = self.mapping(raw, where)
        move_name = self.text(tree, where, "move", "")
        try:
            move = ArmMove[move_name.upper()]
        except KeyError:
            raise self.fail(f"{where}.move", f"must be approach, stop or lift, got "
                            f"{move_name!r}") from None
        if move is ArmMove.STOP:
            self.keys(tree, where, ("move", "duration_s"))
            duration = self.number(tree, where, "duration_s", None, 0.0, 1e6, True)
            return ArmStep(move, 0.0, duration)
        self.keys(tree, where, ("move", "distance_mm", "speed_mm_s"))
        distance = self.number(tree, where, "distance_mm", None, 0.0, 2000.0, True) * _MM
        speed = self.number(tree, where, "speed_mm_s", None, 0.0, 2000.0, True) * _MM
        return ArmStep(move, speed, distance / speed)

    def fault(self, raw: object, where: str, nominal_v: float) -> UnderVoltage:
        tree = self.mapping(raw, where)
        self.keys(tree, where, ("kind", "start_s", "end_s", "supply_v"))
        kind = self.text(tree, where, "kind", "")
        if kind != "under_voltage":
            raise self.fail(f"{where}.kind", f"must be under_voltage, got {kind!r}")
        start = self.number(tree, where, "start_s", None, 0.0)
        end = self.number(tree, where, "end_s", math.inf, start, math.inf, True)
        supply = self.number(tree, where, "supply_v", None, 0.0, nominal_v)
        return UnderVoltage(start, end, supply)


# The size keys of each shape, in the order `_extent` reads them.
_DIMENSIONS: dict[str, tuple[str, ...]] = {
    "cylinder": ("radius_mm",),
    "box": ("width_mm", "height_mm"),
    "plate": ("length_mm", "thickness_mm"),
    "nail": ("length_mm", "diameter_mm"),
}


def _extent(shape: ObjectShape, sizes: list[float]) -> tuple[float, float]:
    if shape is ObjectShape.CYLINDER:
        return 2.0 * sizes[0], 2.0 * sizes[0]
    return sizes[0], sizes[1]


def _uniform_inertia(shape: ObjectShape, mass_kg: float, width_m: float, height_m: float) -> float:
    """A uniform body's inertia about its centre: a disc m d^2 / 8, a rectangle m (w^2 + h^2) / 12
    (a nail's shank as its bounding rectangle: the caps change it by under a percent)."""
    if shape is ObjectShape.CYLINDER:
        return mass_kg * width_m * width_m / 8.0
    return mass_kg * (width_m * width_m + height_m * height_m) / 12.0
