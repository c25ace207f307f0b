"""The paper's figures for one map/query pair of an experiment (Figs. 3-6).

Drawn from the cached descriptors of the pair's test portions, at the (R, W) the grid
search chose:

- Fig. 3: the ground-truth distance matrix;
- Fig. 4: difference matrices before and after enhancement, and forward / backward
  match-score matrices (:func:`lookaround.match.trajectory_costs`), for vanilla and kRadar
  (only when the experiment has both);
- Fig. 5: binarised match-score matrices of the forward search and of the mirrored
  search (LAY), for kRadar or else the last representation. Thresholds: the 5th
  percentile of the forward scores and the 2nd of the mirrored ones, so that, as in the
  paper, the forward search is allowed more matches and still misses reverse revisits;
- Fig. 6: the PR curves of every (representation, search) row on this pair, one colour
  per representation and one line style per search
  (:func:`lookaround.report.plots.row_style`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from lookaround.core.geometry import distance_matrix
from lookaround.evaluate import evaluate_ball_search, evaluate_matches
from lookaround.evaluate.grid import GridChoice
from lookaround.match import (
    Direction,
    SearchConfig,
    difference_matrix,
    enhance_contrast,
    search_difference,
    trajectory_costs,
)
from lookaround.match.pipeline import Odometry
from lookaround.match.registry import search_direction
from lookaround.report import new_figure, plot_row_pr_curves
from lookaround.report.figures import (
    FigureFourPanels,
    figure_four,
    plot_binarised_scores,
    plot_distance_matrix,
    save_figures,
)
from lookaround.report.names import display_name

FORWARD_PERCENTILE = 5.0
MIRRORED_PERCENTILE = 2.0


def write_pair_figures(
    out_dir: str | Path,
    pair_name: str,
    map_xy: np.ndarray,
    query_xy: np.ndarray,
    descriptors: Mapping[str, tuple[np.ndarray, np.ndarray]],
    choices: Mapping[tuple[str, str], GridChoice],
    searches: Sequence[str],
    settings: SearchConfig,
    radius: float,
    pdf: bool = False,
    distances: Mapping[str, str] | None = None,
    odometry: Odometry | None = None,
) -> dict[str, Path]:
    """Write ``fig3.png`` ... ``fig6.png`` for one pair; return ``{caption: PNG path}``.

    Args:
        descriptors: ``{representation: (map (n_map, d), query (n_query, d))}`` of the
            pair's test portions.
        choices: the grid search's ``(R, W)`` per (representation, sequence search).
        settings: the searches' velocities and ``rwindow``; R, W and the direction are
            replaced by each search's.
        radius: ground-truth radius, metres.
        pdf: write each figure as ``figN.pdf`` too.
        distances: ``{representation: distance name}`` where it is not the Euclidean one
            (:class:`lookaround.match.Distance`).
        odometry: the map's and the query's odometry distances, metres, for the spaced
            searches (:data:`lookaround.match.pipeline.Odometry`).
    """
    out = Path(out_dir)
    figures: dict[str, Path] = {}

    fig, ax = new_figure()
    plot_distance_matrix(ax, distance_matrix(map_xy, query_xy), title=f"ground truth, {pair_name}")
    figures["Fig. 3: ground-truth distances (m)"] = save_figures(fig, out / "fig3", pdf=pdf)[0]

    def chosen(rep: str) -> GridChoice | None:
        return choices.get((rep, "lay")) or choices.get((rep, "seqslam"))

    distances = distances or {}
    differences = {
        rep: difference_matrix(m, q, distances.get(rep, "euclidean"))
        for rep, (m, q) in descriptors.items()
    }
    matrices = {}
    for rep, D in differences.items():
        choice = chosen(rep)
        if choice is None:
            continue
        DD = enhance_contrast(D, R=choice.R)
        chosen_settings = settings.replace(R=choice.R, W=choice.W)
        costs = {
            way.value: np.where(np.isinf(c), np.nan, c)
            for way in Direction
            for c in [trajectory_costs(DD, chosen_settings.replace(direction=way))]
        }
        matrices[rep] = (D, DD, costs)

    if "vanilla" in matrices and "kradar" in matrices:
        (vd, vdd, vc), (kd, kdd, kc) = matrices["vanilla"], matrices["kradar"]
        panels = FigureFourPanels(
            vd, vdd, kd, kdd, vc["forward"], vc["backward"], kc["forward"], kc["backward"]
        )
        caption = "Fig. 4: difference and match-score matrices, vanilla vs kRadar"
        figures[caption] = save_figures(figure_four(panels), out / "fig4", pdf=pdf)[0]

    if matrices:
        rep = "kradar" if "kradar" in matrices else list(matrices)[-1]
        costs = matrices[rep][2]
        fig = new_figure(width=10, height=4)[0]
        fig.clear()
        left, right = fig.subplots(1, 2)
        for ax, search, pct in (
            (left, "seqslam", FORWARD_PERCENTILE),
            (right, "lay", MIRRORED_PERCENTILE),
        ):
            scores = costs[search_direction(search)]
            threshold = float(np.nanpercentile(scores, pct))
            plot_binarised_scores(
                ax,
                scores,
                threshold,
                title=f"{display_name(rep)}, {display_name(search)}: lowest {pct:g} % of scores",
            )
        figures["Fig. 5: binarised match scores"] = save_figures(fig, out / "fig5", pdf=pdf)[0]

    curves = {}
    for rep, D in differences.items():
        for search in searches:
            if search == "nn":
                curves[rep, search] = evaluate_ball_search(D, map_xy, query_xy, radius).curve
                continue
            choice = choices.get((rep, search))
            if choice is None:
                continue
            search_settings = settings.replace(
                R=choice.R, W=choice.W, direction=search_direction(search)
            )
            matches = search_difference(D, search_settings, search, odometry)
            curves[rep, search] = evaluate_matches(matches, map_xy, query_xy, radius).curve
    fig, ax = new_figure(width=6, height=5)
    plot_row_pr_curves(ax, curves)
    ax.set_title(f"PR curves, {pair_name}")
    figures["Fig. 6: precision-recall curves"] = save_figures(fig, out / "fig6", pdf=pdf)[0]
    return figures
