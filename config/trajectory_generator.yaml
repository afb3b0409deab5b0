# trajectory_generator parameters (spas_control/nodes/trajectory_generator.py), one node per arm
# in its namespace: `trajectory_generator --ros-args -r __ns:=/arm1 --params-file <this file>`.
#
# Limits of a move about the fulcrum (spas_control.trajectory.MotionLimits): rotation speed and
#   acceleration (rad/s, rad/s^2), insertion speed and acceleration (m/s, m/s^2). These reach
#   pi/6 in 0.86 s, so the paper's pi/6 in 1.5 s and any pi/6 move of 1-3 s are feasible.
# max_cone_angle_rad: a goal's shaft may not leave this cone about the port axis (world -z);
#   H1 starts 57 deg off it and a pi/6 tilt away reaches 87 deg, hence 1.55 rad (88.8 deg).
# insertion_min_m / insertion_max_m: the tip's depth beyond the fulcrum a goal may ask for.
# fulcrum_prior_m: the point the controller starts pivoting about (the launcher sets it from the
#   estimator's prior, spas_control.estimator.start_pivots); the start insertion is measured
#   from it. Default: the paper's F.
# goal_orientation: full (a goal point's rotation is the sensor frame's target, roll included)
#   or shaft (only its z counts; the roll is carried over by the minimal tilt).
/**/trajectory_generator:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    mode: lockstep
    angular_velocity_rad_s: 1.0
    angular_acceleration_rad_s2: 3.0
    insertion_velocity_m_s: 0.05
    insertion_acceleration_m_s2: 0.2
    max_cone_angle_rad: 1.55
    insertion_min_m: 0.03
    insertion_max_m: 0.25
    fulcrum_prior_m: [0.433, 0.0634, -0.4153]
    goal_orientation: full
/arm1/trajectory_generator:
  ros__parameters:
    arm: 1
/arm2/trajectory_generator:
  ros__parameters:
    arm: 2
