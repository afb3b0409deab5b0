"""Graph test of the tissue_detector node with real rclpy publishers and
subscribers: a synthetic push and a synthetic grasp, sample by sample as the cycle protocol
sends them, come out as one `tissue/observation` and one `tissue/state` per sample with the
sample's stamp — the same symbols and states as the offline chain (tissue_features +
decode_windowed) — and the contact flag goes up while the tip is in the tissue. A re-sent sample
is answered again, never decoded twice; a missing, malformed or wrong-shape model file stops the
executable with exit code 2 naming the file and the field."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from test_train_hmm import synthetic_run

from spas_control import tissue_hmm as th
from spas_control import tissue_quantizer as tq
from spas_control import tissue_viterbi as tv
from spas_control.nodes.tissue_detector import TissueDetector
from spas_control.tissue_features import observation_symbols
from spas_description.platform import load_platform
from spas_msgs_py import convert, frames, qos, topics
from spas_msgs_py.msg_types import message_class
from spas_msgs_py.paths import config_path
from spas_node.runtime import ConfigError

ARM = 1
NS = "/arm1"
FRAME = frames.ft_sensor_frame(ARM)
DETECTOR = str(Path(sys.executable).parent / "tissue_detector")


class Rig:
    """The detector under test and a peer node that plays the bridge, the compensator and the
    experiment (gripper), and listens to the detector."""

    def __init__(self, context, overrides=()):
        self.node = TissueDetector(context=context, namespace=NS,
                                   parameter_overrides=[Parameter("arm", value=ARM), *overrides])
        self.peer = Node("peer", context=context, namespace=NS)
        sensor = qos.profile_for(topics.ROLE_SENSOR, qos.LOCKSTEP_MODE)
        command = qos.profile_for(topics.ROLE_COMMAND, qos.LOCKSTEP_MODE)
        js_type = message_class(topics.JOINT_STATE_TYPE)
        self.js_pub = self.peer.create_publisher(js_type, topics.JOINT_STATES, sensor)
        self.w_pub = self.peer.create_publisher(message_class(topics.WRENCH_TYPE), topics.WRENCH,
                                                sensor)
        self.g_pub = self.peer.create_publisher(message_class(topics.FLOAT64_TYPE),
                                                topics.GRIPPER_COMMAND, command)
        self.observations, self.states = [], []
        self.peer.create_subscription(
            js_type, topics.TISSUE_OBSERVATION,
            lambda m: self.observations.append(convert.tissue_observation_from_msg(m)), sensor)
        self.peer.create_subscription(
            js_type, topics.TISSUE_STATE,
            lambda m: self.states.append(convert.tissue_state_from_msg(m)), sensor)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in (
            self.js_pub, self.w_pub, self.g_pub, self.node.obs_pub, self.node.state_pub)))

    def spin_until(self, done, limit_s=10.0):
        end = time.monotonic() + limit_s  # a guard against a hang, not a timing assertion
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        return done()

    def settle(self, n=10):
        for _ in range(n):
            self.executor.spin_once(timeout_sec=0.02)

    def sample(self, q, qd, wrench, stamp_ns, frame=FRAME):
        self.js_pub.publish(convert.joint_state_to_msg(
            frames.joint_names(ARM), [*q, 0.0], [*qd, 0.0], None, stamp_ns))
        msg = convert.wrench_to_msg(np.zeros(6), frame, stamp_ns)
        f, m = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in wrench)  # may carry NaN on purpose
        self.w_pub.publish(msg)

    def play(self, run):
        """Each sample in turn, waiting for its answer (lockstep); the gripper command goes out
        (and is received) before the sample it first applies to."""
        closure = 0.0
        for k, stamp in enumerate(run["stamps_ns"].tolist()):
            if run["closure"][k] != closure:
                closure = float(run["closure"][k])
                self.g_pub.publish(convert.gripper_command_to_msg(closure))
                assert self.spin_until(lambda c=closure: self.node.closure == c)
            self.sample(run["q"][k], run["qd"][k], run["wrench"][k], stamp)
            assert self.spin_until(lambda n=k + 1: len(self.states) == n
                                   and len(self.observations) == n), f"sample {k}"

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def offline(run, n=10, incremental=False):
    model = th.CircularHMM.load(config_path("tissue_hmm.yaml"))
    kin = load_platform().arms["arm1"].model
    symbols = observation_symbols(kin, run["q"], run["qd"], run["wrench"], run["closure"],
                                  run["stamps_ns"], thresholds=model.thresholds)
    states, posteriors = tv.decode_windowed(model, symbols, n, incremental=incremental)
    return symbols, states, posteriors


@pytest.mark.parametrize("action, seed, decoder", [
    ("push", 1000, "redecode"), ("grasp", 1001, "redecode"), ("push", 1000, "incremental")])
def test_a_push_and_a_grasp_raise_the_contact_flag_with_every_output_stamped(
        ros_context, action, seed, decoder):
    """Online as offline (tissue_viterbi.decode_windowed), with either windowed Viterbi."""
    run = synthetic_run(seed, action, ARM)
    symbols, states, posteriors = offline(run, incremental=decoder == "incremental")
    rig = Rig(ros_context, [Parameter("decoder", value=decoder)])
    try:
        rig.play(run)
    finally:
        rig.close()
    stamps = run["stamps_ns"].tolist()
    assert [o.stamp_ns for o in rig.observations] == stamps
    assert [s.stamp_ns for s in rig.states] == stamps
    assert [int(o.observation) for o in rig.observations] == symbols.tolist()
    assert [int(s.state) for s in rig.states] == states.tolist()
    got = np.array([s.posteriors for s in rig.states])
    np.testing.assert_allclose(got, posteriors, atol=1e-12)
    assert np.abs(got.sum(axis=1) - 1.0).max() <= 1e-6
    flag = np.array([s.contact for s in rig.states])
    contact = run["contact"]
    first, last = np.flatnonzero(contact)[[0, -1]]
    on = int(np.flatnonzero(flag)[0]) - first
    off = int(np.flatnonzero(~flag[last + 1:])[0])
    names = [tq.SYMBOL_NAMES[s] for s in symbols[first - 2:first + on + 1]]
    print(f"\n{action}: {len(stamps)} samples, true contact cycles {first}..{last}, flag up on "
          f"{int(flag.sum())} of {int(contact.sum())}: "
          f"first {on} cycles ({on * 15} ms) after the onset (symbols {names}), down {off} cycles "
          f"after the release; C/O symbols at {np.flatnonzero(symbols >= tq.E10_O).tolist()}")
    assert 0 <= on <= 6 and 0 <= off <= 4
    assert not flag[:first].any() and not flag[last + 1 + off:].any()
    if action == "push":
        assert flag.sum() > 0.8 * contact.sum()
    else:
        # the press is detected; pulling the grasped tissue out, the force passes through 0
        # where the push turns into a pull and the ring moves on (S4) before the O comes
        assert [tq.SYMBOL_NAMES[s] for s in symbols if s >= tq.E10_O] == ["C", "O"]
        assert flag.sum() > 0.5 * contact.sum()


def test_a_re_sent_sample_is_answered_again_and_decoded_once(ros_context):
    run = synthetic_run(1000, "push", ARM)
    rig = Rig(ros_context)
    try:
        q, qd, w = run["q"][0], run["qd"][0], run["wrench"][0]
        rig.sample(q, qd, w, 15_000_000)
        assert rig.spin_until(lambda: len(rig.states) == 1)
        rig.sample(q, qd, w, 15_000_000)  # the bridge re-sends; the compensator answers again
        assert rig.spin_until(lambda: len(rig.states) == 2)
        assert rig.node.decoded == 1 and rig.node.decoder._count == 1
        assert rig.states[0].stamp_ns == rig.states[1].stamp_ns == 15_000_000
        np.testing.assert_array_equal(rig.states[0].posteriors, rig.states[1].posteriors)
        # a wrench that overtakes its joint state waits; an older sample is not decoded
        msg = convert.wrench_to_msg(w, FRAME, 45_000_000)
        rig.w_pub.publish(msg)
        rig.settle()
        assert len(rig.states) == 2
        rig.js_pub.publish(convert.joint_state_to_msg(frames.joint_names(ARM), [*q, 0.0],
                                                      [*qd, 0.0], None, 45_000_000))
        assert rig.spin_until(lambda: len(rig.states) == 3)
        assert rig.states[2].stamp_ns == 45_000_000
        rig.sample(q, qd, w, 30_000_000)
        rig.settle()
        assert len(rig.states) == 3 and rig.node.decoded == 2
    finally:
        rig.close()


def test_bad_input_is_counted_and_never_published(ros_context):
    run = synthetic_run(1000, "push", ARM)
    rig = Rig(ros_context)
    try:
        q, qd, w = run["q"][0], run["qd"][0], run["wrench"][0]
        rig.sample(q, qd, [np.nan, *w[1:]], 15_000_000)
        rig.sample(q, qd, w, 30_000_000, frame="arm2_ft_sensor")
        rig.spin_until(lambda: sum(rig.node.rejects.by_cause.values()) == 2)
        assert rig.node.rejects.by_cause == {"wrench": 1, "frame": 1} and rig.states == []
        rig.sample(q, qd, w, 45_000_000)
        assert rig.spin_until(lambda: len(rig.states) == 1)
        assert rig.node.rejects.run == 0
    finally:
        rig.close()


# ---------------------------------------------------------------------------------------------
# configuration: the model file and the thresholds
# ---------------------------------------------------------------------------------------------


def shipped():
    return yaml.safe_load(config_path("tissue_hmm.yaml").read_text())


def write(path, data):
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return str(path)


@pytest.mark.parametrize("overrides, match", [
    ([Parameter("F_min_n", value=1.5)],
     r"parameter 'F_min_n' = 1.5 differs from the model file .*tissue_hmm.yaml \(field "
     r"'quantizer.F_min_n' = 0.5\)"),
    ([Parameter("v_min_m_s", value=0.01)], r"parameter 'v_min_m_s' = 0.01 differs"),
    ([Parameter("still_force", value="total")],
     r"parameter 'still_force' = 'total' differs .*'quantizer.still_force' = 'axial'"),
    ([Parameter("tip_velocity", value="difference")],
     r"'provenance.features.tip_velocity' = 'jacobian'"),
    ([Parameter("window", value=0)], r"parameter 'window'"),
    ([Parameter("prior", value="uniform")], r"parameter 'prior' = 'uniform' is not one of"),
    ([Parameter("decoder", value="fast")], r"parameter 'decoder' = 'fast' is not one of"),
    ([Parameter("arm", value=7)],
     r"parameter 'arm' = 7: \S*config/platform.yaml has no \['arm7'\]"),
])
def test_bad_parameters_stop_the_node_before_the_first_sample(ros_context, overrides, match):
    with pytest.raises(ConfigError, match=match):
        TissueDetector(context=ros_context, namespace=NS, parameter_overrides=overrides)


def bad_model_files(tmp_path):
    data = shipped()
    wrong_shape = dict(data, A=[row[:3] for row in data["A"][:3]])
    not_ring = dict(data, A=[[0.5, 0.0, 0.5, 0.0], *data["A"][1:]])
    return [
        (str(tmp_path / "missing.yaml"), ["tissue HMM model file not found", "missing.yaml"]),
        (write(tmp_path / "malformed.yaml", "A: [[1, 0]\nB: {"),
         ["malformed.yaml: malformed YAML"]),
        (write(tmp_path / "no_b.yaml", {k: v for k, v in data.items() if k != "B"}),
         ["no_b.yaml: field 'B' is missing"]),
        (write(tmp_path / "shape.yaml", wrong_shape),
         ["shape.yaml: field 'A': expected shape 4x4, got 3x3"]),
        (write(tmp_path / "ring.yaml", not_ring),
         ["ring.yaml: field 'A': A[0][2] (NT→TT) = 0.5"]),
    ]


def test_a_bad_model_file_is_a_config_error_naming_the_file_and_field(ros_context, tmp_path):
    for path, words in bad_model_files(tmp_path):
        with pytest.raises(ConfigError) as error:
            TissueDetector(context=ros_context, namespace=NS,
                           parameter_overrides=[Parameter("model_file", value=path)])
        for w in ["parameter 'model_file'", *words]:
            assert w in str(error.value), (w, str(error.value))


def test_the_executable_exits_2_on_a_missing_malformed_or_wrong_shape_model(tmp_path):
    cases = bad_model_files(tmp_path)
    cases = [cases[0], cases[1], cases[3]]  # missing, malformed, wrong shape
    runs = [(subprocess.Popen([DETECTOR, "--ros-args", "-r", "__ns:=/arm1", "-p",
                               f"model_file:={path}"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True), words)
            for path, words in cases]
    for process, words in runs:
        _out, err = process.communicate(timeout=60)
        print(f"\nexit {process.returncode}: {err.strip()}")
        assert process.returncode == 2
        assert "[tissue_detector] configuration error: parameter 'model_file'" in err
        for w in words:
            assert w in err


def test_the_node_imports_no_hmmlearn_or_sklearn():
    code = ("import sys, rclpy\n"
            "from spas_control.nodes.tissue_detector import TissueDetector\n"
            "rclpy.init()\n"
            "node = TissueDetector(namespace='/arm1')\n"
            "node.destroy_node(); rclpy.try_shutdown()\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('hmmlearn', 'sklearn')))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "[]"
