"""The paper's published numbers, to print beside ours.

Source: Gadd, De Martini, Newman, "Look Around You: Sequence-based Radar Place
Recognition with Learned Rotational Invariance", IEEE/ION PLANS 2020
(``/work/shared/paper/look-around-you.tex``): Table I (``tab:hyperpar``, the grid
search's R and W) and Table II (``tab:metrics``, means over 27 trajectory pairs of the
Oxford Radar RobotCar dataset, ground-truth radius 15 m). The paper's "vgg-16/netvlad"
is ``vanilla``, its SeqSLAM variant is ``lay``. Keys are registry names; the column titles
are those of :data:`lookaround.report.tables.COLUMNS`.
"""

from __future__ import annotations

from lookaround.report.tables import COLUMNS

TABLE_ONE: dict[tuple[str, ...], dict[str, float]] = {
    ("vanilla", "seqslam"): {"R": 34, "W": 50},
    ("kradar", "seqslam"): {"R": 37, "W": 60},
    ("vanilla", "lay"): {"R": 31, "W": 60},
    ("kradar", "lay"): {"R": 37, "W": 60},
}
"""Table I: the chosen R and W (scans) per (representation, sequence search)."""

TABLE_TWO: dict[tuple[str, ...], dict[str, float]] = {
    key: dict(zip((title for title, _ in COLUMNS), values, strict=True))
    for key, values in {
        ("vanilla", "nn"): (0.26, 0.34, 0.37, 0.29, 0.03, 0.00),
        ("kradar", "nn"): (0.37, 0.41, 0.40, 0.41, 0.16, 0.06),
        ("vanilla", "seqslam"): (0.47, 0.49, 0.37, 0.60, 0.40, 0.31),
        ("kradar", "seqslam"): (0.52, 0.53, 0.41, 0.64, 0.45, 0.37),
        ("vanilla", "lay"): (0.46, 0.48, 0.36, 0.60, 0.39, 0.32),
        ("kradar", "lay"): (0.53, 0.53, 0.42, 0.62, 0.46, 0.36),
    }.items()
}
"""Table II: the six summary columns per (representation, search), means over pairs."""

HEADLINE = "a boost of 30 % in recall at high levels of precision"
"""The paper's headline claim (its conclusion): kRadar with sequence search against its
earlier kRadar nearest-neighbour approach; in Table II, R@P=80 % 0.37 (SeqSLAM) vs 0.06."""
