"""The compiled kernels (Cython), built with the package: ``pip install .`` (see pyproject.toml).

Kernels that run for milliseconds but took numba seconds to compile on every first run live in
``.pyx`` files beside the modules that use them (docs/benchmarks.md, section 14).
"""
import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

KERNELS = ["dotpuzzle/image/_thin.pyx", "dotpuzzle/subject/_maxflow.pyx",
           "dotpuzzle/image/_chains.pyx", "dotpuzzle/puzzle/_chords.pyx",
           "dotpuzzle/subject/_saliency.pyx",
           "dotpuzzle/image/_flow.pyx", "dotpuzzle/puzzle/_labels.pyx"]


def _extension(path):
    name = path.removesuffix(".pyx").replace("/", ".")
    return Extension(name, [path], include_dirs=[numpy.get_include()],
                     define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
                     # a * b + c rounded twice, as numba's kernels did: the same bits
                     extra_compile_args=["-ffp-contract=off"])


setup(ext_modules=cythonize([_extension(p) for p in KERNELS],
                            compiler_directives={"language_level": 3}))
