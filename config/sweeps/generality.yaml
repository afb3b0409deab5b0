# spas-sweep: the exp4 controller, unchanged, over patients and motions: abdominal stiffness
# K_a x rotation axis x rotation duration = 4 x 3 x 3 = 36 runs (seed 1). No per-cell tuning:
# every run has exp4's parameters (config/experiments/exp4.yaml) but for the grid's keys.
# The run is 5.0 s so that the slowest rotation (from 0.5 s, 3 s long) still has 1.5 s of hold.
# Run: spas-sweep config/sweeps/generality.yaml   (docs/sweeps.md)
scenario: exp4
set:
  scenario.duration: 5.0                   # s, simulated
grid:
  scenario.abdomen_stiffness: [200.0, 350.0, 600.0, 1000.0]   # K_a, N/m (eq. 2)
  scenario.motion.axis:                    # world axis through the fulcrum, pi/6 about it
    X: [1.0, 0.0, 0.0]
    Y: [0.0, 1.0, 0.0]
    X+Y: [0.7071067811865476, 0.7071067811865476, 0.0]
  scenario.motion.duration: [1.0, 2.0, 3.0]                    # s
seeds: [1]
layout: composed
heatmap: {metric: peak_sensor, x: scenario.abdomen_stiffness, y: scenario.motion.axis}
output: runs/sweeps/generality
