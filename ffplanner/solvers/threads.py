"""One BLAS thread for the solver's linear algebra.

The dense and band kernels of a plan are small (reduced Hessians of a few dozen rows,
band LUs with half-bands of 20 … 300, products with ``r`` columns): OpenBLAS's threads
cannot split them usefully, and on a machine whose cores are busy with other work their
spin-waiting costs more than they could give (docs/performance.md has the figures). Everything
``plan`` and the SQP do therefore runs with the BLAS on one thread; the caller's own
thread settings are restored on return.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import ParamSpec, TypeVar

from threadpoolctl import ThreadpoolController

_P = ParamSpec("_P")
_R = TypeVar("_R")

_controller: ThreadpoolController | None = None


def one_blas_thread() -> AbstractContextManager:
    """A context in which numpy's and SciPy's BLAS/LAPACK run on one thread."""
    global _controller
    if _controller is None:
        # created at first use: by then numpy and SciPy have loaded their BLAS libraries
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


def single_threaded(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """Decorate ``fn`` to run inside :func:`one_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
