# Teleoperated palpation (docs/teleoperation.md): the push geometry (push.yaml) with arm 2
# driven by a scripted virtual master (config/teleop/palpate_master.yaml): it approaches the
# tissue, touches it, presses to ~1.5 N and releases twice, and retracts; arm 1 holds still
# (its trajectory generator has no goal). The teleoperation node feeds back the estimated tip
# force (eq. (3) with the tissue force F_P) and the estimator runs gated by the tissue detector
# (Fig. 3 case b while arm 2 touches). Tip ~5 mm above the surface at the start (0.110 m below
# the fulcrum, 500 N/m); presses of 0.15 s: the detector, trained on the scenarios' insertions,
# misses half of a 0.5 s press.
scenario:
  name: teleop_palpate
  description: "arm 2 teleoperated from a scripted master palpates the tissue twice; arm 1 holds"
  mode: lockstep
  duration: 6.0                      # s
  fulcrum: [0.433, 0.0634, -0.4153]  # m, world
  abdomen_stiffness: 350.0           # N/m
  seed: 1
sim:
  control_period_s: 0.015
sensor:
  noise_force_n: 0.05
  noise_torque_nm: 0.002
tissue:
  enabled: true
  depth: 0.110                       # m below the fulcrum
  stiffness: 500.0                   # N/m
detector:
  enabled: true
estimator:
  kalman: true
  prior_error: 0.035                 # m
  lateral_dynamic_noise: true        # the teleop reference aims the shaft through the estimate:
                                     # inertia read as wall deflection would feed back (docs/teleoperation.md)
  tip_force_gate_n: 0.3              # N: a tip the detector calls free but the tip-force solve
                                     # loads is not fused (docs/teleoperation.md)
controller:
  force_feedback: true
teleop:
  arms: [2]
  scripts: {2: teleop/palpate_master.yaml}
  motion_scale: 0.3                  # m of tip per m of stylus
  max_feedback_force_n: 3.0          # N
