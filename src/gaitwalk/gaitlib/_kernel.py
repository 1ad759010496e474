"""The synthesizer's compiled kernel (gaitlib/ckernel/; _kernel.pyi types it), in the build this CPU runs.

setup.py compiles the same C twice: ``_kernel_generic`` for any CPU of the platform and, on x86-64,
``_kernel_avx2`` with AVX2 instructions (20 % fewer instructions a frame, 3-5 % less time; bit-identical
results: neither build fuses multiply-adds). The AVX2 build is loaded where the CPU has AVX2,
unless ``GAITWALK_KERNEL=generic`` asks for the other; ``BUILD`` says which is in use.
"""

import os

from gaitwalk.gaitlib import _kernel_generic

if os.environ.get("GAITWALK_KERNEL") != "generic" and _kernel_generic.cpu_has_avx2():
    from gaitwalk.gaitlib._kernel_avx2 import *  # noqa: F403

    BUILD = "avx2"
else:
    from gaitwalk.gaitlib._kernel_generic import *  # noqa: F403

    BUILD = "generic"
