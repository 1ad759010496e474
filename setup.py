"""Builds the synthesizer's kernel (C, gaitwalk/gaitlib/ckernel/) at install; the rest is in pyproject.toml."""

from __future__ import annotations

import platform
import shutil
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import PlatformError

NO_COMPILER = (
    "gaitwalk builds its synthesizer kernel from C at install: install a C compiler "
    "(e.g. apt install build-essential / xcode-select --install / MSVC Build Tools)"
)
# The same arithmetic on every machine: no fused multiply-adds, no fast-math, no CPU-specific code.
# -O3 and link-time inlining across the kernel's files measured 10% faster than -O2
# (benchmarks/bench_crowd.py); -fno-math-errno only lets sqrt be one instruction; -fno-trapping-math
# (clang's default) lets GCC turn branches on comparisons into selects: 1.9 % fewer instructions, the
# same values (the kernel never enables floating-point traps); -fno-tree-slp-vectorize: GCC's
# straight-line vectoriser built the kernel's quaternion products from permutes and blends, then
# recomputed some of their lanes in scalar (a product 104 instructions, not 28): 1.8 % fewer
# instructions a frame without it, the same values.
FLAGS = {
    "msvc": (["/O2", "/fp:precise"], []),
    "unix": (
        [
            "-O3",
            "-std=c99",
            "-ffp-contract=off",
            "-fno-math-errno",
            "-fno-trapping-math",
            "-fno-tree-slp-vectorize",
            "-fvisibility=hidden",
            "-flto",
        ],
        ["-flto"],
    ),
}
# The second build for x86-64 CPUs with AVX2 (gaitlib/_kernel.py picks it at import where the CPU has
# it): 20 % fewer instructions a frame (3-5 % less time), the same results to the last bit. Only -mavx2, not
# -march=x86-64-v3: with FMA enabled GCC 12 fuses a vectorised quaternion product into vfmaddsub
# even under -ffp-contract=off, which changes the last bits. The link compiles too (-flto), so it
# gets the flag as well.
AVX2_FLAGS = ["-mavx2"]
SOURCES = sorted(str(p) for p in Path("src/gaitwalk/gaitlib/ckernel").glob("*.c"))
HEADERS = sorted(str(p) for p in Path("src/gaitwalk/gaitlib/ckernel").glob("*.h"))


class BuildKernel(build_ext):
    """build_ext with the kernel's flags, and one clear message where there is no C compiler."""

    def build_extensions(self) -> None:
        msvc = self.compiler.compiler_type == "msvc"
        compile_flags, link_flags = FLAGS["msvc"] if msvc else FLAGS["unix"]
        for ext in self.extensions:
            extra = AVX2_FLAGS if ext.name == AVX2_MODULE else []
            ext.extra_compile_args = compile_flags + extra
            ext.extra_link_args = link_flags + extra
            # Linked to libm, the kernel binds its current symbol versions: unlinked, exp and hypot
            # resolved to glibc's compatibility versions, which wrap the same function in errno checks.
            ext.libraries = [] if msvc else ["m"]
        if not msvc and shutil.which(self.compiler.compiler_so[0]) is None:
            raise SystemExit(f"error: {NO_COMPILER} (no {self.compiler.compiler_so[0]!r} on PATH)")
        for suffix in EXTENSION_SUFFIXES:  # a checkout's kernel from before the two builds would shadow gaitlib/_kernel.py
            Path(f"src/gaitwalk/gaitlib/_kernel{suffix}").unlink(missing_ok=True)
        try:
            super().build_extensions()
        except PlatformError as exc:  # MSVC's way of saying there is none
            raise SystemExit(f"error: {NO_COMPILER} ({exc})") from None

    def build_extension(self, ext: Extension) -> None:
        """Each build keeps its objects in a folder of its own: both compile the same sources."""
        shared = self.build_temp
        self.build_temp = str(Path(shared) / ext.name)
        try:
            super().build_extension(ext)
        finally:
            self.build_temp = shared


def kernel(name: str) -> Extension:
    """One build of the kernel, a module named ``name`` (module.c's KERNEL_MODULE)."""
    short = name.rsplit(".", 1)[1]
    return Extension(name, sources=SOURCES, depends=HEADERS, define_macros=[("KERNEL_MODULE", short)])


GENERIC_MODULE, AVX2_MODULE = "gaitwalk.gaitlib._kernel_generic", "gaitwalk.gaitlib._kernel_avx2"
X86_64 = platform.machine().lower() in ("x86_64", "amd64")
MSVC = sys.platform == "win32"  # its /arch:AVX2 would need its own look at contraction; one build there

setup(
    ext_modules=[kernel(GENERIC_MODULE)] + ([kernel(AVX2_MODULE)] if X86_64 and not MSVC else []),
    cmdclass={"build_ext": BuildKernel},
)
