"""spas-analyze: the metrics of recorded runs (docs/ARCHITECTURE.md "Metrics"; computed in
spas_control/analysis/metrics.py), as Markdown (Table III with the paper's values beside ours
when the runs are exp1-exp4, then every run, with the teleoperation goals of teleoperated
runs) or as JSON, and Figs. 9 and 10 (and the teleoperation figure) as PNG.

    spas-analyze BAG... [--json] [--plots DIR] [--out DIR] [--scenario FILE] [--hold-start S]
    spas-analyze BAG --video OUT.gif|OUT.mp4 [--speed X] [--fps N] [--video-size WxH]

Each BAG is a rosbag2 directory (the recorder's, or `ros2 bag record -s mcap`'s) or an .mcap file.
`--video` also renders the run's recorded `/spas/markers` (analysis.video) to a GIF or an mp4.
Exit code 0 (also for a bag cut short: read up to the cut, with a warning); 2 when a bag cannot
be read, a scenario file is unusable or a video cannot be made (the message names it).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from spas_control.analysis.video import DEFAULT_FPS, DEFAULT_SIZE_PX

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spas-analyze",
        description="Metrics of recorded spas runs (docs/ARCHITECTURE.md 'Metrics'): "
                    "Table III beside the paper's, per-run tables or JSON, and Figs. 9/10 as "
                    "PNG. A protective stop (docs/SAFETY.md) is named in the run's row; a bag cut "
                    "short is read up to the cut.",
        epilog="The run's scenario comes from the bag (recorder metadata, or scenario.yaml in "
               "the bag directory or its parent) unless --scenario is given. The hold (for RMS "
               "errors) starts when the last goal ends, unless --hold-start is given.")
    parser.add_argument("bags", nargs="+", metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument("--json", action="store_true",
                        help="print JSON ({\"runs\": [...]}, one object per bag; a field "
                             "that does not apply is null) instead of Markdown")
    parser.add_argument("--plots", metavar="DIR",
                        help="write <bag>_fig10.png for every run, <bag>_fig9.png for runs "
                             "with a tissue detector and <bag>_teleop.png for teleoperated "
                             "runs into DIR")
    parser.add_argument("--out", metavar="DIR",
                        help="also write report.md and metrics.json into DIR")
    parser.add_argument("--scenario", metavar="FILE",
                        help="scenario YAML of the runs (overrides the one stored with a bag)")
    parser.add_argument("--hold-start", type=float, metavar="S",
                        help="simulated time (s) at which the hold starts (overrides the goals)")
    parser.add_argument("--verify-mcap", action="store_true",
                        help="only decode every message with rosbags and with the MCAP "
                             "project's mcap_ros2, compare the field values and say so "
                             "(exit 1 on a difference)")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar on stderr while reading several bags or "
                             "rendering a video")
    video = parser.add_argument_group(
        "video", "render the run as the visualizer showed it: the bag's /spas/markers (record "
        "with spas-launch ... --set visualizer.enabled=true --bag DIR), the whole scene and the "
        "port, with sim time, |F| true and sensed per arm, tissue state and the fused fulcrum "
        "error as overlay")
    video.add_argument("--video", metavar="OUT", help="write OUT.gif (Pillow) or OUT.mp4 "
                       "(needs ffmpeg on PATH) of the one BAG given")
    video.add_argument("--speed", type=float, default=1.0, metavar="X",
                       help="playback speed, x real time (simulated s per video s; default 1)")
    video.add_argument("--fps", type=float, default=DEFAULT_FPS, metavar="N",
                       help=f"frames per second of video (default {DEFAULT_FPS:g})")
    video.add_argument("--video-size", type=_size, default=DEFAULT_SIZE_PX, metavar="WxH",
                       help="frame size in pixels (default {}x{})".format(*DEFAULT_SIZE_PX))
    return parser


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH in pixels (e.g. 640x360), got {text!r}"
                                         ) from None
    return w, h


def analyze(paths, scenario=None, hold_start_s=None, progress=None) -> list:
    """RunResults (analysis.metrics) of the bags at `paths`."""
    from spas_control.analysis.bag import read_bags
    from spas_control.analysis.metrics import run_metrics

    return [run_metrics(bag, hold_start_s) for bag in read_bags(paths, scenario, progress)]


def _plot_names(results) -> list[str]:
    """A file stem per run: the bag directory's name (its parent's when it is just "bag", as in
    `--bag <run_dir>/bag`), made unique."""
    names, seen = [], {}
    for r in results:
        name = r.bag.path.name
        if name == "bag" and r.bag.path.parent.name:
            name = r.bag.path.parent.name
        seen[name] = seen.get(name, 0) + 1
        names.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return names


def _verify(paths) -> int:
    from spas_control.analysis.bag import verify_with_mcap

    status = 0
    for p in paths:
        try:
            count, n_topics, problems = verify_with_mcap(p)
        except Exception as exc:  # rosbags' and mcap's reader errors
            print(f"spas-analyze: bag {p}: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if problems:
            status = 1
            print(f"{p}: {len(problems)} topic(s) differ between rosbags and mcap_ros2:")
            for line in problems:
                print(f"  {line}")
        else:
            print(f"{p}: {count} messages on {n_topics} topics: rosbags and mcap_ros2 decode "
                  "the same timestamps and field values")
    return status


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from spas_control.analysis import plots, report

    for p in args.bags:
        if not Path(p).exists():
            print(f"spas-analyze: bag {p}: no such file or directory", file=sys.stderr)
            return EXIT_USAGE
    for flag, where in (("--out", args.out), ("--plots", args.plots)):
        if where is not None and Path(where).exists() and not Path(where).is_dir():
            print(f"spas-analyze: {flag} {where}: exists and is not a directory",
                  file=sys.stderr)
            return EXIT_USAGE
    if args.verify_mcap:
        return _verify(args.bags)
    if args.video is not None:
        from spas_control.analysis.video import VideoError, check_output

        if len(args.bags) != 1:
            print(f"spas-analyze: --video {args.video}: makes one video: give one BAG, not "
                  f"{len(args.bags)}", file=sys.stderr)
            return EXIT_USAGE
        try:
            check_output(args.video, args.fps, args.speed, args.video_size)
        except VideoError as exc:
            print(f"spas-analyze: {exc}", file=sys.stderr)
            return EXIT_USAGE
    try:
        results = analyze(args.bags, args.scenario, args.hold_start,
                          False if args.no_progress else None)
    except (OSError, ValueError) as exc:
        print(f"spas-analyze: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.video is not None:  # the bag has markers, or nothing is printed
        from spas_control.analysis.video import VideoError, marker_scenes

        try:
            marker_scenes(results[0].bag)
        except VideoError as exc:
            print(f"spas-analyze: {exc}", file=sys.stderr)
            return EXIT_USAGE
    for r in results:
        if r.bag.truncated:
            print(f"spas-analyze: warning: {r.bag.path}: {r.bag.truncated}", file=sys.stderr)
        for problem in r.bag.problems:
            print(f"spas-analyze: {r.bag.path}: skipped {problem}", file=sys.stderr)
    text_json = report.to_json(results)
    text_md = report.markdown(results)
    try:
        print(text_json if args.json else text_md, end="\n" if args.json else "", flush=True)
    except BrokenPipeError:  # `spas-analyze ... | head`
        sys.stdout = open(os.devnull, "w")  # nothing more is printed; no error at exit
        return 0
    try:
        if args.out:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            (out / "report.md").write_text(text_md)
            (out / "metrics.json").write_text(text_json + "\n")
            print(f"report: {out / 'report.md'}\nmetrics: {out / 'metrics.json'}",
                  file=sys.stderr)
        if args.plots:
            for r, name in zip(results, _plot_names(results)):
                written = [plots.fig10(r, Path(args.plots) / f"{name}_fig10.png"),
                           plots.fig9(r, Path(args.plots) / f"{name}_fig9.png"),
                           plots.teleop_figure(r, Path(args.plots) / f"{name}_teleop.png")]
                for path in written:
                    if path is not None:
                        print(f"figure: {path}", file=sys.stderr)
    except OSError as exc:
        print(f"spas-analyze: cannot write: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.video is not None:
        return _video(args, results[0].bag)
    return 0


def _video(args, bag) -> int:
    from spas_control.analysis.bag import progress_bar
    from spas_control.analysis.video import VideoError, render_video

    bars = []

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(progress_bar(total, "rendering", "frame"))
        bars[0](done, f"frame {done}/{total}")

    show = not args.no_progress and sys.stderr.isatty()
    try:
        summary = render_video(bag, args.video, fps=args.fps, speed=args.speed,
                               size_px=args.video_size, progress=progress if show else None)
    except (VideoError, OSError, ValueError) as exc:
        print(f"spas-analyze: {exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if bars:
            bars[0](None, "")
    print(f"video: {summary.path} ({summary.frames} frames at {summary.fps:g} fps, "
          f"{summary.sim_s:.2f} s simulated at x{summary.speed:g}, {summary.bytes / 1e6:.2f} MB, "
          f"{summary.wall_s:.1f} s wall)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
