"""The compiled kernels (Cython), built with the package: ``pip install .`` (see pyproject.toml).

The kernels live in ``.pyx`` files beside the modules that use them: numba took seconds to
compile them on every first run after an install (docs/benchmarks.md, section 14).
"""
import platform
import sys

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

KERNELS = ["dotpuzzle/image/_thin.pyx", "dotpuzzle/subject/_maxflow.pyx",
           "dotpuzzle/image/_chains.pyx", "dotpuzzle/puzzle/_chords.pyx",
           "dotpuzzle/subject/_saliency.pyx",
           "dotpuzzle/image/_flow.pyx", "dotpuzzle/puzzle/_labels.pyx", "dotpuzzle/image/_lab.pyx",
           "dotpuzzle/image/_bilateral.pyx", "dotpuzzle/image/_fdog.pyx"]

# the image filters once more for x86-64 CPUs with AVX2 (_NAME_avx2.pyx includes _NAME.pyx),
# picked at run time by image/rows.py: no FMA and no fast-math, so the same bits as the
# baseline build (SSE2), about 1.5 times as fast
AVX2 = ["dotpuzzle/image/_lab_avx2.pyx", "dotpuzzle/image/_bilateral_avx2.pyx",
        "dotpuzzle/image/_fdog_avx2.pyx"]
X86_64 = platform.machine().lower() in ("x86_64", "amd64") and sys.platform != "win32"


def _extension(path, flags=()):
    name = path.removesuffix(".pyx").replace("/", ".")
    return Extension(name, [path], include_dirs=[numpy.get_include()],
                     define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
                     # a * b + c rounded twice, as numba's kernels did: the same bits on every
                     # machine; no trapping maths (results unchanged, only FP exceptions not
                     # honoured), so that GCC if-converts and vectorises a loop with a max
                     extra_compile_args=["-ffp-contract=off", "-fno-trapping-math", *flags])


setup(ext_modules=cythonize([_extension(p) for p in KERNELS]
                            + [_extension(p, ["-mavx2"]) for p in AVX2 if X86_64],
                            compiler_directives={"language_level": 3}))
