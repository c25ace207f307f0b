"""The runner on real-format input: Oxford-layout folders built from the real scans."""

from __future__ import annotations

import json
import math

import numpy as np

from lookaround.data import open_sequence, write_oxford
from lookaround.experiment import load_experiment, run_experiment
from lookaround.report import read_table_csv

DAY_US = 86_400_000_000


def test_real_format_experiment_end_to_end(shared_data, tmp_path):
    real = open_sequence(shared_data / "oxford-tiny", downsample=8)
    scans = [real.scan(i) for i in range(len(real))]
    folders = []
    for day in range(4):  # four "traversals" of the same 11 real scans, a day apart
        order = np.arange(len(scans)) if day % 2 == 0 else np.arange(len(scans))[::-1]
        folder = tmp_path / f"day{day}"
        write_oxford(folder, real.timestamps + day * DAY_US, (scans[i] for i in order),
                     poses=real.poses[order])  # fmt: skip
        folders.append(folder)
    (tmp_path / "real.toml").write_text(
        "tuning_pairs = 1\n"
        "[dataset]\nkind = 'real'\n"
        f"sequences = {[str(f) for f in folders]}\n"
        "[split]\ntrain = 0.0\ntest = 1.0\n"
        "[traversals]\ntraining = [3]\n"
        "[[representations]]\nname = 'raw-polar'\n"
        "[grid]\nR = [2, 4]\nW = [2, 4]\n"
    )
    config = load_experiment(tmp_path / "real.toml")
    results = run_experiment(config, tmp_path / "out", n_workers=1)
    assert set(results.rows) == {("raw-polar", s) for s in ("nn", "seqslam", "lay")}
    table = read_table_csv(tmp_path / "out" / "table2.csv")
    # empty (NaN) cells: a sequence search's R@5, R@10, R@25
    assert all(0.0 <= v <= 1.0 or math.isnan(v) for _, values in table.rows for v in values)
    recorded = json.loads((tmp_path / "out" / "config.json").read_text())
    assert recorded["map"]["name"] == "day0"
    assert {q["name"] for q in recorded["tuning"] + recorded["final"]} == {"day1", "day2"}
    assert "Fig. 6" in (tmp_path / "out" / "report.md").read_text()
