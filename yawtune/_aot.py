"""The hot kernels compiled ahead of time: a first run as fast as the second.

numba compiles a kernel on its first call and caches it; on an empty cache (a fresh
install, a new ``NUMBA_CACHE_DIR``) that compile was most of a command's time (a replay
19.7 s cold against 2.3 s warm on 2 cores, see docs/performance.md). ``pip install``
therefore builds the kernels listed in :data:`KERNELS` once, with numba's ahead-of-time
compiler (``numba.pycc``, driven by setup.py), into the extension ``yawtune._kernels``: the
same Python source through the same LLVM, without fastmath, so the numbers are the JIT's
bit for bit (tests/test_aot.py compares them).

:func:`compiled` gives a Python caller the kernel's entry: the extension's function
when the extension exists, was built from the kernel sources present now (their digest
is compiled into it, so an edited checkout never runs stale code) and the arguments
have the exported types (an ahead-of-time function does not check them); otherwise the
JIT dispatcher. Kernels called from other compiled code (the emulator's loop) stay JIT.
``YAWTUNE_NO_AOT=1`` in the environment ignores the extension (the JIT alone).

:func:`announce_compiles`: a command that still has to compile says so, once, on stderr.
This module imports numpy and numba only when a kernel module (which imports them anyway) asks.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent

F = "f8[::1]"
F2 = "f8[:, ::1]"
B = "b1[::1]"
I = "i8[::1]"  # noqa: E741 - the dtype's letter, as in the other tokens

_FILTER = [F, F, F, F, F, "f8", "f8", "f8", "i8", "i8", "f8", "f8", "b1", "b1", "i8", F, F, F,
           F, F, F, F, F, F, B, B, "i1[::1]", "i4[::1]"]
_BATCH = [F, F, F, F, F, I, F, "b1[:, ::1]", F, B, F, "b1", F, F, F, I, I, F, F, B, B, "i8", F2, "f8[:, :, ::1]"]

# the emulator's loop: the vehicle's advance_args (Vehicle.advance_args), the filter's (run_loop)
_ADVANCE = ("f8", "i8", B, B, F, "b1", *["f8"] * 8, *[F] * 10, F2, "f8", "f8", "i8", "f8", "b1", F2, F2, F, F2, F2, F,
            *["f8"] * 4, F, F, F2, F2)
_LOOP = ["i8", "i8", "i8", _ADVANCE, F, F2, F2, F, F2, F, "f8", "f8", F, "f8", F, F2, "i8", F, "b1", "b1",
         ("f8", "f8", "f8", "i8", "i8", "f8", "f8", "b1", "b1", "i8", F, F, F), *[F] * 13, B, B, "i1[::1]", "i4[::1]"]

#: module, function: (exported name, return type, argument types in numba's notation; a tuple: a tuple's)
KERNELS: dict[tuple[str, str], tuple[str, str, list[str]]] = {
    ("yawtune.filters.thesis._sensor", "_sensor_kernel"):
        ("sensor_kernel", "none", [F, F2, F2, F, F, F, F, F2, "i8", F, F, F, F]),
    ("yawtune.filters.thesis._sensor", "_field_kernel"): ("field_kernel", "none", [F2, F, F, F, F2, "i8", F, F]),
    ("yawtune.filters.thesis._core", "_filter_kernel"): ("filter_kernel", "none", _FILTER),
    ("yawtune.filters.thesis._core", "_filter_kernel_variants"): ("filter_kernel_variants", "none", _FILTER),
    ("yawtune.scoring._pass", "score_pass"):
        ("score_pass", "Tuple((i8, f8, f8, f8, f8, f8, i8, i8, f8, f8, f8))",
         [F, B, F, B, F, "b1", "b1", "b1", F2, F, "b1"]),
    ("yawtune.filters.batch", "_batch_kernel_serial"): ("batch_kernel_serial", "none", _BATCH),
    ("yawtune.io.i8quatplay._numbers", "_parse_block"):
        ("parse_block", "UniTuple(i8, 4)", ["u1[::1]", "i8", "i8", F2, "i8", I, "i8", "i8", "i8", F, "i8[:, ::1]", I]),
    ("yawtune.io.i8quatplay._numbers", "_close_gaps"): ("close_gaps", "none", [F, "i8", "i8", "i8"]),
    ("yawtune.emulator._loop", "_run"): ("emulator_loop", "none", _LOOP),
    ("yawtune.emulator._iir", "_df2t"): ("df2t", "none", [F, F, F2, F2, F2]),
    ("yawtune.filters.dcm", "_dcm_kernel"):
        ("dcm_kernel", "none", [F, F, F2, F2, F2, F, F, F, F2, "f8", "f8", "f8", "f8", "i8", F, B, "f8[:, :, ::1]"]),
    ("yawtune.filters.madgwick", "madgwick_marg"): ("madgwick_marg", F2, [F, F2, F2, F2, "f8", "f8"]),
}

#: the sources the kernels are compiled from (their module and every module they inline)
SOURCES = ("trig.py", "tilt.py", "filters/thesis/_layout.py", "filters/thesis/_core.py",
           "filters/thesis/_sensor.py", "scoring/_pass.py", "filters/batch.py", "io/i8quatplay/_numbers.py",
           "emulator/_loop.py", "emulator/_iir.py", "emulator/firmware.py", "emulator/vehicle.py", "filters/dcm.py",
           "filters/madgwick.py")


def numba_type(token) -> str:
    """``token`` in numba's signature notation (a tuple of tokens: a Tuple type)."""
    if isinstance(token, tuple):
        return f"Tuple(({', '.join(numba_type(t) for t in token)}))"
    return token


def source_digest(package: Path = _PACKAGE) -> int:
    """63 bits of the SHA-256 of :data:`SOURCES` and :data:`KERNELS`: what the extension was built from."""
    h = hashlib.sha256(repr(sorted(KERNELS.items())).encode())
    for rel in SOURCES:
        h.update(rel.encode() + b"\0" + (package / rel).read_bytes() + b"\0")
    return int.from_bytes(h.digest()[:8], "little") >> 1


_module = None  # the extension, once looked up: False when absent, stale or broken


def _extension():
    global _module
    if _module is None and os.environ.get("YAWTUNE_NO_AOT"):
        _module = False  # the JIT only: to measure it, or to rule the extension out
    if _module is None:
        try:
            mod = importlib.import_module("yawtune._kernels")
            _module = mod if mod.source_digest() == source_digest() else False
        except (ImportError, OSError, AttributeError):
            _module = False
    return _module


def _check(token: str):
    """A test that an argument has the type ``token`` exactly (what the JIT would also
    have compiled for it): arrays of that dtype, rank and C order; scalars of that kind."""
    import numpy as np  # (not at import: the CLI imports this module before any command)

    if isinstance(token, tuple):
        items = [_check(t) for t in token]
        return lambda a: (type(a) is tuple and len(a) == len(items)
                          and all(c(x) for c, x in zip(items, a, strict=True)))
    if "[" in token:
        dtype = np.dtype({"f8": np.float64, "b1": np.bool_, "i8": np.int64, "i1": np.int8, "i4": np.int32,
                          "u1": np.uint8}[token[:2]])
        ndim = token.count(":") - token.count("::")
        return lambda a: (type(a) is np.ndarray and a.dtype == dtype and a.ndim == ndim
                          and a.flags.c_contiguous)
    kinds = {"f8": (float, np.floating), "b1": (bool, np.bool_), "i8": (int, np.integer)}[token]
    if token == "i8":
        return lambda a: isinstance(a, kinds) and not isinstance(a, (bool, np.bool_))
    return lambda a: isinstance(a, kinds)


_entries: dict = {}


def compiled(jit):
    """The entry of the JIT kernel ``jit`` for Python callers: its ahead-of-time build
    when there is one and the arguments fit it, else ``jit`` itself."""
    _listen_if_announced()
    if getattr(jit, "py_func", None) is None:  # not a numba dispatcher (a test's stand-in): as it is
        return jit
    if jit not in _entries:
        _entries[jit] = _entry(jit)
    return _entries[jit]


def _entry(jit):
    spec = KERNELS.get((jit.py_func.__module__, jit.py_func.__name__))
    ext = _extension() if spec is not None else False
    aot = getattr(ext, spec[0], None) if ext else None
    if aot is None:
        return jit
    checks = [_check(t) for t in spec[2]]
    n = len(checks)

    def call(*args):
        if len(args) == n and all(c(a) for c, a in zip(checks, args, strict=True)):
            return aot(*args)
        return jit(*args)

    call.__wrapped__ = jit
    call.aot = aot
    return call


def available() -> bool:
    """Whether the ahead-of-time kernels are installed and current."""
    return bool(_extension())


MESSAGE = "compiling the filter kernels, first run only"
_announce = False
_listening = False


def announce_compiles() -> None:
    """From now on, the first numba compile of this process prints :data:`MESSAGE` on
    stderr when stderr is a terminal (a compile only happens on an empty cache; loading a
    cached kernel is silent)."""
    global _announce
    _announce = True
    if "numba.core.event" in sys.modules:
        _listen_if_announced()


def _listen_if_announced() -> None:
    global _listening
    if not _announce or _listening:
        return
    _listening = True
    from numba.core import event

    class _FirstCompile(event.Listener):
        said = False

        def on_start(self, ev) -> None:
            if not self.said:
                self.said = True
                # for someone waiting at a terminal: piped output (a log, a golden file, a
                # test) does not depend on what the cache held
                if sys.stderr.isatty():
                    print(f"yawtune: {MESSAGE}", file=sys.stderr, flush=True)

        def on_end(self, ev) -> None:
            pass

    event.register("numba:compile", _FirstCompile())
