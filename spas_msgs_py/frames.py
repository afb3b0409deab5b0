"""Frame ids and joint names (docs/CONVENTIONS.md, docs/ARCHITECTURE.md "The graph").

Frames (REP-105 style, no leading slash):
- `world`: the paper's {B0}; z up.
- `armN_base`: the arm's base ({B1}, {B2}); its pose in `world` is a parameter, not in the URDF.
- `armN_flange`: the flange {H}; z along the instrument shaft, from the flange towards the tip.
- `armN_ft_sensor`: the F/T sensor; the flange's orientation, origin on the shaft axis. Wrenches
  are expressed here (eq. (4) is applied to this frame).
- `armN_tip`: the instrument tip {P}.
- `fulcrum`: origin at the current fulcrum estimate, axes parallel to `world` (the paper's
  F = (x, y, z, 0, 0, 0)); goals and references are tip poses in this frame.

Joints: `armN_joint1` ... `armN_joint6` and `armN_gripper_joint`. `/armN/joint_states` lists the
arm joints then the gripper joint (`joint_names`); `/armN/joint_command` the arm joints only
(`arm_joint_names`).

Pure Python: importable without ROS.
"""

from spas_msgs_py.topics import arm_name

WORLD = "world"
FULCRUM = "fulcrum"

#: Revolute joints of one arm (PowerCube-style 6-DOF).
N_ARM_JOINTS = 6


def base_frame(arm: "int | str") -> str:
    """`armN_base` ({B_N})."""
    return f"{arm_name(arm)}_base"


def flange_frame(arm: "int | str") -> str:
    """`armN_flange` ({H})."""
    return f"{arm_name(arm)}_flange"


def ft_sensor_frame(arm: "int | str") -> str:
    """`armN_ft_sensor`: the frame of the arm's wrenches."""
    return f"{arm_name(arm)}_ft_sensor"


def tip_frame(arm: "int | str") -> str:
    """`armN_tip` ({P}); also the joint name of the arm's trajectory goals."""
    return f"{arm_name(arm)}_tip"


def arm_joint_names(arm: "int | str") -> tuple[str, ...]:
    """`("armN_joint1", ..., "armN_joint6")`: the order of `/armN/joint_command`."""
    prefix = arm_name(arm)
    return tuple(f"{prefix}_joint{j}" for j in range(1, N_ARM_JOINTS + 1))


def gripper_joint_name(arm: "int | str") -> str:
    """`armN_gripper_joint`: the jaw, rad (revolute)."""
    return f"{arm_name(arm)}_gripper_joint"


def joint_names(arm: "int | str") -> tuple[str, ...]:
    """Arm joints then the gripper joint: the order of `/armN/joint_states`."""
    return (*arm_joint_names(arm), gripper_joint_name(arm))


__all__ = [
    "WORLD",
    "FULCRUM",
    "N_ARM_JOINTS",
    "base_frame",
    "flange_frame",
    "ft_sensor_frame",
    "tip_frame",
    "arm_joint_names",
    "gripper_joint_name",
    "joint_names",
]
