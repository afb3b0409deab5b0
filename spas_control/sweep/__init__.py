"""Sweeps and tuning at scale (docs/sweeps.md): many lockstep `spas-launch` runs on
dask.distributed (`spas-sweep`), optuna studies over declared parameters (`spas-tune`).

- `spec`: the sweep spec file, validated, expanded into runs (pure).
- `runs`: one run on a worker: a `spas-launch` subprocess, then `spas-analyze --json`; the cache.
- `summary`: groups of runs, Table III statistics, the exp4 goals, sweep.md and the plots.
- `executor`: the dask client (LocalCluster or a scheduler), progress, Ctrl-C.
- `tuning`: the tuning spec and the optuna study.
"""
