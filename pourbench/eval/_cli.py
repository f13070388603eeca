"""CLI commands of the evaluation side (``run``, ``figures``)."""

from __future__ import annotations

import sys
from pathlib import Path

from .._utils import atomic_path, atomic_write_text
from ..data import SPLITS
from ._figures import make_figures
from ._harness import DEFAULT_METHODS, run_benchmark
from ._records import job_files, load_records
from ._report import time_breakdown


def _csv(value):
    return [v.strip() for v in value.split(",") if v.strip()]


def _cmd_run(args):
    methods = _csv(args.methods) if args.methods else list(DEFAULT_METHODS)
    splits = _csv(args.splits) if args.splits else list(SPLITS)
    out = args.out or f"results/{args.name}"
    if args.profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.enable()
    report = run_benchmark(methods=methods, splits=splits, fold_mode=args.folds, seeds=args.seeds,
                           preset=args.preset, env=args.env, data=args.data, out_dir=out, jobs=args.jobs,
                           backend=args.backend, scheduler=args.scheduler, force=args.force,
                           progress=not args.quiet, figures_dir=args.figures, tune=not args.no_tune)
    if args.profile:
        prof.disable()
        stats_path = Path(out) / "profile.txt"
        with atomic_path(stats_path) as tmp, open(tmp, "w") as fh:
            pstats.Stats(prof, stream=fh).sort_stats("cumulative").print_stats(40)

        # jobs skipped as already done report the time they took when they ran
        paths = [d["path"] for d in report.done] + list(report.skipped)
        table = time_breakdown(load_records(paths)[0], report.phases)
        atomic_write_text(Path(out) / "time_breakdown.md", table)
        print(table)
        print(f"cProfile of the parent process (use --jobs 1 to include the jobs' own calls): {stats_path}")
    for note in report.notes:
        print(f"pourbench: note: {note}")
    print(f"\n{len(report.done)} job(s) run, {len(report.skipped)} already done, "
          f"{len(report.failed)} failed, in {report.wall_s:.0f} s -> {out}/report.md")
    if not args.figures:
        print(f"figures: pourbench figures {out} --out DIR")
    if report.corrupt:
        print(f"{len(report.corrupt)} corrupt result file(s) were recomputed")
    if report.failed:
        print("failed jobs:", file=sys.stderr)
        for f in report.failed:
            print(f"  {Path(f['path']).name}: {f['error']}", file=sys.stderr)
        return 1
    return 0


def _cmd_figures(args):
    records, _ = load_records(job_files(args.results))
    if not records:
        print(f"pourbench: error: no finished job files in {Path(args.results) / 'jobs'}", file=sys.stderr)
        return 2
    paths = make_figures(records, args.out)
    print(f"wrote {len(paths)} figures to {args.out}/")
    return 0


def add_eval_commands(sub) -> None:
    r = sub.add_parser("run", help="run the benchmark (resumes; see README)")
    r.add_argument("--methods", help="comma-separated (default: every built-in)")
    r.add_argument("--splits", help="comma-separated (default: all seven)")
    r.add_argument("--folds", choices=("default", "all"), default="default")
    r.add_argument("--seeds", type=int, default=1)
    r.add_argument("--preset", default="default", help="LSTM training preset: default, paper, smoke")
    r.add_argument("--env", choices=("physics", "frc"), default="physics")
    r.add_argument("--data", help="dataset PATH (default: the synthetic lab, seed 0)")
    r.add_argument("--out", help="output directory (default: results/<name>)")
    r.add_argument("--name", default="default", help="run name when --out is not given")
    r.add_argument("--jobs", type=int, default=2, help="parallel jobs (processes or Dask workers)")
    r.add_argument("--backend", choices=("loky", "dask"), default="loky")
    r.add_argument("--scheduler", help="Dask scheduler address (tcp://...); default: a LocalCluster")
    r.add_argument("--force", action="store_true", help="rerun jobs that are already done")
    r.add_argument("--no-tune", action="store_true",
                   help="fit every method with its default (or given) parameters, without the inner validation "
                        "on training elements that chooses them (see README, 'Tuning')")
    r.add_argument("--profile", action="store_true",
                   help="write where the time went (OUT/time_breakdown.md) and a cProfile of the parent "
                        "(OUT/profile.txt)")
    r.add_argument("--figures", metavar="DIR", help="also draw the figures into DIR (the committed ones: paper_figs)")
    r.add_argument("--quiet", action="store_true", help="no progress bars")
    r.set_defaults(func=_cmd_run)
    f = sub.add_parser("figures", help="draw the figures of a results directory")
    f.add_argument("results", help="a results directory (the --out of a run)")
    f.add_argument("--out", default="paper_figs", help="where the figures go (default: paper_figs)")
    f.set_defaults(func=_cmd_figures)
