"""CLI commands of the evaluation side (``run``, ``figures``, ``compare``)."""

from __future__ import annotations

import sys
from pathlib import Path

from .._utils import atomic_path, atomic_write_text
from ..data import SPLITS, PourDataError, load
from ._compare import compare_results
from ._figures import make_figures
from ._harness import run_benchmark
from ._records import job_files, load_records
from ._report import time_breakdown
from ._runfile import ENVS, UsageError, build_config


def _csv(value):
    return [v.strip() for v in value.split(",") if v.strip()]


def _check_data(path) -> None:
    """The ``--data`` file must load as a dataset (found before any work starts)."""
    try:
        load(path)
    except PourDataError as exc:
        raise UsageError(str(exc)) from None
    except Exception as exc:  # a file that is not what its suffix says
        raise UsageError(f"{path}: not a readable dataset ({type(exc).__name__}: {exc})") from None


def _cmd_run(args):
    cfg = build_config(methods=_csv(args.methods) if args.methods else None, sets=args.set, run_file=args.config,
                       splits=_csv(args.splits) if args.splits else None, folds=args.folds, seeds=args.seeds,
                       preset=args.preset, env=args.env, tune=False if args.no_tune else None,
                       device=args.device)
    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if args.data is not None:
        _check_data(args.data)
    out = args.out or f"results/{args.name}"
    Path(out).mkdir(parents=True, exist_ok=True)
    cfg.write(out)
    if args.profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.enable()
    report = run_benchmark(methods=cfg.methods, splits=cfg.splits, fold_mode=cfg.folds, seeds=cfg.seeds,
                           preset=cfg.preset, env=cfg.env, data=args.data, out_dir=out, jobs=args.jobs,
                           backend=args.backend, scheduler=args.scheduler, force=args.force,
                           progress=not args.quiet, method_params=cfg.params, variants=cfg.variants,
                           figures_dir=args.figures, tune=cfg.tune, device=cfg.device)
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


def _finished_records(results):
    if not Path(results).is_dir():
        raise UsageError(f"{results}: no such results directory")
    records, _ = load_records(job_files(results))
    if not records:
        raise UsageError(f"no finished job files in {Path(results) / 'jobs'}")
    return records


def _cmd_figures(args):
    paths = make_figures(_finished_records(args.results), args.out)
    print(f"wrote {len(paths)} figures to {args.out}/")
    return 0


def _cmd_compare(args):
    for d in (args.run, args.reference):
        _finished_records(d)
    c = compare_results(args.run, args.reference)
    print(c.to_markdown())
    if c.missing:
        print(f"missing from {args.run}: " + ", ".join("/".join(map(str, j)) for j in c.missing[:10])
              + (" ..." if len(c.missing) > 10 else ""))
    print(c.summary_line())
    return 0 if c.reproduces else 1


def _cmd_robustness(args):
    from ._robustness import robustness_markdown, run_robustness

    try:
        seeds = [int(x) for x in _csv(args.lab_seeds)]
    except ValueError:
        raise UsageError(f"--lab-seeds: expected comma-separated whole numbers, got {args.lab_seeds!r}") from None
    if len(seeds) < 2:
        raise UsageError("--lab-seeds: at least two lab draws are needed to compare rankings")
    cfg = build_config(methods=_csv(args.methods) if args.methods else None, run_file=args.config,
                       splits=_csv(args.splits) if args.splits else None, folds=args.folds, seeds=args.seeds,
                       tune=False if args.no_tune else None)
    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    cfg.write(args.out)
    metrics = list(dict.fromkeys([args.metric, "w1_ratio", "pour_error_pct"]))
    results = run_robustness(seeds, args.out, metrics=metrics, figures_dir=args.figures, methods=cfg.methods,
                             splits=cfg.splits, fold_mode=cfg.folds, seeds=cfg.seeds, preset=cfg.preset,
                             env=cfg.env, jobs=args.jobs, progress=not args.quiet, tune=cfg.tune,
                             method_params=cfg.params, variants=cfg.variants, device=cfg.device)
    print("\n".join(robustness_markdown(r) for r in results.values()))
    print(f"-> {Path(args.out) / 'robustness.md'}")
    return 0


def add_eval_commands(sub) -> None:
    r = sub.add_parser("run", help="run the benchmark (resumes; see README)",
                       description="Run (or resume) the benchmark: every method x split x fold x seed.")
    r.add_argument("--methods", help="comma-separated method names or run-file variants (default: every built-in)")
    r.add_argument("--splits", help=f"comma-separated, from {', '.join(SPLITS)} (default: all seven)")
    r.add_argument("--folds", default=None,
                   help="default: the paper's held-out elements (cup3, ctn4, beans); all: every runnable choice; "
                        "K: K folds per split, the default one first, the others spread over the elements")
    r.add_argument("--seeds", type=int, default=None,
                   help="seeds of each stochastic method per (split, fold) (default: 3; deterministic methods: 1)")
    r.add_argument("--device", default=None, help="where the LSTMs train: cpu (default, the reference) or cuda")
    r.add_argument("--preset", default=None, help="LSTM training preset: default, paper, smoke (default: default)")
    r.add_argument("--env", choices=ENVS, default=None,
                   help="force in the rollouts: physics (ground truth, default) or frc (the learned network)")
    r.add_argument("--set", action="append", default=[], metavar="METHOD.PARAM=VALUE",
                   help="a method parameter, e.g. dmp.n_basis=30 or lstm.epochs={vel=500} (TOML values; repeatable)")
    r.add_argument("--config", metavar="RUN.toml",
                   help="a run file: methods and named variants with parameters, splits, folds, seeds, preset, "
                        "env, tune (options given here override it); saved as OUT/run.toml")
    r.add_argument("--data", help="dataset PATH (default: the synthetic lab, seed 0)")
    r.add_argument("--out", help="output directory (default: results/<name>)")
    r.add_argument("--name", default="default", help="run name when --out is not given")
    r.add_argument("--jobs", type=int, default=2, help="parallel jobs (processes or Dask workers; default 2)")
    r.add_argument("--backend", choices=("loky", "dask"), default="loky",
                   help="loky: processes on this machine (default); dask: a Dask cluster (see --scheduler)")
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
    rb = sub.add_parser("robustness", help="the same protocol on several lab draws: does the ranking hold?",
                        description="Run the benchmark on synthetic labs drawn with each --lab-seeds seed (into "
                                    "OUT/lab-<seed>, resumable) and report Kendall's tau between the draws' "
                                    "rankings per split, and the orderings that hold on every draw.")
    rb.add_argument("--lab-seeds", default="0,1", help="comma-separated lab seeds (default: 0,1)")
    rb.add_argument("--methods", help="comma-separated methods (default: every built-in)")
    rb.add_argument("--splits", help="comma-separated splits (default: all seven)")
    rb.add_argument("--folds", default=None, help="default, all, or K (as for run)")
    rb.add_argument("--seeds", type=int, default=None, help="seeds of each stochastic method (default: 3)")
    rb.add_argument("--config", metavar="RUN.toml",
                    help="a run file (as for run), e.g. protocols/full.toml; explicit options override it")
    rb.add_argument("--metric", default="w1_ratio",
                    help="the headline metric the methods are ranked by (default: w1_ratio; pour_error_pct is "
                         "always reported beside it)")
    rb.add_argument("--figures", metavar="DIR", help="also draw the rank plots robustness_<metric>.png into DIR")
    rb.add_argument("--jobs", type=int, default=2)
    rb.add_argument("--no-tune", action="store_true")
    rb.add_argument("--quiet", action="store_true")
    rb.add_argument("--out", default="results/robustness", help="output directory (default: results/robustness)")
    rb.set_defaults(func=_cmd_robustness)
    c = sub.add_parser("compare", help="does a run reproduce another? per metric, the largest difference")
    c.add_argument("run", help="the results directory to check")
    c.add_argument("reference", help="the results directory to compare with (e.g. results/default)")
    c.set_defaults(func=_cmd_compare)
