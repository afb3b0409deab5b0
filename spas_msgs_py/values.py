"""What the `*_from_msg` / `*_from_cdr` conversions return: NamedTuples of float64 numpy arrays
and Python scalars in SI units; a stamped value's last field is `stamp_ns` (integer ns).
"""

from typing import NamedTuple

import numpy as np

from spas_msgs_py.enums import DiagnosticLevel, FusionCase, Observation, TissueState


class StampedWrench(NamedTuple):
    wrench: np.ndarray  # (6,) [Fx, Fy, Fz, Mx, My, Mz], N and N*m
    frame_id: str
    stamp_ns: int


class StampedPose(NamedTuple):
    pose: np.ndarray  # (4, 4) homogeneous transform, m
    frame_id: str
    stamp_ns: int


class StampedVector(NamedTuple):
    vector: np.ndarray  # (3,) point (m) or force (N)
    frame_id: str
    stamp_ns: int


class JointArrays(NamedTuple):
    names: tuple[str, ...]
    position: np.ndarray  # rad (gripper jaw: rad)
    velocity: np.ndarray  # rad/s
    effort: np.ndarray  # N*m
    stamp_ns: int


class PositionEstimate(NamedTuple):
    mean: np.ndarray  # (3,) m
    covariance: np.ndarray  # (3, 3) m^2
    rotation: np.ndarray  # (3, 3) orientation of the pose (identity for the fulcrum)
    frame_id: str
    stamp_ns: int


class Trajectory(NamedTuple):
    points: list[tuple[np.ndarray, float]]  # (4x4 target pose, time_from_start s)
    joint_name: str
    frame_id: str
    stamp_ns: int


class TissueObservation(NamedTuple):
    observation: Observation
    stamp_ns: int


class TissueEstimate(NamedTuple):
    state: TissueState  # decoded (Viterbi) state
    posteriors: np.ndarray  # (4,) P(S_i | observations)
    contact: bool
    stamp_ns: int


class StampedFlag(NamedTuple):
    value: bool
    stamp_ns: int


class FusionReport(NamedTuple):
    case: FusionCase
    arms_used: tuple[bool, ...]  # index i: arm i + 1
    stamp_ns: int


class DiagnosticEntry(NamedTuple):
    name: str
    level: DiagnosticLevel
    message: str
    values: dict[str, str]
    hardware_id: str = ""


class Diagnostics(NamedTuple):
    entries: list[DiagnosticEntry]
    stamp_ns: int
