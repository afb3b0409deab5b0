# The drift test of the online bias observer (docs/SIMULATOR.md "The estimator under the
# preset"): exp4_realistic_channels' motion (0.5-2.0 s), then a 120 s hold while every arm's
# F_x bias ramps at a fixed 0.1 N/min. The preset's random drift is off here (its ramps are
# 0.6 N/min at one sigma and its walk 0.2 N in 2 min: they would hide the fixed ramp); every
# other effect of the preset is on. The position loop's gain K_J is halved to 5 1/s: at the
# paper's 10 1/s joint backlash and the seal's friction keep the held shafts hunting in and out
# (a limit cycle of ~0.5 N true abdominal force that a 1.5 s hold hides; docs/SIMULATOR.md).
# `--set compensator.bias_observer=false` is the same hold without the observer.
# Run: spas-launch drift_hold --lockstep --bag B
scenario:
  name: drift_hold
  description: "exp4 motion, then a 120 s hold with a 0.1 N/min bias ramp (bias observer on)"
  preset: realistic
  mode: lockstep
  duration: 122.0                    # s, simulated: 2 s of motion, 120 s of hold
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
  drift:
    random_walk_force_n: 0.0
    random_walk_torque_nm: 0.0
    ramp_force_n_per_s: 0.0
    ramp_torque_nm_per_s: 0.0
    fixed_ramp_force_n_per_s: 0.0016666666666666668   # 0.1 N/min on F_x
tissue:
  enabled: false
estimator:
  kalman: true
  prior_error: 0.035
  model: channels
  Q_m2: 1.0e-11
compensator:
  bias_observer: true
  friction_axial_coulomb_n: 1.0      # the seal's friction as identified (the preset's values)
  friction_axial_viscous_n_s_per_m: 5.0
controller:
  force_feedback: true
  pivot: along_shaft
  K_J: 5.0                           # 1/s (see above)
