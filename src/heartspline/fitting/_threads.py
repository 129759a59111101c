"""Single-threaded BLAS around the small dense solves of a fit.

The systems of a fit are small (a few hundred unknowns) and the per-cell Gram products
tiny; OpenBLAS's thread pools (numpy and scipy each bring one) then cost far more in
start-up and contention than they gain: on the 2-core test machine a 192 x 192
Cholesky took 105 ms with the default threads under load and 0.3 ms in one thread, and
``prepare``'s (N, 3) @ (3, 3) frame product 70 ms against 23.5 ms at 10^5 points. So
every hot path of a fit runs inside :func:`single_threaded_blas`: ``prepare`` and
``check_graph`` (frame products, eigvalsh, the rim's lstsq) and ``fit_prepared`` (the
per-cell products and the banded Cholesky).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

__all__ = ["single_threaded_blas"]


@cache
def _controller() -> Any:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit every loaded BLAS to one thread inside the block (about 10 us to enter)."""
    with _controller().limit(limits=1, user_api="blas"):
        yield
