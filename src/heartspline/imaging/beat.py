"""Whether a short-axis section beats with the ventricle: its area over the cycle.

A section of the LV contracts with the slices below it; one through the valve plane keeps
its size, and one through the atrium grows as the atrium fills in systole. The
localisation (:mod:`heartspline.imaging.localize`) and the active surface's choice of
slices (:mod:`heartspline.segment.cycle`) both ask it of a basal section.
"""

from __future__ import annotations

import numpy as np

from heartspline._typing import FloatArray

__all__ = ["MIN_BEAT_CORRELATION", "beats_with", "summed_area"]

#: A section beats with the ventricle when its area over the cycle correlates with the
#: ventricle's by at least this: 0.9-1.0 for LV sections on the real cines, 0.3 and below
#: for an atrium.
MIN_BEAT_CORRELATION = 0.6


def beats_with(area: FloatArray, ventricle: FloatArray) -> bool | None:
    """Whether ``area`` (t,) follows ``ventricle`` (t,) over the cycle; None if unknown.

    The Pearson correlation over the phases where both are finite, against
    :data:`MIN_BEAT_CORRELATION`. None where fewer than 3 such phases remain or either
    curve is constant there (nothing to correlate).
    """
    a, v = np.asarray(area, dtype=float), np.asarray(ventricle, dtype=float)
    both = np.isfinite(a) & np.isfinite(v)
    if both.sum() < 3 or np.ptp(a[both]) == 0 or np.ptp(v[both]) == 0:
        return None
    return bool(np.corrcoef(a[both], v[both])[0, 1] >= MIN_BEAT_CORRELATION)


def summed_area(area: FloatArray) -> FloatArray:
    """Sum over sections of their areas, (t, m) -> (t,).

    A section's missing phases (NaN) are interpolated in time, periodically; a section
    with no area in any phase counts 0.
    """
    nt = area.shape[0]
    filled = np.array(area, dtype=float)
    t = np.arange(nt)
    for j in range(filled.shape[1]):
        ok = np.isfinite(filled[:, j])
        if not ok.any():
            filled[:, j] = 0.0
        elif not ok.all():
            filled[~ok, j] = np.interp(t[~ok], t[ok], filled[ok, j], period=nt)
    return np.asarray(filled.sum(axis=1))
