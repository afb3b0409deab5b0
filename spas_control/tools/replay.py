"""spas-replay: re-run the fulcrum estimator and the tissue detector on a recorded bag offline,
or play a bag back onto the graph (README "Running, watching, recording, analysing").

    spas-replay BAG --offline [--set estimator.KEY=VALUE ...] [--set detector.KEY=VALUE ...]
                [--detector | --no-detector] [--json]
    spas-replay BAG [--rate R] [--topics T ...] [--mode lockstep|realtime] [--delay S]

Offline (no graph): `spas_control.estimator.FulcrumEstimator` (eqs. (3), (4), (6), (7), Fig. 3)
fed sample by sample through the `fulcrum_estimator` node's stamp matching
(`estimator.input_sync`) from the recorded
`/armN/joint_states` and `/armN/ft_sensor/wrench`; with a detector in the run (or `--detector`)
the section III detector (`tissue_features.OnlineTableIIInputs`, eq. (5)
`tissue_viterbi.WindowedViterbi`) is re-run per arm and gates the estimator as
`/armN/tissue/state` did. Parameters: the recorded run's, routed as the launcher routes them
(`spas_control.launch.node_params.node_parameters`), then `--set` (YAML values).
Printed: the max |offline − recorded `/fulcrum/estimate`| (m; 0 with the run's parameters and
code), the metrics of both runs, and with the detector the decoded states that differ and both
detection scores. `--json`: the same as JSON.

Play: every recorded message (raw CDR) is published again on its topic at `--rate` × real time
with the QoS of its role, like `ros2 bag play --clock`. Exactness and the play rules:
docs/tools.md "spas-replay". Exit code 0; 2 for a bag or a `--set` that cannot be used (the
message names it).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

EXIT_USAGE = 2
OFFLINE_SECTIONS = ("estimator", "detector")
"""Scenario sections `--set` may change offline."""


# ================================================================================ offline


def _load(scenario: dict, overrides):
    """The run's scenario (launch.scenario.Scenario) with `overrides` applied."""
    from spas_control.launch.scenario import load_scenario
    from spas_control.launch.scenario_file import parse_set
    from spas_control.launch.schema import ScenarioError

    data = copy.deepcopy(dict(scenario))
    section = dict(data.get("scenario") or {})
    pairs = []
    if "duration" in section:
        # the stored scenario of a run shortened by --duration has a motion running past its
        # end: re-apply the duration as the override it was (a warning, not an error)
        pairs.append(("scenario.duration", section.pop("duration")))
        data["scenario"] = section
    pairs += [parse_set(o) if isinstance(o, str) else tuple(o) for o in overrides]
    try:
        return load_scenario(data, pairs)
    except ScenarioError as exc:
        raise ValueError(f"scenario: {exc}") from None


def node_parameters_of(scenario: dict, kind: str, overrides=()) -> list[dict]:
    """[{parameter: value}] of every instance (one per arm for per-arm nodes, in arm order) of
    node `kind` in the run (or with the `overrides`, "section.key=value" strings or (key,
    value) pairs): its declared defaults, then what the launcher routes to it from the
    scenario (launch.node_params.node_parameters). ValueError naming the key when the scenario or
    an override does not validate; [] when the run has no such node."""
    from spas_control.launch.node_params import node_parameters
    from spas_control.launch.node_table import node_specs
    from spas_control.launch.schema import ScenarioError

    scn = _load(scenario, overrides)
    try:
        with tempfile.TemporaryDirectory() as run_dir:
            nodes = node_parameters(scn, run_dir=Path(run_dir), nodes=[kind])
    except ScenarioError as exc:
        raise ValueError(f"scenario: {exc}") from None
    defaults = {name: spec.default for name, spec in node_specs(kind).items()}
    return [{**defaults, **{k: v for k, v in n.parameters.items() if k != "use_sim_time"}}
            for n in nodes]


def estimator_node_parameters(scenario: dict, overrides=()) -> dict:
    """{parameter: value} the fulcrum_estimator node of the run had (node_parameters_of)."""
    (params,) = node_parameters_of(scenario, "fulcrum_estimator", overrides)
    return params


@dataclass
class DetectorResult:
    """An offline tissue detector of one arm: stamps (int64 ns, n), decoded states (n,) int,
    posteriors (n, 4), contact (n,) bool (T_i: touching ⇔ S3), the parameters used."""

    stamp_ns: np.ndarray
    state: np.ndarray
    posteriors: np.ndarray
    contact: np.ndarray
    parameters: dict


def run_detector(bag, arm: int, parameters: dict) -> DetectorResult:
    """Re-run arm `arm`'s tissue detector (Table II observation, windowed Viterbi of eq. (5))
    on a read bag, in stamp order as the tissue_detector node decodes a lockstep run; the
    gripper closure of a sample is the latest /armN/gripper/command recorded at or before the
    sample's wrench. ValueError naming the parameter for a model/threshold mismatch."""
    from spas_control.nodes.tissue_detector import load_model
    from spas_control.tissue_features import OnlineTableIIInputs
    from spas_control.tissue_viterbi import DECODERS
    from spas_description.platform import load_platform
    from spas_msgs_py import frames, topics
    from spas_msgs_py.enums import TissueState

    p = parameters
    model = load_model(p)  # ConfigError is a ValueError naming the parameter
    setup = load_platform().arm(arm, f"arm {arm}")
    features = OnlineTableIIInputs(setup.model, p["tip_velocity"])
    decoder = DECODERS[p["decoder"]](model, p["window"], p["prior"])
    js, wr = bag.get(topics.joint_states(arm)), bag.get(topics.wrench(arm))
    if js is None or wr is None:
        raise ValueError(f"bag {bag.path}: arm {arm} needs /armN/joint_states and "
                         f"/armN/ft_sensor/wrench for the detector")
    grip = bag.get(topics.gripper_command(arm))
    common, ij, iw = np.intersect1d(js.stamp_ns, wr.stamp_ns, return_indices=True)
    names = frames.arm_joint_names(arm)
    out = ([], [], [], [])
    for stamp, j, w in zip(common.tolist(), ij.tolist(), iw.tolist()):
        q, qd = _joint_values(js, names, j)
        wrench = wr.values["wrench"][w]
        if q is None or not np.all(np.isfinite(wrench)):
            continue  # the node rejects the input; the sample is not decoded
        closure = 0.0
        if grip is not None:
            before = np.nonzero(grip.log_ns <= wr.log_ns[w])[0]
            if len(before):
                closure = float(grip.values["data"][before[-1]])
        symbol = features.update(stamp, q, qd, wrench, closure).symbol(model.thresholds)
        state = decoder.push(symbol)
        for lst, v in zip(out, (stamp, state, decoder.posteriors.copy(),
                                TissueState(state).touching)):
            lst.append(v)
    return DetectorResult(np.asarray(out[0], dtype=np.int64), np.asarray(out[1], dtype=int),
                          np.asarray(out[2], dtype=float).reshape(-1, 4),
                          np.asarray(out[3], dtype=bool), dict(p))


@dataclass
class OfflineResult:
    """An offline re-run: stamps (int64 ns, n), the fused means (n, 3) m and covariances
    (n, 3, 3) m² of `/fulcrum/estimate`, and per arm the published `/armN/fulcrum/measurement`
    as (stamps, points (k, 3) m); the parameters used."""

    stamp_ns: np.ndarray
    mean_m: np.ndarray
    covariance_m2: np.ndarray
    measurements: list
    parameters: dict


def _joint_values(data, joint_names, k: int):
    """(q, q̇) of message k in the node's joint order, (None, None) if not finite (as the node
    rejects it)."""
    order = [data.names.index(n) for n in joint_names]
    rows = [data.values[f][k] for f in ("position", "velocity", "effort")]
    if not all(np.all(np.isfinite(r)) for r in rows):
        return None, None
    return rows[0][order].copy(), rows[1][order].copy()


def _tissue_value(data, k: int):
    """T_i of message k (effort[0]); None (unknown, counts as touching) unless 0.0 or 1.0."""
    v = float(data.values["effort"][k, 0])
    return None if v not in (0.0, 1.0) else v == 1.0


def run_offline(bag, parameters: dict, tissue: dict | None = None) -> OfflineResult:
    """Re-run the estimator on a read bag (analysis.bag.Bag) with the node's `parameters`
    (estimator_node_parameters), sample by sample as fulcrum_estimator does (module docstring).
    tissue: {arm (1-based): DetectorResult} of an offline detector to gate with instead of the
    recorded /armN/tissue/state (used only when `use_tissue_state`)."""
    from spas_control.estimator import (
        JOINT_STATE,
        TISSUE,
        WRENCH,
        EstimatorArm,
        EstimatorParams,
        FulcrumEstimator,
        arm_samples,
        input_sync,
        parameter_spec,
    )
    from spas_control.nodes.fulcrum_estimator import prior_parameters
    from spas_description.platform import load_platform
    from spas_msgs_py import frames, qos, topics

    p = parameters
    params = EstimatorParams.from_mapping({s.name: p[s.name] for s in parameter_spec()})
    n = int(p["arm_count"])
    platform = load_platform()
    setups = platform.arms_up_to(n, f"arm_count = {n}")
    prior, pivots = prior_parameters(p, n)  # as the node: the launcher's prior, not the truth
    estimator = FulcrumEstimator([EstimatorArm.from_setup(s) for s in setups], params, prior,
                                 pivots)
    use_tissue = bool(p["use_tissue_state"])
    realtime = p["mode"] == qos.REALTIME_MODE
    sync = input_sync(n, use_tissue, params.period_ns, p["buffer_cycles"],
                      p["stale_cycles"] if realtime else None)

    events = []  # (log ns, stamp ns, arm, kind, value): the order the node received them
    for i in range(n):
        sources = [(JOINT_STATE, topics.joint_states(i + 1)), (WRENCH, topics.wrench(i + 1))]
        if use_tissue:
            sources.append((TISSUE, topics.tissue_state(i + 1)))
        for kind, name in sources:
            if kind == TISSUE and tissue is not None and (i + 1) in tissue:
                det, wr = tissue[i + 1], bag.get(topics.wrench(i + 1))
                at = np.searchsorted(wr.stamp_ns, det.stamp_ns).clip(0, len(wr) - 1)
                log = np.where(wr.stamp_ns[at] == det.stamp_ns, wr.log_ns[at], det.stamp_ns)
                events += [(int(t_log), int(t), i, TISSUE, bool(c))
                           for t_log, t, c in zip(log, det.stamp_ns, det.contact)]
                continue
            data = bag.get(name)
            if data is None:
                raise ValueError(f"bag {bag.path}: no readable {name} (needed by the estimator)")
            joint_names = frames.arm_joint_names(i + 1)
            if kind == JOINT_STATE and not set(joint_names) <= set(data.names):
                raise ValueError(f"bag {bag.path}: {name} names {list(data.names)}, expected "
                                 f"{list(joint_names)}")
            for k in range(len(data)):
                if kind == JOINT_STATE:
                    value = _joint_values(data, joint_names, k)
                elif kind == WRENCH:
                    value = data.values["wrench"][k].copy()
                else:
                    value = _tissue_value(data, k)
                events.append((int(data.log_ns[k]), int(data.stamp_ns[k]), i, kind, value))
    events.sort(key=lambda e: (e[0], e[1]))

    stamps, means, covs = [], [], []
    meas = [([], []) for _ in range(n)]
    for _log, stamp, i, kind, value in events:
        for match in sync.add((i, kind), stamp, value):
            if match.repeat:
                continue
            out = estimator.step(match.stamp_ns, arm_samples(match.values, n, use_tissue))
            stamps.append(match.stamp_ns)
            means.append(out.mean_m)
            covs.append(out.covariance_m2)
            for j, point in enumerate(out.published):
                if point is not None:
                    meas[j][0].append(match.stamp_ns)
                    meas[j][1].append(point)
    return OfflineResult(np.asarray(stamps, dtype=np.int64), np.asarray(means).reshape(-1, 3),
                         np.asarray(covs).reshape(-1, 3, 3),
                         [(np.asarray(t, dtype=np.int64), np.asarray(x).reshape(-1, 3))
                          for t, x in meas], dict(parameters))


def max_estimate_difference_m(bag, result: OfflineResult) -> tuple[float | None, int, int]:
    """(max over common stamps of |offline − recorded /fulcrum/estimate| (Euclidean, m), stamps
    compared, stamps of either side without a partner). None if no stamp is common."""
    from spas_msgs_py import topics

    rec = bag.get(topics.FULCRUM_ESTIMATE)
    if rec is None:
        return None, 0, len(result.stamp_ns)
    common, ia, ib = np.intersect1d(rec.stamp_ns, result.stamp_ns, return_indices=True)
    unmatched = len(rec.stamp_ns) + len(result.stamp_ns) - 2 * len(common)
    if not len(common):
        return None, 0, unmatched
    diff = np.linalg.norm(rec.values["position"][ia] - result.mean_m[ib], axis=1)
    return float(diff.max()), int(len(common)), int(unmatched)


def offline_bag(bag, result: OfflineResult, tissue: dict | None = None):
    """The bag with `/fulcrum/estimate` and `/armN/fulcrum/measurement` replaced by the offline
    re-run's, and `/armN/tissue/state` by the offline detector's `tissue` {arm: DetectorResult}
    (for analysis.metrics.run_metrics)."""
    from spas_control.analysis.bag import TopicData
    from spas_msgs_py import topics

    data = dict(bag.topics)
    data[topics.FULCRUM_ESTIMATE] = TopicData(
        topics.FULCRUM_ESTIMATE, topics.POSE_COVARIANCE_TYPE, result.stamp_ns,
        result.stamp_ns.copy(), {"position": result.mean_m, "covariance": result.covariance_m2})
    for j, (t, x) in enumerate(result.measurements):
        name = topics.fulcrum_measurement(j + 1)
        data[name] = TopicData(name, topics.POINT_TYPE, t, t.copy(), {"point": x})
    from spas_msgs_py.enums import STATE_ABBREVS

    for arm, det in (tissue or {}).items():
        name = topics.tissue_state(arm)
        effort = np.zeros((len(det.stamp_ns), len(STATE_ABBREVS)))
        effort[:, 0] = det.contact
        data[name] = TopicData(name, topics.JOINT_STATE_TYPE, det.stamp_ns, det.stamp_ns.copy(),
                               {"position": det.posteriors,
                                "velocity": np.eye(len(STATE_ABBREVS))[det.state],
                                "effort": effort}, STATE_ABBREVS)
    return replace(bag, topics=data)


def _errors(metrics: dict) -> dict:
    out = {"fused": metrics["fused"]["est_error_mm"]}
    out.update({arm: m["est_error_mm"] for arm, m in metrics["arms"].items()})
    return out


def _detector_comparison(bag, tissue: dict) -> dict:
    """{armN: {"samples": stamps both have, "states_differing": of those}} offline vs recorded
    decoded tissue state."""
    from spas_msgs_py import topics

    out = {}
    for arm, det in tissue.items():
        rec = bag.get(topics.tissue_state(arm))
        if rec is None:
            out[topics.arm_name(arm)] = {"samples": 0, "states_differing": None}
            continue
        _, i, j = np.intersect1d(rec.stamp_ns, det.stamp_ns, return_indices=True)
        differ = int(np.sum(np.argmax(rec.values["velocity"][i], axis=1) != det.state[j]))
        out[topics.arm_name(arm)] = {"samples": int(len(i)), "states_differing": differ}
    return out


def _number(value):
    """A --set value YAML left a string but Python reads as a number (`1e-6`: YAML 1.1 wants
    `1.0e-6`) as that float; anything else unchanged."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def offline(bag_path, overrides=(), detector: bool | None = None) -> dict:
    """The offline comparison of one bag (module docstring) as a JSON-able dict: bag, changed
    (the overrides), parameters, max_diff_m, stamps_compared, stamps_unmatched, and
    est_error_mm {"recorded": {fused, armN: {end, rms_hold}}, "offline": ...}; with the tissue
    detector re-run also detector_parameters, detector (states differing per arm) and tissue
    {"recorded"|"offline": {armN: detection metrics}}.

    detector: None = re-run it when the run had one (`detector.enabled`); True = re-run it
    (adds detector.enabled=true: the estimator then gates on it, as the launcher would wire
    it); False = never (the recorded tissue states gate the estimator)."""
    from spas_control.analysis.bag import read_bag
    from spas_control.analysis.metrics import run_metrics

    pairs = []
    for o in overrides:
        from spas_control.launch.scenario_file import parse_set

        key, value = parse_set(o) if isinstance(o, str) else tuple(o)
        value = _number(value)
        if key.split(".", 1)[0] not in OFFLINE_SECTIONS:
            raise ValueError(f"--set {key}: offline only the sections {OFFLINE_SECTIONS} can be "
                             f"changed")
        pairs.append((key, value))
    bag = read_bag(bag_path)
    if bag.scenario is None:
        raise ValueError(f"bag {bag.path}: no scenario stored with it (metadata custom_data "
                         f"spas.scenario or scenario.yaml): the run's parameters are unknown")
    if detector and not any(k == "detector.enabled" for k, _ in pairs):
        pairs.append(("detector.enabled", True))
    detector_keys = [k for k, _ in pairs if k.startswith("detector.") and k != "detector.enabled"]
    if detector is False and detector_keys:
        raise ValueError(f"--set {', '.join(detector_keys)}: the detector is not re-run "
                         f"(--no-detector)")
    params = estimator_node_parameters(bag.scenario, pairs)
    tissue = None
    if detector is not False:
        instances = node_parameters_of(bag.scenario, "tissue_detector", pairs)
        if instances:
            tissue = {p["arm"]: run_detector(bag, p["arm"], p) for p in instances}
        elif detector_keys:
            raise ValueError(f"--set {', '.join(detector_keys)}: the run had no tissue "
                             f"detector (give --detector to run one offline)")
    result = run_offline(bag, params, tissue)
    diff, compared, unmatched = max_estimate_difference_m(bag, result)
    recorded = run_metrics(bag)
    rerun = run_metrics(offline_bag(bag, result, tissue), recorded.hold_start_ns / 1e9)
    extra = {}
    if tissue is not None:
        first = next(iter(tissue.values())).parameters
        extra = {
            "detector_parameters": {k: v for k, v in first.items() if k != "arm"},
            "detector": _detector_comparison(bag, tissue),
            "tissue": {"recorded": {a: m["tissue"] for a, m in recorded.metrics["arms"].items()},
                       "offline": {a: m["tissue"] for a, m in rerun.metrics["arms"].items()}},
        }
    return {
        "bag": str(bag.path),
        "truncated": bag.truncated,
        "changed": {k: v for k, v in pairs},
        "parameters": {k: (list(v) if isinstance(v, (list, tuple)) else v)
                       for k, v in params.items()},
        "max_diff_m": diff,
        "stamps_compared": compared,
        "stamps_unmatched": unmatched,
        "hold_start_s": recorded.hold_start_ns / 1e9,
        "est_error_mm": {"recorded": _errors(recorded.metrics),
                         "offline": _errors(rerun.metrics)},
        **extra,
    }


def _mm(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def offline_markdown(report: dict) -> str:
    """The offline comparison as text: the difference line and a Markdown table."""
    from spas_control.analysis.report import md_row

    changed = ", ".join(f"{k}={v}" for k, v in report["changed"].items()) or "none (the run's)"
    diff = report["max_diff_m"]
    lines = [
        f"bag: {report['bag']}",
        f"changed parameters: {changed}",
        f"max |offline - recorded /fulcrum/estimate|: "
        f"{'-' if diff is None else f'{diff:.3e}'} m over {report['stamps_compared']} samples"
        f" ({report['stamps_unmatched']} unmatched)",
        f"hold from t = {report['hold_start_s']:.3f} s",
        "",
        "| est_error_mm | recorded end | recorded rms_hold | offline end | offline rms_hold |",
        "|---|---|---|---|---|",
    ]
    rec, off = report["est_error_mm"]["recorded"], report["est_error_mm"]["offline"]
    for key in rec:
        lines.append(md_row([key, _mm(rec[key]["end"]), _mm(rec[key]["rms_hold"]),
                             _mm(off[key]["end"]), _mm(off[key]["rms_hold"])]))
    if "detector" in report:
        lines += ["", "tissue detector re-run: " + ", ".join(
            f"{arm} {d['states_differing']} of {d['samples']} states differ from the recorded"
            for arm, d in report["detector"].items()), "",
            "| tissue | recorded accuracy | recorded f1 | offline accuracy | offline f1 |",
            "|---|---|---|---|---|"]
        t_rec, t_off = report["tissue"]["recorded"], report["tissue"]["offline"]
        for arm in t_rec:
            lines.append(md_row([arm, _mm(t_rec[arm]["accuracy"]), _mm(t_rec[arm]["f1"]),
                                 _mm(t_off[arm]["accuracy"]), _mm(t_off[arm]["f1"])]))
    return "\n".join(lines)


# =================================================================================== play


def read_raw(bag_path, topic_names=None) -> tuple[list, dict[str, str], str | None, str | None]:
    """([(bag timestamp ns, topic, raw CDR bytes)] in timestamp order, {topic: type}, mode of
    the bag (recorder metadata) or None, the warning of a bag cut short or None). The
    recorder's own channels are left out. A bag whose MCAP end is missing (recorder killed) is
    read up to the cut (analysis.bag.read_raw_messages)."""
    from spas_control.analysis.bag import RECORDER_NAMESPACE, _custom_data, read_raw_messages

    path = Path(bag_path)
    if not path.exists():
        raise ValueError(f"bag: {path} does not exist")
    wanted = None if not topic_names else set(topic_names)
    raw = read_raw_messages(path, wanted)
    types = {c.topic: c.msgtype for c in raw.connections.values()
             if not c.topic.startswith(RECORDER_NAMESPACE + "/")
             and (wanted is None or c.topic in wanted)}
    out = [(t, topic, data) for topic, t, data in raw.messages if topic in types]
    if wanted is not None and wanted - set(types):
        raise ValueError(f"bag {path}: no topic(s) {sorted(wanted - set(types))} (it has "
                         f"{sorted(types)})")
    out.sort(key=lambda m: m[0])
    mode = _custom_data(path if path.is_dir() else path.parent).get("spas.mode")
    return out, types, mode, raw.truncated


def play(bag_path, rate: float = 1.0, topic_names=None, mode: str | None = None,
         delay_s: float = 1.0, context=None, out=None) -> int:
    """Publish a bag's messages onto the graph (module docstring); returns how many were
    published. `rate` > 0: × real time. `delay_s`: wall time between creating the publishers
    and the first message (for discovery, like `ros2 bag play --delay`). `context`: an rclpy
    Context already initialised (default: the global one, initialised by the caller)."""
    from rclpy.node import Node

    from spas_msgs_py import qos, topics
    from spas_msgs_py.msg_types import message_class

    if not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"rate: expected a finite number > 0, got {rate}")
    messages, types, bag_mode, truncated = read_raw(bag_path, topic_names)
    mode = mode or bag_mode or qos.REALTIME_MODE
    if mode not in qos.MODES:
        raise ValueError(f"mode: expected one of {qos.MODES}, got {mode!r}")
    stream = out if out is not None else sys.stdout
    if truncated:
        print(f"spas-replay: warning: {bag_path}: {truncated}", file=sys.stderr, flush=True)
    node = Node("spas_replay", context=context)
    try:
        pubs = {}
        for name, type_name in types.items():
            try:
                cls = message_class(type_name)
            except (KeyError, ValueError):
                stream.write(f"skipping {name}: type {type_name} is not in the contract\n")
                continue
            spec = topics.find_topic(name)
            role = spec.role if spec is not None else topics.ROLE_STATUS
            pubs[name] = node.create_publisher(cls, name, qos.profile_for(role, mode))
        clock_pub = None
        if topics.CLOCK not in types and (topic_names is None or topics.CLOCK in topic_names):
            clock_pub = node.create_publisher(message_class(topics.CLOCK_TYPE), topics.CLOCK,
                                              qos.profile_for(topics.ROLE_SENSOR, mode))
        stream.write(f"playing {len(messages)} messages on {len(pubs)} topics at {rate:g}x "
                     f"({mode} QoS)\n")
        stream.flush()
        time.sleep(delay_s)
        if not messages:
            return 0
        t0_bag, t0_wall = messages[0][0], time.monotonic()
        last_clock, sent = None, 0
        for stamp, name, raw in messages:
            wait = t0_wall + (stamp - t0_bag) / 1e9 / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            if clock_pub is not None and stamp != last_clock:
                msg = message_class(topics.CLOCK_TYPE)()
                msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
                clock_pub.publish(msg)
                last_clock = stamp
            pub = pubs.get(name)
            if pub is not None:
                pub.publish(raw)  # rclpy: bytes are published as serialized (publish_raw)
                sent += 1
        return sent
    finally:
        node.destroy_node()


# ==================================================================================== CLI


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spas-replay",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Replay a recorded spas run.\n\n"
                    "  --offline: re-run the fulcrum estimator (eqs. 3-4, 6-7) in-process on the "
                    "recorded\n  compensated wrenches and joint states, with the run's parameters "
                    "unless --set\n  changes them; print max |offline - recorded "
                    "/fulcrum/estimate| (m) and the\n  est_error_mm metrics of the recorded run "
                    "beside the offline re-run's.\n"
                    "  default: play the bag onto the graph like `ros2 bag play --clock`: every "
                    "topic\n  (raw CDR) paced by its simulated timestamps at --rate x real time, "
                    "/clock included.",
        epilog="Examples:\n  spas-replay runs/exp4/bag --offline\n"
               "  spas-replay runs/exp4/bag --offline --set estimator.Q_m2=1e-6 --json\n"
               "  spas-replay runs/exp4/bag --rate 0.5 --topics /arm1/ft_sensor/wrench "
               "/arm1/joint_states")
    parser.add_argument("bag", metavar="BAG", help="bag directory (or .mcap file)")
    parser.add_argument("--offline", action="store_true",
                        help="re-run the estimator in-process instead of playing the bag")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        dest="overrides",
                        help="offline: change a scenario key of the estimator or detector "
                             "section (value parsed as YAML), e.g. estimator.Q_m2=1e-6, "
                             "detector.window=20; repeatable")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--detector", dest="detector", action="store_const", const=True,
                       help="offline: re-run a tissue detector per arm even if the run had "
                            "none (the estimator then gates on it)")
    group.add_argument("--no-detector", dest="detector", action="store_const", const=False,
                       help="offline: never re-run the detector; gate with the recorded "
                            "tissue states")
    parser.add_argument("--json", action="store_true", help="offline: print JSON")
    parser.add_argument("--rate", type=float, default=1.0,
                        help="play: speed, x real (simulated) time (default 1)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="play: only these topics (default: all but /recorder/...)")
    parser.add_argument("--mode", choices=("lockstep", "realtime"),
                        help="play: QoS profiles (default: the bag's mode, else realtime)")
    parser.add_argument("--delay", type=float, default=1.0, metavar="S",
                        help="play: wall seconds between creating publishers and the first "
                             "message, for discovery (default 1)")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.offline:
        try:
            report = offline(args.bag, args.overrides, args.detector)
        except (ValueError, OSError) as exc:
            print(f"spas-replay: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if report["truncated"]:
            print(f"spas-replay: warning: {args.bag}: {report['truncated']}", file=sys.stderr)
        try:
            print(json.dumps(report, indent=2) if args.json else offline_markdown(report))
        except BrokenPipeError:  # `| head`: the reader has what it wanted (Python docs'
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # SIGPIPE recipe)
        return 0
    if args.overrides or args.json or args.detector is not None:
        print("spas-replay: --set, --json and --[no-]detector are for --offline",
              file=sys.stderr)
        return EXIT_USAGE
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    try:
        sent = play(args.bag, args.rate, args.topics, args.mode, args.delay)
        print(f"published {sent} messages")
    except (ValueError, OSError) as exc:
        print(f"spas-replay: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
