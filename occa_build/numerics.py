"""The same floating point on every x86-64 machine.

numpy picks its SIMD kernels (AVX2, AVX-512, ...) and OpenBLAS its BLAS kernels (with or without
FMA) for the CPU it runs on, and they round differently: the same project built on two machines
relaxed to surfaces a few ulps apart, and the nesting, deciding on them, took 66, 67 or 68 sheets.
OpenCV and its IPP do the same, and the rings measured from photos moved with them. ``pin`` fixes
all three to the x86-64-v2 baseline that numpy 2 requires anyway, and BLAS to one thread (its
reductions split by thread count), through the environment variables they read when they load.
It must run before numpy is imported; ``import occa_build`` does it, and the build's worker
processes inherit it; our modules load OpenCV through ``opencv``. ``signature`` names the
arithmetic in effect, for the cache keys, and a task runs only in a process whose arithmetic its
key names (``check``).
"""

from __future__ import annotations

import functools
import os
import platform
import sys
import tempfile
from importlib import metadata
from types import ModuleType

BLAS_CORE = "Nehalem"  # OpenBLAS's x86-64-v2 kernels (SSE4.2, no AVX, no FMA)
# numpy's dispatched features above the x86-64-v2 baseline: 2.4 groups them by level, earlier releases name each
FEATURES_GROUPED = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
FEATURES_NAMED = ("AVX F16C FMA3 AVX2 AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL "
                  "AVX512_ICL AVX512_SPR AVX512FP16")
# OpenCV's dispatched features above x86-64-v2 by its names (4.x calls one group CEL, 5.x CLX): it turns off
# only what is named, a group apart from its parts, so every one is named
OPENCV_FEATURES = ("AVX,FP16,FMA3,AVX2,AVX_VNNI,AVX512F,AVX512CD,AVX512BW,AVX512DQ,AVX512VL,AVX512IFMA,AVX512VBMI,"
                   "AVX512VBMI2,AVX512VNNI,AVX512BITALG,AVX512VPOPCNTDQ,AVX512ER,AVX512PF,AVX5124FMAPS,AVX5124VNNIW,"
                   "AVX512-COMMON,AVX512-SKX,AVX512-CLX,AVX512-CEL,AVX512-CNL,AVX512-ICL,AVX512-KNL,AVX512-KNM")
PINNED = {"OPENBLAS_CORETYPE": BLAS_CORE, "OPENBLAS_NUM_THREADS": "1",
          "OPENCV_CPU_DISABLE": OPENCV_FEATURES, "OPENCV_IPP": "sse42"}  # IPP's SSE 4.2 code on every CPU
OPENCV_NOTICE = "OPENCV: Trying to disable"  # what OpenCV prints, as it loads, for each named feature the CPU lacks


def _x86_64() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


@functools.cache
def _features() -> str:
    try:
        major, minor = (int(v) for v in metadata.version("numpy").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return FEATURES_GROUPED
    return FEATURES_GROUPED if (major, minor) >= (2, 4) else FEATURES_NAMED


def wanted() -> dict[str, str]:
    """The environment that pins the arithmetic on this machine (empty off x86-64)."""
    if not _x86_64():
        return {}
    return {**PINNED, "NPY_DISABLE_CPU_FEATURES": _features()}


OPT_OUT = "OCCA_BUILD_NUMERICS"  # 'native': keep the CPU's own kernels (also how a late process tells its workers)
_LATE = False  # numpy was loaded before ``pin`` could set the environment


def pin() -> bool:
    """Set the pinning environment unless numpy is loaded already or ``OCCA_BUILD_NUMERICS`` is
    'native'; whether the arithmetic is pinned. A process too late to pin marks its environment
    'native', so the worker processes it starts compute as it does."""
    global _LATE
    env = wanted()
    if not env or os.environ.get(OPT_OUT) == "native":
        return False
    if all(os.environ.get(k) == v for k, v in env.items()):
        return not _LATE
    if "numpy" in sys.modules:
        _LATE = True
        os.environ[OPT_OUT] = "native"
        return False
    os.environ.update(env)
    return True


def opencv() -> ModuleType:
    """The cv2 module, loaded without the notice OpenCV prints on stderr for each feature the pin
    turns off that this CPU lacks (anything else it prints passes)."""
    if "cv2" in sys.modules or os.environ.get("OPENCV_CPU_DISABLE") != OPENCV_FEATURES:
        import cv2

        return cv2
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            import cv2
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            rest = [line for line in caught.read().decode("utf-8", "replace").splitlines(keepends=True)
                    if not line.startswith(OPENCV_NOTICE)]
            if rest:
                sys.stderr.write("".join(rest))
    return cv2


def signature() -> str:
    """The arithmetic in effect, for cache keys: 'x86-64-v2' when pinned, else 'native-' and the
    machine (its own kernels: results can differ from one CPU to the next)."""
    return "x86-64-v2" if pin() else f"native-{platform.machine().lower() or 'unknown'}"


class ArithmeticMismatch(RuntimeError):
    """A worker computes with other kernels than the build's keys record."""


def check(expected: str) -> None:
    """Raise ArithmeticMismatch unless this process computes with the ``expected`` arithmetic."""
    here = signature()
    if here != expected:
        raise ArithmeticMismatch(
            f"this worker computes with {here} arithmetic where the build expects {expected}: import occa_build "
            f"before numpy in it, or set {OPT_OUT}=native for both")
