"""numba compilation of the core's scalar kernels: ahead of time, or eager and cached on disk.

Two ways a kernel gets its machine code:

* ahead of time (AOT): ``python -m hqp_controller.jit`` (run by ``make setup``) compiles every
  kernel into one extension module, ``hqp_controller/_aot_kernels*.so``, beside a digest of the
  sources it was built from (``_aot_kernels.json``). A process whose sources match that digest
  takes the kernels from there and never imports numba, whose import and cache loads were most
  of a node's start-up (``bench/results/startup.md``).
* otherwise (no AOT module, sources changed since it was built, or ``HQP_DMP_NO_AOT`` set):
  numba compiles each kernel eagerly at import with ``cache=True``, as before, so a changed
  kernel is never run from stale machine code.

It is all or nothing: one changed source file sends every kernel to numba, since kernels call
each other and an AOT function cannot be called from numba-compiled code.
"""

import functools
import hashlib
import importlib
import json
import os
import sys
from typing import Any, Callable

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
#: (k, m) int8 matrix (active sets seen).
STATUS_MATRIX = 'K'
#: (m,) bool vector.
FLAGS = 'B'
#: int64 scalar.
INT = 'i'
#: float64 scalar.
FLOAT = 'f'
_TYPES = {TENSOR: 'float64[:, :, ::1]', MATRIX: 'float64[:, ::1]', VECTOR: 'float64[::1]',
          INDICES: 'int64[::1]', INDEX_MATRIX: 'int64[:, ::1]', STATUS: 'int8[::1]',
          STATUS_MATRIX: 'int8[:, ::1]', FLAGS: 'boolean[::1]', INT: 'int64', FLOAT: 'float64'}


#: The extension module of the AOT kernels and the digest file beside it.
AOT_MODULE = 'hqp_controller._aot_kernels'
_HERE = os.path.dirname(os.path.abspath(__file__))
_ROOT = os.path.dirname(_HERE)
_DIGEST_FILE = os.path.join(_HERE, '_aot_kernels.json')
#: Set (to anything) to ignore the AOT module and compile with numba.
NO_AOT = 'HQP_DMP_NO_AOT'
#: (module name, function name, numba dispatcher) of every kernel compiled with numba.
_COMPILED: list[tuple[str, str, Any]] = []


def compiled(*arguments: str, inline: bool = False) -> Callable[[Callable], Callable]:
    """Compile a function with numba for the given argument types at import (or take its AOT).

    Compiling eagerly keeps the compilation (or the cache load) out of the first solve or
    distance query, i.e. out of a controller's first tick, and makes a call with other array
    types or layouts an error instead of a silent re-compilation. numba keeps the machine code
    in ``__pycache__`` next to the source or, when that is read-only (an installed package), in
    its per-user cache, so a fresh process loads it in a fraction of a second instead of
    compiling for some seconds. With neither writable numba refuses ``cache=True``: the
    function is then compiled in memory by each process. With a current AOT module (module
    docstring) its compiled function is returned instead and numba is not imported.

    Args:
        arguments: the argument types, one of the constants above per argument (``TENSOR``,
            ``MATRIX``, ``VECTOR``, ``INDICES``, ``INDEX_MATRIX``, ``STATUS``,
            ``STATUS_MATRIX``, ``FLAGS``, ``INT``, ``FLOAT``), or strings of their codes
            (``'MVf'``); all arrays C-contiguous. The return type is inferred.
        inline: have numba inline the function into the kernels that call it (a helper split
            out of a hot kernel, whose calls would otherwise pass each array's reference count).
    """
    signature = '(' + ', '.join(_TYPES[code] for code in ''.join(arguments)) + ',)'
    mode = 'always' if inline else 'never'

    def decorate(function: Callable) -> Callable:
        module = _aot_module()
        if module is not None and function.__module__ in _aot_modules():
            return getattr(module, _exported_name(function.__module__, function.__name__))
        # Not AOT, or a kernel of another module than the built ones (a user's own).
        import numba
        try:
            dispatcher = numba.njit(signature, cache=True, inline=mode)(function)
        except RuntimeError:
            dispatcher = numba.njit(signature, inline=mode)(function)
        _COMPILED.append((function.__module__, function.__name__, dispatcher))
        return dispatcher
    return decorate


def entry_point(kernel: Callable) -> Callable:
    """Return the machine-code entry of a :func:`compiled` kernel, without numba's dispatch.

    The dispatcher resolves the argument types of every call (about 0.1 us per argument and
    as much again per call); the entry point of the one eager signature skips that. It does
    not check its arguments: the caller must pass exactly the declared types (C-contiguous
    float64, int64 or int8 arrays, Python ints and floats), as the hot paths that use it do.
    An AOT kernel (module docstring) is machine code already and is returned as it is.
    """
    overloads = getattr(kernel, 'overloads', None)
    if overloads is None:
        return kernel
    return overloads[kernel.signatures[0]].entry_point


def _exported_name(module: str, name: str) -> str:
    return f'{module.replace(".", "__")}___{name}'


def source_digest(files: list[str], root: str = _ROOT) -> str:
    """Return the SHA-256 over the names and contents of ``files`` (paths relative to ``root``).

    The AOT module is used only while the digest of the sources it was built from is unchanged.
    """
    digest = hashlib.sha256()
    for path in files:
        with open(os.path.join(root, path), 'rb') as stream:
            digest.update(path.encode() + b'\0' + stream.read() + b'\0')
    return digest.hexdigest()


@functools.cache
def _built() -> dict:
    """Return what the AOT module was built from (``_aot_kernels.json``), or {} if nothing."""
    try:
        with open(_DIGEST_FILE, encoding='utf-8') as stream:
            return dict(json.load(stream))
    except (OSError, ValueError):
        return {}


def _aot_modules() -> set[str]:
    """Return the modules whose kernels the AOT module holds."""
    return set(_built().get('modules', ()))


@functools.cache
def _aot_module() -> Any:
    """Return the AOT module if it exists and matches the current sources, else None."""
    built = _built()
    if os.environ.get(NO_AOT) or not built:
        return None
    try:
        if built['digest'] != source_digest(built['files']):
            return None
        module = importlib.import_module(AOT_MODULE)
    except (OSError, KeyError, ImportError):
        return None
    if not all(hasattr(module, name) for name in built['names']):
        return None
    return module


def aot_in_use() -> bool:
    """Whether the kernels run from the AOT module (built, and from the current sources)."""
    return _aot_module() is not None


#: The modules that define kernels: importing them registers every kernel.
KERNEL_MODULES = ('hqp_controller.controller', 'ur10_sim_bridge.sim')


def build(output_dir: str = _HERE) -> list[str]:
    """Compile every kernel ahead of time into ``AOT_MODULE`` and write its digest.

    Must run in a process where no kernel module was imported yet, with ``HQP_DMP_NO_AOT`` set
    (``main`` does both), so that the kernels are numba dispatchers with their signatures.

    Returns:
        The exported names.
    """
    from numba.pycc import CC
    for name in KERNEL_MODULES:
        importlib.import_module(name)
    compiler = CC(AOT_MODULE.rsplit('.', 1)[1])
    compiler.output_dir = output_dir
    # The machine this is built on, as numba's JIT does (same instructions, same results).
    compiler.target_cpu = 'host'
    compiler.verbose = False
    names = []
    packages = set()
    for module, name, dispatcher in _COMPILED:
        exported = _exported_name(module, name)
        compiler.export(exported, dispatcher.nopython_signatures[0])(dispatcher.py_func)
        names.append(exported)
        packages.add(os.path.dirname(sys.modules[module].__file__))
    compiler.compile()
    # Every source of the kernels' packages: a kernel also freezes the constants it imports.
    ordered = sorted(os.path.relpath(os.path.join(package, file), _ROOT)
                     for package in packages | {_HERE} for file in os.listdir(package)
                     if file.endswith('.py'))
    with open(_DIGEST_FILE, 'w', encoding='utf-8') as stream:
        json.dump({'digest': source_digest(ordered), 'files': ordered, 'names': names,
                   'modules': sorted({module for module, _, _ in _COMPILED})}, stream, indent=1)
    return names


def main() -> int:
    """Build the AOT kernels (``python -m hqp_controller.jit``) in a fresh interpreter."""
    if not os.environ.get(NO_AOT):
        os.environ[NO_AOT] = '1'
        # A fresh process: the kernels must be imported with the variable already set.
        import subprocess
        return subprocess.call([sys.executable, '-m', 'hqp_controller.jit'])
    # Run as __main__: the kernels register in the module they import, hqp_controller.jit.
    names = importlib.import_module('hqp_controller.jit').build()
    print(f'compiled {len(names)} kernels into {AOT_MODULE}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
