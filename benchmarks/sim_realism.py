"""Real Oxford scans vs simulated scans at the same resolution: a figure and a table.

Reads the real scans in ../shared/data/oxford-tiny (mean-pooled by 7 range bins to the
simulator's default 512 x 0.3024 m), simulates scans along streets of the default city,
prints the statistics of both and their ratio, and writes docs/sim_realism.png.

Run: python benchmarks/sim_realism.py [--shared PATH] [--out docs/sim_realism.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lookaround.data import open_sequence
from lookaround.report import new_figure, save_figure
from lookaround.sim import RadarConfig, SimulationConfig, simulate
from lookaround.sim.realism import (
    AUTOCORRELATION_LAGS,
    HISTOGRAM_EDGES,
    ratio_to_reference,
    scan_statistics,
)

KEYS = ("mean_power", "noise_floor", "above_floor", "range_profile", "autocorr_azimuth",
        "autocorr_range", "histogram")  # fmt: skip


def mean_statistics(scans: list[np.ndarray]) -> dict:
    stats = [scan_statistics(s) for s in scans]
    return {k: np.mean([s[k] for s in stats], axis=0).tolist() for k in KEYS}


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=root.parent / "shared" / "data")
    parser.add_argument("--out", type=Path, default=root / "docs" / "sim_realism.png")
    args = parser.parse_args()

    real_seq = open_sequence(args.shared / "oxford-tiny")
    real = [real_seq.scan(i)[:, : 512 * 7].reshape(400, 512, 7).mean(axis=2)
            for i in range(len(real_seq))]  # fmt: skip
    day = simulate(SimulationConfig(seed=0, n_days=1, rainy_probability=0.0))[0]  # fair day
    picks = np.linspace(0, len(day) - 1, 24).astype(int)
    sim = [day.scan(int(i)) for i in picks]
    r, s = mean_statistics(real), mean_statistics(sim)

    print(
        f"real: {len(real)} Oxford scans mean-pooled to 400 x 512 x 0.3024 m; "
        f"simulated: {len(sim)} scans of {day.name}, {RadarConfig().n_bins} bins"
    )
    print("| statistic | real | simulated | sim / real |")
    print("|---|---|---|---|")
    ratios = ratio_to_reference(s, r)
    for key in ("mean_power", "noise_floor", "above_floor"):
        print(f"| {key} | {r[key]:.4f} | {s[key]:.4f} | {s[key] / r[key]:.2f} |")
    for key in ("autocorr_azimuth", "autocorr_range"):
        for i, lag in enumerate(AUTOCORRELATION_LAGS):
            ratio = ratios[f"{key}_lag{lag}"]
            print(f"| {key} lag {lag} | {r[key][i]:.3f} | {s[key][i]:.3f} | {ratio:.2f} |")
    worst = max(max(v, 1 / v) for v in ratios.values())
    print(f"largest factor between real and simulated: {worst:.2f}")

    fig, axes = new_figure(width=12, height=7)
    fig.clear()
    grid = fig.subplots(2, 3)
    for ax, scan, title in ((grid[0, 0], real[5], "real Oxford scan (pooled)"),
                            (grid[0, 1], sim[5], "simulated scan")):  # fmt: skip
        ax.imshow(scan, aspect="auto", cmap="magma", vmin=0, vmax=0.4, interpolation="nearest")
        ax.set_title(title)
        ax.set_xlabel("range bin")
        ax.set_ylabel("azimuth")
    centres = (HISTOGRAM_EDGES[:-1] + HISTOGRAM_EDGES[1:]) / 2
    grid[0, 2].semilogy(centres, np.maximum(r["histogram"], 1e-6), label="real")
    grid[0, 2].semilogy(centres, np.maximum(s["histogram"], 1e-6), label="simulated")
    grid[0, 2].set_title("power histogram")
    grid[0, 2].set_xlabel("power")
    grid[0, 2].legend()
    grid[1, 0].plot(np.arange(10) / 10 + 0.05, r["range_profile"], "o-", label="real")
    grid[1, 0].plot(np.arange(10) / 10 + 0.05, s["range_profile"], "o-", label="simulated")
    grid[1, 0].set_title("mean power along range")
    grid[1, 0].set_xlabel("fraction of max range")
    grid[1, 0].legend()
    for ax, key in ((grid[1, 1], "autocorr_azimuth"), (grid[1, 2], "autocorr_range")):
        ax.plot(AUTOCORRELATION_LAGS, r[key], "o-", label="real")
        ax.plot(AUTOCORRELATION_LAGS, s[key], "o-", label="simulated")
        ax.set_title(key.replace("_", " "))
        ax.set_xlabel("lag (bins)")
        ax.set_ylim(0, 1)
        ax.legend()
    del axes
    print(f"figure: {save_figure(fig, args.out, dpi=80)}")


if __name__ == "__main__":
    main()
