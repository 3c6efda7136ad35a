"""The numeric libraries' code paths, pinned: the same seed gives the same bytes on every x86-64
machine with AVX2 (x86-64-v3: Intel since 2013, AMD since 2015), not only on one kind of processor.

MKL, torch, OpenBLAS, NumPy and numba each pick their kernels by the processor they run on: the
same training trains other weights on an AVX-512 machine than on an AVX2 one. :func:`pin` sets,
in the environment of this process (and so of every process it starts: the book's kernels, the
pool's workers, Ray's tasks through :func:`environment`), the variables of :data:`PINS`:

* ``MKL_CBWR=AVX2``: torch's matrix products (MKL) on MKL's AVX2 branch, with its deterministic
  reductions and fixed cache sizes: the same results on every Intel processor with AVX2 (Intel's
  documentation). On AMD, MKL runs this branch as ``AUTO`` on its AVX2 kernels (measured on an
  AVX-512 EPYC: the same bytes as ``AUTO`` capped at AVX2), so AMD processors agree among
  themselves; whether an AMD and an Intel processor agree in MKL's last bits Intel does not
  document. ``DKRC_NUMERICS=compatible`` takes MKL's SSE2 branch instead (``COMPATIBLE``, the one
  branch MKL keeps on both makers alike), at twice the cost of a DDPG update;
* ``ATEN_CPU_CAPABILITY=avx2`` and ``ONEDNN_MAX_CPU_ISA=AVX2``: torch's own vectorised kernels
  and its oneDNN at most AVX2;
* ``OPENBLAS_CORETYPE=Haswell``: NumPy's and SciPy's OpenBLAS on their AVX2 kernels;
* ``NPY_DISABLE_CPU_FEATURES``: NumPy's own loops without their AVX-512 variants;
* ``NUMBA_CPU_NAME=haswell`` (features: Haswell's): numba compiles the iterative LQR's passes for
  Haswell, not for the host;
* one thread in MKL, OpenMP and OpenBLAS (:data:`THREADS`): the split of a product between threads
  depends on the machine's core count.

They are set whatever the environment named before (a ``MKL_CBWR`` left from other work does not
change the book's numbers), except ``OPENBLAS_CORETYPE`` where the machine already sets it (some
machines do, as older OpenBLAS builds fail on their processors): that value is kept and named in
:func:`state`. ``DKRC_NUMERICS`` (:data:`MODE_ENV`) chooses: ``avx2`` (the default, above),
``compatible`` (MKL's SSE2 branch) or ``native``, which leaves the environment as it is: each
library then takes its fastest path for the host, and the numbers are the host's own. On a
processor without AVX2, or not x86-64, only the threads and MKL's branch are pinned.

:func:`pin` runs when :mod:`dkrc_lib` is imported; the variables are read by each library when it
loads, so a library loaded before :mod:`dkrc_lib` in the same process keeps its own choice, and
:func:`pin` warns (:class:`NumericsWarning`). :func:`state` is part of every key of the library's
caches (:mod:`dkrc_lib.codekeys`), so models trained on other paths are never loaded as these.
This module imports nothing of the library and no numeric library.
"""

from __future__ import annotations

import functools
import os
import platform
import sys
import warnings

__all__ = ["MODE_ENV", "MODES", "PINS", "THREADS", "NumericsWarning", "pin", "pinned", "state", "environment",
           "host_has_avx2", "report"]

MODE_ENV = "DKRC_NUMERICS"
"""Environment variable choosing the numeric paths: one of :data:`MODES`."""
MODES = ("avx2", "compatible", "native")
"""``avx2`` (the default): the pins of :data:`PINS`; ``compatible``: the same with MKL's SSE2 branch;
``native``: nothing pinned (each library takes the host's fastest path)."""

THREADS = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
"""One thread for every numeric library (the work runs as one process per core)."""

_MKL = {"MKL_CBWR": "AVX2"}
_AVX2 = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "OPENBLAS_CORETYPE": "Haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "NUMBA_CPU_NAME": "haswell",
    "NUMBA_CPU_FEATURES": "",  # with a CPU name, "" means that CPU's own features (not the host's)
}
PINS = {**THREADS, **_MKL, **_AVX2}
"""Every variable :func:`pin` sets on an x86-64 processor with AVX2, and its value."""

_MACHINE_KEEPS = ("OPENBLAS_CORETYPE",)
"""Variables a machine may set for OpenBLAS to run at all on its processor: kept when set."""
_READ_BY = {"numpy": ("NPY_", "OPENBLAS_"), "scipy": ("OPENBLAS_",), "torch": ("MKL_", "OMP_", "ATEN_", "ONEDNN_"),
            "numba": ("NUMBA_",)}
"""Which library reads which variables (by prefix), once, when it loads."""

_X86_64_V3 = {"avx", "avx2", "fma", "bmi1", "bmi2", "f16c", "movbe", "abm"}
"""The processor flags (Linux's names) of x86-64-v3, the level the pins need."""


class NumericsWarning(UserWarning):
    """The numeric paths could not be pinned in this process (a library loaded before dkrc_lib)."""


@functools.lru_cache(maxsize=1)
def host_has_avx2() -> bool:
    """Whether this processor is x86-64 with AVX2, FMA and the rest of x86-64-v3."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return _X86_64_V3 <= set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return False


def _mode() -> str:
    mode = os.environ.get(MODE_ENV) or "avx2"
    if mode not in MODES:
        warnings.warn(NumericsWarning(f"unknown ${MODE_ENV}={mode!r} (expected one of {', '.join(MODES)}): "
                                      "the default, avx2, is taken"), stacklevel=3)
        return "avx2"
    return mode


def _wanted() -> dict[str, str]:
    mode = _mode()
    if mode == "native":
        return {}
    mkl = {"MKL_CBWR": "COMPATIBLE"} if mode == "compatible" else _MKL
    wanted = {**THREADS, **mkl, **(_AVX2 if host_has_avx2() else {})}
    for name in _MACHINE_KEEPS:
        if name in wanted and os.environ.get(name):
            wanted[name] = os.environ[name]  # the machine's value, kept
    return wanted


_STATE: str | None = None


def pin() -> str:
    """Set the pins in this process's environment (before the numeric libraries load); returns
    :func:`state`. Warns if a numeric library was loaded already with another value."""
    global _STATE
    wanted = _wanted()
    changed = {k for k, v in wanted.items() if os.environ.get(k) != v}
    os.environ.update(wanted)
    late = {lib: sorted(k for k in changed if k.startswith(prefixes))
            for lib, prefixes in _READ_BY.items() if lib in sys.modules}
    late = {lib: names for lib, names in late.items() if names}
    if late:
        warnings.warn(NumericsWarning(
            "numeric paths not pinned: " + "; ".join(f"{lib} was loaded before dkrc_lib ({', '.join(names)})"
                                                     for lib, names in late.items())
            + ". Import dkrc_lib before them (the book's kernels and the CLI do): the numbers may differ "
              "from the book's in their last bits"), stacklevel=2)
    _STATE = _describe(wanted)
    return _STATE


def _describe(wanted: dict[str, str]) -> str:
    if not wanted:
        return f"native ({platform.machine()}, {_cpu_name()})"
    level = "x86-64-v3" if host_has_avx2() else f"{platform.machine()} without AVX2: threads and MKL only"
    chosen = {**PINS, "MKL_CBWR": wanted.get("MKL_CBWR", PINS["MKL_CBWR"])}
    return f"pinned {level}: " + ", ".join(f"{k}={v}" + (" (the machine's)" if v != chosen[k] else "")
                                           for k, v in sorted(wanted.items()))


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown processor"


def state() -> str:
    """The paths in force in this process: the pins set, or ``native (...)`` with the processor."""
    return _STATE if _STATE is not None else _describe(_wanted())


def pinned() -> bool:
    """Whether this process runs on the pinned paths (not the opt-out)."""
    return not state().startswith("native")


def environment() -> dict[str, str]:
    """The variables a process started from this one needs for the same paths (for a Ray task's
    runtime environment; a child process inherits them anyway)."""
    return {k: os.environ[k] for k in PINS if k in os.environ}


def report() -> dict[str, str]:
    """What the loaded libraries run on now (torch's capability, NumPy's widest dispatch, numba's
    target, the threads), beside :func:`state`: for the status page and the byte-equality test."""
    out = {"state": state()}
    if "torch" in sys.modules:
        import torch

        out["torch"] = f"{torch.backends.cpu.get_cpu_capability()} kernels, {torch.get_num_threads()} thread(s)"
    if "numpy" in sys.modules:
        from numpy._core._multiarray_umath import __cpu_features__ as features

        widest = [f for f in ("AVX512_SPR", "AVX512_ICL", "X86_V4", "X86_V3", "X86_V2") if features.get(f)]
        out["numpy"] = f"dispatch up to {widest[0] if widest else 'baseline'}"
    if "numba" in sys.modules:
        from numba.core import config

        out["numba"] = f"target {config.CPU_NAME or 'host'}"
    return out
