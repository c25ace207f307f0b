import numpy as np
import pytest

from lookaround.app.demo import run_demo
from lookaround.core.errors import InputError
from lookaround.core.geometry import nearest_distance
from lookaround.sim.synthetic import synthetic_pair


def test_deterministic_per_seed():
    a, b, c = synthetic_pair(200, seed=5), synthetic_pair(200, seed=5), synthetic_pair(200, seed=6)
    np.testing.assert_array_equal(a.map_desc, b.map_desc)
    np.testing.assert_array_equal(a.query_xy, b.query_xy)
    assert not np.array_equal(a.map_desc, c.map_desc)


def test_query_reverses_the_last_stretch_along_the_route():
    p = synthetic_pair(400, reverse_fraction=0.25, seed=1)
    assert p.query_reversed.sum() == 100 and not p.query_reversed[:300].any()
    assert (nearest_distance(p.map_xy, p.query_xy) < 5).all()  # same route, lane offset
    # driving order: the map index of the closest map scan increases, then decreases
    closest = np.argmin(np.linalg.norm(p.map_xy[:, None] - p.query_xy[None], axis=2), axis=0)
    assert np.corrcoef(np.arange(300), closest[:300])[0, 1] > 0.95
    assert np.corrcoef(np.arange(100), closest[300:])[0, 1] < -0.95


def test_descriptors_are_closer_at_the_same_place():
    p = synthetic_pair(400, noise=0.5, aliased_fraction=0.0, seed=2)
    closest = np.argmin(np.linalg.norm(p.map_xy[:, None] - p.query_xy[None], axis=2), axis=0)
    same = np.linalg.norm(p.map_desc[closest] - p.query_desc, axis=1)
    other = np.linalg.norm(p.map_desc[(closest + 200) % 400] - p.query_desc, axis=1)
    assert np.median(same) < 0.8 * np.median(other)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_map": 3}, "n_map must be >= 10"),
        ({"spacing": 0}, "spacing"),
        ({"reverse_fraction": 1.0}, "reverse_fraction"),
        ({"noise": -1}, "noise"),
        ({"aliased_fraction": 2}, "aliased_fraction"),
        ({"dim": 0}, "dim"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(InputError, match=message):
        synthetic_pair(**kwargs)


def test_demo_shows_the_papers_effects(tmp_path):
    result = run_demo(tmp_path, n_scans=600, seed=0)
    s = result.summaries
    for summary in s.values():
        for value in summary.to_dict().values():
            assert 0.0 <= value <= 1.0
    # the mirrored search recovers the reversed stretch that forward SeqSLAM misses
    assert s["LAY"].auc > s["SeqSLAM"].auc + 0.1
    # sequences beat single-scan matching at high precision
    assert s["LAY"].recall_at_p80 > s["NN top-1"].recall_at_p80 + 0.1
    assert all(path.exists() for path in result.files)


@pytest.mark.parametrize("seed, message", [(-1, "seed must be >= 0"), (2**63, "< 2\\*\\*63"),
                                           (1.5, "seed must be an integer")])  # fmt: skip
def test_seeds_are_checked_wherever_they_are_given(seed, message):
    from lookaround.represent.config import TrainConfig
    from lookaround.represent.registry import RepresentationSpec
    from lookaround.sim import SimulationConfig, simulate

    for make in (
        lambda: synthetic_pair(20, seed=seed),
        lambda: simulate(SimulationConfig(seed=seed, n_days=1)),
        lambda: TrainConfig(seed=seed),
        lambda: RepresentationSpec("kradar", seed=seed),
    ):
        with pytest.raises(InputError, match=message):
            make()
