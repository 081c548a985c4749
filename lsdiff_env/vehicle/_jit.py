"""The one place that imports numba: cached, fast-math-free JIT decorators."""

from __future__ import annotations

try:
    import numba
except ImportError as exc:  # pragma: no cover - numba is a core dependency
    raise ImportError(
        "lsdiff_env needs numba for its compiled vehicle core: pip install numba"
    ) from exc

jit = numba.njit(cache=True, nogil=True)
jit_parallel = numba.njit(cache=True, nogil=True, parallel=True)
prange = numba.prange
