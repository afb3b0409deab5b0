# F/T calibration of arm1 (spas_control.wrench), written by
#   spas-calibrate-ft --arm 1 -o config/ft_calibration/arm1.yaml
bias: [0.003402843853829463, -0.003585727382901638, -0.004390807210050775, 0.00016648884203279238,
  -4.256921262808426e-05, 9.019730161087999e-06]
mass_kg: 0.2906189051273872
com_sensor_m: [-7.029131845049293e-05, -8.266645489480523e-06, 0.0722867087760581]
fit: {n_poses: 9, condition_number: 10.83206386402605, rms_force_n: 0.011923117490558195,
  max_force_n: 0.019525149923544576, rms_moment_nm: 0.0003895822874071502, max_moment_nm: 0.000662217498936986}
source: {arm: 1, simulated: true, sim_bias_seed: null, noise: true, seed: 0, samples_per_pose: 60}
