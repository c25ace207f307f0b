"""lookaround: sequence-based radar place recognition with learned rotational invariance.

Implements "Look Around You: Sequence-based Radar Place Recognition with Learned
Rotational Invariance" (Gadd, De Martini, Newman, 2020). Conventions used everywhere:

- a polar scan is ``(n_azimuths, n_range_bins)``, azimuth first;
- ``D[i, j]``: row ``i`` is a map (reference) scan, column ``j`` a query (live) scan;
- timestamps are int64 UNIX microseconds, distances metres, angles radians;
- scores: lower is better, for every search.

Importing lookaround sets ``OMP_WAIT_POLICY=PASSIVE`` unless it is already set: PyTorch
and numba each run an OpenMP thread pool whose idle threads otherwise spin at every
barrier, and with any other process on the CPU the spinning pools starve each other (an
online update measured 15-25x slower; see ``benchmarks/bench_contention.py``). OpenMP
reads the variable when its library loads, so import lookaround before torch, or set it
in the environment.

It also sets ``NUMBA_CACHE_DIR`` (unless set) to ``$XDG_CACHE_HOME/lookaround/numba``
(``~/.cache/lookaround/numba``), so that numba's compiled kernels are cached in the user's
cache rather than beside the installed sources: files left in an installed package's
folders outlive ``pip uninstall``, and that leftover folder would then shadow a later
editable install of the same package (``import lookaround.match.matches`` failing).
Numba reads the variable when it is first imported.
"""

import logging
import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "lookaround", "numba"
    ),
)

from lookaround.core.errors import InputError, LookaroundError

__version__ = "0.1.0"
__all__ = ["InputError", "LookaroundError", "__version__"]

logging.getLogger(__name__).addHandler(logging.NullHandler())
