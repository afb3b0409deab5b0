"""spas_description (platform, placement, the arm models): the paper's start poses (section V)
are placed, H2 is re-aimed at the fulcrum, the URDFs are what the generator writes and what
CONVENTIONS names, and the π/6 rotation about the fulcrum of the control experiment stays reachable.

Run with -s to see the placement figures.
"""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from spas_control.geometry import axis_point_distance, pose_mm_zyz_to_transform
from spas_description import make_urdf
from spas_description.placement import (
    MOTION_ANGLE_RAD,
    MOTION_AXES,
    check_motion,
    placement_report,
)
from spas_description.platform import load_platform, paper_start_flange_poses

F_PAPER_M = np.array([0.433, 0.0634, -0.4153])
H1_PAPER = (532.1, -72.6, -307.2, 2.2, 2.142, -1.745)
H2_PAPER = (545.4, 126.77, -277.0, -2.513, 2.315, 1.748)


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def _angle(a, b) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


def test_h1_is_the_paper_pose_and_its_shaft_passes_through_f():
    H = paper_start_flange_poses()
    np.testing.assert_allclose(H["arm1"], pose_mm_zyz_to_transform(H1_PAPER), atol=1e-15)
    miss_m, along_m = axis_point_distance(H["arm1"], F_PAPER_M)
    assert miss_m < 1e-4 and along_m == pytest.approx(0.200, abs=1e-3)  # |H1 F| = 200 mm


def test_h2_keeps_position_and_roll_and_is_re_aimed_at_f():
    """The paper's H2 shaft misses F by 21 mm (6.4°); the platform's H2 has the same origin,
    its z axis through F (|H2 F| = 189 mm), and differs from the paper's by that 6.4° turn only
    (about an axis normal to both z axes: no roll about the shaft)."""
    H2_paper = pose_mm_zyz_to_transform(H2_PAPER)
    miss_m, _ = axis_point_distance(H2_paper, F_PAPER_M)
    assert miss_m == pytest.approx(0.021, abs=0.0005)
    H2 = paper_start_flange_poses()["arm2"]
    np.testing.assert_array_equal(H2[:3, 3], H2_paper[:3, 3])
    miss_m, along_m = axis_point_distance(H2, F_PAPER_M)
    assert miss_m < 1e-12 and along_m == pytest.approx(0.189, abs=1e-3)
    turn = _angle(H2_paper[:3, 2], H2[:3, 2])
    assert np.degrees(turn) == pytest.approx(6.4, abs=0.05)
    R = H2[:3, :3] @ H2_paper[:3, :3].T
    total = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    assert total == pytest.approx(turn, abs=1e-9)  # the minimal rotation: nothing about z


def test_start_poses_follow_a_moved_fulcrum():
    """A different fulcrum (`scenario.fulcrum`) moves the start poses with it."""
    moved = F_PAPER_M + [0.01, -0.02, 0.03]
    H0, H = paper_start_flange_poses(), paper_start_flange_poses(moved)
    for name in H0:
        np.testing.assert_allclose(H[name][:3, :3], H0[name][:3, :3], atol=0)
        np.testing.assert_allclose(H[name][:3, 3] - moved, H0[name][:3, 3] - F_PAPER_M,
                                   atol=1e-15)


def test_stored_start_configuration_puts_the_flange_on_the_start_pose(platform):
    """config/platform.yaml q_rad: FK lands on H1 / re-aimed H2 within 1e-6 m, 1e-6 rad."""
    starts = paper_start_flange_poses()
    for name, arm in platform.arms.items():
        T = arm.model.flange_pose(arm.q_start)
        assert np.linalg.norm(T[:3, 3] - starts[name][:3, 3]) < 1e-6
        assert _angle(T[:3, 2], starts[name][:3, 2]) < 1e-6


def test_pi_over_6_about_the_fulcrum_y_axis_is_reachable_for_both_arms(platform):
    """Table III motion: both flanges rotated together by π/6 about the world Y axis through F
    in 1.5 s. Along the whole path (31 poses) each arm stays inside its joint limits, away
    from singularities, and under half its velocity limits on the trapezoid."""
    check = check_motion(platform, MOTION_AXES["+Y"], MOTION_ANGLE_RAD, steps=30,
                         axis_name="+Y")
    for name, r in check.arms.items():
        print(f"\n{name} +Y pi/6: min manipulability {r.min_manipulability:.4f}, min joint "
              f"margin {r.min_margin_rad:.3f} rad ({r.min_margin_joint}), peak joint speed "
              f"{r.peak_speed_ratio:.2f} of the limit")
        assert r.reachable
        assert r.min_manipulability > 0.01
        assert r.min_margin_rad > 0.1
        assert r.peak_speed_ratio < 0.5
    print(f"arm clearance (link axes) {check.min_clearance_m:.3f} m")
    assert check.min_clearance_m > 0.1


def test_placement_report_prints_every_horizontal_axis(platform):
    """Any horizontal axis up to π/6: the report lists ±Y, ±X and the two
    horizontal diagonals; each is printed with its figures (or where IK fails)."""
    report = placement_report(platform)
    print("\n" + report)
    for axis_name in MOTION_AXES:
        assert sum(line.split()[0] == axis_name for line in report.splitlines()[3:]) == 2


def test_committed_urdfs_are_what_the_generator_writes():
    for n in (1, 2):
        path = make_urdf.URDF_DIR / f"arm{n}.urdf"
        assert path.read_text() == make_urdf.arm_urdf(n), f"regenerate {path.name}"


@pytest.mark.parametrize("n", [1, 2])
def test_urdf_names_inertials_and_no_collision(n):
    """CONVENTIONS link and joint names; every link has a positive mass and a positive-definite
    inertia; no link has collision geometry (port and tissue forces are analytic)."""
    root = ET.fromstring(make_urdf.arm_urdf(n))
    a = f"arm{n}"
    links = {link.get("name"): link for link in root.iter("link")}
    assert set(links) == {f"{a}_{s}" for s in (
        "base_link", "link1", "link2", "link3", "link4", "link5", "link6", "flange",
        "ft_sensor", "instrument", "tip", "jaw")}
    joints = {j.get("name"): j for j in root.iter("joint")}
    for i in range(1, 7):
        assert joints[f"{a}_joint{i}"].get("type") == "revolute"
    ft = joints[f"{a}_ft_joint"]
    assert ft.get("type") == "fixed"
    assert ft.find("parent").get("link") == f"{a}_ft_sensor"
    assert ft.find("child").get("link") == f"{a}_instrument"
    assert joints[f"{a}_gripper_joint"].find("child").get("link") == f"{a}_jaw"
    assert float(joints[f"{a}_gripper_joint"].find("limit").get("upper")) == 0.6
    for name, link in links.items():
        assert link.find("collision") is None, name
        inertial = link.find("inertial")
        assert float(inertial.find("mass").get("value")) > 0, name
        I = inertial.find("inertia").attrib
        M = np.array([[I["ixx"], I["ixy"], I["ixz"]], [I["ixy"], I["iyy"], I["iyz"]],
                      [I["ixz"], I["iyz"], I["izz"]]], dtype=float)
        ev = np.linalg.eigvalsh(M)
        assert ev.min() > 0 and 2 * ev.max() <= ev.sum() + 1e-15, name  # triangle inequality
    for i in range(1, 7):
        limit = joints[f"{a}_joint{i}"].find("limit")
        assert 1.0 <= float(limit.get("velocity")) <= 2.0  # PowerCube: 1-2 rad/s


@pytest.mark.parametrize("n", [1, 2])
def test_config_instrument_values_are_the_urdfs(platform, n):
    """The gravity compensator's nominal mass and COM (config/platform.yaml) equal the mass
    and COM of instrument + tip + jaw in the URDF, COM on the shaft axis; 0.2–0.4 kg."""
    root = ET.fromstring(make_urdf.arm_urdf(n))
    a = f"arm{n}"
    z_of = {f"{a}_instrument": 0.0, f"{a}_tip": None, f"{a}_jaw": None}
    tip_z = float(next(j for j in root.iter("joint") if j.get("name") == f"{a}_tip_joint")
                  .find("origin").get("xyz").split()[2])
    z_of[f"{a}_tip"] = z_of[f"{a}_jaw"] = tip_z
    m_total, moment = 0.0, np.zeros(3)
    for link in root.iter("link"):
        if link.get("name") in z_of:
            inertial = link.find("inertial")
            m = float(inertial.find("mass").get("value"))
            c = np.array(inertial.find("origin").get("xyz").split(), dtype=float)
            m_total += m
            moment += m * (c + [0, 0, z_of[link.get("name")]])
    inst = platform.arms[a].instrument
    assert inst.mass_kg == pytest.approx(m_total, abs=1e-6)
    np.testing.assert_allclose(inst.com_m, moment / m_total, atol=1e-6)
    assert inst.com_m[0] == inst.com_m[1] == 0.0
    assert 0.2 <= inst.mass_kg <= 0.4
    assert inst.shaft_diameter_m == {1: 0.010, 2: 0.005}[n]
    assert inst.tip_distance_m == pytest.approx(tip_z)


def test_the_shaft_reaches_through_the_fulcrum_to_tissue(platform):
    """At the start pose the fulcrum lies on the shaft and the tip is > 0.12 m beyond it."""
    for name, arm in platform.arms.items():
        S = arm.model.sensor_pose(arm.q_start)
        miss_m, along_m = axis_point_distance(S, F_PAPER_M)
        assert miss_m < 1e-4
        beyond_m = arm.instrument.tip_distance_m - along_m
        print(f"\n{name}: sensor to fulcrum {along_m:.4f} m, tip {beyond_m:.4f} m beyond F")
        assert beyond_m > 0.12


def test_turned_copies_double_the_platform_and_spas_platform_selects_it(tmp_path, monkeypatch):
    """write_turned_copies: arms 3 and 4 are arms 1 and 2 with their bases turned by π about the
    vertical through F, at the same joints, so their start flanges are the originals' turned
    the same way and their shafts pass as close to F; SPAS_PLATFORM makes it the platform of
    every load_platform() call (the nodes inherit it from the launcher)."""
    from spas_control.geometry import rotate_about_axis_through_point
    from spas_description.platform import PLATFORM_ENV, platform_file, write_turned_copies

    path = write_turned_copies(tmp_path)
    monkeypatch.setenv(PLATFORM_ENV, str(path))
    assert platform_file() == path
    four = load_platform()
    assert list(four.arms) == ["arm1", "arm2", "arm3", "arm4"] and four.source == path
    assert [a.urdf_path for a in four.arms.values()][2:] == [tmp_path / "arm3.urdf",
                                                              tmp_path / "arm4.urdf"]
    starts = paper_start_flange_poses()
    for original, copy in (("arm1", "arm3"), ("arm2", "arm4")):
        a, b = four.arms[original], four.arms[copy]
        np.testing.assert_array_equal(b.q_start, a.q_start)
        turned = rotate_about_axis_through_point(a.model.flange_pose(a.q_start), [0, 0, 1],
                                                 np.pi, F_PAPER_M)
        np.testing.assert_allclose(b.model.flange_pose(b.q_start), turned, atol=1e-9)
        np.testing.assert_allclose(starts[copy], turned, atol=1e-9)
        assert axis_point_distance(b.model.sensor_pose(b.q_start), F_PAPER_M)[0] == \
            pytest.approx(axis_point_distance(a.model.sensor_pose(a.q_start), F_PAPER_M)[0],
                          abs=1e-9)
        assert repr(b.instrument) == repr(a.instrument)
    with pytest.raises(ValueError, match=r"parameter 'arm' = 5: \S+platform.yaml has no "
                                         r"\['arm5'\] \(its arms: \['arm1', 'arm2', 'arm3', "
                                         r"'arm4'\]\)"):
        four.arm(5, "parameter 'arm' = 5")
    monkeypatch.setenv(PLATFORM_ENV, str(tmp_path / "missing.yaml"))
    with pytest.raises(ValueError, match=r"platform file \S+missing.yaml \(SPAS_PLATFORM\): "
                                         "no such file"):
        load_platform()


def test_the_paper_fulcrum_is_read_once_from_the_platform_file_and_is_every_default():
    """F = (433, 63.4, −415.3) mm (section V): the nodes' prior and the scene's fulcrum."""
    from spas_control.nodes import (
        force_position_controller,
        fulcrum_estimator,
        trajectory_generator,
    )
    from spas_description import PAPER_FULCRUM_M
    from spas_sim.scene_config import SceneConfig

    assert PAPER_FULCRUM_M == (0.433, 0.0634, -0.4153)
    assert SceneConfig().fulcrum_m == PAPER_FULCRUM_M
    assert load_platform().fulcrum_m.tolist() == list(PAPER_FULCRUM_M)  # the shipped file
    specs = {s.name: s.default for s in (*force_position_controller.PARAMS,
                                         *fulcrum_estimator.NODE_PARAMS,
                                         *trajectory_generator.PARAMS)}
    for name in ("fulcrum_prior_m", "start_pivots_m"):
        assert specs[name] == list(PAPER_FULCRUM_M), name
