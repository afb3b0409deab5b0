# spas-tune: the fuzzy gain tuner of the force_position_controller (Fig. 6; the controller's
# ParamSpecs in spas_control/force_position.py, ControllerParams) on exp4, against a weighted
# sum of Table III metrics, then held out on other seeds and other abdominal stiffnesses.
# Run: spas-tune config/sweeps/tune_fuzzy.yaml [--workers N] [--trials N]   (docs/sweeps.md)
scenario: exp4
parameters:                     # range: the declared one unless narrowed (inside it)
  controller.g_moderate_m_per_n_s: {low: 0.0005, high: 0.01, log: true}  # declared [0, 0.1]
  controller.g_high_m_per_n_s: {low: 0.01, high: 0.05, log: true}        # >= g_moderate
  controller.F_medium_n: {low: 0.2, high: 1.5}                           # F_small < it < F_large
  controller.F_large_n: {low: 1.6, high: 6.0}
  controller.trend_n_per_s: {low: 0.5, high: 8.0, log: true}             # declared [1e-3, 1000]
objective:                      # J per run: N + N + mm/10, averaged over the training runs
  peak_sensor: 1.0
  steady_sensor: 2.0
  error_end: 0.1
train:
  grid: {scenario.abdomen_stiffness: [350.0, 600.0]}   # K_a, N/m
  seeds: [101]
heldout:                        # other seeds AND other stiffnesses than training
  grid: {scenario.abdomen_stiffness: [250.0, 800.0]}
  seeds: [201, 202]
trials: 10                      # trial 0 = the shipped defaults
sampler_seed: 0
layout: composed
output: runs/tune/tune_fuzzy
