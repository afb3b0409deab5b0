# Table III, experiment 4: force feedback ENABLED, Kalman estimation ENABLED (the paper's scheme).
#
# The paper's control experiment (section V.C): start poses H1, H2 (config/platform.yaml: the
# paper's eq. (1) tuples, H2 re-aimed at F), true fulcrum F = (433, 63.4, -415.3) mm, a pi/6
# rotation about the fulcrum's world Y axis in 1.5 s, no tissue, 15 ms control cycle. The rotation
# starts at 0.5 s and ends at 2.0 s; the run holds until 3.5 s (1.5 s of hold, the metrics
# (docs/ARCHITECTURE.md) use the last 0.5 s). Sensor noise on (0.05 N, 0.002 N*m per sample); bias
# zero, because the wrench compensator runs on the nominal instrument mass/COM with zero bias (no
# calibration is given to it). The fulcrum prior is 35 mm off along each start shaft (the paper's
# exp. 1/3 error). Run: spas-launch exp4 [--bag runs]   The other columns: exp1..exp3 (same file,
# other switches).
scenario:
  name: exp4
  description: "Table III exp. 4: force feedback on, Kalman fusion on"
  mode: lockstep
  duration: 3.5                      # s, simulated
  fulcrum: [0.433, 0.0634, -0.4153]  # m, world (paper's F)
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
  pivot: along_shaft                 # the estimate's depth along the shaft sets the pivot, at most
                                     # 0.03 m/s (pivot_rate_max_m_s); sideways only the force loop
                                     # acts (spas_control/force_position.py)
