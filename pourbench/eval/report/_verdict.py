"""The paper's verdict per split beside the one a written rule gives (``protocols/paper.toml``).

The paper (Huang & Sun, Sec. "Identifying success") compares the normalised histograms
h1 (demo vs demo) and h2 (generated vs demo) *by eye*, and only for its own LSTM.  Here a
rule written in the protocol before the run turns the W1-ratio and its 95 % interval
(the report's, :func:`~pourbench.eval.metric_intervals`) into a verdict:

* ``success``: the whole interval lies below ``success_below``;
* ``failure``: the whole interval lies above ``failure_above``;
* ``acceptable``: the whole interval lies within ``[success_below, failure_above]``;
* ``inconclusive``: anything else (the interval straddles a bound): the data cannot tell,
  and an inconclusive cell never counts as agreeing with the paper.

The same rule is applied to every method of the run, so the baselines the paper did not
evaluate get a verdict too; each seed's verdict (on its job's own interval) stands beside
the cell's.
"""

from __future__ import annotations

from ...data import SPLITS
from ..records._records import JobRecord, label_by_config, reported_label
from ._stats import job_w1_bootstrap, metric_intervals, w1_interval

__all__ = ["VERDICTS", "RULE_VERDICTS", "VERDICT_KEYS", "check_verdict_rule", "verdict_of", "verdict_markdown"]

VERDICTS = ("success", "acceptable", "failure")  # what the paper said (and the rule can say)
RULE_VERDICTS = VERDICTS + ("inconclusive",)
VERDICT_KEYS = ("method", "success_below", "failure_above", "straddling", "paper")
#: what an interval that straddles a bound is called: "inconclusive" (the rule since 0.6.0) or
#: "acceptable" (the rule of 0.5.0, kept to redraw its table for comparison)
STRADDLING = ("inconclusive", "acceptable")


def check_verdict_rule(rule: dict) -> list[str]:
    """The problems of a ``[verdict]`` table (``[]`` when it is well formed)."""
    problems = []
    unknown = sorted(set(rule) - set(VERDICT_KEYS))
    if unknown:
        problems.append(f"unknown key(s) {', '.join(unknown)}; accepted: {', '.join(VERDICT_KEYS)}")
    bounds_ok = True
    for key in ("success_below", "failure_above"):
        v = rule.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            problems.append(f"{key} must be a positive number, got {v!r}")
            bounds_ok = False
    if bounds_ok and rule["success_below"] > rule["failure_above"]:
        problems.append("success_below must not exceed failure_above")
    if rule.get("straddling", "inconclusive") not in STRADDLING:
        problems.append(f"straddling must be one of {', '.join(STRADDLING)}, got {rule.get('straddling')!r}")
    if not isinstance(rule.get("method"), str):
        problems.append(f"method must name the paper's method, got {rule.get('method')!r}")
    paper = rule.get("paper", {})
    if not isinstance(paper, dict):
        problems.append("paper must be a table split = verdict")
    else:
        problems += [f"paper: unknown split {sp!r}" for sp in paper if sp not in SPLITS]
        problems += [f"paper: verdict of {sp!r} must be one of {', '.join(VERDICTS)}, got {v!r}"
                     for sp, v in paper.items() if v not in VERDICTS]
    return problems


def verdict_of(low: float, high: float, rule: dict) -> str:
    """The rule's verdict for a W1-ratio interval ``[low, high]``."""
    if high < rule["success_below"]:
        return "success"
    if low > rule["failure_above"]:
        return "failure"
    if rule["success_below"] <= low and high <= rule["failure_above"]:
        return "acceptable"
    return rule.get("straddling", "inconclusive")


def verdict_markdown(records: list[JobRecord], rule: dict) -> list[str]:
    """The report's ``## verdict`` section: per split, the paper's verdict, the paper
    method's W1-ratio with its interval and the rule's verdict, and the other methods'."""
    cells = metric_intervals(label_by_config(records), "w1_ratio")
    main = reported_label({m for m, _ in cells}, rule["method"])
    others = sorted({m for m, _ in cells} - {main})
    splits = [s for s in SPLITS if any(sp == s for _, sp in cells)]
    straddling = rule.get("straddling", "inconclusive")
    lines = ["## verdict (the paper's protocol)", "",
             f"Rule, written in the protocol before the run: success when the 95 % interval of the W1-ratio lies "
             f"below {rule['success_below']:g}, failure when it lies above {rule['failure_above']:g}, acceptable "
             f"when it lies within [{rule['success_below']:g}, {rule['failure_above']:g}], {straddling} when it "
             "straddles a bound" + (" (an inconclusive cell never agrees with the paper)" if straddling ==
                                    "inconclusive" else "") + ".  The paper judged its "
             "normalised histograms by eye and evaluated only its LSTM; the baselines' verdicts are this rule's "
             "alone.  The cell's interval resamples its seeds and test trials together; the rule on each seed's "
             "own interval is listed beside it.", "",
             f"| split | paper's verdict ({main}) | {main} W1-ratio | {main} by the rule | agrees | "
             f"{main} per seed | " + " | ".join(others) + " |",
             "|---|---|---|---|---|---|" + "---|" * len(others)]
    paper = rule.get("paper", {})
    n_agree = n_judged = n_inconclusive = 0
    def cell(m, sp):
        if (m, sp) not in cells:
            return "—", None
        est, lo, hi = cells[m, sp]
        v = verdict_of(lo, hi, rule)
        return f"{est:.3g} [{lo:.3g}, {hi:.3g}] {v}", v

    def per_seed(sp):
        """The rule on each job's own W1 interval (a seed's), where the cell pools several."""
        jobs = sorted((r for r in records if r.method == main and r.split == sp), key=lambda r: (r.fold_name, r.seed))
        boots = [(r, job_w1_bootstrap(r)) for r in jobs]
        return ", ".join(verdict_of(*w1_interval(r.metrics["w1_ratio"], b), rule) for r, b in boots
                         if b is not None) or "—"

    for sp in splits:
        main_text, main_v = cell(main, sp)
        said = paper.get(sp, "—")
        agrees = "—" if main_v is None or said == "—" else ("yes" if said == main_v else
                                                            "cannot tell" if main_v == "inconclusive" else "no")
        if agrees != "—":
            n_judged += 1
            n_agree += agrees == "yes"
            n_inconclusive += agrees == "cannot tell"
        value = main_text.rsplit(" ", 1)[0] if main_v else main_text
        lines.append(f"| {sp} | {said} | {value} | {main_v or '—'} | {agrees} | {per_seed(sp)} | "
                     + " | ".join(cell(m, sp)[0] for m in others) + " |")
    lines += ["", f"The rule agrees with the paper's verdict on {n_agree} of {n_judged} splits"
              + (f" ({n_inconclusive} inconclusive)" if n_inconclusive else "") + ".", ""]
    return lines
