"""Drive trains: motor, planetary gearhead, self-locking worm onto one or more worm wheels.

The parameters of each part (validated when built), the gearhead's torque with its losses, and
the actuator file that gives every figure with its source (`load_actuators`). What the worm
chain does under load (the meshes' power flow, self-locking) is in `sim.plant.worm_chain`.

Sign conventions: every wheel angle is positive in the same sense (for the close drive, the
closing sense of each finger in its own frame); the worm shaft turns N times the wheel angle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.model.yaml_file import read_yaml_mapping
from sim.plant import ActuatorConfigError
from sim.plant.motor import MotorParams, ThermalParams

__all__ = [
    "DEFAULT_ACTUATORS_PATH",
    "Actuators",
    "DriveTrain",
    "Gearhead",
    "WormGear",
    "gearhead_output_torque_nm",
    "load_actuators",
]

DEFAULT_ACTUATORS_PATH = Path(__file__).with_name("actuators.yaml")

_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0


@dataclass(frozen=True, slots=True)
class Gearhead:
    """A backdrivable planetary gearhead: output turns 1/ratio of the motor."""

    ratio: float
    efficiency: float

    def __post_init__(self) -> None:
        if not self.ratio > 0.0:
            raise ActuatorConfigError(f"gearhead ratio must be positive, got {self.ratio!r}")
        if not 0.0 < self.efficiency <= 1.0:
            raise ActuatorConfigError(
                f"gearhead efficiency must be in (0, 1], got {self.efficiency!r}"
            )


@dataclass(frozen=True, slots=True)
class WormGear:
    """A worm onto worm wheels: geometry and mesh friction give both efficiencies."""

    ratio: float  # worm turns per wheel turn (wheel teeth / worm starts)
    lead_angle_rad: float
    friction_coefficient: float
    normal_pressure_angle_rad: float

    def __post_init__(self) -> None:
        if not self.ratio > 0.0:
            raise ActuatorConfigError(f"worm ratio must be positive, got {self.ratio!r}")
        if not 0.0 < self.lead_angle_rad < math.pi / 4.0:
            raise ActuatorConfigError("worm lead angle must be in (0, 45) deg")
        if not 0.0 <= self.friction_coefficient < 1.0:
            raise ActuatorConfigError("worm friction coefficient must be in [0, 1)")
        if not 0.0 <= self.normal_pressure_angle_rad < math.pi / 3.0:
            raise ActuatorConfigError("worm normal pressure angle must be in [0, 60) deg")

    @property
    def forward_efficiency(self) -> float:
        """Worm driving the wheel: (cos phi_n - f tan l) / (cos phi_n + f cot l)."""
        cos_phi, f = math.cos(self.normal_pressure_angle_rad), self.friction_coefficient
        tan_l = math.tan(self.lead_angle_rad)
        return (cos_phi - f * tan_l) / (cos_phi + f / tan_l)

    @property
    def backward_efficiency(self) -> float:
        """Wheel driving the worm: (cos phi_n - f cot l) / (cos phi_n + f tan l); <= 0 locks."""
        cos_phi, f = math.cos(self.normal_pressure_angle_rad), self.friction_coefficient
        tan_l = math.tan(self.lead_angle_rad)
        return (cos_phi - f / tan_l) / (cos_phi + f * tan_l)

    @property
    def self_locking(self) -> bool:
        return self.backward_efficiency <= 0.0


@dataclass(frozen=True, slots=True)
class DriveTrain:
    """Motor -> gearhead -> worm -> `wheels` worm wheels (2 for the close drive)."""

    motor: MotorParams
    gearhead: Gearhead
    worm: WormGear
    wheels: int
    encoder_counts_per_rev: int

    def __post_init__(self) -> None:
        if self.wheels < 1:
            raise ActuatorConfigError(f"a worm drives at least one wheel, got {self.wheels}")
        if self.encoder_counts_per_rev < 1:
            raise ActuatorConfigError("encoder counts per revolution must be positive")

    @property
    def total_ratio(self) -> float:
        """Motor turns per wheel turn."""
        return self.gearhead.ratio * self.worm.ratio

    @property
    def worm_side_inertia_kg_m2(self) -> float:
        """The rotor's inertia seen at the worm shaft (the gearhead's own is negligible)."""
        return self.motor.rotor_inertia_kg_m2 * self.gearhead.ratio**2

    @property
    def counts_per_wheel_rad(self) -> float:
        return self.encoder_counts_per_rev * self.total_ratio / (2.0 * math.pi)


@dataclass(frozen=True, slots=True)
class Actuators:
    """The gripper's three drives: one close drive (both theta1), one distal drive per finger."""

    supply_voltage_v: float
    close: DriveTrain
    distal: DriveTrain


def gearhead_output_torque_nm(
    gearhead: Gearhead, motor_torque_nm: float, motor_speed_rad_s: float
) -> float:
    """Torque at the gearhead output for a net torque on the motor shaft.

    Loss on the power flow: N eta tau when the motor drives (tau w >= 0), N tau / eta when the
    output drives the motor (braking).
    """
    if motor_torque_nm * motor_speed_rad_s >= 0.0:
        return gearhead.ratio * gearhead.efficiency * motor_torque_nm
    return gearhead.ratio * motor_torque_nm / gearhead.efficiency


# --- the actuator file --------------------------------------------------------------------


def _figure(path: Path, section: Mapping[str, Any], where: str, key: str) -> float:
    """A {value, source} figure; every figure must say where it comes from."""
    entry = section.get(key)
    if not isinstance(entry, Mapping):
        raise ActuatorConfigError(
            f"{path}: {where}.{key}: missing, or not a {{value, source}} mapping"
        )
    value, source = entry.get("value"), entry.get("source")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ActuatorConfigError(f"{path}: {where}.{key}.value: must be a number, got {value!r}")
    if not isinstance(source, str) or not source.strip():
        raise ActuatorConfigError(f"{path}: {where}.{key}.source: every figure needs its source")
    return float(value)


def _section(path: Path, parent: Mapping[str, Any], where: str, key: str) -> Mapping[str, Any]:
    value = parent.get(key)
    if not isinstance(value, Mapping):
        raise ActuatorConfigError(f"{path}: {where}{key}: missing, or not a mapping")
    return value


def _motor(path: Path, name: str, raw: Mapping[str, Any]) -> MotorParams:
    where = f"motors.{name}"

    def fig(key: str) -> float:
        return _figure(path, raw, where, key)

    thermal = ThermalParams(
        winding_housing_k_per_w=fig("thermal_resistance_winding_housing_k_per_w"),
        housing_ambient_k_per_w=fig("thermal_resistance_housing_ambient_k_per_w"),
        winding_time_constant_s=fig("winding_time_constant_s"),
        housing_time_constant_s=fig("housing_time_constant_s"),
        max_winding_c=fig("max_winding_c"),
    )
    return MotorParams(
        name=name,
        nominal_voltage_v=fig("nominal_voltage_v"),
        resistance_22c_ohm=fig("resistance_ohm"),
        inductance_h=fig("inductance_uh") * 1e-6,
        torque_constant_nm_per_a=fig("torque_constant_mnm_per_a") * 1e-3,
        rotor_inertia_kg_m2=fig("rotor_inertia_gcm2") * 1e-7,
        no_load_speed_rad_s=fig("no_load_speed_rpm") * _RPM,
        no_load_current_a=fig("no_load_current_a"),
        rated_torque_nm=fig("rated_torque_mnm") * 1e-3,
        thermal=thermal,
    )


def _drive(
    path: Path, name: str, raw: Mapping[str, Any], motors: Mapping[str, MotorParams]
) -> DriveTrain:
    where = f"drives.{name}"
    motor_name = raw.get("motor")
    if motor_name not in motors:
        raise ActuatorConfigError(
            f"{path}: {where}.motor: {motor_name!r} is not one of {sorted(motors)}"
        )
    wheels = raw.get("wheels")
    if isinstance(wheels, bool) or not isinstance(wheels, int):
        raise ActuatorConfigError(f"{path}: {where}.wheels: must be an integer, got {wheels!r}")

    def fig(key: str) -> float:
        return _figure(path, raw, where, key)

    counts = fig("encoder_counts_per_rev")
    if counts != int(counts):
        raise ActuatorConfigError(f"{path}: {where}.encoder_counts_per_rev: must be whole")
    return DriveTrain(
        motor=motors[str(motor_name)],
        gearhead=Gearhead(fig("gearhead_ratio"), fig("gearhead_efficiency")),
        worm=WormGear(
            ratio=fig("worm_ratio"),
            lead_angle_rad=fig("worm_lead_angle_deg") * _DEG,
            friction_coefficient=fig("worm_friction_coefficient"),
            normal_pressure_angle_rad=fig("worm_normal_pressure_angle_deg") * _DEG,
        ),
        wheels=wheels,
        encoder_counts_per_rev=int(counts),
    )


def load_actuators(path: Path | None = None) -> Actuators:
    """Read an actuator file (the shipped one by default) into SI dataclasses, validated once."""
    path = DEFAULT_ACTUATORS_PATH if path is None else path
    raw = read_yaml_mapping(path, ActuatorConfigError)
    try:
        motors_raw = _section(path, raw, "", "motors")
        motors = {
            str(name): _motor(path, str(name), _section(path, motors_raw, "motors.", str(name)))
            for name in motors_raw
        }
        drives_raw = _section(path, raw, "", "drives")
        return Actuators(
            supply_voltage_v=_figure(path, raw, "(top)", "supply_voltage_v"),
            close=_drive(path, "close", _section(path, drives_raw, "drives.", "close"), motors),
            distal=_drive(path, "distal", _section(path, drives_raw, "drives.", "distal"), motors),
        )
    except ActuatorConfigError as exc:
        message = str(exc)
        raise ActuatorConfigError(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from None
