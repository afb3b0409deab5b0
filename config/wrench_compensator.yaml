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
/arm1/wrench_compensator:
  ros__parameters:
    arm: 1
    calibration_file: ""
    mode: lockstep
    joint_state_buffer: 32
/arm2/wrench_compensator:
  ros__parameters:
    arm: 2
    calibration_file: ""
    mode: lockstep
    joint_state_buffer: 32
