"""The dataset card as text."""

from __future__ import annotations

from ...data import PourDataset
from ..metrics._outcome import SPILL_TOLERANCE_ML, SUCCESS_TOLERANCE

MAX_OUTLIER_LINES = 20  # the rest is in the JSON


def format_card(ds: PourDataset, stats: dict) -> str:
    """The card as text (markdown-ish), from :func:`card_stats`' ``stats``."""
    lines = [f"# Dataset card: {ds.source}", "", f"trials: {stats['n_trials']}   sampling: {1 / ds.dt:.0f} Hz", ""]
    for key, counts in stats["counts"].items():
        lines.append(f"{key} ({len(counts)}): " + ", ".join(f"{k}={v}" for k, v in counts.items()))
    for key, unit in (("length_s", "s"), ("peak_deg", "deg")):
        d = stats[key]
        lines.append(f"{key}: min {d['min']:.2f}  q25 {d['q25']:.2f}  median {d['median']:.2f}  "
                     f"q75 {d['q75']:.2f}  max {d['max']:.2f} {unit}")
    if "outliers" in stats:
        lines += [""] + _format_outliers(stats["outliers"])
    lines += ["", "per material (medians): n, length s, peak deg, angle when 30 % had left (deg)"]
    for m, d in stats["by_material"].items():
        lines.append(f"  {m:8s} {d['n']:5d} {d['length_s']:7.2f} {d['peak_deg']:8.1f} {d['onset_deg']:8.1f}")
    lines += ["", "default splits: held-out elements, train, test"]
    for name, d in stats["splits"].items():
        if "error" in d:
            lines.append(f"  {name:24s} {d['error']}")
        else:
            lines.append(f"  {name:24s} {'+'.join(d['fold']):22s} {d['train']:5d} {d['test']:5d}")
    if "realism" in stats:
        lines += [""] + _format_realism(stats["realism"])
    return "\n".join(lines)



def _fmt(x, spec: str = ".2f") -> str:
    return "n/a" if x is None else format(x, spec)



def _format_outliers(o: dict) -> list[str]:
    """The card's outliers: one line per flagged trial and field, at most 20."""
    items = o["items"]
    head = (f"outliers (robust z beyond {o['z_threshold']:g} among the trials, or within "
            f"{o['edge_fraction'] * 100:g} % of a limit's bound): ")
    if not items:
        return [head + "none"]
    lines = [head + f"{len(items)}"]
    for d in items[:MAX_OUTLIER_LINES]:
        lines.append(f"  {d['trial']:12s} {d['field']:14s} {d['value']:12.4g}  {d['reason']}")
    if len(items) > MAX_OUTLIER_LINES:
        lines.append(f"  ... and {len(items) - MAX_OUTLIER_LINES} more (all in --json)")
    return lines


def _format_realism(r: dict) -> list[str]:
    """The card's "## Realism" block, one line per number with what it means."""
    r2, dtw, ratio = r["r2"], r["dtw"], r["ratio"]
    lines = ["## Realism", "",
             f"R^2 pooled over out-of-fold predictions, gradient boosting, {r['n_folds']}-fold GroupKFold "
             f"over {r['n_groups']} cup x container x material combinations "
             "(1 = the features fix the target, <= 0 = they say nothing on unseen combinations):"]
    described = {"peak_deg": "peak angle", "duration_s": "duration", "poured_ml": "poured volume"}
    for target, label in described.items():
        s = r2[target]
        lines.append(f"  R^2 of {label} from z: {_fmt(s['z'])} (z + subject: {_fmt(s['z+subject'])}; "
                     f"z + first-half force: {_fmt(s['z+force'])})")
    lines += ["",
              "DTW of theta (deg), medians (same << different = combinations shape the pour):",
              f"  same combination: {_fmt(dtw['same_median'])} ({dtw['n_same_pairs']} pairs)",
              f"  different combinations: {_fmt(dtw['different_median'])} ({dtw['n_different_pairs']} pairs)",
              f"  nearest z in another combination: {_fmt(dtw['nearest_z_median'])} "
              f"({dtw['n_nearest_z']} trials)",
              "  nearest-z other-combination trial closer than the median same-combination partner: "
              + (f"{dtw['nearest_z_closer_fraction']:.2f} of {dtw['n_compared']} trials "
                 "(high = z alone finds a look-alike pour)" if dtw["nearest_z_closer_fraction"] is not None
                 else "n/a (no trial has both a same-combination partner and another combination)"),
              ""]
    spill = r["spill_fraction"]
    lines.append(f"spilling trials (> {SPILL_TOLERANCE_ML:g} mL): "
                 + ("n/a (no v_spilled_ml)" if spill is None else f"{spill:.1%}"))
    if ratio is None:
        lines.append("poured / target volume: n/a (no v_poured_ml / v_target_ml)")
    else:
        lines += [f"poured / target volume ({ratio['n']} trials): median {ratio['median']:.3f}, "
                  f"IQR {ratio['q25']:.3f}-{ratio['q75']:.3f}, 5-95 % {ratio['q05']:.3f}-{ratio['q95']:.3f}",
                  f"  within +-{SUCCESS_TOLERANCE:.0%} of target: {ratio['within_10pct']:.1%} "
                  "(how accurately the subjects hit the requested amount)"]
    return lines
