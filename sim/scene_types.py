"""A simulation scene's data: its objects, table, arm script, start pose and faults, in SI units.

Frozen dataclasses, every coordinate in the palm frame of `sim.model.kinematics` at time 0
(origin midway between the joints A, +x toward the right finger, +y the approach direction).
`sim.scene` reads them from a scene file (`load_scene`), validated once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from sim.model.params import GripperParams
from sim.plant.shapes import Box, Capsule, HalfPlane, Shape, circle

__all__ = [
    "ArmMove",
    "ArmStep",
    "GripperStart",
    "ObjectShape",
    "Scene",
    "SceneObject",
    "Table",
    "UnderVoltage",
]


class ObjectShape(IntEnum):
    CYLINDER = 1  # seen end-on: a disc of `width_m` diameter
    BOX = 2  # `width_m` along its own x, `height_m` along its own y
    PLATE = 3  # a card or a coin seen edge-on: `width_m` long, `height_m` thick
    NAIL = 4  # its shank lying in the plane: `width_m` long, `height_m` in diameter


@dataclass(frozen=True, slots=True)
class SceneObject:
    """One body in the palm frame at time 0. A fixed object has infinite mass and inertia."""

    name: str
    shape: ObjectShape
    width_m: float
    height_m: float
    x_m: float
    y_m: float
    angle_rad: float
    fixed: bool
    mass_kg: float
    inertia_kg_m2: float  # about its centre, normal to the plane
    friction: float  # Coulomb coefficient against the finger pads and links

    def geometry(self, x_m: float, y_m: float, angle_rad: float) -> Shape:
        """The contact shape (`sim.plant.shapes`) with the centre at (x, y), turned by angle."""
        if self.shape is ObjectShape.CYLINDER:
            return circle((x_m, y_m), 0.5 * self.width_m)
        if self.shape is ObjectShape.NAIL:
            half_core = 0.5 * (self.width_m - self.height_m)  # the capsule's caps are its ends
            dx, dy = half_core * math.cos(angle_rad), half_core * math.sin(angle_rad)
            return Capsule((x_m - dx, y_m - dy), (x_m + dx, y_m + dy), 0.5 * self.height_m)
        return Box((x_m, y_m), (0.5 * self.width_m, 0.5 * self.height_m), angle_rad)

    def initial_geometry(self) -> Shape:
        return self.geometry(self.x_m, self.y_m, self.angle_rad)


@dataclass(frozen=True, slots=True)
class Table:
    """A table whose surface crosses the palm's axis (x = 0) `surface_m` along +y.

    The surface faces the palm; `inclination_rad` > 0 lowers it toward +x (it recedes from the
    palm on the right finger's side), the way Fig. 19 tilts the base.
    """

    surface_m: float
    inclination_rad: float
    friction: float

    def half_plane(self) -> HalfPlane:
        """The solid below the surface, its outward normal toward the palm (-y, tilted)."""
        along = (math.cos(self.inclination_rad), math.sin(self.inclination_rad))
        return HalfPlane((0.0, self.surface_m), (along[1], -along[0]))


class ArmMove(IntEnum):
    APPROACH = 1  # the palm moves along +y, toward the object
    STOP = 2
    LIFT = 3  # the palm moves along -y, away from the table


@dataclass(frozen=True, slots=True)
class ArmStep:
    move: ArmMove
    speed_m_s: float  # 0 for STOP
    duration_s: float


@dataclass(frozen=True, slots=True)
class UnderVoltage:
    """The supply sags to `supply_v` from `start_s` until `end_s` (math.inf: for good)."""

    start_s: float
    end_s: float
    supply_v: float


@dataclass(frozen=True, slots=True)
class GripperStart:
    """Joint angles at time 0; theta4 starts at rest on the stopper (the spring's preload)."""

    theta1_rad: float  # both fingers: one worm drives both theta1
    theta3_left_rad: float
    theta3_right_rad: float


@dataclass(frozen=True, slots=True)
class Scene:
    name: str
    description: str
    source: str
    params: GripperParams
    start: GripperStart
    supply_v: float
    ambient_c: float
    table: Table | None
    objects: tuple[SceneObject, ...]
    arm: tuple[ArmStep, ...]
    faults: tuple[UnderVoltage, ...]

    def supply_v_at(self, t_s: float) -> float:
        """The supply voltage at plant time t: the lowest of the sags in force, else nominal."""
        sags = [f.supply_v for f in self.faults if f.start_s <= t_s < f.end_s]
        return min(sags, default=self.supply_v)

    def palm_at(self, t_s: float) -> tuple[float, float]:
        """(offset along +y in metres, velocity in m/s) of the palm at plant time t."""
        offset_m, start_s = 0.0, 0.0
        for step in self.arm:
            sign = {ArmMove.APPROACH: 1.0, ArmMove.STOP: 0.0, ArmMove.LIFT: -1.0}[step.move]
            velocity = sign * step.speed_m_s
            if t_s < start_s + step.duration_s:
                return offset_m + velocity * (t_s - start_s), velocity
            offset_m += velocity * step.duration_s
            start_s += step.duration_s
        return offset_m, 0.0
