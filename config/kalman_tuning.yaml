# Kalman tuning of the fulcrum estimator, written by spas-tune-kalman (spas_control/
# tools/tune_kalman.py): the estimator's defaults for Q_m2 (random-walk variance per
# cycle, m^2), R_scale (factor on the eq. (3) noise variance along the shaft),
# R_lateral_m2 (variance across the shaft, m^2) and min_lateral_force_n (eq. (3) gate,
# N); spas_control/estimator.py explains each. Chosen by the lowest mean RMS error of
# the fused estimate over the hold on closed-loop simulated training runs (exp4-like,
# static and breathing); `provenance` says how, and what held-out runs showed.
values: {Q_m2: 3.0e-08, R_scale: 1.0, R_lateral_m2: 2.5e-07, min_lateral_force_n: 0.15}
provenance:
  command: 'spas-tune-kalman '
  runs: 'closed loop in-process (scene + compensation + estimator + force_position
    + trapezoid references): exp4-like, prior error 0.035 m, pi/6 about Y in 1.5 s
    from 0.5 s, 4 s, noise 0.05 N / 0.002 N*m; breathing runs the same with 5 mm 0.25
    Hz, 6 s'
  criterion: min mean RMS fused error over the hold (from 2.0 s) over the training
    runs
  search: 'coordinate descent, 2 round(s), from {''Q_m2'': 1e-07, ''R_scale'': 1.0,
    ''R_lateral_m2'': 2.5e-07, ''min_lateral_force_n'': 0.15}'
  grid:
    Q_m2: [1.0e-09, 1.0e-08, 3.0e-08, 1.0e-07, 3.0e-07, 1.0e-06]
    R_scale: [0.5, 1.0, 2.0, 4.0]
    R_lateral_m2: [6.25e-08, 2.5e-07, 1.0e-06, 4.0e-06]
    min_lateral_force_n: [0.1, 0.15, 0.25, 0.5]
  train_seeds:
    static: [101, 102, 103, 104]
    breathing: [101, 102]
  train_score_mm: 0.557
  test_seeds:
    static: [201, 202, 203, 204]
    breathing: [201, 202]
  test_static:
    end_mm: {mean: 0.673, worst: 0.877}
    rms_hold_mm: {mean: 0.811, worst: 0.937}
    peak_true_force_n_worst: 0.763
    steady_true_force_n_worst: 0.081
  test_breathing:
    end_mm: {mean: 0.818, worst: 0.889}
    rms_hold_mm: {mean: 0.709, worst: 0.725}
    peak_true_force_n_worst: 0.798
    steady_true_force_n_worst: 0.325
  test_static_K_a_200:
    end_mm: {mean: 0.804, worst: 1.465}
    rms_hold_mm: {mean: 0.973, worst: 1.223}
    peak_true_force_n_worst: 0.676
    steady_true_force_n_worst: 0.077
  test_static_K_a_1000:
    end_mm: {mean: 0.53, worst: 0.602}
    rms_hold_mm: {mean: 0.654, worst: 0.772}
    peak_true_force_n_worst: 1.139
    steady_true_force_n_worst: 0.06
