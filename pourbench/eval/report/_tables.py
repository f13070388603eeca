"""The report's Markdown sections on which differences are real (numbers from :mod:`._stats`)."""

from __future__ import annotations

from ...data import SPLITS
from ..records._records import JobRecord
from ._stats import paired_tests, rank_dominance, rank_test, split_orderings


def _ordering_text(ordered, flags) -> str:
    text = f"{ordered[0][0]} {ordered[0][1]:.3g}"
    for (m, v), resolved in zip(ordered[1:], flags):
        text += f" {'<' if resolved else '≈'} {m} {v:.3g}"
    return text



def summary_markdown(records: list[JobRecord], tests: dict | None = None) -> list[str]:
    """The report's summary: the differences that are significant, and only those.
    ``tests``: metric -> :func:`paired_tests` rows, where the caller has them."""
    tests = tests or {}
    phrases = []
    n_blocks = 0
    for metric, label in (("w1_ratio", "W1-ratio"), ("pour_error_pct", "pour error")):
        res = rank_test(records, metric)
        n_blocks = max(n_blocks, res["n_blocks"])
        dom = rank_dominance(res)
        if not res["avg_rank"]:
            continue
        if dom:
            phrases.append(f"by {label}, " + "; ".join(
                f"{', '.join(better)} {'ranks' if len(better) == 1 else 'rank'} above {', '.join(worse)}"
                for better, worse in dom))
        else:
            phrases.append(f"by {label}, no method's average rank differs from another's by more than the CD")
    if not phrases:
        return []
    lines = ["## summary", "",
             f"Significant at alpha 0.05 over the {n_blocks} (split, fold) blocks (Nemenyi critical difference "
             "on average ranks; see *significance*): " + "; ".join(phrases) + ".  No other ordering of the "
             "tables below is resolved over the splits; per split, the orderings that the intervals and paired "
             "tests resolve are marked in *orderings per split*.", ""]
    n_sig = {}
    for metric in ("pour_error_pct", "paired_dtw"):
        rows = tests[metric] if metric in tests else paired_tests(records, metric)
        n_sig[metric] = (sum(r["significant"] for r in rows), len(rows))
    parts = [(f"{n_sig[m][0]} of {n_sig[m][1]}", label)
             for m, label in (("pour_error_pct", "pour error"), ("paired_dtw", "paired DTW")) if n_sig[m][1]]
    if parts:  # (pour error is not available on recordings)
        text = " and ".join(f"{count} {'method pairs differ significantly ' if i == 0 else ''}in {label}"
                            for i, (count, label) in enumerate(parts))
        lines += [f"Per split (Wilcoxon signed-rank, Holm): {text}.", ""]
    return lines



def orderings_markdown(records: list[JobRecord], intervals: dict | None = None,
                       tests: dict | None = None) -> list[str]:
    """Per split, the methods in order with ``<`` where the order is resolved and ``≈``
    where not.  ``intervals``, ``tests``: metric -> intervals / :func:`paired_tests` rows,
    where the caller has them."""
    intervals, tests = intervals or {}, tests or {}
    lines = ["## orderings per split", "",
             "Methods from best to worst; `a < b`: resolved (w1_ratio: the 95 % intervals do not "
             "overlap, a conservative test; pour_error_pct: Wilcoxon signed-rank significant after Holm, and for "
             "a method with several seeds the intervals, which carry the seeds' spread, do not overlap), "
             "`a ≈ b`: not resolved.  Only neighbours are compared: in `a ≈ b ≈ c`, a and c may still differ.",
             ""]
    for metric in ("w1_ratio", "pour_error_pct"):
        orders = split_orderings(records, metric, intervals.get(metric), tests.get(metric))
        if not orders:
            continue
        lines += [f"### {metric}", "", "| split | ordering | resolved neighbour pairs |", "|---|---|---|"]
        for sp, (ordered, flags) in orders.items():
            lines.append(f"| {sp} | {_ordering_text(ordered, flags)} | {sum(flags)} of {len(flags)} |")
        lines.append("")
    return lines



def significance_markdown(records: list[JobRecord], tests: dict | None = None) -> list[str]:
    """The report's significance section (lines of Markdown); ``tests``: metric ->
    :func:`paired_tests` rows, where the caller has them."""
    tests = tests or {}
    lines = ["## significance", "",
             "Average ranks over the (split, fold) blocks (1 = best; a method's value in a block is its mean "
             "over seeds), Friedman test and Nemenyi critical difference at alpha 0.05 (Demšar 2006).  The "
             "blocks share test trials and training sets, so the Friedman p-value is optimistic; the per-split "
             "paired tests below are the evidence.", ""]
    for metric in ("w1_ratio", "pour_error_pct"):
        res = rank_test(records, metric)
        if not res["avg_rank"]:
            continue
        ranked = sorted(zip(res["avg_rank"], res["methods"]))
        lines.append(f"- **{metric}**: " + ", ".join(f"{m} {r:.2f}" for r, m in ranked)
                     + f"; Friedman p = {res['friedman_p']:.2g}, CD = {res['cd']:.2f}; not resolved "
                       f"(within CD): " + ("; ".join("{" + ", ".join(c) + "}" for c in res["cliques"]) or "none"))
    lines += ["", "Per split, Wilcoxon signed-rank on per-trial values (mean over seeds), Holm-adjusted over the "
              "pairs of the split: the pairs whose difference is significant (alpha 0.05), better one first.", ""]
    for metric in ("pour_error_pct", "paired_dtw"):
        rows = tests[metric] if metric in tests else paired_tests(records, metric)
        if not rows:  # not available (no ground truth), or a single method
            continue
        lines += [f"### {metric}", "", "| split | significant pairs (better < worse) | unresolved pairs |",
                  "|---|---|---|"]
        for sp in [s for s in SPLITS if any(r["split"] == s for r in rows)]:
            sig = [r for r in rows if r["split"] == sp and r["significant"]]
            txt = ", ".join(f"{r['a']} < {r['b']}" if r["median_diff"] < 0 else f"{r['b']} < {r['a']}"
                            for r in sig)
            n_un = sum(1 for r in rows if r["split"] == sp and not r["significant"])
            lines.append(f"| {sp} | {txt or '—'} | {n_un} |")
        lines.append("")
    return lines
