"""The ``pourbench`` command.

Exit codes: 0 success; 1 some jobs failed (each is listed; the others completed), or
``compare`` found a difference beyond its tolerance; 2 a usage or input error (one line
``pourbench: error: ...``, found before any expensive work starts); 130 interrupted
(Ctrl-C: one line saying what was kept; finished jobs are complete records).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ._checks import name_list


def _limits(args):
    """The data limits with the ``--limit NAME=LO,HI`` items applied."""
    from ..data import parse_limit_items

    return parse_limit_items(args.limit or [])


__all__ = ["main", "build_parser", "name_list"]


def _load_dataset(path, seed=0, lab="v2", limits=None):
    """``path`` loaded and checked against ``limits`` (default: the defaults), or the
    synthetic lab's dataset when ``path`` is ``None``."""
    from ..data import DEFAULT_LIMITS, load
    from ..lab import synthetic_dataset

    if path is None:
        return synthetic_dataset(seed=seed, lab=lab)
    return load(path, limits=DEFAULT_LIMITS if limits is None else limits)


def _cmd_data_generate(args):
    from ..data import save, write_raw_dir
    from ..lab import simulate_lab
    from ._checks import at_least, writable_dir, writable_file

    at_least(args.n_trials, 1, "--n-trials")
    at_least(args.seed, 0, "--seed")
    writable_file(args.out, "--out")
    if args.raw:
        writable_dir(args.raw_out or Path(args.out).with_suffix("").as_posix() + "_raw", "--raw-out")
    ds, raws = simulate_lab(n_trials=args.n_trials, seed=args.seed, keep_raw=args.raw, lab=args.lab)
    out = save(ds, args.out)
    print(f"wrote {out} ({len(ds)} trials, lab {ds.lab}, hash {ds.content_hash()})")
    if args.raw:
        raw_dir = Path(args.raw_out or Path(out).with_suffix("").as_posix() + "_raw")
        write_raw_dir(raws, raw_dir)
        print(f"wrote raw streams to {raw_dir}/")
    return 0


def _cmd_data_describe(args):
    from .._utils import atomic_write_text
    from ..eval import card_stats, format_card, plot_card

    from ._checks import writable_file

    for option, value in (("--plot", args.plot), ("--json", args.json)):
        if value:
            writable_file(value, option)
    limits = _limits(args)
    ds = _load_dataset(args.path, args.seed, args.lab, limits)
    stats, seconds, peak = card_stats(ds, limits)
    print(format_card(ds, stats))
    if args.plot:
        plot_card(ds, seconds, peak, Path(args.plot))
        print(f"\nplot: {args.plot}")
    if args.json:
        atomic_write_text(args.json, json.dumps(stats, indent=2, default=str))
        print(f"statistics: {args.json}")
    return 0


def _cmd_data_ingest(args):
    from ..data import ingest_dir, save
    from ._checks import writable_file

    writable_file(args.out, "--out")
    ds = ingest_dir(args.raw_dir, limits=_limits(args))
    out = save(ds, args.out)
    print(f"ingested {len(ds)} trials from {args.raw_dir} into {out}")
    return 0


def _cmd_methods(args):
    from ..methods import registry_report

    print(registry_report())
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``pourbench: error: ...``, exit 2), like every other usage error."""

    def error(self, message):
        self.exit(2, f"pourbench: error: {message} (see {self.prog} --help)\n")


def _add_limit_option(parser) -> None:
    from ..data import DataLimits

    parser.add_argument("--limit", action="append", metavar="NAME=LO,HI",
                        help="widen (or narrow) a physical range the data is checked against, for an unusual "
                             "rig, e.g. theta_deg=-90,270; repeatable; names: " + ", ".join(DataLimits.names()))


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    from ..lab import LAB_VERSION, LAB_VERSIONS

    p = _Parser(prog="pourbench", description="Benchmark of pouring trajectory generators.",
                epilog="exit codes: 0 ok; 1 some jobs failed (or compare found a difference); 2 usage or input error")
    p.add_argument("--version", action="version", version=f"pourbench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    data = sub.add_parser("data", help="generate, describe or ingest datasets").add_subparsers(
        dest="data_cmd", required=True)
    g = data.add_parser("generate", help="run the synthetic lab")
    g.add_argument("--out", required=True, help="output .npz")
    g.add_argument("--seed", type=int, default=0, help="the lab's seed (default 0, the committed dataset)")
    g.add_argument("--n-trials", type=int, default=1138, help="number of trials (default 1138, the paper's)")
    g.add_argument("--lab", choices=LAB_VERSIONS, default=LAB_VERSION,
                   help="the lab's version: v2 (current) or v1 (the first lab, bit for bit, for comparison)")
    g.add_argument("--raw", action="store_true", help="also write the raw sensor streams (CSV)")
    g.add_argument("--raw-out", help="directory for the raw streams (default: OUT_raw/)")
    g.set_defaults(func=_cmd_data_generate)
    d = data.add_parser("describe", help="print the dataset card")
    d.add_argument("path", nargs="?", help="dataset (.npz, .npy, CSV dir or raw dir); default: synthetic")
    d.add_argument("--seed", type=int, default=0, help="seed of the synthetic dataset")
    d.add_argument("--lab", choices=LAB_VERSIONS, default=LAB_VERSION, help="version of the synthetic lab")
    d.add_argument("--plot", metavar="PNG", help="also draw the card (distributions, realism) into PNG")
    d.add_argument("--json", help="also write the statistics as JSON")
    _add_limit_option(d)
    d.set_defaults(func=_cmd_data_describe)
    i = data.add_parser("ingest", help="turn raw lab streams into a dataset")
    i.add_argument("raw_dir", help="a raw directory: trials.csv, ft/<id>.csv, tracker/<id>.csv")
    i.add_argument("--out", required=True, help="output .npz")
    _add_limit_option(i)
    i.set_defaults(func=_cmd_data_ingest)

    m = sub.add_parser("methods", help="list available methods")
    m.set_defaults(func=_cmd_methods)

    from ._eval import add_eval_commands

    add_eval_commands(sub)
    return p


def _configure_logging(quiet: bool) -> None:
    """Diagnostics go through :mod:`logging` as ``pourbench: ...`` lines on stderr; with
    ``--quiet`` progress and third-party warnings are silenced, in this process and in the
    job workers it starts (they inherit ``PYTHONWARNINGS``), but never pourbench's own
    warnings: they are about the data or the results (a run file whose dataset changed)."""
    import logging
    import os
    import warnings

    logger = logging.getLogger("pourbench")
    if not logger.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("pourbench: %(message)s"))
        logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.INFO)
    if quiet:
        warnings.simplefilter("ignore")
        os.environ["PYTHONWARNINGS"] = "ignore"


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        _configure_logging(bool(getattr(args, "quiet", False)))
        from .._manifest import ForeignFileError, overwriting
        from ..data import PourDataError
        from ..eval import UsageError

        try:
            with overwriting(bool(getattr(args, "overwrite", False))):
                return int(args.func(args) or 0)
        except (PourDataError, UsageError, ForeignFileError) as exc:
            print(f"pourbench: error: {exc}", file=sys.stderr)
            return 2
    except KeyboardInterrupt as exc:  # Ctrl-C: one line, no traceback (results are written atomically)
        print(f"\npourbench: interrupted{': ' + str(exc) if str(exc) else ''}", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
