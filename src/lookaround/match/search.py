"""SeqSLAM sequence search, forward, backward, or both ("Look Around You").

Conventions: ``DD[r, q]`` has map rows ``r`` and query columns ``q``; lower is better.

A query ``q`` is matched by sweeping straight trajectories through a window of ``W + 1``
query columns. Centred (the paper, pySeqSLAM): the window is columns ``q - h .. q + h``
(``h = W/2``, ``W`` made even). Causal (online): the window is columns ``q - W .. q``.
For every integer move ``m`` from ``int(vmin*W)`` to ``int(vmax*W)``, ``v = m/W``, the
trajectory visits rows ``start + o_k`` (forward) or ``start - o_k`` (backward) with
``o_k = floor(k*v)``, ``k = 0..W``; its cost is the sum of ``DD`` along it, ``+inf`` if it
leaves the map. The best trajectory's row gives the match, and the score is its cost over
the best cost outside a window of ``rwindow`` rows around it (lower = more distinctive).

Two methods:

- ``"exact"``: the trajectories above, identical to pySeqSLAM for the forward search;
  cost grows with ``W`` and the number of velocities.
- ``"lines"``: digital lines ``row = b + floor(t*v)`` over a fixed number of slopes
  ``n_velocities`` between ``vmin`` and ``vmax``, summed with running window sums along
  each line, so the cost does not depend on ``W``. Each line deviates from the exact
  trajectory with the same start by at most one row; the benchmark measures how often the
  matches differ.
- ``"follow"``: the speed-following search. A path visits one row per window column and
  each step advances ``0 .. max_step`` map rows (forward; backward it goes down by as
  many), so a query that stops (a move of 0), slows down or speeds up is followed, and a
  map that stopped is passed by moves of 2 or more. Its cost is the sum of ``DD`` along it
  plus ``step_penalty`` per change of move; the profile row is the path's row at the
  query column (the centre of a centred window, the newest column of a causal one), and
  the profile is the cheapest path through each row there (a dynamic programme, two
  sweeps towards the query column). Both directions take the cheaper direction per row.

The compiled kernels (:func:`~lookaround.match.kernels.search_exact`,
:func:`~lookaround.match.kernels.search_lines`, the selection rule
:func:`~lookaround.match.kernels.select`) are in :mod:`lookaround.match.kernels`, shared
with the online localiser.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from lookaround.core.checks import finite_matrix
from lookaround.match import kernels
from lookaround.match.matches import Matches
from lookaround.match.settings import Direction, Method, SearchConfig


def sequence_search(
    DD: np.ndarray, settings: SearchConfig | None = None, **fields: Any
) -> Matches:
    """Best trajectory match for every query column of an enhanced difference matrix.

    Args:
        DD: ``(n_map, n_query)`` finite (contrast-enhanced) difference matrix.
        settings: the search (:class:`SearchConfig`; its ``R`` is not used here), by
            default ``SearchConfig()``: W=10, v 0.8-1.2, rwindow=10, both directions,
            exact, centred.
        fields: :class:`SearchConfig` fields that replace those of ``settings``, e.g.
            ``W=10, direction="forward", causal=True, method="lines"``.

    Returns:
        Matches of length ``n_query``. Centred: defined for ``h <= q < n_query - h``; causal:
        for ``q >= W``; with ``partial`` for every column, a window that reaches past the
        first or last column summed over the columns it has. Method ``follow``: ``index``
        is the best path's row at column ``q``, in every direction. Otherwise, forward:
        ``index = r* + h`` where ``r*`` is the best start row (clipped to the last row,
        reachable only when ``vmin*W < h``). Backward: ``index = r* - h`` (clipped to 0).
        Both: the best centre row ``c`` of ``min(F[c - h], B[c + h])``; direction +1 where
        the forward trajectory attains it (ties count as forward). Score = best / second
        best, where the second best is the minimum outside rows ``[i - rwindow//2, i +
        rwindow//2)`` of the profile; 0 when the second best is +inf, 1 when both are 0;
        an ``rwindow`` that could leave no row outside it is refused
        (:meth:`SearchConfig.check_rwindow`).
    """
    matches, _ = _run(DD, SearchConfig.build(settings, **fields), keep_costs=False)
    return matches


def trajectory_costs(
    DD: np.ndarray, settings: SearchConfig | None = None, **fields: Any
) -> np.ndarray:
    """The match-score matrix the search minimises (the paper's Fig. 4 e-h).

    Args:
        DD, settings, fields: as :func:`sequence_search`, except that without ``settings``
            the direction defaults to forward.

    Returns:
        ``(n_map, n_query)`` float64: entry ``[r, q]`` is the lowest cost of a trajectory
        whose profile row is ``r`` for query ``q`` (start row for one direction, centre row
        for both, row at ``q`` when causal or ``follow``; see :func:`sequence_search`);
        +inf where no trajectory fits in the map, NaN in the columns that have no window.
    """
    if settings is None:
        fields.setdefault("direction", Direction.FORWARD)
    _, costs = _run(DD, SearchConfig.build(settings, **fields), keep_costs=True)
    return costs


def _run(DD: np.ndarray, settings: SearchConfig, keep_costs: bool):
    """Validate, run the kernel; return the matches and (if asked) the cost matrix."""
    DD = finite_matrix(DD, "DD", "(n_map, n_query)")
    W, h, signs = settings.W, settings.half, settings.signs
    n_map, n_query = DD.shape
    if not keep_costs:  # matches are scored against the best outside the rwindow
        settings.check_rwindow(n_map)
    if settings.causal:
        first_column, q_lo, q_hi, index_shift = -W, W, n_query, 0
    else:
        first_column, q_lo, q_hi = -h, h, n_query - h
        one_way = settings.direction is not Direction.BOTH
        index_shift = int(signs[0]) * h if one_way else 0
    if settings.partial:
        q_lo, q_hi = 0, n_query

    index = np.full(n_query, -1, dtype=np.int64)
    score = np.full(n_query, np.nan)
    dirs = np.zeros(n_query, dtype=np.int8)
    # query-major costs, or an empty placeholder when not kept
    costs = np.full((n_query, n_map) if keep_costs else (0, 1), np.nan)
    if q_hi > q_lo:
        rwindow = settings.rwindow
        exact = settings.method is Method.EXACT
        rough, error = _float32_pass(DD, W + 1) if exact and not keep_costs else (None, 0.0)
        if rough is None:
            ddt, rough = kernels.transpose(DD), np.empty((0, 1), dtype=np.float32)
        else:  # only single rows are summed in float64: DD.T as it lies
            ddt = DD.T
        if settings.method is Method.FOLLOW:
            kernels.search_follow(
                ddt,
                signs,
                settings.max_step,
                settings.step_penalty,
                W,
                W if settings.causal else h,
                first_column,
                q_lo,
                q_hi,
                rwindow,
                settings.partial,
                index,
                score,
                dirs,
                costs,
            )
        elif settings.method is Method.EXACT:
            kernels.search_exact(
                ddt,
                rough,
                error,
                settings.anchor_offsets(),
                signs,
                first_column,
                q_lo,
                q_hi,
                index_shift,
                rwindow,
                settings.partial,
                index,
                score,
                dirs,
                costs,
            )
        else:
            slopes = settings.slopes()
            floors = np.floor(np.arange(n_query)[None, :] * slopes[:, None]).astype(np.int64)
            n_chunks = max(1, min(4 * numba.get_num_threads(), (q_hi - q_lo) // (4 * W + 1)))
            kernels.search_lines(
                ddt,
                floors,
                _line_sets(settings),
                signs,
                W,
                first_column,
                q_lo,
                q_hi,
                n_chunks,
                index_shift,
                rwindow,
                index,
                score,
                dirs,
                costs,
            )
    matches = Matches(index=index, score=score, direction=dirs)
    return matches, (np.ascontiguousarray(costs.T) if keep_costs else None)


def _float32_pass(DD: np.ndarray, n_steps: int) -> tuple[np.ndarray | None, float]:
    """``(rough, error)`` for :func:`kernels.search_exact`: ``DD.T`` as float32 and a bound
    on the difference between the float32 and float64 sums of ``n_steps`` of its entries;
    ``(None, 0)`` when the sums could overflow float32.

    With ``M`` the largest ``|entry|`` and ``u = 2**-24``, rounding to float32 and the
    float32 sum differ from the exact sum by at most ``n M u (1 + 1.01 (n - 1))``, the
    float64 sum by far less; ``2 n (n M u + 2**-126)`` covers both, and subnormals."""
    big = float(max(DD.max(), -DD.min()))
    if n_steps * big > 1e37:
        return None, 0.0
    error = 2.0 * n_steps * (n_steps * big * 2.0**-24 + 2.0**-126)
    return kernels.transpose(DD, np.float32), error


def _line_sets(settings: SearchConfig) -> np.ndarray:
    """``(n_sets, 3)``: (sign, row offset of the anchor at the reference step, that step)."""
    W, h = settings.W, settings.half
    if settings.causal:
        sets = {Direction.FORWARD: (1, 0, W), Direction.BACKWARD: (-1, 0, W)}
    elif settings.direction is Direction.BOTH:
        sets = {Direction.FORWARD: (1, -h, 0), Direction.BACKWARD: (-1, h, 0)}
    else:
        sets = {Direction.FORWARD: (1, 0, 0), Direction.BACKWARD: (-1, 0, 0)}
    return np.array([sets[d] for d in settings.directions], dtype=np.int64)
