"""numba compilation of the core's scalar kernels: eager signatures, machine code cached."""

from typing import Callable

import numba

# Argument types of :func:`compiled`, one code each (``::1``: C-contiguous). Kernels name their
# signatures with these constants, e.g. ``compiled(MATRIX, VECTOR, FLOAT)``.
#: (k, m, n) float64 array.
TENSOR = 'T'
#: (m, n) float64 matrix.
MATRIX = 'M'
#: (m,) float64 vector.
VECTOR = 'V'
#: (m,) int64 vector (indices, counts).
INDICES = 'I'
#: (m, n) int64 matrix.
INDEX_MATRIX = 'J'
#: (m,) int8 vector (the solver's active-set status).
STATUS = 'S'
#: int64 scalar.
INT = 'i'
#: float64 scalar.
FLOAT = 'f'
_TYPES = {TENSOR: 'float64[:, :, ::1]', MATRIX: 'float64[:, ::1]', VECTOR: 'float64[::1]',
          INDICES: 'int64[::1]', INDEX_MATRIX: 'int64[:, ::1]', STATUS: 'int8[::1]',
          INT: 'int64', FLOAT: 'float64'}


def compiled(*arguments: str) -> Callable[[Callable], Callable]:
    """Compile a function with numba for the given argument types at import, cached on disk.

    Compiling eagerly keeps the compilation (or the cache load) out of the first solve or
    distance query, i.e. out of a controller's first tick, and makes a call with other array
    types or layouts an error instead of a silent re-compilation. numba keeps the machine code
    in ``__pycache__`` next to the source or, when that is read-only (an installed package), in
    its per-user cache, so a fresh process loads it in a fraction of a second instead of
    compiling for some seconds. With neither writable numba refuses ``cache=True``: the
    function is then compiled in memory by each process.

    Args:
        arguments: the argument types, one of the constants above per argument (``TENSOR``,
            ``MATRIX``, ``VECTOR``, ``INDICES``, ``INDEX_MATRIX``, ``STATUS``, ``INT``,
            ``FLOAT``), or strings of their codes (``'MVf'``); all arrays C-contiguous. The
            return type is inferred.
    """
    signature = '(' + ', '.join(_TYPES[code] for code in ''.join(arguments)) + ',)'

    def decorate(function: Callable) -> Callable:
        try:
            return numba.njit(signature, cache=True)(function)
        except RuntimeError:
            return numba.njit(signature)(function)
    return decorate


def entry_point(kernel: Callable) -> Callable:
    """Return the machine-code entry of a :func:`compiled` kernel, without numba's dispatch.

    The dispatcher resolves the argument types of every call (about 0.1 us per argument and
    as much again per call); the entry point of the one eager signature skips that. It does
    not check its arguments: the caller must pass exactly the declared types (C-contiguous
    float64, int64 or int8 arrays, Python ints and floats), as the hot paths that use it do.
    """
    return kernel.overloads[kernel.signatures[0]].entry_point
