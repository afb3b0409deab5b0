# Free motion: lateral moves (rotations about the fulcrum, about world X and Y) and in/out moves
# (insertion) of both instruments, with the abdominal forces a 35 mm prior error causes and no
# tissue contact (tissue off). The estimate has to converge while the instruments move; the
# force feedback keeps the lateral force low. Both arms move together (one goal for "all").
scenario:
  name: free_motion
  description: "lateral and in/out moves of both instruments, no tissue contact"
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
estimator:
  kalman: true
  prior_error: 0.035                 # m
controller:
  force_feedback: true
actions:
  - {time: 0.5, arm: all, label: lateral +X, goal: {axis: [1.0, 0.0, 0.0], angle: 0.2, duration: 1.0}}
  - {time: 1.7, arm: all, label: lateral -X, goal: {axis: [1.0, 0.0, 0.0], angle: -0.2, duration: 1.0}}
  - {time: 2.9, arm: all, label: in, goal: {insertion_delta: 0.02, duration: 0.8}}
  - {time: 3.9, arm: all, label: out, goal: {insertion_delta: -0.02, duration: 0.8}}
  - {time: 4.9, arm: all, label: lateral +Y, goal: {axis: [0.0, 1.0, 0.0], angle: 0.2, duration: 1.0}}
