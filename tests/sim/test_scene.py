"""Scene files: parsing into SI dataclasses, the arm script and supply sags, and every refusal."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sim.plant.shapes import Box, Capsule
from sim.scene import DEFAULT_SCENE, SceneError, load_scene, resolve_scene
from sim.scene_types import ArmMove, ObjectShape

FULL = """
name: demo
gripper: {theta1_deg: -20, theta3_deg: [-40, -50]}
supply_v: 24
ambient_c: 30
table: {surface_mm: 150, inclination_deg: 15, friction: 0.3}
objects:
  - {name: can, shape: cylinder, radius_mm: 40, x_mm: 5, y_mm: 80, fixed: true}
  - {name: card, shape: plate, length_mm: 54, thickness_mm: 0.76, y_mm: 149.6, mass_g: 5}
  - {name: nail, shape: nail, length_mm: 40, diameter_mm: 2.5, y_mm: 148.75, mass_g: 2,
     angle_deg: 90, inertia_g_mm2: 300}
arm:
  - {move: approach, distance_mm: 10, speed_mm_s: 5}
  - {move: stop, duration_s: 1}
  - {move: lift, distance_mm: 30, speed_mm_s: 15}
faults:
  - {kind: under_voltage, start_s: 1.0, end_s: 2.0, supply_v: 8}
  - {kind: under_voltage, start_s: 1.5, supply_v: 10}
"""


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_full_scene_is_read_in_si_units(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, FULL))
    assert scene.name == "demo"
    assert scene.start.theta1_rad == pytest.approx(math.radians(-20))
    assert scene.start.theta3_left_rad == pytest.approx(math.radians(-40))
    assert scene.start.theta3_right_rad == pytest.approx(math.radians(-50))
    assert scene.supply_v == 24.0 and scene.ambient_c == 30.0
    assert scene.table is not None and scene.table.surface_m == pytest.approx(0.150)
    can_, card, nail = scene.objects
    assert can_.shape is ObjectShape.CYLINDER and can_.width_m == pytest.approx(0.080)
    assert can_.fixed and math.isinf(can_.mass_kg) and math.isinf(can_.inertia_kg_m2)
    assert card.mass_kg == pytest.approx(0.005)
    # a uniform plate: m (w^2 + h^2) / 12
    assert card.inertia_kg_m2 == pytest.approx(0.005 * (0.054**2 + 0.00076**2) / 12)
    assert nail.inertia_kg_m2 == pytest.approx(300e-9)


def test_object_geometry_follows_the_shape(tmp_path: Path) -> None:
    can_, card, nail = load_scene(write(tmp_path, FULL)).objects
    disc = can_.initial_geometry()
    assert isinstance(disc, Capsule) and disc.start == disc.end == pytest.approx((0.005, 0.080))
    assert disc.radius_m == pytest.approx(0.040)
    plate = card.initial_geometry()
    assert isinstance(plate, Box) and plate.half_extents_m == pytest.approx((0.027, 0.00038))
    shank = nail.initial_geometry()
    assert isinstance(shank, Capsule) and shank.radius_m == pytest.approx(0.00125)
    # turned 90 deg: the shank along y, 40 mm tip to tip including its rounded ends
    assert shank.start[0] == pytest.approx(0.0, abs=1e-12)
    tip_to_tip = abs(shank.end[1] - shank.start[1]) + 2 * shank.radius_m
    assert tip_to_tip == pytest.approx(0.040)


def test_the_table_faces_the_palm_and_tilts_away_toward_plus_x(tmp_path: Path) -> None:
    table = load_scene(write(tmp_path, FULL)).table
    assert table is not None
    plane = table.half_plane()
    assert plane.point == pytest.approx((0.0, 0.150))
    assert plane.normal[1] < 0.0  # toward the palm
    # a point along the surface 10 mm toward +x lies 10 tan(15 deg) mm farther from the palm
    along = (-plane.normal[1], plane.normal[0])
    assert along[1] / along[0] == pytest.approx(math.tan(math.radians(15)))


def test_the_arm_script_moves_the_palm_piecewise_linearly(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, FULL))
    assert [s.move for s in scene.arm] == [ArmMove.APPROACH, ArmMove.STOP, ArmMove.LIFT]
    assert scene.palm_at(0.0) == (0.0, pytest.approx(0.005))
    assert scene.palm_at(1.0) == (pytest.approx(0.005), pytest.approx(0.005))
    assert scene.palm_at(2.5) == (pytest.approx(0.010), 0.0)  # stopped
    assert scene.palm_at(3.0 + 1.0) == (pytest.approx(0.010 - 0.015), pytest.approx(-0.015))
    assert scene.palm_at(100.0) == (pytest.approx(0.010 - 0.030), 0.0)  # the script is over


def test_the_supply_sags_in_its_windows_and_the_lowest_wins(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, FULL))
    assert scene.supply_v_at(0.5) == 24.0
    assert scene.supply_v_at(1.2) == 8.0
    assert scene.supply_v_at(1.7) == 8.0  # both sags: the deeper one
    assert scene.supply_v_at(2.0) == 10.0  # the first is over, the second lasts for good
    assert scene.supply_v_at(1e6) == 10.0


def test_the_default_scene_is_the_gripper_alone() -> None:
    scene = load_scene()
    assert scene.source == str(DEFAULT_SCENE)
    assert scene.objects == () and scene.table is None and scene.arm == ()
    assert scene.supply_v_at(10.0) == 12.0


def test_an_empty_file_is_the_gripper_alone_at_the_defaults(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, ""))
    assert scene.objects == () and scene.start.theta1_rad == pytest.approx(math.radians(-30))


def test_shipped_scenes_are_found_by_name() -> None:
    assert resolve_scene("box_parallel").name == "box_parallel.yaml"
    with pytest.raises(SceneError, match="no shipped scene of that name"):
        resolve_scene("no_such_scene")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "objects: [{shape: cylinder, radius_mm: 5, y_mm: 1, colour: red}]",
            r"objects\[0\]\.colour: unknown key",
        ),
        ("speed: 3", r"speed: unknown key"),
        ("objects: [{shape: sphere, y_mm: 1}]", r"objects\[0\]\.shape: must be one of"),
        ("objects: [{shape: cylinder, radius_mm: 5, fixed: true}]", r"objects\[0\]\.y_mm: missing"),
        ("objects: [{shape: cylinder, radius_mm: -5, y_mm: 1}]", r"radius_mm: must be in \(0"),
        (
            "objects: [{shape: box, width_mm: 5, height_mm: 5, y_mm: 1}]",
            r"objects\[0\]\.mass_g: missing",
        ),
        (
            "objects: [{shape: box, width_mm: 5, height_mm: 5, y_mm: 1, fixed: true, mass_g: 3}]",
            r"mass_g: a fixed object has no mass",
        ),
        (
            "objects: [{shape: nail, length_mm: 2, diameter_mm: 3, y_mm: 1, mass_g: 1}]",
            r"longer than it is thick",
        ),
        (
            "objects: [{shape: cylinder, radius_mm: 5, y_mm: '1', fixed: true}]",
            r"y_mm: must be a number",
        ),
        (
            "objects: [{shape: cylinder, radius_mm: 5, y_mm: 1, fixed: yes please}]",
            r"fixed: must be true or false",
        ),
        (
            "objects: [{name: a, shape: cylinder, radius_mm: 5, y_mm: 1, fixed: true},"
            " {name: a, shape: cylinder, radius_mm: 5, y_mm: 9, fixed: true}]",
            r"objects: names must be unique",
        ),
        ("gripper: {theta1_deg: 40}", r"gripper\.theta1_deg: theta1 = 40\.000 deg is outside"),
        ("gripper: {theta3_deg: 10}", r"gripper\.theta3_deg: must be \[left, right\]"),
        ("gripper: {theta3_deg: [-45, 30]}", r"gripper\.theta3_deg\.right: must be in \[-90, 15\]"),
        ("gripper: {params: missing.yaml}", r"gripper\.params: .*cannot read"),
        ("table: {inclination_deg: 5}", r"table\.surface_mm: missing"),
        ("table: {surface_mm: 100, inclination_deg: 75}", r"table\.inclination_deg: must be in"),
        ("arm: [{move: jump}]", r"arm\[0\]\.move: must be approach, stop or lift"),
        ("arm: [{move: lift, distance_mm: 10}]", r"arm\[0\]\.speed_mm_s: missing"),
        ("arm: [{move: stop, duration_s: 1, speed_mm_s: 3}]", r"arm\[0\]\.speed_mm_s: unknown"),
        ("faults: [{kind: fire, start_s: 0}]", r"faults\[0\]\.kind: must be under_voltage"),
        (
            "faults: [{kind: under_voltage, start_s: 2, end_s: 1, supply_v: 8}]",
            r"faults\[0\]\.end_s: must be in \(2",
        ),
        (
            "faults: [{kind: under_voltage, start_s: 0, supply_v: 30}]",
            r"faults\[0\]\.supply_v: must be in \[0, 12\]",
        ),
        ("objects: {name: a}", r"objects: must be a list"),
        ("- just\n- a list", r"the top level must be a mapping"),
        ("objects: [", r"not valid YAML"),
    ],
)
def test_bad_scenes_are_refused_naming_the_file_and_key(
    tmp_path: Path, text: str, message: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(SceneError, match=message) as caught:
        load_scene(path)
    assert str(caught.value).startswith(str(path))
    assert "\n" not in str(caught.value)


def test_a_params_file_beside_the_scene_is_merged_over_the_defaults(tmp_path: Path) -> None:
    write(tmp_path, "palm_spacing_mm: 70.0\n", "wide.yaml")
    scene = load_scene(write(tmp_path, "gripper: {params: wide.yaml}"))
    assert scene.params.palm_spacing_m == pytest.approx(0.070)


def test_a_missing_file_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "nope.yaml")
