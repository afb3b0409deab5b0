"""Generate the two arm models `spas_description/urdf/arm1.urdf`, `arm2.urdf`.

Run `python -m spas_description.make_urdf` after changing a number here; the URDFs are committed.

Each arm is built like a CISOBOT arm (paper section V.A): six Schunk PowerCube (PRL) rotary
modules — base yaw, shoulder pitch, elbow pitch, wrist roll, wrist pitch, wrist roll — so that
in the zero configuration the arm stands straight up along the base z axis. Link lengths (m):
base column to shoulder 0.30, upper arm 0.35, forearm 0.30 (wrist roll module half-way),
wrist pitch axis to flange 0.10. Module masses follow the PRL 120/100/80/60 data (1–4 kg).

Distal to the flange {H} (docs/CONVENTIONS.md names): `armN_ft_sensor` (ATI Gamma-like, 33.3 mm
along the flange z axis, same orientation), the fixed joint `armN_ft_joint` (parent
`armN_ft_sensor`, child `armN_instrument`: the sensing joint), the instrument (handle adapter
coaxial with a rigid shaft of 10 mm on arm 1, 5 mm on arm 2; COM on the shaft axis), `armN_tip`
({P}) at the shaft end with the flange's orientation, and the revolute `armN_gripper_joint`
(axis tip x) to `armN_jaw`. Jaw angle q_g in rad, 0 … 0.6: q_g = 0 is fully open (jaw swung
0.6 rad off the shaft axis), q_g = 0.6 closed (jaw along the shaft), so the gripper command
c ∈ [0, 1] (0 open … 1 closed) maps to q_g = 0.6·c. The jaw's COM is on its pivot, so the
instrument's mass and COM seen by the F/T sensor do not depend on q_g.

No collision geometry anywhere: the shafts cross at the fulcrum, and port and tissue forces are
computed analytically by the scene. The base pose in `world` is not in the URDF
(config/platform.yaml).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

URDF_DIR = Path(__file__).resolve().parent / "urdf"

# Arm chain: (joint name suffix, origin z in the parent link (m), axis, lower, upper (rad),
#             velocity limit (rad/s), effort limit (N·m)). PowerCube PRL: 1.2 rad/s on the
# big modules, 1.5–2.0 rad/s on the wrist.
ARM_JOINTS = (
    ("joint1", 0.20, "0 0 1", -math.radians(170), math.radians(170), 1.2, 150.0),
    ("joint2", 0.10, "0 1 0", -math.radians(120), math.radians(120), 1.2, 150.0),
    ("joint3", 0.35, "0 1 0", -math.radians(150), math.radians(150), 1.5, 70.0),
    ("joint4", 0.15, "0 0 1", -math.radians(170), math.radians(170), 2.0, 20.0),
    ("joint5", 0.15, "0 1 0", -math.radians(120), math.radians(120), 2.0, 20.0),
    ("joint6", 0.05, "0 0 1", -math.radians(170), math.radians(170), 2.0, 8.0),
)
FLANGE_OFFSET_M = 0.05  # joint6 axis origin to the flange face; wrist pitch axis to flange 0.10 m
FT_SENSOR_THICKNESS_M = 0.0333  # ATI Gamma
GRIPPER_UPPER_RAD = 0.6
TIP_DISTANCE_M = 0.30  # sensor origin to tip along z: fulcrum at ~0.17 m, tissue to ~0.13 m beyond

# Link bodies: (mass kg, radius m, length m, COM z m) as solid cylinders along the link z axis.
ARM_LINKS = {
    "base_link": (4.0, 0.07, 0.20, 0.10),
    "link1": (3.6, 0.06, 0.10, 0.05),  # PRL 120 yaw module
    "link2": (3.2, 0.05, 0.35, 0.14),  # PRL 120 shoulder + tube + elbow side
    "link3": (2.1, 0.045, 0.15, 0.06),  # PRL 100 elbow + tube
    "link4": (1.3, 0.04, 0.15, 0.07),  # PRL 80 wrist roll
    "link5": (1.0, 0.035, 0.05, 0.02),  # PRL 60 wrist pitch
    "link6": (0.45, 0.035, 0.05, 0.02),  # PRL 60 wrist roll (PW 70 side)
    "flange": (0.05, 0.035, 0.01, 0.005),
    "ft_sensor": (0.255, 0.0375, FT_SENSOR_THICKNESS_M, FT_SENSOR_THICKNESS_M / 2),
}


@dataclass(frozen=True)
class Instrument:
    """A rigid laparoscopic instrument, everything distal to the sensing joint."""

    shaft_diameter_m: float
    shaft_mass_kg: float
    handle_mass_kg: float = 0.20  # coaxial handle/adapter, 40 mm x 60 mm
    handle_radius_m: float = 0.02
    handle_length_m: float = 0.06
    tip_mass_kg: float = 0.005  # clevis of the jaw
    jaw_mass_kg: float = 0.005
    tip_distance_m: float = TIP_DISTANCE_M

    def instrument_link_inertial(self):
        """Mass (kg), COM z (m) and inertia about the COM (kg m²) of handle + shaft."""
        m_h, m_s = self.handle_mass_kg, self.shaft_mass_kg
        z_h, z_s = self.handle_length_m / 2, self.tip_distance_m / 2
        m = m_h + m_s
        z = (m_h * z_h + m_s * z_s) / m
        I_h = cylinder_inertia(m_h, self.handle_radius_m, self.handle_length_m)
        I_s = cylinder_inertia(m_s, self.shaft_diameter_m / 2, self.tip_distance_m)
        shift = np.diag([1.0, 1.0, 0.0])
        I = I_h + I_s + shift * (m_h * (z_h - z) ** 2 + m_s * (z_s - z) ** 2)
        return m, z, I

    def nominal_mass_com(self):
        """Total mass (kg) and COM (m, in armN_ft_sensor) of all links distal to armN_ft_joint."""
        m_i, z_i, _ = self.instrument_link_inertial()
        m_t = self.tip_mass_kg + self.jaw_mass_kg  # both at the tip (jaw COM on its pivot)
        m = m_i + m_t
        return m, np.array([0.0, 0.0, (m_i * z_i + m_t * self.tip_distance_m) / m])


INSTRUMENTS = {
    1: Instrument(shaft_diameter_m=0.010, shaft_mass_kg=0.080),
    2: Instrument(shaft_diameter_m=0.005, shaft_mass_kg=0.040),
}
COLORS = {1: "0.20 0.35 0.75 1", 2: "0.75 0.35 0.20 1"}


def cylinder_inertia(mass_kg: float, radius_m: float, length_m: float) -> np.ndarray:
    """Inertia (kg m²) of a solid cylinder along z about its centre."""
    ixx = mass_kg * (3 * radius_m**2 + length_m**2) / 12
    return np.diag([ixx, ixx, mass_kg * radius_m**2 / 2])


def _inertial(mass_kg: float, com_z_m: float, I: np.ndarray) -> str:
    return (
        f'    <inertial>\n      <origin xyz="0 0 {com_z_m:.6g}" rpy="0 0 0"/>\n'
        f'      <mass value="{mass_kg:.6g}"/>\n'
        f'      <inertia ixx="{I[0, 0]:.6g}" ixy="0" ixz="0" iyy="{I[1, 1]:.6g}" iyz="0"'
        f' izz="{I[2, 2]:.6g}"/>\n    </inertial>\n'
    )


def _cylinder_visual(radius_m, length_m, z_m, material, rpy="0 0 0", y_m=0.0):
    return (
        f'    <visual>\n      <origin xyz="0 {y_m:.6g} {z_m:.6g}" rpy="{rpy}"/>\n'
        f'      <geometry><cylinder radius="{radius_m:.6g}" length="{length_m:.6g}"/></geometry>\n'
        f'      <material name="{material}"/>\n    </visual>\n'
    )


def _box_visual(size, z_m, material, rpy="0 0 0", y_m=0.0):
    return (
        f'    <visual>\n      <origin xyz="0 {y_m:.6g} {z_m:.6g}" rpy="{rpy}"/>\n'
        f'      <geometry><box size="{size[0]:.6g} {size[1]:.6g} {size[2]:.6g}"/></geometry>\n'
        f'      <material name="{material}"/>\n    </visual>\n'
    )


def _link(name: str, body: str) -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name, kind, parent, child, z_m, axis=None, limit=None) -> str:
    text = (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="0 0 {z_m:.6g}" rpy="0 0 0"/>\n'
    )
    if axis is not None:
        text += f'    <axis xyz="{axis}"/>\n'
    if limit is not None:
        lo, hi, vel, eff = limit
        text += (
            f'    <limit lower="{lo:.6f}" upper="{hi:.6f}" velocity="{vel:g}" effort="{eff:g}"/>\n'
        )
    return text + "  </joint>\n"


def arm_urdf(n: int, like: int | None = None) -> str:
    """URDF text of arm `n` (1-based), with the instrument and colour of arm `like` (default:
    n itself; another arm's lets a study build more arms than the shipped two)."""
    a = f"arm{n}"
    like = n if like is None else like
    tool = INSTRUMENTS[like]
    m_tool, com_tool = tool.nominal_mass_com()
    out = [
        '<?xml version="1.0"?>\n',
        "<!-- GENERATED by spas_description/make_urdf.py; do not edit by hand.\n"
        "     Regenerate with: python -m spas_description.make_urdf\n"
        f"     {a}: PowerCube-like 6-DOF arm, F/T sensor, {tool.shaft_diameter_m * 1000:g} mm"
        f" instrument (mass {m_tool:.4g} kg, COM z {com_tool[2]:.5g} m in {a}_ft_sensor;\n"
        f"     tip {tool.tip_distance_m:g} m from the sensor origin). Gripper joint: 0 open ..."
        f" {GRIPPER_UPPER_RAD:g} rad closed.\n     No collision geometry (by design). -->\n",
        f'<robot name="{a}">\n',
        '  <material name="module"><color rgba="0.55 0.57 0.60 1"/></material>\n',
        '  <material name="tube"><color rgba="0.85 0.85 0.87 1"/></material>\n',
        f'  <material name="{a}_color"><color rgba="{COLORS[like]}"/></material>\n',
        '  <material name="sensor"><color rgba="0.15 0.15 0.15 1"/></material>\n',
        '  <material name="steel"><color rgba="0.70 0.72 0.75 1"/></material>\n',
    ]
    # Arm links with PowerCube-like visuals: a cube module at each joint, tubes between.
    lengths = [j[1] for j in ARM_JOINTS[1:]] + [FLANGE_OFFSET_M]
    names = ["base_link"] + [f"link{i}" for i in range(1, 7)]
    for i, lname in enumerate(names):
        mass, r, length, com_z = ARM_LINKS[lname]
        I = cylinder_inertia(mass, r, length)
        span = ARM_JOINTS[0][1] if i == 0 else lengths[i - 1]
        body = _inertial(mass, com_z, I)
        body += _cylinder_visual(r * 0.8, span, span / 2, "tube")
        if i > 0:
            cube = 2 * r
            body += _box_visual((cube, cube, cube), 0.0, f"{a}_color" if i % 2 else "module")
        else:
            body += _cylinder_visual(0.12, 0.02, 0.01, "module")
        out.append(_link(f"{a}_{lname}", body))
    for i, (suffix, z, axis, lo, hi, vel, eff) in enumerate(ARM_JOINTS):
        parent = f"{a}_{names[i]}"
        out.append(_joint(f"{a}_{suffix}", "revolute", parent, f"{a}_link{i + 1}", z, axis,
                          (lo, hi, vel, eff)))
    # Flange {H} and sensor.
    for lname in ("flange", "ft_sensor"):
        mass, r, length, com_z = ARM_LINKS[lname]
        body = _inertial(mass, com_z, cylinder_inertia(mass, r, length))
        body += _cylinder_visual(r, length, length / 2, "sensor" if lname == "ft_sensor" else
                                 "module")
        out.append(_link(f"{a}_{lname}", body))
    out.append(_joint(f"{a}_flange_joint", "fixed", f"{a}_link6", f"{a}_flange", FLANGE_OFFSET_M))
    out.append(_joint(f"{a}_ft_mount_joint", "fixed", f"{a}_flange", f"{a}_ft_sensor",
                      FT_SENSOR_THICKNESS_M))
    # Instrument: handle + shaft in one rigid link; sensing joint at the sensor origin.
    m_i, z_i, I_i = tool.instrument_link_inertial()
    body = _inertial(m_i, z_i, I_i)
    body += _cylinder_visual(tool.handle_radius_m, tool.handle_length_m,
                             tool.handle_length_m / 2, f"{a}_color")
    body += _cylinder_visual(tool.shaft_diameter_m / 2, tool.tip_distance_m,
                             tool.tip_distance_m / 2, "steel")
    out.append(_link(f"{a}_instrument", body))
    out.append(_joint(f"{a}_ft_joint", "fixed", f"{a}_ft_sensor", f"{a}_instrument", 0.0))
    # Tip {P} (fixed jaw half) and the moving jaw.
    r_s = tool.shaft_diameter_m / 2
    body = _inertial(tool.tip_mass_kg, 0.0, cylinder_inertia(tool.tip_mass_kg, r_s, 0.01))
    body += _box_visual((r_s, r_s, 0.012), 0.006, "steel", y_m=-r_s / 2)
    out.append(_link(f"{a}_tip", body))
    out.append(_joint(f"{a}_tip_joint", "fixed", f"{a}_instrument", f"{a}_tip",
                      tool.tip_distance_m))
    body = _inertial(tool.jaw_mass_kg, 0.0, cylinder_inertia(tool.jaw_mass_kg, r_s, 0.012))
    # At q_g = 0 the jaw is open by GRIPPER_UPPER_RAD; closing turns it about +x onto the axis.
    s, c = math.sin(GRIPPER_UPPER_RAD), math.cos(GRIPPER_UPPER_RAD)
    body += (
        f'    <visual>\n      <origin xyz="0 {0.006 * s + r_s / 2:.6g} {0.006 * c:.6g}"'
        f' rpy="{-GRIPPER_UPPER_RAD:.6g} 0 0"/>\n'
        f'      <geometry><box size="{r_s:.6g} {r_s:.6g} 0.012"/></geometry>\n'
        f'      <material name="steel"/>\n    </visual>\n'
    )
    out.append(_link(f"{a}_jaw", body))
    out.append(_joint(f"{a}_gripper_joint", "revolute", f"{a}_tip", f"{a}_jaw", 0.0, "1 0 0",
                      (0.0, GRIPPER_UPPER_RAD, 2.0, 1.0)))
    out.append("</robot>\n")
    return "".join(out)


def main() -> None:
    URDF_DIR.mkdir(parents=True, exist_ok=True)
    for n in INSTRUMENTS:
        path = URDF_DIR / f"arm{n}.urdf"
        path.write_text(arm_urdf(n))
        m, com = INSTRUMENTS[n].nominal_mass_com()
        print(f"wrote {path} (instrument {m:.4f} kg, COM {com.round(6).tolist()} m)")


if __name__ == "__main__":
    main()
