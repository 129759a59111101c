"""The per-cell moments of :mod:`.lsq` as one compiled pass (numba, optional).

The numpy assembly sorts each chunk of points by knot cell and takes one small BLAS
product per cell; a compiled loop needs no sort: every point adds its
``tau_u^alpha tau_v^beta`` and ``tau_u^a tau_v^b x`` straight into its cell's moments,
which stay in cache (about 1 KB per cell), on uniform or uneven knots (a search for
the span on uneven ones). It is used for large point sets and big nets (many cells,
where numpy's one product per cell and chunk costs most: 64 x 48 at 10^6 points 76 ms
against 140) when numba is installed (``pip install heartspline[fast]``); on the
default 16 x 12 net numpy's moments are as fast (56 ms against 62). The tests hold it
to the numpy path at 1e-12. Compiled once per machine (``cache=True``, about 3 s),
loaded in about 0.1 s after that.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from heartspline._typing import FloatArray

__all__ = ["compiled_moments"]


def _moments_loop(u: FloatArray, v: FloatArray, x: FloatArray, lo_u: float, scale_u: float,
                  n_su: int, lo_v: float, scale_v: float, n_sv: int, p: int, q: int,
                  mom: FloatArray, breaks_u: FloatArray, inv_u: FloatArray,
                  breaks_v: FloatArray, inv_v: FloatArray
                  ) -> None:  # pragma: no cover - compiled by numba
    """Add every point's moments into ``mom`` (cells, 2p+1 + d(p+1), 2q+1), in place.

    Spans are found as :func:`heartspline.spline.basis.find_spans` finds them (clipped
    to the domain): by division on uniform knots (an empty ``breaks_*``), else by a
    search of the axis' domain knots ``breaks_*`` with the spans' inverse widths
    ``inv_*``.
    """
    n_up, n_vp = 2 * p + 1, 2 * q + 1
    pu = np.empty(n_up)
    pv = np.empty(n_vp)
    for i in range(len(u)):
        if len(breaks_u) == 0:
            a = (u[i] - lo_u) * scale_u
            su = min(max(int(np.floor(a)), 0), n_su - 1)
            tu = a - su
        else:
            su = min(max(int(np.searchsorted(breaks_u, u[i], side="right")) - 1, 0), n_su - 1)
            tu = (u[i] - breaks_u[su]) * inv_u[su]
        if len(breaks_v) == 0:
            b = (v[i] - lo_v) * scale_v
            sv = min(max(int(np.floor(b)), 0), n_sv - 1)
            tv = b - sv
        else:
            sv = min(max(int(np.searchsorted(breaks_v, v[i], side="right")) - 1, 0), n_sv - 1)
            tv = (v[i] - breaks_v[sv]) * inv_v[sv]
        pu[0] = 1.0
        pv[0] = 1.0
        for k in range(1, n_up):
            pu[k] = pu[k - 1] * tu
        for k in range(1, n_vp):
            pv[k] = pv[k - 1] * tv
        c = su * n_sv + sv
        for al in range(n_up):
            w = pu[al]
            for be in range(n_vp):
                mom[c, al, be] += w * pv[be]
        for ch in range(x.shape[1]):
            for al in range(p + 1):
                w = pu[al] * x[i, ch]
                row = n_up + ch * (p + 1) + al
                for be in range(q + 1):
                    mom[c, row, be] += w * pv[be]


@cache
def compiled_moments() -> Callable[..., Any] | None:
    """The compiled moments loop, or ``None`` when numba is not installed."""
    try:
        import numba
    except ImportError:
        return None
    try:
        return numba.njit(cache=True, nogil=True)(_moments_loop)
    except RuntimeError:  # no writable cache location: compile in every process
        return numba.njit(nogil=True)(_moments_loop)
