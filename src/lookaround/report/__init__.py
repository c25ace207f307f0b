"""Reports: tables and figures. Plot functions draw on a given axis and never call show()."""

from lookaround.report.plots import new_figure, plot_pr_curves, save_figure
from lookaround.report.tables import metrics_table

__all__ = ["metrics_table", "new_figure", "plot_pr_curves", "save_figure"]
