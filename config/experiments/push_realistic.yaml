# push under the simulator's `realistic` preset (docs/SIMULATOR.md), with the control stack of
# exp4_realistic_channels: estimator.model channels, Q_m2 1e-11, the compensator's bias observer
# and the seal's identified axial friction removed, and the pivot along the shaft (as exp1-exp4):
# with `point` the shaft is driven through the first, uncertain estimate (the 35 mm prior, then
# the first fusion) and the start-up lurch (|q_dot| ~0.5 rad/s in the first 0.1 s, 3.5 N on the
# wall) reads as touching in the first 0.32 s. The tissue-detection figures under the preset
# (docs/SIMULATOR.md, "Tissue detection with friction and drift on") come from this file.
# The actions and the tissue are push.yaml's. Run: spas-launch push_realistic [--bag B]
scenario:
  name: push_realistic
  preset: realistic
  description: "arm 2 presses into the tissue, holds, withdraws; arm 1 free, under the realistic preset"
  mode: lockstep
  duration: 5.0                      # s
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
  model: channels
  Q_m2: 1.0e-11                      # m^2 per cycle (as exp4_realistic_channels)
compensator:
  bias_observer: true
  friction_axial_coulomb_n: 1.0      # the seal's friction as identified (the preset's values)
  friction_axial_viscous_n_s_per_m: 5.0
controller:
  force_feedback: true
  pivot: along_shaft
actions:
  - {time: 1.0, arm: 2, label: press, goal: {insertion_delta: 0.046, duration: 1.2}}
  - {time: 3.0, arm: 2, label: withdraw, goal: {insertion_delta: -0.046, duration: 1.2}}
