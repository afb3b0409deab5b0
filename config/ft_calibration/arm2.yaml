# F/T calibration of arm2 (spas_control.wrench), written by
#   spas-calibrate-ft --arm 2 -o config/ft_calibration/arm2.yaml
bias: [-0.002776769349094863, -0.0033977718939683737, 0.007327191346916056, 1.9354118351343687e-05,
  -0.0002001729197218215, -3.3716918115039744e-05]
mass_kg: 0.2490430334239283
com_sensor_m: [-0.00016523934649824063, 0.00010974982334162822, 0.060105487759707546]
fit: {n_poses: 6, condition_number: 21.36599029203826, rms_force_n: 0.007368722496484015,
  max_force_n: 0.010333182591531686, rms_moment_nm: 0.00020168005192636756, max_moment_nm: 0.000311906973936449}
source: {arm: 2, simulated: true, sim_bias_seed: null, noise: true, seed: 0, samples_per_pose: 60}
