"""The one-BLAS-thread guard limits every loaded BLAS inside its block and restores it after."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from heartspline._threads import blas_threads_limited, one_blas_thread


def _blas_threads() -> list[int]:
    return [int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


def test_the_guard_limits_inside_and_restores_after_even_nested_or_raising() -> None:
    np.ones((2, 2)) @ np.ones((2, 2))  # BLAS loaded
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        with blas_threads_limited():
            assert set(_blas_threads()) <= {1}
            with blas_threads_limited():
                assert set(_blas_threads()) <= {1}
            assert set(_blas_threads()) <= {1}  # the inner block leaves the outer's limit
        assert _blas_threads() == before
        with pytest.raises(ValueError, match="inside"), blas_threads_limited():
            raise ValueError("inside")
        assert _blas_threads() == before
        assert one_blas_thread(_blas_threads)() == [1] * len(before)
        assert _blas_threads() == before
