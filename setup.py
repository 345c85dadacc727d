"""Builds ``yawtune._kernels``: the hot numba kernels compiled ahead of time (see yawtune/_aot.py).

Everything else is in pyproject.toml. ``pip install .`` runs this with numba and numpy from
the build requirements; ``python setup.py build_ext --inplace`` builds it into a checkout.
A failed build is not a failed install: yawtune then compiles the kernels on first use,
as it always could.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
import time
import types
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def _kernel_modules() -> types.ModuleType:
    """yawtune._aot, with the kernel modules importable from this tree with the build
    requirements only (numba, numpy, pandas): the io packages on the way to the CSV
    parser, whose other modules import pyarrow, are empty stand-ins."""
    sys.path.insert(0, str(ROOT))
    for pkg in ("yawtune.io", "yawtune.io.i8quatplay"):
        stub = types.ModuleType(pkg)
        stub.__path__ = [str(ROOT / pkg.replace(".", "/"))]
        sys.modules[pkg] = stub
    return importlib.import_module("yawtune._aot")


def _cc(build_dir: str, only=None):
    """The CC of the extension: every kernel of KERNELS, or those in ``only``."""
    os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="yawtune-build-numba-"))
    aot = _kernel_modules()
    import numba.pycc.compiler as pycc_compiler
    from numba.pycc import CC

    # the exports release the GIL (as nogil=True does for a JIT kernel), so that the batch
    # evaluator can run them on several threads; none calls back into Python
    plain = getattr(pycc_compiler.Flags, "plain", pycc_compiler.Flags)

    def flags():
        f = plain()
        f.release_gil = True
        return f

    flags.plain = plain
    pycc_compiler.Flags = flags
    cc = CC("_kernels", source_module="yawtune._aot")
    cc.output_dir = build_dir
    for (module, name), (export, restype, args) in aot.KERNELS.items():
        if only is not None and (module, name) not in only:
            continue
        jit = getattr(importlib.import_module(module), name)
        params = ", ".join(f"a{i}" for i in range(len(args)))
        ns = {"kernel": jit}
        exec(f"def {export}({params}):\n    return kernel({params})\n", ns)
        cc.export(export, f"{restype}({', '.join(aot.numba_type(a) for a in args)})")(ns[export])
    digest = aot.source_digest(ROOT / "yawtune")

    def source_digest():
        return digest

    cc.export("source_digest", "i8()")(source_digest)
    return cc


def _compile(out: Path, only=None) -> None:
    cc = _cc(str(out.parent), only)
    cc.output_file = out.name
    cc.compile()


class BuildKernels(build_ext):
    """build_ext that compiles the kernels with numba.pycc, and warns instead of failing:
    when the whole does not compile (a kernel's arguments changed and KERNELS did not),
    the kernels that compile on their own are built, the others left to the JIT."""

    def run(self) -> None:
        for ext in self.extensions:
            out = Path(self.get_ext_fullpath(ext.name))
            out.parent.mkdir(parents=True, exist_ok=True)
            t0 = time.perf_counter()
            try:
                _compile(out)
            except Exception as exc:  # noqa: BLE001 - any failure leaves the JIT path, which always works
                print(f"warning: yawtune's ahead-of-time kernels did not compile together ({type(exc).__name__}: "
                      f"{exc}); trying them one by one", file=sys.stderr)
                from yawtune._aot import KERNELS

                good = set()
                with tempfile.TemporaryDirectory() as tmp:
                    for key in KERNELS:
                        try:
                            _compile(Path(tmp) / out.name, {key})
                            good.add(key)
                        except Exception as one:  # noqa: BLE001
                            print(f"warning: {'.'.join(key)} left to the JIT ({type(one).__name__}: {one})",
                                  file=sys.stderr)
                try:
                    if not good:
                        continue
                    _compile(out, good)
                except Exception as again:  # noqa: BLE001
                    print(f"warning: yawtune's ahead-of-time kernels were not built ({again}); they will be "
                          "compiled on first use", file=sys.stderr)
                    continue
            print(f"built {out} in {time.perf_counter() - t0:.0f} s", file=sys.stderr)


setup(ext_modules=[Extension("yawtune._kernels", sources=[])], cmdclass={"build_ext": BuildKernels})
