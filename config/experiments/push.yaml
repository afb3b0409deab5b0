# Pushing (the paper's conclusion asks for experiments beyond grasping): arm 2 presses its
# instrument ~10 mm into the tissue and withdraws; arm 1 holds still, so the estimator runs on
# arm 1 alone while arm 2 touches (Fig. 3 case b). Depths as in grasp.yaml: once the estimate
# has converged arm 2's tip rests ~0.086 m below the true fulcrum; a 46 mm insertion from
# 1.0 s (34 mm down) meets the surface 0.110 m below F and presses ~10 mm into it (~5 N
# at 500 N/m). Tissue detector on; fulcrum prior 35 mm off; Kalman fusion and force feedback on.
# spas-tissue-dataset randomises this file's depth, stiffness, press depth, speeds, noise, seed.
scenario:
  name: push
  description: "arm 2 presses into the tissue, holds, withdraws; arm 1 free"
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
controller:
  force_feedback: true
actions:
  - {time: 1.0, arm: 2, label: press, goal: {insertion_delta: 0.046, duration: 1.2}}
  - {time: 3.0, arm: 2, label: withdraw, goal: {insertion_delta: -0.046, duration: 1.2}}
