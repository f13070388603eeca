"""CLI commands of the evaluation side (``run``, ``figures``, ``compare``, ``robustness``).

No command writes into a committed folder by default: ``run`` writes into
``results/local/<name>``, ``figures`` into ``RESULTS/figures``, ``robustness`` into
``results/local/robustness``; the make targets that regenerate committed results name
them explicitly (``results/README.md``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from .._manifest import claim
from .._utils import atomic_path, atomic_write_text
from ..data import DEFAULT_FOLDS, SPLITS
from ._checks import Interrupted, at_least, name_list, note, writable_dir
from ..eval import (UsageError, against_config, build_config, compare_results, job_files, load_comparison,
                    load_records, make_figures, run_benchmark)
from ..eval.harness._run import DEFAULT_OUT
from ..eval.harness._runconfig import ENVS
from ..eval.records._records import INVALID_MARK, label_by_config
from ..eval.report._report import time_breakdown


def _cmd_run(args):
    options = dict(sets=args.set, splits=name_list(args.splits, "--splits"), folds=args.folds, seeds=args.seeds,
                   preset=args.preset, env=args.env, tune=False if args.no_tune else None, device=args.device,
                   lab_seed=args.lab_seed, data=args.data, limits=args.limit,
                   reference=False if args.no_reference else None)
    if args.against:
        if args.config:
            raise UsageError("--against takes the protocol from the reference's run.toml: leave --config out")
        writable_dir(args.against, "--against")
        cfg = against_config(args.against, name_list(args.methods, "--methods"), **options)
    else:
        cfg = build_config(methods=name_list(args.methods, "--methods"), run_file=args.config, **options)
    at_least(args.jobs, 1, "--jobs")
    if args.job_timeout is not None and not args.job_timeout > 0:
        raise UsageError(f"--job-timeout must be a positive number of seconds, got {args.job_timeout:g}")
    out = str(writable_dir(args.out or DEFAULT_OUT.parent / args.name, "--out"))
    if args.figures:
        writable_dir(args.figures, "--figures")
    if args.profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.enable()
    try:
        report = run_benchmark(cfg, out_dir=out, jobs=args.jobs, backend=args.backend,
                               scheduler=args.scheduler, force=args.force, progress=not args.quiet,
                               figures_dir=args.figures, reuse=tuple(args.reuse), job_timeout=args.job_timeout,
                               against=args.against)
    except KeyboardInterrupt:
        n = len(load_records(job_files(out))[0]) if Path(out).is_dir() else 0
        raise Interrupted(f"{n} finished job(s) are kept in {out}; run again to resume") from None
    if args.profile:
        prof.disable()
        stats_path = claim(Path(out) / "profile.txt")
        with atomic_path(stats_path) as tmp, open(tmp, "w") as fh:
            pstats.Stats(prof, stream=fh).sort_stats("cumulative").print_stats(40)

        # jobs skipped as already done report the time they took when they ran
        paths = report.record_paths()
        table = time_breakdown(load_records(paths)[0], report.phases)
        atomic_write_text(claim(Path(out) / "time_breakdown.md"), table)
        print(table)
        print(f"cProfile of the parent process (use --jobs 1 to include the jobs' own calls): {stats_path}")
    for text in report.notes:
        note(text)
    reused = f", {len(report.reused)} taken from {', '.join(args.reuse)}" if report.reused else ""
    if report.taken:
        reused += f", {len(report.taken)} computed meanwhile by another run on {out}"
    print(f"\n{len(report.done)} job(s) run, {len(report.skipped)} already done{reused}, "
          f"{len(report.failed)} failed, in {report.wall_s:.0f} s -> {out}/report.md")
    if not args.figures:
        print(f"figures: pourbench figures {out}")
    if report.corrupt:
        print(f"{len(report.corrupt)} corrupt result file(s) were recomputed")
    if report.failed:
        print("failed jobs:", file=sys.stderr)
        for f in report.failed:
            print(f"  {Path(f['path']).name}: {f['error']}", file=sys.stderr)
        return 1
    return 0


def _finished_records(results, show: bool = True):
    """The finished records of one comparison of the folder ``results`` (one dataset and
    version: :func:`~pourbench.eval.load_comparison`); what it left out is noted
    (with ``show``, or where nothing is left to read)."""
    if not Path(results).is_dir():
        raise UsageError(f"{results}: no such results directory")
    sel = load_comparison(results)
    if show or not sel.records:
        for text in sel.notes:
            note(text)
    if not sel.records:
        of = f" of dataset {sel.dataset_hash}" if sel.dataset_hash and sel.notes else ""
        raise UsageError(f"no finished job files{of} in {Path(results) / 'jobs'}")
    return sel.records


def _cmd_figures(args):
    at_least(args.jobs, 1, "--jobs")
    records = _finished_records(args.results)
    out = str(writable_dir(args.out or Path(args.results) / "figures", "--out"))
    labels = {r.method for r in label_by_config(records)}
    split = sorted(m for m in labels - {r.method for r in records} if not m.endswith(INVALID_MARK))
    if split:
        note("a method ran with several configurations in this folder; drawn apart as " + ", ".join(split))
    paths = make_figures(records, out, n_jobs=args.jobs)
    print(f"wrote {len(paths)} figures to {out}/")
    return 0


def _cmd_compare(args):
    for d in dict.fromkeys((args.run, args.reference)):
        _finished_records(d, show=False)  # a usage error before any comparison
    c = compare_results(args.run, args.reference, common_only=args.common)
    for text in c.notes:
        note(text)
    print(c.to_markdown())
    if c.missing:
        print(f"missing from {args.run}: " + ", ".join("/".join(map(str, j)) for j in c.missing[:10])
              + (" ..." if len(c.missing) > 10 else ""))
    print(c.summary_line())
    return 0 if c.reproduces else 1


def _cmd_robustness(args):
    from ..eval import run_robustness
    from ..eval.report._agreement import robustness_markdown

    from ..eval import METRICS

    try:
        seeds = list(dict.fromkeys(int(x) for x in args.lab_seeds.split(",") if x.strip()))
    except ValueError:
        raise UsageError(f"--lab-seeds: expected comma-separated whole numbers, got {args.lab_seeds!r}") from None
    if len(seeds) < 2:
        raise UsageError("--lab-seeds: at least two different lab draws are needed to compare rankings")
    if min(seeds) < 0:
        raise UsageError(f"--lab-seeds: a lab seed is a whole number >= 0, got {min(seeds)}")
    if args.metric not in METRICS:
        raise UsageError(f"unknown metric {args.metric!r}; accepted: {', '.join(METRICS)}")
    cfg = build_config(methods=name_list(args.methods, "--methods"), run_file=args.config,
                       splits=name_list(args.splits, "--splits"), folds=args.folds, seeds=args.seeds,
                       tune=False if args.no_tune else None)
    at_least(args.jobs, 1, "--jobs")
    writable_dir(args.out, "--out")
    if args.figures:
        writable_dir(args.figures, "--figures")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    cfg.write(args.out)
    metrics = list(dict.fromkeys([args.metric, "w1_ratio", "pour_error_pct"]))
    reuse = {}
    for item in args.reuse:
        seed, eq, folder = item.partition("=")
        if not eq or not seed.strip().isdigit() or not Path(folder).is_dir():
            raise UsageError(f"--reuse {item!r}: expected LAB_SEED=RESULTS_DIR with an existing folder, "
                             "e.g. 0=results/default")
        reuse.setdefault(int(seed), []).append(folder)
    results = run_robustness(seeds, args.out, metrics=metrics, figures_dir=args.figures, reuse=reuse, config=cfg,
                             jobs=args.jobs, progress=not args.quiet)
    print("\n".join(robustness_markdown(r) for r in results.values()))
    print(f"-> {Path(args.out) / 'robustness.md'}")
    return 0


def _cmd_docs(args):
    from ..eval.report._blocks import fill_blocks

    stale = []
    for name in args.files:
        path = Path(name)
        if not path.is_file():
            raise UsageError(f"{name}: no such file")
        try:
            text = path.read_text()
            new = fill_blocks(text, args.root)
        except ValueError as exc:
            raise UsageError(f"{name}: {exc}") from None
        if new != text:
            stale.append(name)
            if not args.check:
                atomic_write_text(path, new)
    verb = "out of date" if args.check else "rewritten"
    print(f"{len(stale)} of {len(args.files)} file(s) {verb}" + (": " + ", ".join(stale) if stale else ""))
    return 1 if args.check and stale else 0


def add_eval_commands(sub) -> None:
    r = sub.add_parser("run", help="run the benchmark (resumes; see README)",
                       description="Run (or resume) the benchmark: every method x split x fold x seed.")
    r.add_argument("--methods", help="comma-separated method names, run-file variants or package.module:Class paths "
                                     "(default: every built-in)")
    r.add_argument("--against", metavar="RESULTS_DIR",
                   help="run the new --methods beside a reference results folder (e.g. results/default): its "
                        "run.toml's protocol and methods, their records referred to, never recomputed; the report "
                        "ranks the new methods among them")
    r.add_argument("--splits", help=f"comma-separated, from {', '.join(SPLITS)} (default: all seven)")
    r.add_argument("--folds", default=None,
                   help=f"default: the paper's held-out elements ({', '.join(DEFAULT_FOLDS[SPLITS[-1]])}); all: every "
                        "runnable choice; "
                        "K: K folds per split, the default one first, the others spread over the elements")
    r.add_argument("--seeds", type=int, default=None,
                   help="seeds of each stochastic method per (split, fold) (default: 3; deterministic methods: 1)")
    r.add_argument("--device", default=None, help="where the LSTMs train: cpu (default, the reference) or cuda")
    r.add_argument("--preset", default=None, help="LSTM training preset: default, paper, smoke (default: default)")
    r.add_argument("--env", choices=ENVS, default=None,
                   help="force in the rollouts: physics (the lab's ground truth), frc (the learned force network, "
                        "one per split and fold, shared by every method), or auto (default: physics where the data "
                        "has the ground truth, frc for recordings)")
    r.add_argument("--set", action="append", default=[], metavar="METHOD.PARAM=VALUE",
                   help="a method parameter, e.g. dmp.n_basis=30 or lstm.epochs={vel=500} (TOML values; repeatable)")
    r.add_argument("--config", metavar="RUN.toml",
                   help="a run file: methods and named variants with parameters, splits, folds, seeds, preset, "
                        "env, tune (options given here override it); saved as OUT/run.toml")
    r.add_argument("--data", help="dataset PATH: .npz, .npy (the paper's layout), a CSV directory or raw streams "
                                  "(default: the synthetic lab, --lab-seed)")
    r.add_argument("--lab-seed", type=int, default=None,
                   help="the synthetic lab's draw when no --data is given (default 0, the committed results)")
    r.add_argument("--limit", action="append", default=[], metavar="NAME=LO,HI",
                   help="widen a plausibility limit of the data for an unusual rig, e.g. theta_deg=-90,270 "
                        "(pourbench.data.DataLimits; repeatable)")
    r.add_argument("--out", help="output directory (default: results/local/<name>, git-ignored)")
    r.add_argument("--name", default="default", help="run name when --out is not given")
    r.add_argument("--jobs", type=int, default=2, help="parallel jobs (processes or Dask workers; default 2)")
    r.add_argument("--backend", choices=("loky", "dask"), default="loky",
                   help="loky: processes on this machine (default); dask: a Dask cluster (see --scheduler)")
    r.add_argument("--scheduler", help="Dask scheduler address (tcp://...); default: a LocalCluster")
    r.add_argument("--force", action="store_true", help="rerun jobs that are already done")
    r.add_argument("--overwrite", action="store_true",
                   help="replace files in the output folders that pourbench did not write (they are listed in no "
                        ".pourbench-manifest.json; without it the command stops, exit 2, naming the first)")
    r.add_argument("--job-timeout", type=float, default=None, metavar="SECONDS",
                   help="end a job that runs longer and record it as failed (JobTimeout); loky backend")
    r.add_argument("--reuse", action="append", default=[], metavar="RESULTS_DIR",
                   help="take finished records of the same jobs (same key) from another results folder instead "
                        "of computing them (nothing is copied; repeatable)")
    r.add_argument("--no-tune", action="store_true",
                   help="fit every method with its default (or given) parameters, without the inner validation "
                        "on training elements that chooses them (see README, 'Tuning')")
    r.add_argument("--no-reference", action="store_true",
                   help="leave out the human reference (each test trial demonstrated again by the lab, the "
                        "'demonstrated-again' row of every table; lab data only)")
    r.add_argument("--profile", action="store_true",
                   help="write where the time went (OUT/time_breakdown.md) and a cProfile of the parent "
                        "(OUT/profile.txt)")
    r.add_argument("--figures", metavar="DIR", help="also draw the figures into DIR (the committed ones: paper_figs)")
    r.add_argument("--quiet", action="store_true",
                   help="no progress bars or third-party warnings (pourbench's own warnings stay)")
    r.set_defaults(func=_cmd_run)
    f = sub.add_parser("figures", help="draw the figures of a results directory")
    f.add_argument("results", help="a results directory (the --out of a run)")
    f.add_argument("--out", help="where the figures go (default: RESULTS/figures; the committed ones: "
                                  "make figures)")
    f.add_argument("--overwrite", action="store_true",
                   help="replace files in the output folders that pourbench did not write (they are listed in no "
                        ".pourbench-manifest.json; without it the command stops, exit 2, naming the first)")
    f.add_argument("--jobs", type=int, default=2, help="processes drawing the histograms (default 2)")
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
    rb.add_argument("--overwrite", action="store_true",
                    help="replace files in the output folders that pourbench did not write (they are listed in no "
                         ".pourbench-manifest.json; without it the command stops, exit 2, naming the first)")
    rb.add_argument("--reuse", action="append", default=[], metavar="LAB_SEED=RESULTS_DIR",
                    help="refer to that folder's finished records of lab draw LAB_SEED's jobs instead of computing "
                         "them (e.g. 0=results/default; repeatable)")
    rb.add_argument("--out", default="results/local/robustness",
                    help="output directory (default: results/local/robustness, git-ignored)")
    rb.set_defaults(func=_cmd_robustness)
    c = sub.add_parser("compare", help="does a run reproduce another? per metric, the largest difference")
    c.add_argument("run", help="the results directory to check")
    c.add_argument("reference", help="the results directory to compare with (e.g. results/default)")
    c.add_argument("--common", action="store_true",
                   help="judge only the jobs both hold (a run of part of the reference); the others are counted")
    c.set_defaults(func=_cmd_compare)
    dc = sub.add_parser("docs", help="fill the result tables of README/docs files from the committed reports")
    dc.add_argument("files", nargs="+", help="Markdown files with <!-- pourbench:table REPORT METRIC --> blocks")
    dc.add_argument("--root", default=".", help="where the blocks' report paths start (default: .)")
    dc.add_argument("--check", action="store_true", help="only say whether they are up to date (exit 1 if not)")
    dc.set_defaults(func=_cmd_docs)
