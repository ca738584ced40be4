"""numba for the kernels of :mod:`fxts_kernels.segway`: the two decorators, the compiled entry points, their cache.

The kernel module is plain Python and imports nothing of numba: its functions carry :func:`kernel` (a
function other kernels call) or :func:`entry` (a kernel Python calls, with the argument types it is called
with), both of which only record the function and return it unchanged. :func:`compiled` turns an entry
into machine code on request: numba's ``register_jitable`` on every recorded kernel (the very function
objects, so that a compiled caller compiles them too) and ``numba.njit`` with the entry's signatures on
the entry itself. Nothing is recompiled from bytecode and no global is rebound: the module's names stay
the plain functions, which is also what runs wherever numba is missing or switched off.

Why the signatures. An entry compiles eagerly, for exactly the types it declares, when :func:`compiled`
is first asked for it (the plant's import of its integrator, the controller node's construction, a
sweep worker's first run), never on a call in a 10 kHz loop; a call with other argument types is refused
by numba (``TypeError``) instead of compiling a new version then.

The cache. Compiling all entries takes about 25 s of CPU (minutes of wall time on a busy machine), so
the machine code is kept on disk in ``$XDG_CACHE_HOME/fxts/numba/<digest>`` (``~/.cache/fxts/numba/<digest>``),
the digest covering numba's and llvmlite's versions, Python's and the bytes of every module compiled (the
kernels and this one): an edited kernel is never served stale, and numba's own index (the source file's
time stamp) never has to be trusted across versions. ``make setup`` fills it (:func:`warm`, ``python -m
fxts_kernels``); loading from it is what every process pays (docs/performance.md).

Switched off: ``FXTS_KERNELS=python`` in the environment, numba's own ``NUMBA_DISABLE_JIT=1``, or numba
not installed; :func:`available` says which applies, and :func:`compiled` then returns the plain function.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["available", "cache_dir", "compiled", "entry", "kernel", "warm"]

F = TypeVar("F", bound=Callable[..., Any])

_KERNELS: list[Callable[..., Any]] = []
"""Every function marked :func:`kernel` or :func:`entry`, in the order of definition."""
_SIGNATURES: dict[Callable[..., Any], tuple[str, ...]] = {}
"""The argument types of each entry (numba signature strings)."""
_BUILT: dict[Callable[..., Any], Any] = {}
"""The compiled dispatcher of each entry built in this process."""
_STATE: dict[str, Any] = {}
"""``available``: the answer of :func:`available`; ``cache``: the cache directory (``""``: none writable)."""
ENV = "FXTS_KERNELS"
"""``FXTS_KERNELS=python`` runs the plain functions even where numba is installed."""


def kernel(fn: F) -> F:
    """Mark ``fn`` as a kernel: compiled into any compiled kernel that calls it; returned unchanged."""
    _KERNELS.append(fn)
    return fn


def entry(*signatures: str) -> Callable[[F], F]:
    """Mark a kernel that Python calls compiled (:func:`compiled`), for the argument types ``signatures``
    (numba signature strings, e.g. ``"(UniTuple(float64, 4), float64, float64)"``); returned unchanged."""

    def mark(fn: F) -> F:
        _SIGNATURES[fn] = signatures
        return kernel(fn)

    return mark


def available() -> bool:
    """Whether :func:`compiled` compiles: numba importable, and neither ``FXTS_KERNELS=python`` nor
    ``NUMBA_DISABLE_JIT=1`` set."""
    if "available" not in _STATE:
        ok = os.environ.get(ENV, "").strip().lower() != "python"
        if ok:
            try:
                import numba  # noqa: PLC0415 - only a process that asks for compiled kernels pays for it
            except ImportError:
                ok = False
            else:
                ok = not numba.config.DISABLE_JIT
        _STATE["available"] = ok
    return _STATE["available"]


def compiled(fn: F) -> F:
    """The compiled version of the entry ``fn`` (built, or loaded from the cache, on first use and kept for
    the process); ``fn`` itself when :func:`available` is false."""
    if fn not in _SIGNATURES:
        msg = f"{getattr(fn, '__name__', fn)!r} is not a kernel entry (fxts_kernels.jit.entry)"
        raise ValueError(msg)
    if not available():
        return fn
    if fn not in _BUILT:
        _BUILT[fn] = _build(fn)
    return _BUILT[fn]  # type: ignore[no-any-return]


def cache_dir() -> Path:
    """Where the compiled code is kept: one directory per version of numba, Python and the compiled sources
    (found without importing numba)."""
    from fxts_kernels import segway  # noqa: F401, PLC0415 - the kernels: what is compiled, whoever asks first

    versions = " ".join(importlib.metadata.version(d) for d in ("numba", "llvmlite"))
    digest = hashlib.sha256(f"{versions} {sys.version}".encode())
    for name in sorted({fn.__module__ for fn in _KERNELS} | {__name__}):
        digest.update(Path(sys.modules[name].__file__ or "").read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "fxts" / "numba" / digest.hexdigest()[:16]


def warm() -> list[str]:
    """Compile (or load) every entry and mark the cache complete; the entries that were not complete in it.

    What ``make setup`` runs (``python -m fxts_kernels``), so that no node compiles during a run: a
    cold compile takes seconds, and a node's lifecycle transition is answered within 5 s.
    """
    done = cache_dir() / ".complete"
    if done.exists() or not available():  # a warm cache is found without importing numba: set-up stays quick
        return []
    names = [fn.__name__ for fn in _SIGNATURES]
    for fn in _SIGNATURES:
        compiled(fn)
    if _STATE["cache"]:
        done.touch()
    return names


def _build(fn: Callable[..., Any]) -> Any:
    import numba  # noqa: PLC0415
    from numba.extending import register_jitable  # noqa: PLC0415

    if "cache" not in _STATE:
        for k in _KERNELS:  # the callees: compiled as part of whichever compiled kernel calls them
            register_jitable(k)
        path = cache_dir()
        try:
            path.mkdir(parents=True, exist_ok=True)
            (path / ".writable").touch()
        except OSError:  # no writable cache: compile in every process
            _STATE["cache"] = ""
        else:
            _STATE["cache"] = str(path)
    where: str = _STATE["cache"]
    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = where or before  # read once, when the dispatcher below sets up its cache
    try:
        return numba.njit(list(_SIGNATURES[fn]), cache=bool(where))(fn)
    finally:
        numba.config.CACHE_DIR = before


def main() -> int:
    """``python -m fxts_kernels``: :func:`warm`, saying what it did."""
    t = time.perf_counter()
    names = warm()
    if names:
        print(f"compiled the kernels {', '.join(names)} with numba in {time.perf_counter() - t:.0f} s "
              f"(cached in {cache_dir()})")
    return 0
