# Fig. 9 (section V.B): a grasp with the tissue detector running. Arm 2 moves its instrument
# down onto the tissue, closes the gripper on it, moves up and releases it while still moving
# up; arm 1 holds still. Depths: a reference is relative to the ESTIMATED fulcrum, so while the
# estimate converges from its 35 mm prior error (first ~0.5 s) arm 2's tip rises from 0.106 m
# to ~0.086 m below the true fulcrum (measured; arm 1's settles ~0.058 m below F). The tissue
# surface is 0.110 m below F (world -z), clear of the start pose (the tip never touches it
# before the first action); the 44 mm insertion from 1.0 s (43 deg off vertical: 32 mm down)
# presses ~8 mm into it (~4 N at 500 N/m, above Table II's F_max = 2 N); arm 1 stays clear.
# Fulcrum prior 35 mm off, Kalman fusion and force feedback on (the paper's scheme); sensor noise
# as in exp1-exp4. Run: spas-launch grasp [--bag runs]; analyse with spas-analyze (Fig. 9).
# spas-tissue-dataset (spas_control/tools/tissue_dataset.py) runs this file with randomised
# depth, stiffness, press depth, speeds, noise and seed for the detector's training data.
scenario:
  name: grasp
  description: "Fig. 9: arm 2 down onto tissue, grasp, up, release while moving up"
  mode: lockstep
  duration: 5.5                      # s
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
  - {time: 1.0, arm: 2, label: down, goal: {insertion_delta: 0.044, duration: 1.2}}
  - {time: 2.5, arm: 2, label: grasp, gripper: 1.0}
  - {time: 2.9, arm: 2, label: up, goal: {insertion_delta: -0.054, duration: 1.4}}
  - {time: 3.6, arm: 2, label: release, gripper: 0.0}
