# free_motion under the simulator's `realistic` preset (docs/SIMULATOR.md), with the control stack of
# exp4_realistic_channels: estimator.model channels, Q_m2 1e-11, the compensator's bias observer
# and the seal's identified axial friction removed, and the pivot along the shaft (as exp1-exp4):
# with `point` the shaft is driven through the first, uncertain estimate (the 35 mm prior, then
# the first fusion) and the start-up lurch (|q_dot| ~0.5 rad/s in the first 0.1 s, 3.5 N on the
# wall) reads as touching in the first 0.32 s. The tissue-detection figures under the preset
# (docs/SIMULATOR.md, "Tissue detection with friction and drift on") come from this file.
# The actions and the tissue are free_motion.yaml's. Run: spas-launch free_motion_realistic [--bag B]
scenario:
  name: free_motion_realistic
  preset: realistic
  description: "lateral and in/out moves of both instruments, no tissue contact, under the realistic preset"
  mode: lockstep
  duration: 6.5                      # s
  fulcrum: [0.433, 0.0634, -0.4153]  # m, world
  abdomen_stiffness: 350.0           # N/m
  seed: 1
sim:
  control_period_s: 0.015
sensor:
  noise_force_n: 0.05
  noise_torque_nm: 0.002
tissue:
  enabled: false
detector:
  enabled: true                      # the goal: no false touching in free motion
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
  - {time: 0.5, arm: all, label: lateral +X, goal: {axis: [1.0, 0.0, 0.0], angle: 0.2, duration: 1.0}}
  - {time: 1.7, arm: all, label: lateral -X, goal: {axis: [1.0, 0.0, 0.0], angle: -0.2, duration: 1.0}}
  - {time: 2.9, arm: all, label: in, goal: {insertion_delta: 0.02, duration: 0.8}}
  - {time: 3.9, arm: all, label: out, goal: {insertion_delta: -0.02, duration: 0.8}}
  - {time: 4.9, arm: all, label: lateral +Y, goal: {axis: [0.0, 1.0, 0.0], angle: 0.2, duration: 1.0}}
