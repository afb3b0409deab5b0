# fulcrum_estimator parameters (spas_control/nodes/fulcrum_estimator.py): one node for all arms,
# `fulcrum_estimator --ros-args --params-file <this file>`. The math and the meaning of each
# value: spas_control/estimator.py.
#
# kalman: Kalman measurement fusion (eqs. 6-7); false = Table III "Kalman estimation disabled",
#   each arm pivots about its own latest raw measurement.
# use_tissue_state: gate each arm by /armN/tissue/state (and wait for it every sample).
# fulcrum_prior_m: the prior fulcrum (where the fusion starts; e.g. the registered port), with
#   the uncertainty P0 = max(prior_error_m^2, R_floor_m2)*I; start_pivots_m: where each arm
#   pivots before its first measurement without Kalman (3 numbers per arm, or 3 for all). There
#   is no true fulcrum here: spas-launch derives both from a scenario (scenario.fulcrum moved by
#   estimator.prior_error along each start shaft axis, + into the body; x0 their mean).
# sensor_noise_force_n / sensor_noise_torque_nm: the F/T noise the measurement covariance R is
#   built from (the simulated sensor's: scenario sensor.noise_force_n / noise_torque_nm).
# abdomen_stiffness_n_m: the nominal K_a of eq. (2) the fused points are corrected with (the
#   shaft sits F_lat/K_a off the fulcrum); a fixed nominal value, NOT the scenario's K_a.
# measurement_min_lateral_force_n: the gate of the published /armN/fulcrum/measurement (and of
#   the pivots without Kalman); the fusion's own gate is the tuned min_lateral_force_n.
# model: paper (one fulcrum shared by all arms, the paper's eqs. 6-7) or channels (each arm
#   pivots in its own channel of a port centred at the fused point: arm i's measurement enters
#   minus channel_offsets_m[i], 3 per arm, m, world; /fulcrum/estimate is the port centre).
# tip_force_gate_n: a second touching cue (kalman): an arm whose compensated wrench, split into
#   the wall's force and a tip force about its current pivot (spas_control/tip_force.py), puts
#   more than this (N) on the tip is neither published nor fused; 0.0 = off (the detector only).
#   tip_force_gate_after_s: armed this long after the first sample (s): about the prior's pivot
#   the wall's force reads as a tip force.
# lateral_dynamic_noise: add (sigma_F,dyn / K_a)^2 to the variance across the shaft (sigma_F,dyn:
#   the instrument's un-compensated inertial force m*|a_COM|): the F_lat/K_a wall correction
#   then does not take an accelerating shaft's inertia for the wall's deflection. false = R as
#   in the paper's tuning (Table III).
# Q_m2, R_scale, R_lateral_m2, min_lateral_force_n are NOT set here: their defaults come from
#   config/kalman_tuning.yaml (spas-tune-kalman). Set them only to override the tuning.
fulcrum_estimator:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm_count: 2
    mode: lockstep
    kalman: true
    use_tissue_state: false
    fulcrum_prior_m: [0.433, 0.0634, -0.4153]
    start_pivots_m: [0.433, 0.0634, -0.4153]
    prior_error_m: 0.035
    sensor_noise_force_n: 0.05
    sensor_noise_torque_nm: 0.002
    model: paper
    channel_offsets_m: [0.0, 0.0, 0.0]
    max_distance_m: 0.3
    abdomen_stiffness_n_m: 350.0
    measurement_min_lateral_force_n: 0.5
    R_floor_m2: 1.0e-08
    tip_force_gate_n: 0.0
    tip_force_gate_after_s: 0.3
    lateral_dynamic_noise: false
    control_period_s: 0.015
    stale_cycles: 3
    buffer_cycles: 10
