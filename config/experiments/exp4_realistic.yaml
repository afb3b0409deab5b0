# Table III, experiment 4 (config/experiments/exp4.yaml) in a harder, truer world: the simulator
# effects' `realistic` preset (docs/SIMULATOR.md) - a two-channel port body (channels 10 mm off
# the port axis, in foam, the body held by a stiffening, relaxing wall), trocar friction, F/T bias
# drift, one cycle of command delay, joint backlash and a slower joint response - with exp4's
# sensor noise. The estimator and the controller are exp4's, unchanged. Each arm starts with its
# shaft through its own channel; the fulcrum prior is 35 mm off along each start shaft from
# scenario.fulcrum (the port centre), as in exp4.  Run: spas-launch exp4_realistic [--bag runs]
scenario:
  name: exp4_realistic
  description: "Table III exp. 4 (force feedback on, Kalman fusion on) with the realistic preset"
  preset: realistic
  mode: lockstep
  duration: 3.5                      # s, simulated
  fulcrum: [0.433, 0.0634, -0.4153]  # m, world (paper's F): the port centre at rest
  abdomen_stiffness: 350.0           # K_a, N/m (eq. 2)
  seed: 1
  motion:
    axis: [0.0, 1.0, 0.0]            # world Y through the fulcrum
    angle: 0.5235987755982988        # pi/6 rad
    duration: 1.5                    # s
    start: 0.5                       # s
sim:
  control_period_s: 0.015            # 15 ms cycle = 15 physics steps of 1 ms
sensor:
  noise_force_n: 0.05
  noise_torque_nm: 0.002
tissue:
  enabled: false
estimator:
  kalman: true
  prior_error: 0.035                 # m along each start shaft
controller:
  force_feedback: true
  pivot: along_shaft
