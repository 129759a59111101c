"""One BLAS thread around work made of many small dense products (any package may use it).

numpy's ``(N, 3) @ (3, 3)`` products (frame changes, voxel <-> world maps of mask
points) go to OpenBLAS, whose thread pool costs far more than it gains on them when
the cores are busy: on the 2-core test machine the frame changes of one phantom
extraction took 150-200 ms with the default threads under load and 6 ms in one thread.
:func:`one_blas_thread` limits every loaded BLAS to one thread for the duration of a
call (about 8 us to enter and leave once the controller exists; 15 ms to build it, once).

The systems of a fit are small too (a few hundred unknowns, tiny per-cell Gram
products): a 192 x 192 Cholesky took 105 ms with the default threads under load and
0.3 ms in one thread, and ``prepare``'s frame product 70 ms against 23.5 ms at 10^5
points; so ``prepare``, ``check_graph`` and ``fit_prepared`` run in one thread as well.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache, wraps
from typing import Any, ParamSpec, TypeVar

__all__ = ["blas_threads_limited", "one_blas_thread"]

_P = ParamSpec("_P")
_R = TypeVar("_R")


@cache
def _controller() -> Any:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@cache
def _blas_libraries() -> tuple[Any, ...]:
    """The BLAS libraries' threadpoolctl controllers (those of :func:`_controller`)."""
    return tuple(_controller().select(user_api="blas").lib_controllers)


@contextmanager
def blas_threads_limited() -> Iterator[None]:
    """Limit every loaded BLAS to one thread inside the block.

    What ``ThreadpoolController.limit(limits=1, user_api="blas")`` does, through each
    library's own thread-count calls: ``limit`` surveys every library (its full info)
    on each entry, which cost half of an entry and exit (16 us against 8 us measured;
    several times that when its code is out of cache, as after other work).
    """
    changed = []
    for lib in _blas_libraries():
        threads = lib.get_num_threads()
        if threads != 1:
            lib.set_num_threads(1)
            changed.append((lib, threads))
    try:
        yield
    finally:
        for lib, threads in reversed(changed):
            if threads is not None:
                lib.set_num_threads(threads)


def one_blas_thread(func: Callable[_P, _R]) -> Callable[_P, _R]:
    """Decorate ``func`` so that it runs with one BLAS thread (:func:`blas_threads_limited`)."""
    @wraps(func)
    def limited(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with blas_threads_limited():
            return func(*args, **kwargs)

    return limited
