# force_position_controller parameters (spas_control/nodes/force_position_controller.py), one
# node per arm in its namespace:
#   force_position_controller --ros-args -r __ns:=/arm1 --params-file <this file>
# The launcher (spas-launch) writes its own file per run from the scenario; this one is for
# running the node by hand. Ranges and units: the node's ParamSpec list (`ros2 param describe`)
# and spas_control/force_position.py (ControllerParams: the law's parameters, same names).
#
# mode: lockstep | realtime, as the bridge. control_period_s: the bridge's cycle (dt of the law).
# wait_for_estimate: lockstep, wait for /fulcrum/estimate(t_k) (false: no estimator running).
# use_tissue_state: wait for tissue/state(t_k) and freeze the force loop while touching.
# kalman: pivot about /fulcrum/estimate; false (Table III "Kalman estimation disabled"): about
#   the arm's own latest /armN/fulcrum/measurement.
# pivot: point (the shaft is driven through the estimate) or along_shaft (the estimate's depth
#   along the shaft sets the pivot, followed at most at pivot_rate_max_m_s; lateral correction
#   by the force loop only; Table III's exp1-4 use it): spas_control/force_position.py, "Which
#   point the caller passes as p̂_F".
# fulcrum_prior_m: the pivot before any estimate (m, world); give the trajectory generator the
#   same point (spas_control.estimator.start_pivots).
# channel_offset_m: kalman, the pivot is /fulcrum/estimate plus this offset (m, world): the
#   arm's channel offset with the estimator's model channels, 0 with paper.
# stale_cycles: realtime, sensor input older than this many cycles -> zero command.
# force_feedback: Table III's "force feedback" column. K_J: position-loop gain, 1/s (Fig. 6).
/arm1/force_position_controller:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm: 1
    mode: lockstep
    control_period_s: 0.015
    wait_for_estimate: true
    use_tissue_state: false
    kalman: true
    pivot: point
    fulcrum_prior_m: [0.433, 0.0634, -0.4153]
    channel_offset_m: [0.0, 0.0, 0.0]
    stale_cycles: 3
    diagnostics_period_s: 0.5
    K_J: 10.0
    force_feedback: true
    feed_forward: true
    dls_sigma_threshold: 0.02
    dls_lambda_max: 0.02
    delta_P_max_m: 0.04
    F_small_n: 0.1
    F_medium_n: 0.5
    F_large_n: 3.0
    trend_n_per_s: 2.0
    trend_filter_s: 0.1
    g_small_m_per_n_s: 0.0
    g_moderate_m_per_n_s: 0.004
    g_high_m_per_n_s: 0.01
    pivot_rate_max_m_s: 0.03
    dt_max_s: 0.1
/arm2/force_position_controller:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm: 2
    mode: lockstep
    control_period_s: 0.015
    wait_for_estimate: true
    use_tissue_state: false
    kalman: true
    pivot: point
    fulcrum_prior_m: [0.433, 0.0634, -0.4153]
    channel_offset_m: [0.0, 0.0, 0.0]
    stale_cycles: 3
    diagnostics_period_s: 0.5
    K_J: 10.0
    force_feedback: true
    feed_forward: true
    dls_sigma_threshold: 0.02
    dls_lambda_max: 0.02
    delta_P_max_m: 0.04
    F_small_n: 0.1
    F_medium_n: 0.5
    F_large_n: 3.0
    trend_n_per_s: 2.0
    trend_filter_s: 0.1
    g_small_m_per_n_s: 0.0
    g_moderate_m_per_n_s: 0.004
    g_high_m_per_n_s: 0.01
    pivot_rate_max_m_s: 0.03
    dt_max_s: 0.1
