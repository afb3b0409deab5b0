# Bimanual teleoperation (docs/teleoperation.md): both arms driven at once by two scripted
# virtual masters (config/teleop/bimanual_master1.yaml, bimanual_master2.yaml) in the push
# geometry (push.yaml). The three cases of Fig. 3 all occur: both tips free (the start, the
# end), one touching (arm 2 palpates while arm 1 descends; arm 1 holds its press after arm 2
# released), both touching (arm 2's second press while arm 1 presses). The estimator fuses
# the free arms only (tissue detector on); each master feels its own arm's tip force.
scenario:
  name: teleop_bimanual
  description: "both arms teleoperated from two scripted masters: free/free, one and both touching"
  mode: lockstep
  duration: 7.0                      # s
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
  arms: [1, 2]
  scripts: {1: teleop/bimanual_master1.yaml, 2: teleop/bimanual_master2.yaml}
  motion_scale: 0.3                  # m of tip per m of stylus
  max_feedback_force_n: 3.0          # N
