import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.evaluate import pr_curve
from lookaround.match.registry import SEARCHES
from lookaround.report import new_figure, plot_pr_curves, plot_row_pr_curves, row_style
from lookaround.report.figures import (
    FigureFourPanels,
    figure_four,
    plot_binarised_scores,
    plot_difference_matrix,
    plot_distance_matrix,
    plot_score_matrix,
    save_figures,
)
from lookaround.report.plots import COLOURS, LINE_STYLES
from lookaround.represent.registry import REPRESENTATIONS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
RNG = np.random.default_rng(0)


def matrix(n_map: int = 6, n_query: int = 5) -> np.ndarray:
    return RNG.uniform(0, 10, size=(n_map, n_query))


def test_distance_matrix_draws_the_input_rows_as_map_near_dark():
    D = matrix()
    fig, ax = new_figure()
    plot_distance_matrix(ax, D)
    image = ax.images[0]
    np.testing.assert_array_equal(image.get_array(), D)
    assert image.get_cmap().name == "gray"  # 0 m -> black
    assert ax.get_xlabel() == "query scan" and ax.get_ylabel() == "map scan"
    assert len(fig.axes) == 2  # the colour bar


def test_difference_matrix_draws_the_input():
    D = matrix(3, 7)
    _, ax = new_figure()
    plot_difference_matrix(ax, D, title="raw", colorbar=False)
    np.testing.assert_array_equal(ax.images[0].get_array(), D)
    assert ax.get_title() == "raw"


def test_score_matrix_masks_the_undefined_scores():
    S = matrix()
    S[:, :2] = np.nan
    _, ax = new_figure()
    plot_score_matrix(ax, S)
    data = ax.images[0].get_array()
    np.testing.assert_array_equal(np.ma.getmaskarray(data), np.isnan(S))
    np.testing.assert_array_equal(data.compressed(), S[~np.isnan(S)])


def test_binarised_scores_accept_at_or_below_the_threshold():
    S = np.array([[0.1, 0.5, np.nan], [0.9, 0.5, 0.2]])
    _, ax = new_figure()
    plot_binarised_scores(ax, S, threshold=0.5)
    np.testing.assert_array_equal(ax.images[0].get_array(), [[1, 1, 0], [0, 1, 1]])


def test_figure_four_and_pr_curves_are_written_as_pngs(tmp_path):
    scores = matrix()
    scores[:, 0] = np.nan
    panels = FigureFourPanels(*(matrix() for _ in range(4)), *(scores.copy() for _ in range(4)))
    fig = figure_four(panels)
    assert len([ax for ax in fig.axes if ax.images]) == 8
    np.testing.assert_array_equal(fig.axes[0].images[0].get_array(), panels.vanilla_difference)
    paths = save_figures(fig, tmp_path / "fig4", pdf=True)
    assert paths == [tmp_path / "fig4.png", tmp_path / "fig4.pdf"]
    assert paths[0].read_bytes()[:8] == PNG_MAGIC
    assert paths[1].read_bytes()[:5] == b"%PDF-"

    fig, ax = new_figure()
    curve = pr_curve(np.arange(4.0), np.array([True, True, False, True]), n_positives=4)
    plot_pr_curves(ax, {"kRadar LAY": curve})
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), curve.recall)
    (png,) = save_figures(fig, tmp_path / "fig6")
    assert png.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize(
    "call, argument",
    [
        (lambda ax: plot_distance_matrix(ax, np.zeros(5)), "distances"),
        (lambda ax: plot_distance_matrix(ax, -np.ones((2, 2))), "distances"),
        (lambda ax: plot_difference_matrix(ax, np.full((2, 2), np.nan)), "difference"),
        (lambda ax: plot_score_matrix(ax, np.zeros((0, 3))), "scores"),
        (lambda ax: plot_score_matrix(ax, np.full((2, 2), np.inf)), "scores"),
        (lambda ax: plot_binarised_scores(ax, np.zeros((2, 2)), np.nan), "threshold"),
    ],
)
def test_bad_matrices_name_the_argument(call, argument):
    _, ax = new_figure()
    with pytest.raises(InputError, match=argument):
        call(ax)


def test_figure_four_refuses_mismatched_shapes():
    arrays = [matrix() for _ in range(8)]
    arrays[6] = matrix(6, 4)
    with pytest.raises(InputError, match="kradar_forward has shape"):
        figure_four(FigureFourPanels(*arrays))


def test_fig_six_gives_each_row_its_own_colour_and_line_style():
    """A dozen curves and more: one colour per representation, one line style and width per
    search, no two rows drawn alike."""
    from matplotlib import colormaps

    assert len(REPRESENTATIONS) <= len(colormaps[COLOURS].colors)  # else colours repeat
    assert len(SEARCHES) <= len(LINE_STYLES)
    curve = pr_curve(np.arange(4.0), np.array([True, True, False, True]), n_positives=4)
    rows = [(r, s) for r in REPRESENTATIONS for s in SEARCHES]
    assert len(rows) >= 12
    _, ax = new_figure()
    plot_row_pr_curves(ax, {row: curve for row in rows})
    drawn = {
        line.get_label(): (line.get_color(), line.get_linestyle(), line.get_linewidth())
        for line in ax.lines
    }
    assert len(drawn) == len(rows) and len(set(drawn.values())) == len(rows)
    assert drawn["kRadar LAY"][0] == drawn["kRadar NN"][0] != drawn["vanilla LAY"][0]
    assert drawn["kRadar LAY"][1] == drawn["vanilla LAY"][1] != drawn["kRadar SeqSLAM"][1]
    assert row_style("kradar", "lay") == row_style("kradar", "lay")  # the same in every figure
    with pytest.raises(InputError, match="search 'bfs'"):
        row_style("kradar", "bfs")
