"""lookaround: sequence-based radar place recognition with learned rotational invariance.

Implements "Look Around You: Sequence-based Radar Place Recognition with Learned
Rotational Invariance" (Gadd, De Martini, Newman, 2020). Conventions used everywhere:

- a polar scan is ``(n_azimuths, n_range_bins)``, azimuth first;
- ``D[i, j]``: row ``i`` is a map (reference) scan, column ``j`` a query (live) scan;
- timestamps are int64 UNIX microseconds, distances metres, angles radians;
- scores: lower is better, for every search.
"""

import logging

from lookaround.errors import InputError, LookaroundError

__version__ = "0.1.0"
__all__ = ["InputError", "LookaroundError", "__version__"]

logging.getLogger(__name__).addHandler(logging.NullHandler())
