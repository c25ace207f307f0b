"""Real Oxford scans vs simulated scans at the same resolution: a table, a classifier and a
figure.

Reads the real scans in ../shared/data/oxford-tiny (11 consecutive scans, mean-pooled by
7 range bins to the simulator's default 512 x 0.3024 m), simulates runs of 11 consecutive
scans on moving stretches of a fair day of the default benchmark at each seed, and prints
for each statistic the real value, the simulated value and their ratio (acceptance: every
ratio within 0.8-1.25 at every seed), and each range band's weakest returns on a log
scale (the floor's share, the share just above it, the mean log level of the weak bins;
acceptance: within the same tolerance). Then a logistic regression on simple features of
50 x 64 patches (the weak returns among them), cross-validated with whole scans held out,
tries to tell real patches from simulated ones (acceptance: AUC <= 0.8), also refitted on
each range band alone and after each band's power distribution is mapped onto the real
one (what is left is the arrangement of the returns), and the same test between simulated
scans only, one stretch against many, as the reference for what sampling a single real
street finds by itself, and against simulated scans at the real scans' own place along
the recorded Oxford routes (../shared/data/oxford-routes). Writes docs/sim_realism.png: a
real and a simulated scan, polar and Cartesian, and the statistics.

Run: python benchmarks/sim_realism.py [--shared PATH] [--seeds 0 1] [--out docs/sim_realism.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import GroupKFold, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from lookaround.core.geometry import arc_length, transform_points
from lookaround.data import open_sequence
from lookaround.data.align import align_traversals
from lookaround.data.cartesian import polar_to_cartesian
from lookaround.data.kitti import load_kitti
from lookaround.data.poses import read_oxford_odometry
from lookaround.data.sequence import Trajectory
from lookaround.report import new_figure, save_figure
from lookaround.sim import RadarConfig, SimulationConfig, simulate
from lookaround.sim.output import native_levels, pooling_lattice
from lookaround.sim.realism import (
    AUTOCORRELATION_LAGS,
    HISTOGRAM_EDGES,
    PATCH_SHAPE,
    PERCENTILES,
    TRAVEL_DISTANCES,
    WEAK_RETURNS,
    band_quantiles,
    band_weak_returns,
    floor_clustering,
    match_band_distributions,
    native_count_ratios,
    native_transitions,
    patch_features,
    point_falloff,
    quiet_azimuth_gain,
    ratio_to_reference,
    scan_statistics,
    streaks,
    travel_correlation,
)

KEYS = ("mean_power", "noise_floor", "above_floor", "percentiles", "bright_regions",
        "range_profile", "autocorr_azimuth", "autocorr_range", "histogram")  # fmt: skip
TOLERANCE = (0.8, 1.25)
RUN = 11  # consecutive scans per simulated run, as many as the real sample has
BAND_QUANTILES = (0.5, 0.75, 0.9, 0.99, 0.999)
MATCHED_RANKS = ((0.0, 1.0), (0.5, 0.95), (0.99, 1.0))  # parts of each band's distribution


def mean_statistics(runs: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Statistics averaged over every scan of every run; travel correlation over the runs'
    pairs. ``runs``: ``(scans (N, A, B), travelled (N,))`` each."""
    stats = [scan_statistics(s) for scans, _ in runs for s in scans]
    out = {k: np.mean([s[k] for s in stats], axis=0).tolist() for k in KEYS}
    per_run = np.array([travel_correlation(scans, t) for scans, t in runs])
    out["travel_correlation"] = np.nanmean(per_run, axis=0).tolist()
    return out


def simulated_runs(seed: int, n_runs: int) -> tuple[str, list[tuple[np.ndarray, np.ndarray]]]:
    """``n_runs`` runs of consecutive scans where the vehicle moves (> 3 m/s), spread over
    a fair-weather map day of the default benchmark at ``seed``."""
    day = simulate(SimulationConfig(seed=seed, n_days=1, rainy_probability=0.0))[0]
    step = np.linalg.norm(np.diff(day.poses[:, :2], axis=0), axis=1)
    moving = np.convolve(step > 0.75, np.ones(RUN - 1), "valid") == RUN - 1  # 3 m/s at 4 Hz
    starts = np.flatnonzero(moving)
    starts = starts[np.linspace(0, len(starts) - 1, n_runs).astype(int)]
    runs = []
    for s in starts:
        scans = np.stack([day.scan(int(i)) for i in range(s, s + RUN)])
        travelled = np.concatenate([[0.0], np.cumsum(step[s : s + RUN - 1])])
        runs.append((scans, travelled))
    return day.name, runs


FEATURES = ([f"hist_{k}" for k in range(8)] + ["p10", "p50", "p90", "p99", "mean", "std",
            "grad_azimuth", "grad_range", "autocorr_azimuth_1", "autocorr_azimuth_2",
            "autocorr_range_1", "autocorr_range_2", *WEAK_RETURNS, "range_band"])  # fmt: skip


def same_place_scans(shared: Path, timestamps: np.ndarray, seed: int) -> tuple[list, float]:
    """One fair-weather scan of each of the 27 simulated Oxford traversals at the real
    scans' own place, the same street with simulated buildings: oxford-tiny's odometry
    (which chains its traversal from the start) aligned to the first route of
    ``shared/oxford-routes/poses`` (the simulation's frame), and from each simulated
    traversal the scan nearest the real scan ``k % 11``. Also returns how far along that
    route the real scans begin, metres."""
    ts, poses = read_oxford_odometry(shared / "oxford-tiny" / "gt" / "radar_odometry.csv")
    rows = np.searchsorted(ts, timestamps)
    routes = sorted((shared / "oxford-routes" / "poses").glob("*_gt.txt.gz"))
    route = load_kitti(routes[0]).trajectory
    tiny = Trajectory("oxford-tiny", ts, poses, "odometry")
    T = align_traversals(route, [tiny]).alignments[0].T_map_query
    place = transform_points(T, poses[rows, :2])
    nearest = int(np.argmin(np.linalg.norm(route.xy - place[0], axis=1)))
    start = float(arc_length(route.xy)[nearest])
    config = SimulationConfig(seed=seed, routes=tuple(str(r) for r in routes),
                              n_days=len(routes), rainy_probability=0.0)  # fmt: skip
    scans = []
    for k, day in enumerate(simulate(config)):
        i = int(np.argmin(np.linalg.norm(day.poses[:, :2] - place[k % len(place)], axis=1)))
        scans.append(day.scan(i))
    return scans, start


def patch_table(real: list[np.ndarray], sim: list[np.ndarray]):
    """Patch features ``x``, labels ``y`` (1 real) and scan of origin ``g`` of both sets."""
    features, labels, groups = [], [], []
    for label, scans in ((1, real), (0, sim)):
        for scan in scans:
            f = patch_features(scan)
            features.append(f)
            labels.append(np.full(len(f), label))
            groups.append(np.full(len(f), len(groups)))
    return np.concatenate(features), np.concatenate(labels), np.concatenate(groups)


def classifier_auc(x: np.ndarray, y: np.ndarray, g: np.ndarray) -> float:
    """Cross-validated AUC of a logistic regression telling real patches from simulated
    ones, whole scans held out together (5 folds)."""
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
    score = cross_val_predict(model, x, y, groups=g, cv=GroupKFold(5), method="decision_function")
    return float(roc_auc_score(y, score))


def band_aucs(x: np.ndarray, y: np.ndarray, g: np.ndarray) -> dict[float, float]:
    """The classifier refitted on the patches of each range band alone (the band's first
    bin / n_bins, ``range_band``): its cross-validated AUC per band."""
    band = x[:, FEATURES.index("range_band")]
    return {float(b): classifier_auc(x[band == b], y[band == b], g[band == b])
            for b in np.unique(band)}  # fmt: skip


def print_band_distributions(real: list[np.ndarray], sim: list[np.ndarray]) -> None:
    """Each range band's power quantiles, real against simulated, in the sensor's output
    counts (1/255); then the patch classifier refitted after the simulated scans' power
    distribution in each band is mapped onto the real one (whole, or only part of it):
    what it still finds is the arrangement of the returns, not their levels."""
    real, sim = np.stack(real), np.stack(sim)
    counts = {name: band_quantiles(s, BAND_QUANTILES) * 255
              for name, s in (("real", real), ("sim", sim))}  # fmt: skip
    width = PATCH_SHAPE[1] * RadarConfig().range_resolution
    print("| band (m) | " + " | ".join(f"q{q:g} real / sim" for q in BAND_QUANTILES) + " |")
    print("|---|" + "---|" * len(BAND_QUANTILES))
    for b, (r, s) in enumerate(zip(counts["real"], counts["sim"], strict=True)):
        cells = " | ".join(f"{x:.1f} / {y:.0f}" for x, y in zip(r, s, strict=True))
        print(f"| {b * width:.0f}-{(b + 1) * width:.0f} | {cells} |")
    matched = []
    for ranks in MATCHED_RANKS:
        mapped = match_band_distributions(sim, real, ranks=ranks)
        auc = classifier_auc(*patch_table(list(real), list(mapped)))
        matched.append(f"ranks {ranks[0]:g}-{ranks[1]:g} {auc:.3f}")
    print("classifier with each band's simulated power distribution mapped onto the real "
          "one, by rank (a diagnostic): " + ", ".join(matched))  # fmt: skip


def print_weak_returns(real: np.ndarray, sims: dict[int, np.ndarray]) -> float:
    """Each range band's weakest returns on a log scale (:func:`band_weak_returns`), real
    against every scan of the simulated runs at each seed, with their ratios; returns the
    largest factor between them."""
    width = PATCH_SHAPE[1] * RadarConfig().range_resolution
    reference = band_weak_returns(real)
    ratios = {s: band_weak_returns(scans) / reference for s, scans in sims.items()}
    print("| band (m) | " + " | ".join(f"{k} real / " + " / ".join(f"seed {s}" for s in sims)
                                      for k in WEAK_RETURNS) + " |")  # fmt: skip
    print("|---|" + "---|" * len(WEAK_RETURNS))
    for b, row in enumerate(reference):
        cells = [f"{row[k]:.3f} / " + " / ".join(f"{ratios[s][b, k]:.2f}" for s in sims)
                 for k in range(len(WEAK_RETURNS))]  # fmt: skip
        print(f"| {b * width:.0f}-{(b + 1) * width:.0f} | " + " | ".join(cells) + " |")
    every = np.concatenate([r.ravel() for r in ratios.values()])
    return float(np.max(np.maximum(every, 1 / every)))


LATTICE_STEPS = (6, 9, 12, 15, 18)  # output steps 1-3 native levels above the floor


def print_lattice_steps(real: np.ndarray, sims: dict[int, np.ndarray]) -> None:
    """How often bins sit at each of the first output steps above the floor that pooling
    7 native 8-bit levels gives (:func:`lookaround.sim.output.pooling_lattice`: 6 = one
    native bin at 2 power counts, 9 = one at 3, 12 = two at 2, ...), per range band, real
    against every scan of the simulated runs at each seed, and the share of bins off that
    lattice (none in the real scans)."""
    width = PATCH_SHAPE[1] * RadarConfig().range_resolution
    lattice = pooling_lattice(RadarConfig().native_per_bin, RadarConfig().db_per_unit)
    sets = {"real": real, **{f"seed {s}": scans for s, scans in sims.items()}}
    steps = {
        k: np.rint(v * 255 * RadarConfig().native_per_bin).astype(int) for k, v in sets.items()
    }
    print("| band (m) | " + " | ".join(f"step {k}: " + " / ".join(sets) for k in LATTICE_STEPS)
          + " | off the lattice: " + " / ".join(sets) + " |")  # fmt: skip
    print("|---|" + "---|" * (len(LATTICE_STEPS) + 1))
    for b in range(real.shape[2] // PATCH_SHAPE[1]):
        band = {
            k: v[:, :, b * PATCH_SHAPE[1] : (b + 1) * PATCH_SHAPE[1]] for k, v in steps.items()
        }
        cells = [
            " / ".join(f"{np.mean(v == k):.4f}" for v in band.values()) for k in LATTICE_STEPS
        ]
        cells.append(" / ".join(f"{np.mean(~lattice[v]):.4f}" for v in band.values()))
        print(f"| {b * width:.0f}-{(b + 1) * width:.0f} | " + " | ".join(cells) + " |")


NATIVE_BANDS = ((39.0, 58.0), (116.0, 155.0))  # metres: a busy range, the quietest one
NATIVE_COUNTS = (2, 3, 4, 5, 6)  # power counts whose native levels no other count shares
NATIVE_PAIRS = ((9, 0), (12, 6), (6, 6), (0, 0))  # native levels, one bin to the next


def print_native_bins(native: np.ndarray) -> None:
    """The real native 8-bit bins (``native`` ``(n_scans, n_azimuths, n_native)`` levels)
    of :data:`NATIVE_BANDS` against the native bins the output table models for a uniform
    diffuse stretch (:func:`lookaround.sim.output.native_levels`) at the receiver noise
    alone and 2 dB above it, with the configured looks and with one: the share at the
    floor, how the floor clusters into pooled bins, how many more bins hold c counts than
    c + 1, and level-to-level transitions."""
    config = RadarConfig()
    cell = config.speckle_cell / config.native_resolution
    rows = {}
    for near, far in NATIVE_BANDS:
        lo, hi = (int(m / config.native_resolution) for m in (near, far))
        lo = -(-lo // config.native_per_bin) * config.native_per_bin  # on a pooled bin
        rows[f"real {near:.0f}-{far:.0f} m"] = native[..., lo:hi]
    for looks in sorted({config.diffuse_looks, 1}, reverse=True):
        for db in (0.0, 2.0):
            rows[f"model, {looks} look{'s' * (looks > 1)}, noise + {db:g} dB"] = native_levels(
                db / 10,
                400_000,
                cell,
                config.noise_counts,
                config.db_per_unit,
                looks,
                uncorrelated=config.uncorrelated_share,
            )
    heads = [f"{c}:{c + 1} counts" for c in NATIVE_COUNTS] + [f"{a}->{b}" for a, b in NATIVE_PAIRS]
    print("| native bins | at the floor | all 7 of a pooled bin / 1 | " + " | ".join(heads) + " |")
    print("|---|---|---|" + "---|" * len(heads))
    for name, levels in rows.items():
        ratios = native_count_ratios(levels, config.db_per_unit, NATIVE_COUNTS)
        moves = native_transitions(levels, NATIVE_PAIRS)
        cells = [f"{x:.2f}" for x in ratios] + [f"{x:.4f}" for x in moves]
        clustered = floor_clustering(levels, config.native_per_bin)
        print(
            f"| {name} | {np.mean(levels == 0):.3f} | {clustered:.3f} | "
            + " | ".join(cells)
            + " |"
        )


def one_scan_a_run(runs: list[tuple[np.ndarray, np.ndarray]], skip: int = -1) -> list:
    """One scan of each run (scan ``k % RUN`` of run ``k``), leaving run ``skip`` out."""
    return [scans[k % RUN] for k, (scans, _) in enumerate(runs) if k != skip]


def one_stretch_auc(runs: list[tuple[np.ndarray, np.ndarray]], stretches: int = 8) -> np.ndarray:
    """The classifier's AUC between simulated scans only: the ``RUN`` consecutive scans of
    one stretch against one scan of each other run, for ``stretches`` evenly spaced
    stretches. The real sample is one street; this is what that alone lets the test find
    when both sides come from the same simulator."""
    aucs = []
    for k in np.linspace(0, len(runs) - 1, stretches).astype(int):
        others = one_scan_a_run(runs, skip=k)
        aucs.append(classifier_auc(*patch_table(list(runs[k][0]), others)))
    return np.array(aucs)


def print_features(x: np.ndarray, y: np.ndarray, top: int = 8) -> None:
    """The features that separate real from simulated patches most: each one's own AUC
    (0.5 = useless, either way round) and its standardised coefficient in the logistic
    regression fitted on all patches (positive: more of it reads as real)."""
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)).fit(x, y)
    coef = model[-1].coef_[0]
    single = np.array([roc_auc_score(y, x[:, k]) for k in range(x.shape[1])])
    order = np.argsort(-np.abs(single - 0.5))[:top]
    print("| feature | real mean | simulated mean | own AUC | coefficient |")
    print("|---|---|---|---|---|")
    for k in order:
        print(f"| {FEATURES[k]} | {x[y == 1, k].mean():.4g} | {x[y == 0, k].mean():.4g} | "
              f"{single[k]:.3f} | {coef[k]:+.2f} |")  # fmt: skip
    strongest = np.argsort(-np.abs(coef))[:top]
    print("largest coefficients: " + ", ".join(f"{FEATURES[k]} {coef[k]:+.1f}" for k in strongest))


def print_table(r: dict, sims: dict[int, dict]) -> float:
    """Print real, simulated and ratio per statistic and seed; return the worst factor."""
    seeds = list(sims)
    head = " | ".join(f"seed {s} | ratio" for s in seeds)
    print(f"| statistic | real | {head} |")
    print("|---|---|" + "---|---|" * len(seeds))
    rows = [(k, k, None) for k in ("mean_power", "noise_floor", "above_floor", "bright_regions")]
    for key, labels in (("percentiles", PERCENTILES),
                        ("autocorr_azimuth", AUTOCORRELATION_LAGS),
                        ("autocorr_range", AUTOCORRELATION_LAGS),
                        ("travel_correlation", TRAVEL_DISTANCES)):  # fmt: skip
        rows += [(f"{key}_{v:g}", key, i) for i, v in enumerate(labels)]
    ratios = {s: ratio_to_reference(sims[s], r) for s in seeds}
    worst = 1.0
    for name, key, i in rows:
        real_value = r[key] if i is None else r[key][i]
        cells = []
        for s in seeds:
            value = sims[s][key] if i is None else sims[s][key][i]
            ratio = ratios[s][name]
            worst = max(worst, ratio, 1 / ratio)
            flag = "" if TOLERANCE[0] <= ratio <= TOLERANCE[1] else " (out)"
            cells.append(f"{value:.4g} | {ratio:.2f}{flag}")
        print(f"| {name} | {real_value:.4g} | " + " | ".join(cells) + " |")
    return worst


def print_artefacts(sets: dict[str, list[np.ndarray]]) -> None:
    """Per set of scans: azimuth-wide streaks (:func:`streaks`) per scan, the share one
    azimuth wide, their median and 90th-percentile strength, the receiver's gain seen
    on the quiet far range (:func:`quiet_azimuth_gain`) and how far bright point-like
    returns fall one azimuth off their peak (:func:`point_falloff`, median)."""
    print("| scans | streaks a scan | one azimuth wide | strength median / p90 | "
          "quiet far range: CV of azimuth means | correlation of two far bands | "
          "points: dB down one azimuth off the peak |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name, scans in sets.items():
        found = [streaks(s) for s in scans]
        widths = np.array([w for f in found for _, w, _ in f])
        strength = np.array([x for f in found for _, _, x in f])
        gain = np.array([quiet_azimuth_gain(s) for s in scans])
        falloff = np.concatenate([point_falloff(s) for s in scans])
        print(f"| {name} | {np.mean([len(f) for f in found]):.1f} | "
              f"{np.mean(widths == 1) if len(widths) else float('nan'):.2f} | "
              f"{np.median(strength) if len(strength) else float('nan'):.2f} / "
              f"{np.percentile(strength, 90) if len(strength) else float('nan'):.2f} | "
              f"{gain[:, 0].mean():.3f} | {gain[:, 1].mean():.3f} | "
              f"{np.median(falloff):.2f} ({len(falloff)} peaks) |")  # fmt: skip


def main() -> None:
    root = Path(__file__).resolve().parents[1]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shared", type=Path, default=root.parent / "shared" / "data")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--runs", type=int, default=30, help="simulated runs per seed")
    parser.add_argument("--out", type=Path, default=root / "docs" / "sim_realism.png")
    args = parser.parse_args()

    real_seq = open_sequence(args.shared / "oxford-tiny")
    real = np.stack([real_seq.scan(i)[:, : 512 * 7].reshape(400, 512, 7).mean(axis=2)
                     for i in range(len(real_seq))])  # fmt: skip
    real_step = np.linalg.norm(np.diff(real_seq.trajectory.poses[:, :2], axis=0), axis=1)
    r = mean_statistics([(real, np.concatenate([[0.0], np.cumsum(real_step)]))])
    sims, names, all_runs = {}, {}, {}
    for seed in args.seeds:
        names[seed], all_runs[seed] = simulated_runs(seed, args.runs)
        sims[seed] = mean_statistics(all_runs[seed])
    print(
        f"real: {len(real)} consecutive Oxford scans mean-pooled to 400 x 512 x 0.3024 m "
        f"({real_step.sum():.1f} m driven); simulated: {args.runs} runs of {RUN} moving "
        f"scans of {', '.join(names.values())}"
    )
    worst = print_table(r, sims)
    print(f"largest factor between real and simulated: {worst:.2f} "
          f"(acceptance: every ratio within {TOLERANCE[0]}-{TOLERANCE[1]})")  # fmt: skip
    print("weakest returns per range band, real value / simulated-to-real ratio per seed "
          "(every scan of the runs):")  # fmt: skip
    weak = print_weak_returns(real, {s: np.concatenate([scans for scans, _ in all_runs[s]])
                                     for s in args.seeds})  # fmt: skip
    print(f"largest factor between real and simulated weak returns: {weak:.2f} "
          f"(acceptance: within {TOLERANCE[0]}-{TOLERANCE[1]})")  # fmt: skip
    print("share of bins at the first output steps above the floor, per range band:")
    print_lattice_steps(real, {s: np.concatenate([scans for scans, _ in all_runs[s]])
                               for s in args.seeds})  # fmt: skip
    print("native bins before pooling, real against the output table's model of them:")
    native = np.stack([np.rint(real_seq.scan(i) * 255) for i in range(len(real_seq))])
    print_native_bins(native.astype(int))
    one_a_run = {s: one_scan_a_run(all_runs[s]) for s in args.seeds}
    print_artefacts({"real": list(real), **{f"seed {s}": one_a_run[s] for s in args.seeds}})
    # the classifier's scans: one scan of each run
    tables = {s: patch_table(list(real), one_a_run[s]) for s in args.seeds}
    sim_scans = one_a_run[args.seeds[0]]
    print(
        f"patch classifier (logistic regression, {len(real)} real vs {len(sim_scans)} "
        f"simulated scans, whole scans held out): AUC "
        + ", ".join(f"{classifier_auc(*tables[s]):.3f} at seed {s}" for s in args.seeds)
        + " (acceptance: <= 0.8)"
    )
    bands = band_aucs(*tables[args.seeds[0]])
    print(
        f"per range band, the classifier refitted on its patches alone (seed {args.seeds[0]}): "
        + ", ".join(
            f"from {b * RadarConfig().max_range:.0f} m {auc:.3f}" for b, auc in bands.items()
        )
    )
    print(f"features at seed {args.seeds[0]}:")
    print_features(*tables[args.seeds[0]][:2])
    print(f"power per range band at seed {args.seeds[0]}, output counts:")
    print_band_distributions(list(real), sim_scans)
    floor = one_stretch_auc(all_runs[args.seeds[0]])
    print(
        f"reference, simulated scans only: {RUN} consecutive scans of one stretch vs one scan "
        f"of each other run, AUC median {np.median(floor):.3f} ({floor.min():.3f}-"
        f"{floor.max():.3f} over {len(floor)} stretches): what sampling one street finds alone"
    )
    if (args.shared / "oxford-routes" / "poses").is_dir():
        place, start = same_place_scans(args.shared, real_seq.timestamps, args.seeds[0])
        print(
            f"same street: one scan of each of the {len(place)} simulated Oxford traversals at "
            f"the real scans' place ({start:.0f} m along the first route), AUC "
            f"{classifier_auc(*patch_table(list(real), place)):.3f}"
        )
    figure = realism_figure(figure_scan(list(real)), figure_scan(sim_scans), r, sims)
    print(f"figure: {save_figure(figure, args.out, dpi=80)}")


def figure_scan(scans: list[np.ndarray]) -> np.ndarray:
    """The scan of a set that the figure draws: the sixth, or the last of fewer."""
    return scans[min(5, len(scans) - 1)]


def realism_figure(real_scan: np.ndarray, sim_scan: np.ndarray, r: dict, sims: dict):
    """Real and simulated scan, polar and Cartesian, and the statistics side by side."""
    fig, _ = new_figure(width=16, height=10)
    fig.clear()
    grid = fig.subplots(2, 4)
    for col, scan, title in ((0, real_scan, "real Oxford scan (pooled)"),
                             (1, sim_scan, "simulated scan")):  # fmt: skip
        ax = grid[0, col]
        ax.imshow(scan, aspect="auto", cmap="magma", vmin=0, vmax=0.4, interpolation="nearest")
        ax.set_title(f"{title}, polar")
        ax.set_xlabel("range bin")
        ax.set_ylabel("azimuth")
        cart = polar_to_cartesian(scan, 0.3024, size=400, metres_per_pixel=0.4)
        ax = grid[1, col]
        ax.imshow(cart, cmap="magma", vmin=0, vmax=0.4, interpolation="nearest")
        ax.set_title(f"{title}, Cartesian (80 m around)")
        ax.set_axis_off()
    sim = next(iter(sims.values()))
    centres = (HISTOGRAM_EDGES[:-1] + HISTOGRAM_EDGES[1:]) / 2
    ax = grid[0, 2]
    ax.semilogy(centres, np.maximum(r["histogram"], 1e-6), label="real")
    ax.semilogy(centres, np.maximum(sim["histogram"], 1e-6), label="simulated")
    ax.set_title("power histogram")
    ax.set_xlabel("power")
    ax = grid[0, 3]
    ax.plot(np.arange(10) / 10 + 0.05, r["range_profile"], "o-", label="real")
    ax.plot(np.arange(10) / 10 + 0.05, sim["range_profile"], "o-", label="simulated")
    ax.set_title("mean power along range")
    ax.set_xlabel("fraction of max range")
    ax = grid[1, 2]
    for key, style in (("autocorr_azimuth", "o-"), ("autocorr_range", "s--")):
        ax.plot(AUTOCORRELATION_LAGS, r[key], style, color="C0", label=f"real, {key[9:]}")
        ax.plot(AUTOCORRELATION_LAGS, sim[key], style, color="C1", label=f"sim, {key[9:]}")
    ax.set_title("autocorrelation")
    ax.set_xlabel("lag (azimuths or bins)")
    ax.set_ylim(0, 1)
    ax = grid[1, 3]
    ax.plot(TRAVEL_DISTANCES, r["travel_correlation"], "o-", label="real")
    ax.plot(TRAVEL_DISTANCES, sim["travel_correlation"], "o-", label="simulated")
    ax.set_title("correlation of scans while driving")
    ax.set_xlabel("metres apart")
    ax.set_ylim(0, 1)
    for ax in (grid[0, 2], grid[0, 3], grid[1, 2], grid[1, 3]):
        ax.legend()
    return fig


if __name__ == "__main__":
    main()
