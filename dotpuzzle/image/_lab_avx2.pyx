# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""_lab.pyx compiled for CPUs with AVX2 (setup.py): the same code and the same bits, eight
floats a vector instead of four; :func:`dotpuzzle.image.rows.kernels` picks it."""
include "_lab.pyx"
