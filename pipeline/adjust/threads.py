"""BLAS thread limits for the adjustment, from one ThreadpoolController.

threadpoolctl's `threadpool_limits()` finds the loaded BLAS libraries anew on every call
(5-6 ms, a tenth of a small calibration's adjustment); the libraries are loaded with numpy,
so they are found once here and reused.
"""

from functools import lru_cache

from threadpoolctl import ThreadpoolController


@lru_cache(maxsize=1)
def _controller():
    return ThreadpoolController()


def blas_limit(threads):
    """A context manager limiting BLAS to `threads` threads."""
    return _controller().limit(limits=threads, user_api="blas")
