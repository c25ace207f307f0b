"""Plain, obviously-correct reference formulations that the fast kernels are tested against.

``search_loop`` follows the written definition literally, one query, row and velocity at a
time (as pySeqSLAM does); ``search_lines_loop`` does the same for the W-independent "lines"
method; ``search_shift_add`` is the plain-numpy vectorisation (one shifted full-matrix add
per trajectory step), which benchmarks/bench_search.py also uses as its baseline;
``profile_loop`` is the exact-trajectory profile of one window, one trajectory at a time.
``follow_costs_loop`` enumerates every path of the speed-following search, one move
sequence at a time.
``patch_normalise_loop`` normalises one patch of one image at a time, as OpenSeqSLAM's
``patchNormalize.m`` does (real values, population std, edge remainders as patches).
"""

from __future__ import annotations

import itertools

import numpy as np


def enhance_contrast_loop(D: np.ndarray, R: int) -> np.ndarray:
    n = D.shape[0]
    DD = np.zeros(D.shape)
    for i in range(n):
        a = max(0, i - R // 2)
        b = min(n, i + R // 2 + 1)
        v = D[a:b, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            std = np.std(v, 0, ddof=1) if b - a > 1 else np.zeros(D.shape[1])
        flat = (v == v[0]).all(axis=0) | (b - a < 2) | (std == 0)
        DD[i, :] = np.where(flat, 0.0, (D[i, :] - np.mean(v, 0)) / np.where(flat, 1.0, std))
    return DD - DD.min()


def _offsets(W: int, vmin: float, vmax: float) -> np.ndarray:
    move = np.arange(int(vmin * W), int(vmax * W) + 1)
    v = move.astype(float) / W
    return np.floor(np.arange(W + 1)[None, :] * v[:, None]).astype(int)


def select_row(profile: np.ndarray, rwindow: int):
    """(best row, score) of one profile, or (None, nan)."""
    best_row = int(np.argmin(profile))
    best = profile[best_row]
    if best == np.inf:
        return None, np.nan
    window = set(
        range(max(0, best_row - rwindow // 2), min(len(profile), best_row + rwindow // 2))
    )
    outside = [r for r in range(len(profile)) if r not in window]
    if not outside:
        return best_row, np.nan
    second = min(profile[r] for r in outside)
    if second == 0:
        return best_row, 1.0
    return best_row, best / second


def search_loop(DD, W, vmin, vmax, rwindow, direction="forward", causal=False):
    """Literal per-query search: returns (index, score, direction) arrays."""
    W = W + W % 2
    h = W // 2
    n_map, n_query = DD.shape
    offs = _offsets(W, vmin, vmax)
    index = np.full(n_query, -1)
    score = np.full(n_query, np.nan)
    dirs = np.zeros(n_query, dtype=int)

    def cost(start_row, first_col, sign, o):
        total = 0.0
        for k in range(W + 1):
            row = start_row + sign * o[k]
            if row < 0 or row >= n_map:
                return np.inf
            total += DD[row, first_col + k]
        return total

    queries = range(W, n_query) if causal else range(h, n_query - h)
    for q in queries:
        first_col = q - W if causal else q - h
        fwd = np.full(n_map, np.inf)
        bwd = np.full(n_map, np.inf)
        for r in range(n_map):
            for o in offs:
                if causal:  # r is the row at column q
                    fwd[r] = min(fwd[r], cost(r - o[-1], first_col, 1, o))
                    bwd[r] = min(bwd[r], cost(r + o[-1], first_col, -1, o))
                elif direction == "both":  # r is the centre row
                    fwd[r] = min(fwd[r], cost(r - h, first_col, 1, o))
                    bwd[r] = min(bwd[r], cost(r + h, first_col, -1, o))
                else:  # r is the start row
                    fwd[r] = min(fwd[r], cost(r, first_col, 1, o))
                    bwd[r] = min(bwd[r], cost(r, first_col, -1, o))
        if direction == "forward":
            profile, d, shift = fwd, np.ones(n_map, dtype=int), 0 if causal else h
        elif direction == "backward":
            profile, d, shift = bwd, -np.ones(n_map, dtype=int), 0 if causal else -h
        else:
            profile = np.minimum(fwd, bwd)
            d, shift = np.where(fwd <= bwd, 1, -1), 0
        row, s = select_row(profile, rwindow)
        if row is not None:
            index[q] = min(max(row + shift, 0), n_map - 1)
            score[q] = s
            dirs[q] = d[row]
    return index, score, dirs


def profile_loop(columns, slots, offsets, signs, a, b):
    """Exact-trajectory profile of anchors ``a .. b - 1`` over the window ``columns[slots]``
    (``offsets``: ``(n_sets, n_trajectories, len(slots))`` rows relative to the anchor):
    each trajectory summed oldest column first, in the columns' dtype; returns (profile,
    direction), ``+inf`` and 0 where no trajectory stays in the map, ties to the first set."""
    n_map = columns.shape[1]
    anchors = np.arange(a, b)
    profile = np.full(b - a, np.inf, dtype=columns.dtype)
    direction = np.zeros(b - a, dtype=np.int8)
    for set_offsets, sign in zip(offsets, signs, strict=True):
        for o in set_offsets:
            rows = anchors[:, None] + o[None, :]  # (anchors, steps)
            inside = ((rows >= 0) & (rows < n_map)).all(axis=1)
            rows = np.clip(rows, 0, n_map - 1)
            total = columns[slots[0], rows[:, 0]].copy()
            for k in range(1, len(slots)):
                total += columns[slots[k], rows[:, k]]
            total[~inside] = np.inf
            better = total < profile
            profile[better], direction[better] = total[better], sign
    return profile, direction


def search_lines_loop(DD, W, slopes, rwindow, direction, causal):
    """Literal "lines" search: window sums along the digital lines
    ``row = b + sign * floor(t * v)`` for each slope ``v``; returns (index, score, direction)."""
    W += W % 2
    h = W // 2
    n_map, n_query = DD.shape
    index = np.full(n_query, -1)
    score = np.full(n_query, np.nan)
    dirs = np.zeros(n_query, dtype=int)
    signs = {"forward": [1], "backward": [-1], "both": [1, -1]}[direction]
    queries = range(W, n_query) if causal else range(h, n_query - h)
    for q in queries:
        t0 = q - W if causal else q - h
        profile = np.full(n_map, np.inf)
        prof_dir = np.zeros(n_map, dtype=int)
        for sign in signs:
            d, k_ref = (0, W) if causal else ((-sign * h, 0) if direction == "both" else (0, 0))
            for v in slopes:
                for c in range(n_map):
                    b = c + d - sign * np.floor((t0 + k_ref) * v)
                    rows = [int(b + sign * np.floor(t * v)) for t in range(t0, t0 + W + 1)]
                    if min(rows) < 0 or max(rows) >= n_map:
                        continue
                    total = sum(DD[r, t0 + k] for k, r in enumerate(rows))
                    if total < profile[c]:
                        profile[c], prof_dir[c] = total, sign
        best = int(np.argmin(profile))
        if profile[best] == np.inf:
            continue
        inside = np.zeros(n_map, bool)
        inside[max(0, best - rwindow // 2) : min(n_map, best + rwindow // 2)] = True
        second = profile[~inside].min() if (~inside).any() else np.nan
        shift = 0 if causal or direction == "both" else signs[0] * h
        index[q] = min(max(best + shift, 0), n_map - 1)
        score[q] = np.nan if np.isnan(second) else (1.0 if second == 0 else profile[best] / second)
        dirs[q] = prof_dir[best]
    return index, score, dirs


def search_shift_add(DD, W=10, vmin=0.8, vmax=1.2, rwindow=10):
    """Plain-numpy forward centred search: one shifted full-matrix add per step and velocity."""
    W = W + W % 2
    h = W // 2
    n_map, n_query = DD.shape
    offs = _offsets(W, vmin, vmax)
    n_valid = n_query - W
    index = np.full(n_query, -1)
    score = np.full(n_query, np.nan)
    if n_valid <= 0:
        return index, score
    padded = np.vstack([DD, np.full((int(offs.max()), n_query), np.inf)])
    profile = np.full((n_map, n_valid), np.inf)
    for o in offs:
        total = np.zeros((n_map, n_valid))
        for k in range(W + 1):
            total += padded[o[k] : o[k] + n_map, k : k + n_valid]
        np.minimum(profile, total, out=profile)
    best_row = np.argmin(profile, axis=0)
    cols = np.arange(n_valid)
    best = profile[best_row, cols]
    rows = np.arange(n_map)[:, None]
    inside = (rows >= best_row - rwindow // 2) & (rows < best_row + rwindow // 2)
    second = np.where(inside, np.inf, profile).min(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(second == 0, 1.0, best / second)
    ratio = np.where(inside.all(axis=0), np.nan, ratio)
    ok = np.isfinite(best)
    index[h : h + n_valid] = np.where(ok, np.minimum(best_row + h, n_map - 1), -1)
    score[h : h + n_valid] = np.where(ok, ratio, np.nan)
    return index, score


def follow_costs_loop(DD, W, max_step, penalty, direction="forward", causal=False, partial=False):
    """``(n_map, n_query)``: the cheapest speed-following path through each row at each query
    column, by enumerating every start row and every sequence of moves in ``0 .. max_step``
    (negated backward) over the window, its cost the sum along it plus ``penalty`` per
    change of move; NaN in the columns without a window, +inf where no path stays in the
    map. ``partial``: every column, its window cut to the matrix's columns."""
    W = W + W % 2
    h = W // 2
    n_map, n_query = DD.shape
    signs = {"forward": [1], "backward": [-1], "both": [1, -1]}[direction]
    costs = np.full((n_map, n_query), np.nan)
    before, after = (W, 0) if causal else (h, h)
    for q in range(n_query):
        first, last = q - before, q + after
        if partial:
            first, last = max(first, 0), min(last, n_query - 1)
        elif first < 0 or last >= n_query:
            continue
        costs[:, q] = np.inf
        for sign in signs:
            for start in range(n_map):
                for moves in itertools.product(range(max_step + 1), repeat=last - first):
                    rows = start + sign * np.concatenate([[0], np.cumsum(moves, dtype=int)])
                    if rows.min() < 0 or rows.max() >= n_map:
                        continue
                    total = sum(DD[rows[k], first + k] for k in range(last - first + 1))
                    total += penalty * sum(moves[k] != moves[k - 1] for k in range(1, len(moves)))
                    costs[rows[q - first], q] = min(costs[rows[q - first], q], total)
    return costs


def patch_normalise_loop(images, size, flat_std=1e-6):
    """Per image, per ``size`` x ``size`` patch (the last ones the remainders): the patch
    minus its mean over its standard deviation, zero where that is at most ``flat_std``."""
    images = np.asarray(images, dtype=np.float64)
    out = np.zeros(images.shape)
    n, height, width = images.shape
    for k in range(n):
        for top in range(0, height, size):
            for left in range(0, width, size):
                patch = images[k, top : top + size, left : left + size]
                mean = sum(float(v) for v in patch.ravel()) / patch.size
                std = np.sqrt(sum((float(v) - mean) ** 2 for v in patch.ravel()) / patch.size)
                if std > flat_std:
                    out[k, top : top + size, left : left + size] = (patch - mean) / std
    return out.astype(np.float32)
