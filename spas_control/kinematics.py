"""Arm kinematics on pinocchio: the paper's ^B T_H (Fig. 1.a) and the Jacobian the
inverse-Jacobian speed control (Fig. 5, Fig. 6) needs, for one 6-DOF arm of the platform.

Symbols: {B} = `armN_base` (pose in `world` = {B0} is `T_world_base`, a parameter, not in the
URDF), {H} = `armN_flange`, `armN_ft_sensor` (the frame eq. (4) is applied to), {P} = `armN_tip`.
All poses 4x4 homogeneous in `world`, SI units (m, rad).

Joint vector `q` (rad): the six arm joints `armN_joint1` … `armN_joint6`, in that order. A
7th element, when given, is the gripper jaw angle (`armN_gripper_joint`); it only moves
`armN_jaw`, so it is optional everywhere and 0 when left out. Jacobians are always 6x6, with
respect to the six arm joints.

Everything kinematic is pinocchio's: FK (`forwardKinematics`, `updateFramePlacement`), frame
Jacobians, SE(3) log and its Jacobian for the inverse kinematics. The calls reuse one
`pin.Data` and one configuration buffer; an `ArmModel` is therefore not thread-safe.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin

ARM_DOF = 6
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def manipulability(J: np.ndarray) -> float:
    """Yoshikawa's manipulability w = sqrt(det(J Jᵀ)) of a 6xn Jacobian (0 at a singularity;
    mixed units m/rad and rad/rad as J's)."""
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != 6 or not np.all(np.isfinite(J)):
        raise ValueError(f"J: expected a finite 6xn matrix, got shape {J.shape}")
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


class ArmModel:
    """One arm from its URDF, placed in `world` by `T_world_base`.

    `urdf` is a file path (str or Path) or the URDF XML itself (a `robot_description` string,
    recognised by its leading '<'). Joint names, position limits `q_lower`/`q_upper` (rad) and
    velocity limits `qdot_max` (rad/s) of the six arm joints come from the URDF.
    """

    def __init__(self, urdf, T_world_base=None):
        text = str(urdf)
        if text.lstrip().startswith("<"):
            self.model = pin.buildModelFromXML(text)
        else:
            path = Path(text)
            if not path.is_file():
                raise ValueError(f"urdf: no such file {path}")
            self.model = pin.buildModelFromUrdf(str(path))
        names = list(self.model.names)[1:]
        arm = [n for n in names if re.fullmatch(r"arm\d+_joint\d", n)]
        if len(arm) != ARM_DOF or not all(n.endswith(f"_joint{i + 1}") for i, n in enumerate(arm)):
            raise ValueError(f"urdf: expected joints armN_joint1..armN_joint6, got {names}")
        self.prefix = arm[0].rsplit("_", 1)[0]
        self.joint_names = tuple(arm)
        self.gripper_joint_name = f"{self.prefix}_gripper_joint"
        idx_q = [self.model.idx_qs[self.model.getJointId(n)] for n in arm]
        if idx_q != list(range(ARM_DOF)):
            raise ValueError(f"urdf: arm joints must come first in the tree, got q index {idx_q}")
        self.q_lower = self.model.lowerPositionLimit[:ARM_DOF].copy()
        self.q_upper = self.model.upperPositionLimit[:ARM_DOF].copy()
        self.qdot_max = self.model.velocityLimit[:ARM_DOF].copy()
        self.frame_ids = {f.name: i for i, f in enumerate(self.model.frames)}
        for name in ("flange", "ft_sensor", "tip"):
            if f"{self.prefix}_{name}" not in self.frame_ids:
                raise ValueError(f"urdf: missing link {self.prefix}_{name}")
        # An operational frame on the shaft axis, re-placed at distance d by shaft_point_jacobian.
        sensor = self.model.frames[self.frame_ids[f"{self.prefix}_ft_sensor"]]
        self._sensor_in_joint = pin.SE3(sensor.placement)
        self._shaft_point = self.model.addFrame(
            pin.Frame(f"{self.prefix}_shaft_point", sensor.parentJoint,
                      self.frame_ids[f"{self.prefix}_ft_sensor"], pin.SE3(sensor.placement),
                      pin.FrameType.OP_FRAME))
        self._shaft_offset = pin.SE3.Identity()
        # Base placement is folded into the universe-attached joint and frames, so every
        # oMf / LOCAL_WORLD_ALIGNED quantity pinocchio computes is already in `world`.
        self._root_joints = [j for j in range(1, self.model.njoints) if self.model.parents[j] == 0]
        self._root_joint_placements = [pin.SE3(self.model.jointPlacements[j])
                                       for j in self._root_joints]
        self._root_frames = [i for i, f in enumerate(self.model.frames)
                             if i > 0 and f.parentJoint == 0]
        self._root_frame_placements = [pin.SE3(self.model.frames[i].placement)
                                       for i in self._root_frames]
        self.data = self.model.createData()
        self._q = pin.neutral(self.model)
        self.T_world_base = np.eye(4) if T_world_base is None else T_world_base

    # -- base placement ---------------------------------------------------------------------
    @property
    def T_world_base(self) -> np.ndarray:
        """4x4 pose of `armN_base` ({B}) in `world` ({B0})."""
        return self._T_world_base.copy()

    @T_world_base.setter
    def T_world_base(self, T) -> None:
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_world_base: expected a finite 4x4 transform, got shape {T.shape}")
        R = T[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("T_world_base: rotation part is not a rotation matrix")
        self._T_world_base = T.copy()
        M = pin.SE3(R, T[:3, 3])
        for j, X in zip(self._root_joints, self._root_joint_placements):
            self.model.jointPlacements[j] = M * X
        for i, X in zip(self._root_frames, self._root_frame_placements):
            self.model.frames[i].placement = M * X

    # -- helpers -----------------------------------------------------------------------------
    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index of a URDF link/joint name (`arm1_tip`; the prefix may be
        omitted: `tip`)."""
        fid = self.frame_ids.get(frame)
        if fid is None:
            fid = self.frame_ids.get(f"{self.prefix}_{frame}")
        if fid is None:
            raise ValueError(f"frame: unknown frame {frame!r} of {self.prefix}")
        return fid

    def _load(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape not in ((ARM_DOF,), (ARM_DOF + 1,)) or not np.all(np.isfinite(q)):
            raise ValueError(f"q: expected 6 (or 7 with the gripper) finite joint angles in rad, "
                             f"got {q!r}")
        n = q.shape[0]
        self._q[:n] = q
        if n == ARM_DOF:
            self._q[ARM_DOF:] = 0.0
        return self._q

    # -- forward kinematics -------------------------------------------------------------------
    def fk(self, q, frame: str) -> np.ndarray:
        """4x4 pose in `world` of `frame` (any URDF link or joint name) at joint angles q."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self._load(q))
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def frame_poses(self, q, frames) -> np.ndarray:
        """(n, 4, 4) poses in `world` of several frames at joint angles q, from one FK pass."""
        fids = [self.frame_id(f) for f in frames]
        pin.forwardKinematics(self.model, self.data, self._load(q))
        return np.array([pin.updateFramePlacement(self.model, self.data, f).homogeneous
                         for f in fids])

    def flange_pose(self, q) -> np.ndarray:
        """^B0 T_H: the flange {H} in `world`."""
        return self.fk(q, f"{self.prefix}_flange")

    def sensor_pose(self, q) -> np.ndarray:
        """`armN_ft_sensor` in `world` (eq. (4): fulcrum = T·[0, 0, d, 1])."""
        return self.fk(q, f"{self.prefix}_ft_sensor")

    def tip_pose(self, q) -> np.ndarray:
        """{P}: the instrument tip in `world`."""
        return self.fk(q, f"{self.prefix}_tip")

    # -- differential kinematics ------------------------------------------------------------
    def frame_jacobian(self, q, frame: str) -> np.ndarray:
        """6x6 Jacobian [v; ω] of `frame`'s origin, world axes (LOCAL_WORLD_ALIGNED), w.r.t.
        the six arm joints (v in m/s per rad/s, ω in rad/s per rad/s)."""
        fid = self.frame_id(frame)
        J = pin.computeFrameJacobian(self.model, self.data, self._load(q), fid, _LWA)
        return J[:, :ARM_DOF]

    def shaft_point_jacobian(self, q, d_m: float) -> np.ndarray:
        """6x6 Jacobian [v; ω] of the shaft point at distance `d_m` (m) along the sensor z axis
        from the sensor origin — the point T_world_ft_sensor·[0, 0, d, 1] of eq. (4), e.g. the
        estimated fulcrum — in world axes, w.r.t. the six arm joints. The speed controller
        inverts it (Fig. 6)."""
        d = float(d_m)
        if not np.isfinite(d):
            raise ValueError(f"d_m: expected a finite distance in m, got {d_m!r}")
        self._shaft_offset.translation = np.array([0.0, 0.0, d])
        self.model.frames[self._shaft_point].placement = self._sensor_in_joint * self._shaft_offset
        J = pin.computeFrameJacobian(self.model, self.data, self._load(q), self._shaft_point, _LWA)
        return J[:, :ARM_DOF]

    # -- inverse kinematics ------------------------------------------------------------------
    def ik(self, T_target_world, frame: str, q_seed, *, tol_m: float = 1e-8,
           tol_rad: float = 1e-8, max_iter: int = 200, damping: float = 1e-6,
           max_step_rad: float = 0.2) -> np.ndarray:
        """Joint angles (6, rad) putting `frame` at `T_target_world`, by damped least squares
        closed-loop IK on the SE(3) log error (pinocchio's examples/inverse-kinematics.py),
        started from `q_seed` and kept inside the joint limits at every step. For start-up,
        not for the control cycle.

        Raises ValueError if the error does not fall below tol_m / tol_rad in max_iter steps
        (unreachable pose, or a seed on the wrong side of a joint limit).
        """
        T = np.asarray(T_target_world, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_target_world: expected a finite 4x4 transform, got {T.shape}")
        fid = self.frame_id(frame)
        oMdes = pin.SE3(T[:3, :3], T[:3, 3])
        q = self._load(q_seed).copy()
        q[:ARM_DOF] = np.clip(q[:ARM_DOF], self.q_lower, self.q_upper)
        eye6 = damping * np.eye(6)
        for _ in range(max_iter):
            pin.forwardKinematics(self.model, self.data, q)
            iMd = pin.updateFramePlacement(self.model, self.data, fid).actInv(oMdes)
            err = pin.log6(iMd).vector  # [v; ω] in the frame's local axes
            if np.linalg.norm(err[:3]) < tol_m and np.linalg.norm(err[3:]) < tol_rad:
                return q[:ARM_DOF].copy()
            J = pin.computeFrameJacobian(self.model, self.data, q, fid)[:, :ARM_DOF]
            J = -pin.Jlog6(iMd.inverse()) @ J
            dq = -J.T @ np.linalg.solve(J @ J.T + eye6, err)
            step = np.max(np.abs(dq))
            if step > max_step_rad:
                dq *= max_step_rad / step
            q[:ARM_DOF] = np.clip(q[:ARM_DOF] + dq, self.q_lower, self.q_upper)
        raise ValueError(f"T_target_world: IK of {self.prefix} frame {frame!r} did not converge "
                         f"in {max_iter} iterations (position error {np.linalg.norm(err[:3]):.3g} "
                         f"m, rotation error {np.linalg.norm(err[3:]):.3g} rad)")

    def joint_limit_margin(self, q) -> np.ndarray:
        """Per-joint distance (rad) of q to the nearer position limit (negative outside)."""
        q = self._load(q)[:ARM_DOF]
        return np.minimum(q - self.q_lower, self.q_upper - q)
