# wrench_compensator parameters (spas_control/nodes/wrench_compensator.py), one node per arm in
# its namespace: `wrench_compensator --ros-args -r __ns:=/arm1 --params-file <this file>`.
#
# calibration_file: a YAML written by `spas-calibrate-ft -o FILE` (bias, mass_kg,
#   com_sensor_m); a relative path is taken under the package's config/ directory
#   (config/ft_calibration/ holds the results for the simulated arms). Empty: zero bias and the
#   nominal instrument mass/COM of config/platform.yaml (right for the simulator with its
#   sensor bias off).
# mode: lockstep (reliable QoS) or realtime (best effort), as the bridge.
# joint_state_buffer: joint states kept to find the one with a wrench's stamp.
# control_period_s: the bridge's cycle, the bias observer's dt (s).
# friction_axial_coulomb_n, friction_axial_viscous_n_s_per_m, friction_axial_band_m_s: the
#   trocar seal's identified friction along the shaft (spas_control/trocar_friction.py), removed
#   from F_z at the shaft's axial speed. 0, 0: none (default).
# bias_observer: remove the sensor's drift online (spas_control/bias_observer.py): re-zero
#   while every joint is slower than bias_still_speed_rad_s for bias_still_time_s and the
#   residual is below bias_max_force_n / bias_max_torque_nm, with the low-pass time constant
#   bias_time_constant_s. Off (default): the calibrated bias only.
/arm1/wrench_compensator:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm: 1
    calibration_file: ""
    mode: lockstep
    joint_state_buffer: 32
    control_period_s: 0.015
    friction_axial_coulomb_n: 0.0
    friction_axial_viscous_n_s_per_m: 0.0
    friction_axial_band_m_s: 0.001
    bias_observer: false
    bias_time_constant_s: 10.0
    bias_still_speed_rad_s: 0.01
    bias_still_time_s: 0.5
    bias_max_force_n: 0.5
    bias_max_torque_nm: 0.05
/arm2/wrench_compensator:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm: 2
    calibration_file: ""
    mode: lockstep
    joint_state_buffer: 32
    control_period_s: 0.015
    friction_axial_coulomb_n: 0.0
    friction_axial_viscous_n_s_per_m: 0.0
    friction_axial_band_m_s: 0.001
    bias_observer: false
    bias_time_constant_s: 10.0
    bias_still_speed_rad_s: 0.01
    bias_still_time_s: 0.5
    bias_max_force_n: 0.5
    bias_max_torque_nm: 0.05
