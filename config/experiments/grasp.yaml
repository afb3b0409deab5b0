# Fig. 9 (section V.B): a grasp with the tissue detector running. Arm 2 moves its instrument
# down onto the tissue, closes the gripper on it, moves up and releases it while still moving
# up; arm 1 holds still. Depths: a reference is relative to the ESTIMATED fulcrum, so while the
# estimate converges from its 35 mm prior error (first ~0.5 s) arm 2's tip rises from 0.105 m
# to ~0.088 m below the true fulcrum (measured on this file's run; arm 1's settles ~0.057 m
# below F). The tissue surface is 0.095 m below F (world -z): the 20 mm insertion from 1.0 s
# (43 deg off vertical: 14.6 mm down) presses ~8 mm into it (~2.4 N at 300 N/m, above Table
# II's F_max = 2 N); arm 1 stays clear.
# Fulcrum prior 35 mm off, Kalman fusion and force feedback on (the paper's scheme); sensor noise
# as in exp1-exp4. Run: spas-launch grasp [--bag runs]; analyse with spas-analyze (Fig. 9).
scenario:
  name: grasp
  description: "Fig. 9: arm 2 down onto tissue, grasp, up, release while moving up"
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
  depth: 0.095                       # m below the fulcrum
  stiffness: 300.0                   # N/m
detector:
  enabled: true
estimator:
  kalman: true
  prior_error: 0.035                 # m
controller:
  force_feedback: true
actions:
  - {time: 1.0, arm: 2, label: down, goal: {insertion_delta: 0.02, duration: 1.0}}
  - {time: 2.3, arm: 2, label: grasp, gripper: 1.0}
  - {time: 2.7, arm: 2, label: up, goal: {insertion_delta: -0.03, duration: 1.2}}
  - {time: 3.3, arm: 2, label: release, gripper: 0.0}
