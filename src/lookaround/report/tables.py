"""Tables of summary metrics (Table II of the paper)."""

from __future__ import annotations

from collections.abc import Mapping

from lookaround.evaluate.metrics import PRSummary

COLUMNS = (
    ("AUC", "auc"),
    ("max F1", "max_f1"),
    ("max F2", "max_f2"),
    ("max F0.5", "max_f05"),
    ("R@P=60%", "recall_at_p60"),
    ("R@P=80%", "recall_at_p80"),
)


def metrics_table(rows: Mapping[str, PRSummary], first_column: str = "method") -> str:
    """Markdown table, one row per named summary, the paper's Table II columns."""
    header = [first_column] + [title for title, _ in COLUMNS]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, summary in rows.items():
        values = [f"{getattr(summary, key):.2f}" for _, key in COLUMNS]
        lines.append("| " + " | ".join([name, *values]) + " |")
    return "\n".join(lines)
