"""Keep BLAS single-threaded around our small dense linear algebra.

With a few hundred unknowns, BLAS threads cost more than they save and fight the other core
(measured here: a 41-point sweep took 0.3 s single-threaded and 3-7 s with threads on a busy
machine). `tentacle_sim/__init__.py` sets the thread variables when it is imported before numpy;
this decorator covers callers who imported numpy first.
"""

from __future__ import annotations

import functools

__all__ = ["single_threaded_blas"]


def single_threaded_blas(fn):
    """Run `fn` with BLAS limited to one thread (about 0.25 ms per call, and threadpoolctl's import
    the first time), unless numpy loaded after `tentacle_sim` had set one thread."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import tentacle_sim

        if tentacle_sim.BLAS_SINGLE_THREADED_AT_LOAD:  # numpy loaded single-threaded: nothing to limit
            return fn(*args, **kwargs)
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
