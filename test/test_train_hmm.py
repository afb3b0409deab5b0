"""spas-train-hmm: bags in, a circular HMM of Fig. 4 out, trained from the true
contact of `/sim/armN/tip_contact` and carrying its provenance.

The bags here are written by this module with rosbags, with the message types of the graph
(sensor_msgs/JointState, geometry_msgs/WrenchStamped, std_msgs/Float64) and the recorder's topic
names: `write_synthetic_bag` moves an arm of config/platform.yaml by its Jacobian (insertion
along the shaft, sideways rotation about the fulcrum) and models the forces (tissue spring
K·penetration at the tip, a grasp spring while the gripper is closed, the abdominal wall's
lateral force during sideways moves, sensor noise). Not the PyBullet scene: a kinematic replay
with model forces, so the bags are small and exact.

Also a script: `.venv/bin/python test/test_train_hmm.py DIR` writes the synthetic training and
held-out bags from which the first shipped config/tissue_hmm.yaml was trained (its provenance).
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from spas_control import tissue_hmm as th
from spas_control import tissue_quantizer as tq
from spas_control import tissue_viterbi as tv
from spas_control.tissue_baselines import TwoStateHMM
from spas_control.tools import train_hmm
from spas_msgs_py import frames, topics

DT_NS = 15_000_000  # control cycle
TRAIN_HMM = str(Path(sys.executable).parent / "spas-train-hmm")


# ---------------------------------------------------------------------------------------------
# a synthetic recording: kinematics of the platform's arm, model forces
# ---------------------------------------------------------------------------------------------


def synthetic_run(seed: int, action: str, arm: int = 1):
    """One run of `action` ("push", "grasp", "free_motion"), one row per 15 ms cycle.

    push/grasp: rest, in at 15–40 mm/s through a tissue surface 10–25 mm deeper than the start
    tip, press 3–6 mm (K 400–1200 N/m), hold 15–35 cycles, out to the start, rest, a sideways
    move (rotation about the fulcrum, tip at 20–40 mm/s) with 1.5–3 N of abdominal-wall force,
    rest. grasp: the gripper closes 3 cycles into the hold and opens 2–5 mm above the surface on
    the way out; the tissue pulls (grasp spring 300–600 N/m) until then. free_motion: the same
    in/out without tissue and two sideways moves with 1–3 N. Returns a dict of arrays."""
    from spas_description.platform import load_platform

    rng = np.random.default_rng(seed)
    platform = load_platform()
    setup = platform.arms[topics.arm_name(arm)]
    model, F = setup.model, platform.fulcrum_m
    dt = DT_NS * 1e-9
    speed = rng.uniform(0.015, 0.04)
    surface, press = rng.uniform(0.010, 0.025), rng.uniform(0.003, 0.006)
    K, K_grasp = rng.uniform(400, 1200), rng.uniform(300, 600)
    rest0, hold, rest1 = (int(x) for x in rng.integers((8, 15, 8), (20, 35, 16)))
    tissue = action != "free_motion"
    bottom = surface + press if tissue else rng.uniform(0.01, 0.03)
    n_move = int(np.ceil(bottom / speed / dt))
    v_in = bottom / (n_move * dt)
    n_side = int(rng.integers(15, 30))
    # per cycle: (axial speed m/s, sideways tip speed m/s, abdominal lateral force N)
    plan = [(0.0, 0.0, 0.0)] * rest0 + [(v_in, 0.0, 0.0)] * n_move + [(0.0, 0.0, 0.0)] * hold
    plan += [(-v_in, 0.0, 0.0)] * n_move + [(0.0, 0.0, 0.0)] * rest1
    for _ in range(1 if tissue else 2):
        v_side, F_abd = rng.uniform(0.02, 0.04), rng.uniform(1.5 if tissue else 1.0, 3.0)
        plan += [(0.0, v_side, F_abd)] * n_side + [(0.0, 0.0, 0.0)] * 6
        plan += [(0.0, -v_side, F_abd)] * n_side + [(0.0, 0.0, 0.0)] * 8
    T = len(plan)
    close_k = rest0 + n_move + 3 if action == "grasp" else None
    open_above = rng.uniform(0.002, 0.005)
    q = np.array(setup.q_start, dtype=float)
    side_axis = None
    rows = {k: [] for k in ("q", "qd", "wrench", "closure", "contact")}
    depth, closed, opened = 0.0, False, False
    for k, (v_axial, v_side, F_abd) in enumerate(plan):
        S = model.sensor_pose(q)
        u, p_tip = S[:3, 2], model.tip_pose(q)[:3, 3]
        if side_axis is None:
            side_axis = np.cross(u, [0.0, 0.0, 1.0])
            side_axis /= np.linalg.norm(side_axis)
        rho = p_tip - F
        omega = side_axis * (v_side / np.linalg.norm(rho))
        twist = np.concatenate([v_axial * u + np.cross(omega, rho), omega])
        qd = np.linalg.lstsq(model.frame_jacobian(q, "tip"), twist, rcond=None)[0]
        penetration = depth - surface
        if close_k is not None and k == close_k:
            closed = True
        if closed and not opened and v_axial < 0 and penetration < -open_above:
            closed, opened = False, True
        grasped = closed and not opened
        in_tissue = tissue and penetration > 0
        F_tip_z = -K * penetration if in_tissue else (-K_grasp * penetration if grasped else 0.0)
        contact = bool(in_tissue or (grasped and tissue))
        F_lat = np.array([F_abd, 0.0]) + 0.3 + rng.normal(0.0, 0.15, 2)
        force = np.array([F_lat[0], F_lat[1], F_tip_z + rng.normal(0.0, 0.15)])
        torque = setup.instrument.tip_distance_m * np.cross([0, 0, 1.0], [0, 0, F_tip_z])
        torque += 0.15 * np.cross([0, 0, 1.0], [F_lat[0], F_lat[1], 0.0])
        rows["q"].append(q.copy())
        rows["qd"].append(qd)
        rows["wrench"].append(np.concatenate([force, torque]))
        rows["closure"].append(1.0 if closed else 0.0)
        rows["contact"].append(contact)
        q = q + qd * dt
        depth += v_axial * dt
    out = {k: np.array(v) for k, v in rows.items()}
    out["stamps_ns"] = DT_NS * np.arange(1, T + 1, dtype=np.int64)
    return out


def write_synthetic_bag(path, seed: int, action: str, arm: int = 1, repeat_sample: int = 5,
                        with_contact: bool = True) -> dict:
    """`synthetic_run` as a rosbag2 bag (MCAP) with the recorder's topics and log times (the
    recorder logs a stamped message at its stamp, a gripper command at the latest /clock): per
    sample joint_states, a gripper command when the command changes (sent on that sample, so
    logged at its stamp too), the compensated wrench, the true contact; sample `repeat_sample`
    re-sent once (same stamp), as lockstep does. Returns the run's arrays."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    run = synthetic_run(seed, action, arm)
    store = get_typestore(Stores.ROS2_JAZZY)
    Time = store.types["builtin_interfaces/msg/Time"]
    Header = store.types["std_msgs/msg/Header"]
    JointState = store.types["sensor_msgs/msg/JointState"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    Wrench = store.types["geometry_msgs/msg/Wrench"]
    WrenchStamped = store.types["geometry_msgs/msg/WrenchStamped"]
    Float64 = store.types["std_msgs/msg/Float64"]

    def header(stamp, frame=""):
        return Header(stamp=Time(sec=int(stamp // 10**9), nanosec=int(stamp % 10**9)),
                      frame_id=frame)

    names = list(frames.joint_names(arm))
    with Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        # as the recorder stores the run's scenario (spas_control.analysis.bag)
        writer.set_custom_data("spas.scenario", yaml.safe_dump(
            {"scenario": {"name": action, "seed": seed}}))
        conn = {name: writer.add_connection(name, type_, typestore=store) for name, type_ in (
            (topics.joint_states(arm), "sensor_msgs/msg/JointState"),
            (topics.wrench(arm), "geometry_msgs/msg/WrenchStamped"),
            (topics.gripper_command(arm), "std_msgs/msg/Float64"),
            (topics.sim_tip_contact(arm), "sensor_msgs/msg/JointState"))}

        def put(topic, msg, type_, log_ns):
            writer.write(conn[topic], int(log_ns), store.serialize_cdr(msg, type_))

        previous = 0.0
        samples = list(range(run["stamps_ns"].size))
        samples.insert(repeat_sample + 1, repeat_sample)
        for k in samples:
            t = log = int(run["stamps_ns"][k])
            position = np.append(run["q"][k], 0.0)
            velocity = np.append(run["qd"][k], 0.0)
            put(topics.joint_states(arm), JointState(
                header=header(t), name=names, position=position, velocity=velocity,
                effort=np.zeros(len(names))), "sensor_msgs/msg/JointState", log)
            if run["closure"][k] != previous:
                previous = run["closure"][k]
                put(topics.gripper_command(arm), Float64(data=float(previous)),
                    "std_msgs/msg/Float64", log)
            f, m = run["wrench"][k][:3], run["wrench"][k][3:]
            put(topics.wrench(arm), WrenchStamped(
                header=header(t, frames.ft_sensor_frame(arm)),
                wrench=Wrench(force=Vector3(x=f[0], y=f[1], z=f[2]),
                              torque=Vector3(x=m[0], y=m[1], z=m[2]))),
                "geometry_msgs/msg/WrenchStamped", log)
            if with_contact:
                put(topics.sim_tip_contact(arm), JointState(
                    header=header(t), name=["contact"],
                    position=np.array([1.0 if run["contact"][k] else 0.0]),
                    velocity=np.zeros(1), effort=np.zeros(1)),
                    "sensor_msgs/msg/JointState", log)
    return run


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    plan = [(0, "push", 1), (1, "grasp", 1), (2, "free_motion", 2), (3, "grasp", 2),
            (4, "push", 2), (5, "free_motion", 1)]
    return [(root / f"{action}_{seed}", write_synthetic_bag(root / f"{action}_{seed}", seed,
                                                             action, arm))
            for seed, action, arm in plan]


# ---------------------------------------------------------------------------------------------
# reading a bag
# ---------------------------------------------------------------------------------------------


def test_a_bag_reads_back_as_one_row_per_sample_with_the_gripper_held_at_its_samples(bags):
    path, run = bags[1]  # grasp, arm 1, sample 5 re-sent
    rec = train_hmm.read_bag(path)
    assert list(rec.arms) == [1]
    arm = rec.arms[1]
    T = run["stamps_ns"].size
    print(f"\n{path.name}: {T} samples written + 1 re-sent; read {arm.stamps_ns.size}, "
          f"{int(arm.contact.sum())} contact cycles, gripper closed on "
          f"{int((arm.closure > 0.5).sum())} cycles; scenario {rec.scenario} seed {rec.seed}")
    assert arm.stamps_ns.tolist() == run["stamps_ns"].tolist()  # the repeat counted once
    np.testing.assert_array_equal(arm.q, run["q"])
    np.testing.assert_array_equal(arm.qd, run["qd"])
    np.testing.assert_array_equal(arm.wrench, run["wrench"])
    np.testing.assert_array_equal(arm.closure, run["closure"])  # commanded before its wrench
    np.testing.assert_array_equal(arm.contact, run["contact"])
    assert (rec.scenario, rec.seed) == ("grasp", 1)


def test_a_command_logged_after_a_samples_wrench_is_held_from_the_next_sample():
    from spas_control.tissue_features import closure_at

    # wrenches logged at 10, 20, 30, 40; commands: close at 20 (tie: held at 20), open at 35
    held = closure_at([10, 20, 30, 40], [20, 35], [1.0, 0.0])
    assert held.tolist() == [0.0, 1.0, 1.0, 0.0]


# ---------------------------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------------------------


def test_training_from_bags_writes_a_ring_model_with_its_provenance(bags, tmp_path, capsys):
    out = tmp_path / "model.yaml"
    argv = [*(str(p) for p, _ in bags), "-o", str(out), "--note", "test bags"]
    assert train_hmm.main(argv) == 0
    printed = capsys.readouterr()
    print(printed.out)
    assert "Baum-Welch [" in printed.err and "reading bags [" in printed.err  # progress bars
    assert "training (circular_4_state, k = 3, anchor = 3)" in printed.out
    model = th.CircularHMM.load(out)
    assert np.all(model.A[~th.RING_MASK] == 0.0)  # Fig. 4: the ring's zeros
    assert np.all(np.diag(model.A) > 0.5)
    prov = model.provenance
    assert [b["bag"] for b in prov["bags"]] == [p.name for p, _ in bags]
    assert [b["seed"] for b in prov["bags"]] == [0, 1, 2, 3, 4, 5]
    assert [b["scenario"] for b in prov["bags"]][:3] == ["push", "grasp", "free_motion"]
    assert prov["labels"] == {"source": "/sim/armN/tip_contact", "k": 3}
    assert prov["settings"]["anchor"] == 3.0 and prov["note"] == "test bags"
    assert prov["features"] == {"tip_velocity": "jacobian", "gripper_threshold": 0.5}
    replay = prov["replay_on_training_data"]
    print(f"replay on the 6 training runs: {replay}")
    # the first millimetres of a press are below F_min = 1 N (V, like a free insertion): the
    # onset cannot be seen before the force is, which bounds F1 on these 40-60 cycle contacts
    assert replay["touching_f1_mean"] > 0.85
    assert replay["onset_delay_ms_median"] <= 90 and replay["release_delay_ms_median"] <= 60
    # the symbols of a push are the node's: an in-tissue press is vertical with force
    B = model.B
    assert B[th.S3_TT, [tq.E2_VF_HIGH, tq.E3_VF_LOW, tq.E8_QF_HIGH]].sum() > 0.5
    assert B[th.S1_NT, [tq.E7_Q, tq.E1_V, tq.E4_H, tq.E5_HF_HIGH]].sum() > 0.7


def test_two_state_writes_the_baseline_model(bags, tmp_path, capsys):
    out = tmp_path / "two.yaml"
    assert train_hmm.main([str(bags[0][0]), str(bags[1][0]), "-o", str(out), "--two-state",
                           "--n-iter", "5"]) == 0
    assert "training (two_state" in capsys.readouterr().out
    model = TwoStateHMM.load(out)
    assert model.B.shape == (2, 11)
    with pytest.raises(ValueError, match="field 'kind'"):
        th.CircularHMM.load(out)


def test_the_difference_tip_velocity_is_the_jacobian_one_a_sample_later(bags):
    from spas_control.tissue_features import tip_motion
    from spas_description.platform import load_platform

    model = load_platform().arms["arm1"].model
    rec = train_hmm.read_bag(bags[0][0]).arms[1]
    v_jacobian, _ = tip_motion(model, rec.q, rec.qd)
    v_difference, _ = tip_motion(model, rec.q, stamps_ns=rec.stamps_ns, method="difference")
    # the bag's q_{k+1} = q_k + qd_k·dt: the FK difference at k + 1 is J·qd at k, up to the
    # curvature of the joint path over one cycle — well below a tenth of v_min (0.5 mm/s)
    error = np.abs(v_difference[1:] - v_jacobian[:-1]).max()
    print(f"\nmax |v_difference(k+1) - v_jacobian(k)| = {error * 1e3:.4f} mm/s over "
          f"{rec.stamps_ns.size} samples (peak speed "
          f"{np.linalg.norm(v_jacobian, axis=1).max() * 1e3:.1f} mm/s)")
    assert error < 0.1 * tq.DEFAULT_THRESHOLDS.v_min_m_s


def test_bad_input_exits_2_with_a_message(bags, tmp_path):
    not_a_bag = tmp_path / "empty"
    not_a_bag.mkdir()
    run = subprocess.run([TRAIN_HMM, str(not_a_bag), "-o", str(tmp_path / "m.yaml")],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and f"bag {not_a_bag}: cannot be read" in run.stderr
    unlabelled = tmp_path / "unlabelled"
    write_synthetic_bag(unlabelled, 9, "push", with_contact=False)
    assert train_hmm.main([str(unlabelled), "-o", str(tmp_path / "m.yaml")]) == 2
    run = subprocess.run([TRAIN_HMM, str(bags[0][0]), "-o", str(tmp_path / "m.yaml"),
                          "--F-min-n", "3"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "'F_min_n' < 'F_max_n' required" in run.stderr
    assert not (tmp_path / "m.yaml").exists()


def test_help_explains_the_inputs_labels_and_choices():
    run = subprocess.run([TRAIN_HMM, "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    for words in ("/sim/armN/tip_contact", "--anchor", "--two-state", "provenance",
                  "Exit code 2", "re-purposes"):
        assert words in run.stdout


# ---------------------------------------------------------------------------------------------
# the shipped model
# ---------------------------------------------------------------------------------------------


def test_the_shipped_model_is_a_ring_with_the_detectors_thresholds_and_says_where_it_came_from():
    from spas_msgs_py.paths import config_path

    path = config_path("tissue_hmm.yaml")
    model = th.CircularHMM.load(path)
    # the node's defaults (F_min 0.5 N, F_max 2 N, still force F_v: docs/tissue_detection.md)
    assert model.thresholds == tq.DETECTOR_THRESHOLDS == tq.QuantizerThresholds(
        0.5, 2.0, 0.005, "axial")
    assert np.all(model.A[~th.RING_MASK] == 0.0)
    prov = model.provenance
    assert prov["trained_by"] == "spas-train-hmm" and "SIMULATED bags" in prov["note"]
    assert "spas-tissue-dataset generate" in prov["note"]
    assert prov["features"]["tip_velocity"] == "jacobian"
    text = path.read_text()
    assert "# PROVENANCE" in text and "# regenerate: spas-train-hmm" in text


def test_the_shipped_model_detects_a_held_out_synthetic_push_and_grasp(tmp_path):
    from spas_msgs_py.paths import config_path

    model = th.CircularHMM.load(config_path("tissue_hmm.yaml"))
    for seed, action in ((1000, "push"), (1001, "grasp"), (1002, "free_motion")):
        path = tmp_path / action
        write_synthetic_bag(path, seed, action, arm=1 + seed % 2)
        rec = train_hmm.read_bag(path)
        (arm, r), = rec.arms.items()
        from spas_control.tissue_features import observation_symbols
        from spas_description.platform import load_platform

        kin = load_platform().arms[topics.arm_name(arm)].model
        s = observation_symbols(kin, r.q, r.qd, r.wrench, r.closure, r.stamps_ns,
                                thresholds=model.thresholds)
        touching = tv.decode_windowed(model, s, 10)[0] == th.S3_TT
        scores = train_hmm.touching_scores(touching, r.contact)
        print(f"\nheld-out {action} seed {seed}: {int(r.contact.sum())} contact cycles, F1 "
              f"{scores['f1']}, onset delays {scores['onset_delays']}, release delays "
              f"{scores['release_delays']} cycles")
        if action == "free_motion":
            assert not touching.any()  # 1-3 N of abdominal force is not tissue
        else:
            assert scores["f1"] > 0.85
            assert scores["onset_delays"][0] <= 6 and scores["release_delays"][0] <= 4


# ---------------------------------------------------------------------------------------------
# script: the synthetic bags of the shipped model
# ---------------------------------------------------------------------------------------------

SHIPPED_TRAINING = [(seed, ("push", "grasp", "free_motion")[seed % 3], 1 + (seed // 3) % 2)
                    for seed in range(24)]
SHIPPED_HELD_OUT = [(seed, ("push", "grasp", "free_motion")[seed % 3], 1 + (seed // 3) % 2)
                    for seed in range(100, 112)]


def write_shipped_bags(root: Path) -> None:
    for group, plan in (("train", SHIPPED_TRAINING), ("held_out", SHIPPED_HELD_OUT)):
        for seed, action, arm in plan:
            path = root / group / f"{action}_seed{seed}_arm{arm}"
            path.parent.mkdir(parents=True, exist_ok=True)
            write_synthetic_bag(path, seed, action, arm)
            print(path)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: test/test_train_hmm.py DIR  (writes DIR/train/*, "
                         "DIR/held_out/*)")
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    write_shipped_bags(Path(sys.argv[1]))
    with open(Path(sys.argv[1]) / "plan.yaml", "w") as f:
        yaml.safe_dump({"train": SHIPPED_TRAINING, "held_out": SHIPPED_HELD_OUT}, f)
