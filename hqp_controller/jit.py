"""numba compilation of the core's scalar kernels: eager signatures, machine code cached."""

from typing import Callable

import numba

# Argument type codes of :func:`compiled` (``::1``: C-contiguous).
_TYPES = {'T': 'float64[:, :, ::1]', 'M': 'float64[:, ::1]', 'V': 'float64[::1]',
          'I': 'int64[::1]', 'J': 'int64[:, ::1]', 'S': 'int8[::1]', 'i': 'int64',
          'f': 'float64'}


def compiled(arguments: str) -> Callable[[Callable], Callable]:
    """Compile a function with numba for the given argument types at import, cached on disk.

    Compiling eagerly keeps the compilation (or the cache load) out of the first solve or
    distance query, i.e. out of a controller's first tick, and makes a call with other array
    types or layouts an error instead of a silent re-compilation. numba keeps the machine code
    in ``__pycache__`` next to the source or, when that is read-only (an installed package), in
    its per-user cache, so a fresh process loads it in a fraction of a second instead of
    compiling for some seconds. With neither writable numba refuses ``cache=True``: the
    function is then compiled in memory by each process.

    Args:
        arguments: one code per argument: ``T`` (k, m, n) float64 array, ``M`` (m, n) float64
            matrix, ``V`` float64 vector, ``I`` int64 vector, ``J`` (m, n) int64 matrix, ``S``
            int8 vector, ``i`` int64, ``f`` float64; all arrays C-contiguous. The return type is
            inferred.
    """
    signature = '(' + ', '.join(_TYPES[code] for code in arguments) + ',)'

    def decorate(function: Callable) -> Callable:
        try:
            return numba.njit(signature, cache=True)(function)
        except RuntimeError:
            return numba.njit(signature)(function)
    return decorate
