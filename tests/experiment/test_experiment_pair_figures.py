import numpy as np

from lookaround.evaluate.grid import GridChoice
from lookaround.experiment.pair_figures import write_pair_figures
from lookaround.match import SearchConfig
from lookaround.sim.synthetic import synthetic_pair


def write_figures(out, pdf=False):
    pair = synthetic_pair(150, seed=9)
    rng = np.random.default_rng(0)
    other = pair.query_desc + rng.normal(0, 0.5, pair.query_desc.shape).astype(np.float32)
    descriptors = {"vanilla": (pair.map_desc, other), "kradar": (pair.map_desc, pair.query_desc)}
    choices = {(rep, s): GridChoice(R=10, W=10, precision_at_r80=0.5, auc=0.5)
               for rep in descriptors for s in ("seqslam", "lay")}  # fmt: skip
    settings = SearchConfig(vmin=0.8, vmax=1.2, rwindow=10)
    return write_pair_figures(out, "a vs b", pair.map_xy, pair.query_xy, descriptors, choices,
                              ["nn", "seqslam", "lay"], settings, 15.0, pdf=pdf)  # fmt: skip


def test_all_four_figures_for_both_networks(tmp_path):
    figures = write_figures(tmp_path)
    assert len(figures) == 4
    for path in figures.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"fig{n}.png" for n in (3, 4, 5, 6)]


def test_pdf_on_request_beside_every_png(tmp_path):
    figures = write_figures(tmp_path, pdf=True)
    assert [p.name for p in figures.values()] == [f"fig{n}.png" for n in (3, 4, 5, 6)]
    names = sorted(p.name for p in tmp_path.iterdir())  # no temporary files left
    assert names == sorted(f"fig{n}.{s}" for n in (3, 4, 5, 6) for s in ("png", "pdf"))
    for n in (3, 4, 5, 6):
        assert (tmp_path / f"fig{n}.pdf").read_bytes()[:5] == b"%PDF-"
