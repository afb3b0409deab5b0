# exp4_realistic (Table III exp. 4 under the simulator's `realistic` preset, docs/SIMULATOR.md)
# with the estimator that models that world: estimator.model channels (each arm pivots in its
# own channel, the fusion state is the port centre, the channel offsets from the port's
# geometry scenario.port.channel_offsets), a slower random walk of the port centre (the trocar's
# friction drags the port body by mm along each sliding shaft; following that drag with the
# pivot along the shaft feeds the slide back: the hold becomes a limit cycle at Q = 1e-9), and
# in each wrench compensator the online bias observer and the seal's identified axial friction
# removed from F_z (the tissue detector's vertical and still observations).
# `--set estimator.model=paper` is the paper's single-point fusion on the same run. Run: spas-launch exp4_realistic_channels [--bag B]
scenario:
  name: exp4_realistic_channels
  description: "exp4 under the realistic preset, channel-model fusion and bias observer"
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
  prior_error: 0.035                 # m along each start shaft (from each channel)
  model: channels
  Q_m2: 1.0e-11                      # m^2 per cycle (tuned on dev seeds 1, 100, 101)
compensator:
  bias_observer: true
  friction_axial_coulomb_n: 1.0      # the seal's friction as identified (the preset's values)
  friction_axial_viscous_n_s_per_m: 5.0
controller:
  force_feedback: true
  pivot: along_shaft
