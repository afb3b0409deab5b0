# spas-sweep: Table III exp. 4 (force feedback and Kalman fusion on) over seeds 1-10.
# Run: spas-sweep config/sweeps/exp4_seeds.yaml [--workers N]   (docs/sweeps.md)
scenario: exp4
seeds: {first: 1, last: 10}
layout: composed          # one process per run: the cheapest
keep: {bags: false}       # metrics, logs and the scenario are kept; the bags are not
output: runs/sweeps/exp4_seeds
