"""The compiled kernels (Cython), built with the package: ``pip install .`` (see pyproject.toml).

The kernels live in ``.pyx`` files beside the modules that use them: numba took seconds to
compile them on every first run after an install (docs/benchmarks.md, section 14).
"""
import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

KERNELS = ["dotpuzzle/image/_thin.pyx", "dotpuzzle/subject/_maxflow.pyx",
           "dotpuzzle/image/_chains.pyx", "dotpuzzle/puzzle/_chords.pyx",
           "dotpuzzle/subject/_saliency.pyx",
           "dotpuzzle/image/_flow.pyx", "dotpuzzle/image/_lab.pyx",
           "dotpuzzle/image/_bilateral.pyx", "dotpuzzle/image/_fdog.pyx"]


def _extension(path):
    name = path.removesuffix(".pyx").replace("/", ".")
    return Extension(name, [path], include_dirs=[numpy.get_include()],
                     define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
                     # a * b + c rounded twice, as numba's kernels did: the same bits on every machine
                     extra_compile_args=["-ffp-contract=off"])


setup(ext_modules=cythonize([_extension(p) for p in KERNELS],
                            compiler_directives={"language_level": 3}))
