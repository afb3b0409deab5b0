"""The two fusion models side by side (docs/SIMULATOR.md "The estimator under the preset"): for
each arm, the point it pivots about under `estimator.model: channels` and under `paper`, against
its channel's true pivot `/sim/armN/channel_pivot`, from two recorded runs of the same scenario.

In: two bags (channels, paper) with the simulator's port body on. Out: a PNG, one column per arm:
the three world components of each pivot minus the true channel pivot at the start (mm, so the
channel's own motion shows as the truth's curve), and the distance of each pivot from the true
one (mm, `metrics.arm_pivot_series`, the metric `pivot_error_mm`).

    python -m spas_control.analysis.pivot_figure BAG_CHANNELS BAG_PAPER OUT.png
"""

from __future__ import annotations

import sys
from pathlib import Path

from spas_control.analysis import metrics
from spas_control.analysis.bag import read_bag
from spas_msgs_py import topics


def pivot_figure(bag_channels, bag_paper, out_png) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bags = {"channels": read_bag(bag_channels), "paper": read_bag(bag_paper)}
    arms = bags["channels"].arms
    fig, axes = plt.subplots(4, len(arms), figsize=(6 * len(arms), 10), sharex=True,
                             squeeze=False)
    colours = {"channels": "tab:blue", "paper": "tab:red"}
    for j, n in enumerate(arms):
        truth = bags["channels"].get(topics.sim_channel_pivot(n))
        if truth is None:
            raise ValueError(f"{bag_channels}: no {topics.sim_channel_pivot(n)} (port body off)")
        t0 = bags["channels"].get(topics.CLOCK).stamp_ns[0]
        ref = truth.values["point"][0]
        for k, axis in enumerate("xyz"):
            ax = axes[k, j]
            ax.plot((truth.stamp_ns - t0) / 1e9, 1e3 * (truth.values["point"][:, k] - ref[k]),
                    "k", lw=2, label="true channel pivot")
            for name, bag in bags.items():
                series = metrics.arm_pivot_series(bag, n)
                if series is not None:
                    ax.plot((series[0] - t0) / 1e9, 1e3 * (series[1][:, k] - ref[k]),
                            color=colours[name], label=f"pivot, {name}")
            ax.set_ylabel(f"{axis} − start, mm")
            ax.set_ylim(-40, 40)
            ax.grid(True, alpha=0.3)
        ax = axes[3, j]
        for name, bag in bags.items():
            series = metrics.arm_pivot_series(bag, n)
            t, e = metrics.estimate_error_m(truth.stamp_ns, truth.values["point"], *series)
            ax.plot((t - t0) / 1e9, 1e3 * e, color=colours[name], label=name)
        ax.set_ylabel("|pivot − true|, mm")
        ax.set_xlabel("t, s")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        axes[0, j].set_title(f"arm {n}")
    axes[0, 0].legend(fontsize=8)
    axes[3, 0].legend(fontsize=8)
    fig.suptitle("Each arm's pivot under the two fusion models against its channel's true pivot")
    fig.tight_layout()
    out = Path(out_png)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 3:
        print("usage: python -m spas_control.analysis.pivot_figure BAG_CHANNELS BAG_PAPER OUT.png",
              file=sys.stderr)
        return 2
    print(pivot_figure(*argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
