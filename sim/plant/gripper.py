"""The two-finger plant: both fingers' dynamics, three worm drives, spring and stopper, end stops,
contact with fixtures, free objects and a table, a palm moved by a scripted arm.

One step advances the plant by dt under the three drives' commands (close, left distal, right
distal; `sim.drive.plant_io.DriveCommand`):
  1. the supply (`SupplySchedule`) and the palm (`ArmSchedule`) at the step's start;
  2. each motor's current is the settled current loop's (`quasi_static_current_a`: the loops
     settle within a cycle, see `sim.plant.motor`); its torque, less friction, goes through
     the gearhead to its worm;
  3. each finger's terms once (`sim.plant.finger`: D^-1, bias, capsules, point Jacobians), the
     spring and stopper at theta4, and every contact (`sim.plant.contact`): the phalanges'
     capsules against the fixtures (the table is one) and the free objects, the objects
     against the fixtures and each other, a cheap bounding-box test first;
  4. the worm chains: theta1 of both fingers on the close worm, theta3 of each on its own.
     They couple only through the fingers, weakly (the reflected rotor inertias are about 100
     times a finger's), so they are solved in turn (block Gauss-Seidel, two sweeps or one
     at a fixed point: `sim.plant.chains`), each by `solve_chain` with the effective inertia
     and load its wheels present while the other chains' accelerations are held; a joint on
     its end stop (theta1, theta3: `FingerGeometry` limits) pushed further is held there;
  5. semi-implicit Euler for the chains, stopping at zero speed rather than crossing it (the
     worm then decides from rest) and at the end stops (a hard, inelastic stop); the light
     coordinates (theta4, the objects) linearly implicit (`sim.plant.coupling`).
The world is the palm frame at the arm's start (`sim.plant.bodies`); each finger computes in
its own frame (the left one mirrored, `sim.model.kinematics.to_palm`), and contact geometry
runs in the world frame.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from sim.drive.plant_io import DriveCommand, MotorFeedback
from sim.model.dynamics import Body, FingerDynamics, finger_dynamics
from sim.model.params import GripperParams
from sim.model.statics import spring_torque_nm
from sim.plant.bodies import (
    ArmSchedule,
    Fixture,
    FreeObject,
    ObjectState,
    SupplySchedule,
    initial_object_state,
)
from sim.plant.chains import (
    FreeFinger,
    chain_motion,
    chains,
    drive_torque_nm,
    free_finger,
    motor_current_a,
    next_thermal,
)
from sim.plant.contact import ContactParams
from sim.plant.coupling import ContactRecord, Party, PartyKind, light_velocities
from sim.plant.drivetrain import (
    Actuators,
    DriveTrain,
)
from sim.plant.finger import (
    CAPSULE_BODIES,
    FingerGeometryCache,
    finger_terms,
    geometry_cache,
)
from sim.plant.gather import ContactGather, FingerFrame, Gathered
from sim.plant.motor import (
    ThermalState,
)
from sim.plant.shapes import Shape, Vec, bounds

__all__ = [
    "DEFAULT_CONTACT",
    "PHALANGES",
    "FingerState",
    "FingerTruth",
    "GripperState",
    "PlantParams",
    "StepTruth",
    "initial_state",
    "motor_feedback",
    "plant_params",
    "step",
]

# The phalanges as capsules: (body, first point, second point) of `FingerPose.points`; the
# distal one's core is moved toward the object so that its face is the pad's (sim.plant.finger).
PHALANGES: tuple[tuple[Body, str, str], ...] = (
    (Body.AB, "A", "B"),
    (Body.BCK, "B", "K"),
    (Body.KHI, "K", "I"),
)
Vec3 = tuple[float, float, float]
Forces = tuple[tuple[Body, Vec, Vec], ...]  # (body, point, force), in the finger's frame
# A rubber-padded fingertip (5 mm pad, Shore A 60: E about 3.6 MPa by Gent's relation) pressed
# by a 10 mm wide phalanx onto a 16 mm cylinder has a contact strip about 8 mm wide, so
# k = E A / t = 3.6e6 * (8e-3 * 10e-3) / 5e-3 = 5.8e4 N/m: 5e4 N/m (10 N sinks 0.2 mm; a flat
# card face, 20 mm of pad, is about 1.4e5). Hunt-Crossley damping lambda = c / k = 10 s/m
# gives a restitution of 0.75 at a 50 mm/s impact (rubber: 0.7-0.8), and no force pulls
# (the damping term vanishes at first touch). mu 0.5; friction reaches 71 % of mu f_n at
# 0.1 mm/s of slip, so a held object creeps at most at that speed.
DEFAULT_CONTACT = ContactParams(5e4, 5e5, 0.5, 1e-4)
_FREE_BODY = ((0.0, 0.0),) * 3  # an object's own stiffness and damping: none


@dataclass(frozen=True, slots=True)
class _Derived:
    """What every step needs of the parameters, computed once per PlantParams."""

    by_mode: tuple[tuple[float, float], tuple[float, float]]  # close, distal: 1/eta_f, eta_b
    capacities: tuple[tuple[float, float], tuple[float, float]]  # close, distal motor
    fixture_bounds: tuple[tuple[float, float, float, float] | None, ...]
    finger_contact: tuple[ContactParams, ...]  # against each fixture, then each object
    object_contact: tuple[tuple[ContactParams, ...], ...]  # object i: each fixture, each object
    links: tuple[tuple[Party, Party, Party], tuple[Party, Party, Party]]  # per finger, capsule
    fixture_parties: tuple[Party, ...]
    object_parties: tuple[Party, ...]


@dataclass(frozen=True, slots=True)
class PlantParams:
    gripper: GripperParams
    fingers: tuple[FingerDynamics, FingerDynamics]  # left (gravity mirrored), right
    geometry: FingerGeometryCache
    actuators: Actuators
    link_radius_m: float  # the phalanges' half thickness
    pad_radius_m: float  # the distal capsule's: the pad's edge (its face stays the pad's)
    contact: ContactParams  # every pair; the friction coefficient is the pair's (see below)
    stopper_stiffness_nm_per_rad: float
    stopper_damping_nm_s_per_rad: float
    ambient_c: float
    fixtures: tuple[Fixture, ...]
    objects: tuple[FreeObject, ...]
    gravity_m_s2: Vec  # world frame
    arm: ArmSchedule
    supply: SupplySchedule
    derived: _Derived = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "derived", _derive(self))


def _with_friction(contact: ContactParams, mu: float) -> ContactParams:
    return dataclasses.replace(contact, friction_coefficient=mu)


def _modes(drive: DriveTrain) -> tuple[float, float]:
    return 1.0 / drive.worm.forward_efficiency, drive.worm.backward_efficiency


def _links(k: int) -> tuple[Party, Party, Party]:
    ab, bck, khi = CAPSULE_BODIES
    return (
        Party(PartyKind.FINGER, k, ab),
        Party(PartyKind.FINGER, k, bck),
        Party(PartyKind.FINGER, k, khi),
    )


def _derive(p: PlantParams) -> _Derived:
    """Pair friction: against a fixture, the fixture's; a finger against an object, the
    object's; two objects, the geometric mean of theirs."""
    close, distal = p.actuators.close, p.actuators.distal
    fixtures = tuple(_with_friction(p.contact, f.friction) for f in p.fixtures)
    object_contact = tuple(
        fixtures
        + tuple(_with_friction(p.contact, math.sqrt(o.friction * b.friction)) for b in p.objects)
        for o in p.objects
    )
    return _Derived(
        (_modes(close), _modes(distal)),
        (close.motor.thermal.capacities_j_per_k(), distal.motor.thermal.capacities_j_per_k()),
        tuple(bounds(f.shape) for f in p.fixtures),
        fixtures + tuple(_with_friction(p.contact, o.friction) for o in p.objects),
        object_contact,
        (_links(0), _links(1)),
        tuple(Party(PartyKind.FIXTURE, k) for k in range(len(p.fixtures))),
        tuple(Party(PartyKind.OBJECT, j) for j in range(len(p.objects))),
    )


@dataclass(frozen=True, slots=True)
class FingerState:
    theta3_rad: float
    theta3_rad_s: float
    theta4_rad: float
    theta4_rad_s: float


@dataclass(frozen=True, slots=True)
class GripperState:
    time_s: float
    theta1_rad: float  # both fingers, each in its own frame (the one close worm)
    theta1_rad_s: float
    left: FingerState
    right: FingerState
    currents_a: tuple[float, float, float]  # close, left distal, right distal
    thermal: tuple[ThermalState, ThermalState, ThermalState]
    objects: tuple[ObjectState, ...] = ()  # as PlantParams.objects, world frame


@dataclass(frozen=True, slots=True)
class FingerTruth:
    """Ground truth of one finger for a step (never on the drives' frames)."""

    contact_forces_n: Forces  # at the step's start, finger frame
    theta1_mesh_torque_nm: float  # with the end stop's share when it holds theta1
    theta3_mesh_torque_nm: float


@dataclass(frozen=True, slots=True)
class StepTruth:
    """What the plant knows of one step: contacts at its start, the state at its end."""

    left: FingerTruth
    right: FingerTruth
    close_stuck: bool  # theta1 held by the worm or an end stop
    contacts: tuple[ContactRecord, ...]  # every contact, palm frame
    theta4_rad: tuple[float, float]  # left, right
    objects: tuple[ObjectState, ...]  # world frame
    palm_m: Vec  # the palm's position in the world at the step's end
    palm_m_s: Vec
    supply_v: float
    currents_a: tuple[float, float, float]
    winding_c: tuple[float, float, float]
    at_end_stop: tuple[bool, bool, bool]  # theta1, left theta3, right theta3


def plant_params(
    gripper: GripperParams,
    actuators: Actuators,
    obstacles_palm: Sequence[Shape] = (),
    *,
    link_radius_m: float | None = None,
    pad_radius_m: float | None = None,
    contact: ContactParams = DEFAULT_CONTACT,
    stopper_stiffness_nm_per_rad: float = 50.0,
    stopper_damping_nm_s_per_rad: float = 0.05,
    ambient_c: float = 25.0,
    fixtures: Sequence[Fixture] = (),
    objects: Sequence[FreeObject] = (),
    arm: ArmSchedule | None = None,
    supply: SupplySchedule | None = None,
) -> PlantParams:
    """Assemble the plant. `obstacles_palm` are fixed shapes in the world frame (the palm's at
    the start) with `contact`'s friction; `fixtures` name theirs; `objects` are free. The arm
    holds the palm still at the origin and the supply at `actuators.supply_voltage_v` unless
    schedules are given. Gravity is the finger model's (`FingerParams.gravity_m_s2`, right
    finger = palm axes); the left finger's model gets it mirrored.

    Defaults: the phalanges as thick as the parameters say (6 mm, the link estimate's), the
    distal capsule as round as the pad's edge (`pad_edge_radius_m`, its face at the pad's);
    `DEFAULT_CONTACT` (a rubber pad, see there); a stopper of 50 N m/rad, so that the 40 Nmm
    preload sinks 0.05 deg.
    """
    gx, gy = gripper.finger.gravity_m_s2
    radius = gripper.phalanx_thickness_m / 2.0 if link_radius_m is None else link_radius_m
    pad_radius = gripper.pad_edge_radius_m if pad_radius_m is None else pad_radius_m
    named = tuple(
        Fixture(f"obstacle {k}", s, contact.friction_coefficient)
        for k, s in enumerate(obstacles_palm)
    )
    return PlantParams(
        gripper=gripper,
        fingers=(
            finger_dynamics(gripper.finger, gravity_m_s2=(-gx, gy)),
            finger_dynamics(gripper.finger),
        ),
        geometry=geometry_cache(gripper, pad_radius),
        actuators=actuators,
        link_radius_m=radius,
        pad_radius_m=pad_radius,
        contact=contact,
        stopper_stiffness_nm_per_rad=stopper_stiffness_nm_per_rad,
        stopper_damping_nm_s_per_rad=stopper_damping_nm_s_per_rad,
        ambient_c=ambient_c,
        fixtures=named + tuple(fixtures),
        objects=tuple(objects),
        gravity_m_s2=(gx, gy),
        arm=ArmSchedule.still() if arm is None else arm,
        supply=SupplySchedule.constant(actuators.supply_voltage_v) if supply is None else supply,
    )


def initial_state(params: PlantParams, theta1_rad: float, theta3_rad: float) -> GripperState:
    """At rest, both fingers alike, theta4 pressed on its stopper by the spring's preload,
    the objects where their shapes are, motors at ambient temperature."""
    finger_params = params.gripper.finger
    sink = max(-spring_torque_nm(finger_params.spring, finger_params.geometry.theta4_min_rad), 0.0)
    theta4 = finger_params.geometry.theta4_min_rad - sink / params.stopper_stiffness_nm_per_rad
    finger = FingerState(theta3_rad, 0.0, theta4, 0.0)
    cold = ThermalState(params.ambient_c, params.ambient_c)
    return GripperState(
        0.0, theta1_rad, 0.0, finger, finger, (0.0, 0.0, 0.0), (cold, cold, cold),
        tuple(initial_object_state(o) for o in params.objects),
    )  # fmt: skip


def _theta4_torque_nm(params: PlantParams, theta4: float, theta4_rad_s: float) -> tuple[float, Vec]:
    """Spring (Sec. 4.1) plus the stopper, a stiff damped penalty below theta4_min; and the
    stopper's stiffness and damping for the implicit update."""
    torque = spring_torque_nm(params.gripper.finger.spring, theta4)
    sink = params.gripper.finger.geometry.theta4_min_rad - theta4
    if sink <= 0.0:
        return torque, (0.0, 0.0)
    push = params.stopper_stiffness_nm_per_rad * sink
    push -= params.stopper_damping_nm_s_per_rad * theta4_rad_s
    stiff = (params.stopper_stiffness_nm_per_rad, params.stopper_damping_nm_s_per_rad)
    return torque + max(push, 0.0), stiff


# --- the step ------------------------------------------------------------------------------


def _drives(
    params: PlantParams,
    state: GripperState,
    commands: tuple[DriveCommand, DriveCommand, DriveCommand],
    supply_v: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Each motor's current and the torque it puts on its worm (close, left, right)."""
    act = params.actuators
    close, distal = act.close, act.distal
    thermal = state.thermal
    w1, w2, w3 = state.theta1_rad_s, state.left.theta3_rad_s, state.right.theta3_rad_s
    currents = (
        motor_current_a(close, commands[0], supply_v, w1, thermal[0].winding_c),
        motor_current_a(distal, commands[1], supply_v, w2, thermal[1].winding_c),
        motor_current_a(distal, commands[2], supply_v, w3, thermal[2].winding_c),
    )
    return currents, (
        drive_torque_nm(close, currents[0], w1),
        drive_torque_nm(distal, currents[1], w2),
        drive_torque_nm(distal, currents[2], w3),
    )


def _frames(params: PlantParams, state: GripperState) -> tuple[FingerFrame, FingerFrame]:
    frames = []
    for k, f in enumerate((state.left, state.right)):
        q = (state.theta1_rad, f.theta3_rad, f.theta4_rad)
        qd = (state.theta1_rad_s, f.theta3_rad_s, f.theta4_rad_s)
        terms = finger_terms(params.fingers[k], params.geometry, q, qd)
        frames.append(FingerFrame(k, -1.0 if k == 0 else 1.0, params.fingers[k], terms, qd))
    return frames[0], frames[1]


def _free_fingers(
    params: PlantParams, state: GripperState, frames: Sequence[FingerFrame], out: Gathered
) -> tuple[list[FreeFinger], list[tuple[float, float]]]:
    """Each finger's accelerations without its worms (bias, spring, stopper, contacts), and
    the stopper's stiffness and damping on its theta4."""
    free, own = [], []
    for k, f in enumerate((state.left, state.right)):
        tau4, stopper = _theta4_torque_nm(params, f.theta4_rad, f.theta4_rad_s)
        own.append(stopper)
        rest, gen = frames[k].terms.rest, out.generalized[k]
        free.append(free_finger(frames[k].terms, (rest[0] + gen[0], rest[1] + gen[1],
                                             rest[2] + gen[2] + tau4)))  # fmt: skip
    return free, own


def _light(
    params: PlantParams,
    state: GripperState,
    frames: Sequence[FingerFrame],
    free: Sequence[FreeFinger],
    meshes: tuple[tuple[float, float], tuple[float, float]],
    own: list[tuple[float, float]],
    out: Gathered,
    dt_s: float,
) -> list[float]:
    """The light coordinates' new velocities: theta4 of each finger (its acceleration with
    both chains' mesh torques, `meshes` per finger), then each object's."""
    masses, velocities, forces = [], [], []
    for k, f in enumerate((state.left, state.right)):
        m, d44 = free[k].minv, frames[k].terms.d44
        a4 = free[k].free[2] + m[2] * meshes[k][0] + m[4] * meshes[k][1]
        masses.append(d44)
        velocities.append(f.theta4_rad_s)
        forces.append(d44 * a4)
    for obj, s, w in zip(params.objects, state.objects, out.wrenches, strict=True):
        masses += (obj.mass_kg, obj.mass_kg, obj.inertia_kg_m2)
        velocities += (s.vx_m_s, s.vy_m_s, s.omega_rad_s)
        forces += w
        own += _FREE_BODY
    return light_velocities(masses, velocities, forces, own, out.couplings, dt_s)


def _moved_objects(
    state: GripperState, light: Sequence[float], dt_s: float
) -> tuple[ObjectState, ...]:
    moved = []
    for j, s in enumerate(state.objects):
        vx, vy, w = light[2 + 3 * j], light[3 + 3 * j], light[4 + 3 * j]
        moved.append(ObjectState(s.x_m + dt_s * vx, s.y_m + dt_s * vy, s.angle_rad + dt_s * w,
                                 vx, vy, w))  # fmt: skip
    return tuple(moved)


def step(
    params: PlantParams,
    state: GripperState,
    commands: tuple[DriveCommand, DriveCommand, DriveCommand],
    dt_s: float,
) -> tuple[GripperState, StepTruth]:
    """Advance the plant by dt under the close, left-distal and right-distal commands."""
    supply_v = params.supply.at(state.time_s)
    palm, palm_v = params.arm.at(state.time_s)
    currents, worm_torques = _drives(params, state, commands, supply_v)
    frames = _frames(params, state)
    gathering = ContactGather(params, palm, palm_v, state.objects)
    gathering.fingers(frames)
    gathering.objects_among()
    out = gathering.out
    free, own = _free_fingers(params, state, frames, out)
    close, distal = chains(params, worm_torques, free, state)
    meshes = (
        (close.mesh_torques_nm[0], distal[0].mesh_torques_nm[0]),
        (close.mesh_torques_nm[1], distal[1].mesh_torques_nm[0]),
    )
    light = _light(params, state, frames, free, meshes, own, out, dt_s)

    geom = params.gripper.finger.geometry
    theta1, theta1_rad_s, stop1 = chain_motion(
        state.theta1_rad, state.theta1_rad_s, close.acceleration_rad_s2,
        geom.theta1_min_rad, geom.theta1_max_rad, dt_s,
    )  # fmt: skip
    fingers, stops = [], [stop1]
    for k, f in enumerate((state.left, state.right)):
        theta3, theta3_rad_s, stop3 = chain_motion(
            f.theta3_rad, f.theta3_rad_s, distal[k].acceleration_rad_s2,
            geom.theta3_min_rad, geom.theta3_max_rad, dt_s,
        )  # fmt: skip
        stops.append(stop3)
        fingers.append(FingerState(theta3, theta3_rad_s, f.theta4_rad + dt_s * light[k], light[k]))
    capacities, ambient, act = params.derived.capacities, params.ambient_c, params.actuators
    hot = state.thermal
    thermal = (
        next_thermal(act.close, capacities[0], currents[0], hot[0], ambient, dt_s),
        next_thermal(act.distal, capacities[1], currents[1], hot[1], ambient, dt_s),
        next_thermal(act.distal, capacities[1], currents[2], hot[2], ambient, dt_s),
    )
    objects = _moved_objects(state, light, dt_s)
    new_state = GripperState(state.time_s + dt_s, theta1, theta1_rad_s, fingers[0], fingers[1],
                             currents, thermal, objects)  # fmt: skip
    end_palm, end_palm_v = params.arm.at(new_state.time_s)
    truth = StepTruth(
        FingerTruth(tuple(out.finger_forces[0]), *meshes[0]),
        FingerTruth(tuple(out.finger_forces[1]), *meshes[1]),
        close.stuck, tuple(out.records), (fingers[0].theta4_rad, fingers[1].theta4_rad),
        objects, end_palm, end_palm_v, supply_v, currents,
        (thermal[0].winding_c, thermal[1].winding_c, thermal[2].winding_c),
        (stops[0], stops[1], stops[2]),
    )  # fmt: skip
    return new_state, truth


def motor_feedback(params: PlantParams, state: GripperState, motor: int) -> MotorFeedback:
    """What drive `motor` (0 close, 1 left distal, 2 right distal) measures at its shaft."""
    act = params.actuators
    if motor == 0:
        drive, angle, speed = act.close, state.theta1_rad, state.theta1_rad_s
    else:
        finger = state.left if motor == 1 else state.right
        drive, angle, speed = act.distal, finger.theta3_rad, finger.theta3_rad_s
    return MotorFeedback(
        position_rad=angle * drive.total_ratio,
        velocity_rad_s=speed * drive.total_ratio,
        current_a=state.currents_a[motor],
        winding_temp_c=state.thermal[motor].winding_c,
        supply_v=params.supply.at(state.time_s),
    )
