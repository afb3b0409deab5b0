# Kalman tuning of the fulcrum estimator, written by spas-tune-kalman (spas_control/
# tools/tune_kalman.py): the estimator's defaults for Q_m2 (random-walk variance per
# cycle, m^2), R_scale (factor on the eq. (3) noise variance along the shaft),
# R_lateral_m2 (variance across the shaft, m^2) and min_lateral_force_n (eq. (3) gate,
# N); spas_control/estimator.py explains each. Chosen by the lowest mean RMS error of
# the fused estimate over the hold on closed-loop simulated training runs (exp4-like,
# static and breathing); `provenance` says how, and what held-out runs showed.
values: {Q_m2: 1.0e-07, R_scale: 4.0, R_lateral_m2: 6.25e-08, min_lateral_force_n: 0.35}
provenance:
  command: spas-tune-kalman (run with -o to a scratch file, then copied here)
  runs: 'closed loop in-process (scene + compensation + estimator + force_position
    + trapezoid references): exp4-like, prior error 0.035 m, pi/6 about Y in 1.5 s
    from 0.5 s, 4 s, noise 0.05 N / 0.002 N*m; breathing runs the same with 5 mm 0.25
    Hz, 6 s'
  criterion: min mean RMS fused error over the hold (from 2.0 s) over the training
    runs
  search: 'coordinate descent, 2 round(s), from {''Q_m2'': 1e-07, ''R_scale'': 1.0,
    ''R_lateral_m2'': 2.5e-07, ''min_lateral_force_n'': 0.25}'
  grid:
    Q_m2: [1.0e-09, 1.0e-08, 3.0e-08, 1.0e-07, 3.0e-07, 1.0e-06]
    R_scale: [0.5, 1.0, 2.0, 4.0]
    R_lateral_m2: [6.25e-08, 2.5e-07, 1.0e-06, 4.0e-06]
    min_lateral_force_n: [0.25, 0.35, 0.5]
  train_seeds:
    static: [101, 102, 103, 104]
    breathing: [101, 102]
  train_score_mm: 0.463
  test_seeds:
    static: [201, 202, 203, 204]
    breathing: [201, 202]
  test_static:
    end_mm: {mean: 0.331, worst: 0.401}
    rms_hold_mm: {mean: 0.348, worst: 0.404}
    peak_true_force_n_worst: 0.918
    steady_true_force_n_worst: 0.135
  test_breathing:
    end_mm: {mean: 0.638, worst: 0.756}
    rms_hold_mm: {mean: 0.734, worst: 0.75}
    peak_true_force_n_worst: 0.941
    steady_true_force_n_worst: 0.342
  test_static_K_a_200:
    end_mm: {mean: 1.009, worst: 1.158}
    rms_hold_mm: {mean: 1.126, worst: 1.223}
    peak_true_force_n_worst: 0.774
    steady_true_force_n_worst: 0.197
  test_static_K_a_1000:
    end_mm: {mean: 0.307, worst: 0.343}
    rms_hold_mm: {mean: 0.307, worst: 0.343}
    peak_true_force_n_worst: 1.137
    steady_true_force_n_worst: 0.063
