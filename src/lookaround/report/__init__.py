"""Reports: tables and figures. Plot functions draw on a given axis and never call show()."""

from lookaround.core.plotting import check_figure_path, new_figure, save_figure
from lookaround.report.figures import (
    FigureFourPanels,
    figure_four,
    plot_binarised_scores,
    plot_difference_matrix,
    plot_distance_matrix,
    plot_score_matrix,
    save_figures,
)
from lookaround.report.observations import (
    Headline,
    Observation,
    PairMetrics,
    Verdict,
    headline,
    judge_following,
    judge_invariance,
    judge_observations,
)
from lookaround.report.paired import PairedComparison, bootstrap_interval, compare_pairs
from lookaround.report.plots import plot_pr_curves, plot_row_pr_curves, row_style
from lookaround.report.tables import (
    Table,
    average_coverage,
    average_recalls,
    average_reverse,
    average_summaries,
    beside,
    metrics_table,
    read_table_csv,
    table_one,
    table_two,
    write_table,
)
from lookaround.report.writer import write_report

__all__ = [
    "FigureFourPanels",
    "Headline",
    "Observation",
    "PairMetrics",
    "PairedComparison",
    "Table",
    "Verdict",
    "average_recalls",
    "average_reverse",
    "average_coverage",
    "average_summaries",
    "beside",
    "bootstrap_interval",
    "compare_pairs",
    "figure_four",
    "headline",
    "judge_following",
    "judge_invariance",
    "judge_observations",
    "metrics_table",
    "new_figure",
    "plot_binarised_scores",
    "plot_difference_matrix",
    "plot_distance_matrix",
    "plot_pr_curves",
    "plot_row_pr_curves",
    "plot_score_matrix",
    "read_table_csv",
    "row_style",
    "check_figure_path",
    "save_figure",
    "save_figures",
    "table_one",
    "table_two",
    "write_report",
    "write_table",
]
