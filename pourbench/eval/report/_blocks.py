"""Result tables in the README and docs, generated from a committed report, never copied
by hand.  A block is::

    <!-- pourbench:table results/default/report.md w1_ratio -->
    ...the table of section "## w1_ratio (...)" of that report...
    <!-- /pourbench:table -->

(the report's path relative to the repository root), and the table of the methods' tags
(``<!-- pourbench:tags -->`` ... ``<!-- /pourbench:tags -->``, from
:data:`~pourbench.methods.TAGS`).  :func:`fill_blocks` rewrites every block from its
source; ``pourbench docs --check`` (and a test) says whether a file is up to date.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["fill_blocks", "report_table"]

TAGS_BLOCK = re.compile(r"(<!-- pourbench:tags -->\n)(?P<body>.*?)(<!-- /pourbench:tags -->)", re.S)
BLOCK = re.compile(r"(<!-- pourbench:table (?P<report>\S+) (?P<metric>\w+) -->\n)(?P<body>.*?)"
                   r"(<!-- /pourbench:table -->)", re.S)


def report_table(report: str, metric: str) -> str:
    """The Markdown table of section ``## <metric> (...)`` of ``report``'s text."""
    lines = report.splitlines()
    heads = [i for i, line in enumerate(lines) if re.match(rf"## {re.escape(metric)}( \(|$)", line)]
    if not heads:
        raise ValueError(f"the report has no section for {metric!r}")
    table = []
    for line in lines[heads[0] + 1:]:
        if line.startswith("|"):
            table.append(line)
        elif table:
            break
    return "\n".join(table) + "\n"


def fill_blocks(text: str, root: str | Path) -> str:
    """``text`` with every block filled from its report (paths relative to ``root``)."""
    root = Path(root)

    def repl(m):
        path = root / m["report"]
        if not path.exists():
            raise ValueError(f"{m['report']}: no such report (named by a pourbench:table block)")
        return m.group(1) + report_table(path.read_text(), m["metric"]) + m.group(5)

    from ...methods import tags_table

    text = TAGS_BLOCK.sub(lambda m: m.group(1) + tags_table() + m.group(3), text)
    return BLOCK.sub(repl, text)
