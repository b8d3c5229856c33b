"""Frozen copy of ``ttc_reference.ttc``, ``ttc_observation`` and ``scs`` before the numba kernels.

The plain-numpy reference implementation, kept verbatim (only the imports between the three
modules point here) so that ``tests/test_ttc_equivalence.py`` and ``benchmarks/bench_ttc.py``
can compare the optimised code against it. Do not change it, and do not use it elsewhere.
"""
