"""Symbolic model generation for the TSA antagonistic-triad universal joint.

Data flows one way: params (TOML) -> symbolic model (SymPy) -> CasADi functions
-> C and Python code + rendered controller templates.
"""

import os

__version__ = "0.1.0"

# One BLAS thread per process, set before NumPy and SciPy load their OpenBLAS (every entry point imports
# this package first: ``python -m derive``, ``python -m validate``, the tests' conftest). Every matrix of
# the toolchain is tiny (the synthesis's 13 x 13 expm, 3 x 3 solves): threads only add their wake-ups,
# and on a loaded 2-core machine (two pytest workers, a Dask cluster) OpenBLAS's spinning threads made
# one expm 200x slower (11.5 ms against 0.057 ms). A value already in the environment is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
del _var
