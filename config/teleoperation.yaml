# teleoperation parameters (spas_control/nodes/teleoperation.py), one node per teleoperated arm
# in its namespace, instead of that arm's trajectory_generator:
#   teleoperation --ros-args -r __ns:=/arm2 --params-file <this file>
# Ranges and units: the node's ParamSpec list; the mapping and the feedback filter:
# spas_control/teleoperation.py; the tip-force solver: spas_control/tip_force.py.
#
# master: the /masterN device driving this arm (0: N = the arm's index).
# mode: lockstep | realtime, as the bridge. wait_for_estimate: lockstep, wait for
#   /fulcrum/estimate(t_k). wait_for_master: lockstep, wait for the master's pose (and buttons)
#   of t_k (a virtual master, spas-teleop, answers every /clock); false: the newest sample.
# stale_cycles: a master sample older than this holds the arm (realtime: wall time).
# clutch_source: buttons (/masterN/buttons, sensor_msgs/Joy, button clutch_button; stamped, so
#   lockstep runs repeat exactly) or clutch (/masterN/clutch, std_msgs/Bool, latest value).
# fulcrum_prior_m: the fulcrum before any estimate (the launcher: the estimator's prior).
# Mapping: motion_scale (tip m per stylus m), device_to_world_rpy_rad (device base frame in
#   world, URDF rpy), port_axis_world (into the body), insertion_min_m/insertion_max_m (tip depth
#   beyond the fulcrum), max_cone_angle_rad (about the port axis), max_tip_speed_m_s,
#   max_master_step_m (a larger stylus step in one cycle is a rejected jump), follow_roll,
#   stylus_roll_axis, max_roll_speed_rad_s, max_master_step_rad.
# Feedback: force_scale (N per N), feedback_cutoff_hz, max_feedback_force_n,
#   max_feedback_rate_n_s. Tip-force solver: sigma_force_n, sigma_moment_nm (the sensor noise of
#   config/experiments/*.yaml), min_lever_m; tip_force_cutoff_hz: low-pass of the published
#   estimate (the feedback takes the unfiltered one through its own filter).
/**/teleoperation:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    master: 0
    mode: lockstep
    control_period_s: 0.015
    wait_for_estimate: true
    wait_for_master: true
    stale_cycles: 3
    clutch_source: buttons
    clutch_button: 0
    fulcrum_prior_m: [0.433, 0.0634, -0.4153]
    channel_offset_m: [0.0, 0.0, 0.0]
    motion_scale: 0.3
    device_to_world_rpy_rad: [0.0, 0.0, 0.0]
    port_axis_world: [0.0, 0.0, -1.0]
    insertion_min_m: 0.03
    insertion_max_m: 0.25
    max_cone_angle_rad: 0.7853981633974483
    max_tip_speed_m_s: 0.05
    max_master_step_m: 0.01
    follow_roll: false
    stylus_roll_axis: [0.0, 0.0, 1.0]
    max_roll_speed_rad_s: 1.0
    max_master_step_rad: 0.3
    force_scale: 1.0
    feedback_cutoff_hz: 5.0
    max_feedback_force_n: 3.0
    max_feedback_rate_n_s: 30.0
    sigma_force_n: 0.05
    sigma_moment_nm: 0.002
    tip_force_cutoff_hz: 10.0
    min_lever_m: 0.005
    diagnostics_period_s: 0.5
/arm1/teleoperation:
  ros__parameters:
    arm: 1
/arm2/teleoperation:
  ros__parameters:
    arm: 2
