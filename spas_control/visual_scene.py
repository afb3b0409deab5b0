"""The 3D scene of a spas run as plain primitives (`spas_msgs_py.markers.Primitive`): numpy in,
primitives out, no rclpy. The visualizer node only serialises them to `/spas/markers`; a bag's
reader gets the same ones back with `spas_msgs_py.markers.markers_from_msg`.

In (`SceneInputs`, each value with its sample's stamp): per arm the joint angles q (FK by the
platform's `ArmModel`) and, when present, the compensated F/T wrench (`armN_ft_sensor`), the
tip-force estimate (`armN_tip`) and the Table I tissue state; the fused fulcrum estimate with
its 3x3 position covariance; the true fulcrum; the true fulcrum at the start (the simulator puts
the tissue surface `tissue_depth_m` below it, world -z).
Out (`VisualScene.primitives`), namespaces `armN/...` per arm: `links` (line strip through the
joint origins, base to sensor), `joints` (sphere list), `shaft` (cylinder, sensor origin to tip,
the shaft's diameter), `tip` (sphere in its Table I state's colour, `TISSUE_RGBA`),
`abdominal_force` (the compensated force, from the shaft point nearest the fulcrum) and
`tip_force` (from the tip): arrows of `force_scale_m_per_n` (id 0) with a text label in N
(id 1). Global: `port` (translucent disc about world z at the true fulcrum, else the estimate),
`fulcrum/true`, `fulcrum/estimate` (spheres), `fulcrum/covariance` (`covariance_ellipsoid`:
semi-axes `covariance_sigmas`·sqrt of the eigenvalues, along the eigenvectors), `tissue`.
An arrow's direction and anchor use the arm's q of the scene (its stamp: the wrench's own).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from spas_control.params import ranged, validate_ranged_fields
from spas_msgs_py.enums import TissueState
from spas_msgs_py.markers import Primitive
from spas_msgs_py.rotations import matrix_quaternion

TISSUE_RGBA = {TissueState.NT: (0.2, 0.8, 0.2, 1.0), TissueState.NTT: (0.95, 0.85, 0.1, 1.0),
               TissueState.TT: (0.9, 0.1, 0.1, 1.0), TissueState.NNTT: (1.0, 0.55, 0.0, 1.0)}
"""Tip colour per Table I state: NT green, NTT yellow, TT red, NNTT orange."""
UNKNOWN_RGBA = (0.8, 0.8, 0.8, 1.0)  # tip without a tissue state (no detector)
ARM_RGBA = ((0.25, 0.45, 0.85, 1.0), (0.9, 0.5, 0.15, 1.0))  # arm 1 blue, arm 2 orange, ...
SHAFT_RGBA = (0.7, 0.7, 0.72, 1.0)
ABDOMINAL_RGBA = (1.0, 0.85, 0.0, 1.0)
TIP_FORCE_RGBA = (0.0, 0.85, 0.9, 1.0)
TRUE_RGBA = (0.1, 0.75, 0.2, 1.0)
ESTIMATE_RGBA = (0.85, 0.2, 0.85, 1.0)
COVARIANCE_RGBA = (0.85, 0.2, 0.85, 0.3)
PORT_RGBA = (0.95, 0.75, 0.6, 0.35)
TISSUE_SURFACE_RGBA = (0.85, 0.45, 0.45, 0.5)
TEXT_RGBA = (1.0, 1.0, 1.0, 1.0)
ARROW_SHAPE_M = (0.004, 0.008, 0.01)  # shaft diameter, head diameter, head length
MIN_SCALE_M = 1e-5  # no zero-size marker (viewers refuse them): a flat ellipsoid axis
_IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SceneStyle:
    """Sizes and scales of the scene; the visualizer's parameters (`parameter_table`)."""

    force_scale_m_per_n: float = ranged(0.02, 1e-4, 1.0, "m/N", "arrow length per newton")
    min_force_n: float = ranged(0.02, 0.0, 100.0, "N", "no arrow for a smaller force")
    covariance_sigmas: float = ranged(3.0, 0.5, 10.0, "sigma", "the covariance ellipsoid's "
                                      "semi-axes in standard deviations")
    link_width_m: float = ranged(0.03, 1e-3, 0.5, "m", "width of the arm's link strip")
    joint_diameter_m: float = ranged(0.045, 1e-3, 0.5, "m", "diameter of a joint sphere")
    tip_diameter_m: float = ranged(0.012, 1e-3, 0.1, "m", "diameter of the tip sphere")
    fulcrum_diameter_m: float = ranged(0.01, 1e-3, 0.1, "m", "diameter of a fulcrum sphere")
    port_radius_m: float = ranged(0.04, 1e-3, 0.5, "m", "radius of the port disc")
    port_thickness_m: float = ranged(0.01, 1e-4, 0.1, "m", "thickness of the port disc")
    tissue_enabled: bool = ranged(False, None, None, "", "draw the tissue surface (the "
                                  "simulator's tissue.enabled)")
    tissue_depth_m: float = ranged(0.15, 0.0, 1.0, "m", "tissue surface below the true "
                                   "fulcrum at the start, world -z (the simulator's tissue.depth)")
    tissue_half_size_m: float = ranged(0.12, 1e-3, 1.0, "m", "half side of the tissue plate")
    text_height_m: float = ranged(0.015, 1e-3, 0.2, "m", "height of a force label")

    def __post_init__(self):
        validate_ranged_fields(self)

    @classmethod
    def from_mapping(cls, values) -> SceneStyle:
        """The style of the fields present in `values` (a node's parameters)."""
        return cls(**{f.name: values[f.name] for f in fields(cls) if f.name in values})


@dataclass(frozen=True)
class ArmInputs:
    """One arm's latest inputs: q (6 or 7 with the gripper, rad) of stamp `stamp_ns`, and
    when present a wrench (`.wrench` (6,) N and N*m in armN_ft_sensor, `.stamp_ns`), the
    tip-force estimate (the same, armN_tip) and the tissue state (`.state`, `.stamp_ns`)."""

    q: np.ndarray
    stamp_ns: int
    wrench: object = None
    tip_wrench: object = None
    tissue: object = None


@dataclass(frozen=True)
class SceneInputs:
    """Every input of one scene; `arms[i]` is arm i + 1 (None: no joint state yet). estimate:
    `.mean` (3,) m, `.covariance` (3, 3) m², `.stamp_ns`; true_fulcrum and tissue_origin:
    `.vector` (3,) m, `.stamp_ns` (None: not published)."""

    arms: Sequence[ArmInputs | None]
    estimate: object = None
    true_fulcrum: object = None
    tissue_origin: object = None


def covariance_ellipsoid(covariance, sigmas: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, semi_axes_m): the sigmas-σ ellipsoid of a 3x3 covariance (m²), xᵀC⁻¹x = sigmas²:
    R's columns are the eigenvectors (a proper rotation), semi_axes = sigmas·sqrt(λ)."""
    C = np.asarray(covariance, dtype=float)
    lam, R = np.linalg.eigh(0.5 * (C + C.T))
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    return R, sigmas * np.sqrt(np.clip(lam, 0.0, None))


def force_arrow(anchor, force, scale_m_per_n: float) -> tuple[np.ndarray, float]:
    """(points (2, 3): anchor and anchor + scale·force, m; |force| N) of a force arrow."""
    anchor = np.asarray(anchor, dtype=float)
    force = np.asarray(force, dtype=float)
    return np.array([anchor, anchor + scale_m_per_n * force]), float(np.linalg.norm(force))


class VisualScene:
    """The primitives of a scene (module docstring). arms: per arm (ArmModel placed in world,
    shaft diameter m), arm 1 first."""

    def __init__(self, arms: Sequence[tuple], style: SceneStyle | None = None):
        self.style = SceneStyle() if style is None else style
        self.arms = []
        for model, diameter in arms:
            p = model.prefix
            chain = [f"{p}_base_link", *model.joint_names, f"{p}_flange", f"{p}_ft_sensor"]
            self.arms.append((model, float(diameter), chain + [f"{p}_tip"]))

    def primitives(self, inputs: SceneInputs) -> list[Primitive]:
        s, out = self.style, []
        est, true = inputs.estimate, inputs.true_fulcrum
        reference = est.mean if est is not None else None if true is None else true.vector
        for i, arm in enumerate(inputs.arms):
            if arm is not None:
                out.extend(self._arm(i, arm, reference))
        disc = true if true is not None else None if est is None else est
        if disc is not None:
            centre = disc.vector if disc is true else disc.mean
            out.append(Primitive("cylinder", "port", 0, np.array(centre, float), _IDENTITY_Q,
                                 np.array([2 * s.port_radius_m, 2 * s.port_radius_m,
                                           s.port_thickness_m]), np.array(PORT_RGBA),
                                 stamp_ns=disc.stamp_ns))
        d = np.full(3, s.fulcrum_diameter_m)
        if true is not None:
            out.append(Primitive("sphere", "fulcrum/true", 0, np.array(true.vector, float),
                                 _IDENTITY_Q, d, np.array(TRUE_RGBA), stamp_ns=true.stamp_ns))
        if est is not None:
            out.append(Primitive("sphere", "fulcrum/estimate", 0, np.array(est.mean, float),
                                 _IDENTITY_Q, d, np.array(ESTIMATE_RGBA), stamp_ns=est.stamp_ns))
            R, semi = covariance_ellipsoid(est.covariance, s.covariance_sigmas)
            out.append(Primitive("sphere", "fulcrum/covariance", 0, np.array(est.mean, float),
                                 np.array(matrix_quaternion(R)), np.maximum(2 * semi, MIN_SCALE_M),
                                 np.array(COVARIANCE_RGBA), stamp_ns=est.stamp_ns))
        origin = inputs.tissue_origin
        if s.tissue_enabled and origin is not None:
            top = np.array(origin.vector, float) - [0.0, 0.0, s.tissue_depth_m]
            thick = 0.004
            out.append(Primitive("cube", "tissue", 0, top - [0.0, 0.0, thick / 2], _IDENTITY_Q,
                                 np.array([2 * s.tissue_half_size_m, 2 * s.tissue_half_size_m,
                                           thick]), np.array(TISSUE_SURFACE_RGBA),
                                 stamp_ns=origin.stamp_ns))
        return out

    def _arm(self, i: int, arm: ArmInputs, reference) -> list[Primitive]:
        s = self.style
        model, diameter, frames = self.arms[i]
        ns, stamp = f"arm{i + 1}", arm.stamp_ns
        T = model.frame_poses(arm.q, frames)
        chain, p_s, R_s, p_tip = T[:-1, :3, 3], T[-2, :3, 3], T[-2, :3, :3], T[-1, :3, 3]
        rgba = np.array(ARM_RGBA[i % len(ARM_RGBA)])
        length = float(np.linalg.norm(p_tip - p_s))  # the tip is on the sensor's z axis
        tissue = getattr(arm.tissue, "state", None)
        out = [
            Primitive("line_strip", f"{ns}/links", 0, scale=np.array([s.link_width_m, 0, 0]),
                      rgba=rgba, points=chain.copy(), stamp_ns=stamp),
            Primitive("sphere_list", f"{ns}/joints", 0, scale=np.full(3, s.joint_diameter_m),
                      rgba=rgba, points=chain[1:7].copy(), stamp_ns=stamp),
            Primitive("cylinder", f"{ns}/shaft", 0, 0.5 * (p_s + p_tip),
                      np.array(matrix_quaternion(R_s)),
                      np.array([diameter, diameter, length]), np.array(SHAFT_RGBA),
                      stamp_ns=stamp),
            Primitive("sphere", f"{ns}/tip", 0, p_tip.copy(), _IDENTITY_Q,
                      np.full(3, s.tip_diameter_m),
                      np.array(TISSUE_RGBA.get(tissue, UNKNOWN_RGBA)), stamp_ns=stamp),
        ]
        if arm.wrench is not None:
            z = R_s[:, 2]
            depth = 0.0 if reference is None else float(z @ (np.asarray(reference) - p_s))
            anchor = p_s + np.clip(depth, 0.0, length) * z
            out += self._arrow(f"{ns}/abdominal_force", anchor, R_s @ arm.wrench.wrench[:3],
                               arm.wrench.stamp_ns, ABDOMINAL_RGBA)
        if arm.tip_wrench is not None:
            out += self._arrow(f"{ns}/tip_force", p_tip, T[-1, :3, :3] @ arm.tip_wrench.wrench[:3],
                               arm.tip_wrench.stamp_ns, TIP_FORCE_RGBA)
        return out

    def _arrow(self, ns: str, anchor, force, stamp: int, rgba) -> list[Primitive]:
        s = self.style
        points, magnitude = force_arrow(anchor, force, s.force_scale_m_per_n)
        if magnitude < s.min_force_n:
            return []
        return [Primitive("arrow", ns, 0, scale=np.array(ARROW_SHAPE_M), rgba=np.array(rgba),
                          points=points, stamp_ns=stamp),
                Primitive("text", ns, 1, points[1].copy(), _IDENTITY_Q,
                          np.array([0.0, 0.0, s.text_height_m]), np.array(TEXT_RGBA),
                          text=f"{magnitude:.2f} N", stamp_ns=stamp)]


__all__ = ["ArmInputs", "SceneInputs", "SceneStyle", "VisualScene", "covariance_ellipsoid",
           "force_arrow", "TISSUE_RGBA"]
