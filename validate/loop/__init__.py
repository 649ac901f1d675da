"""The simulation loop: the generated bundle compiled and stepped against the compiled plant.

Consumes: a generated folder (``OUT/c`` the controller bundle, ``OUT/plant`` the host plant).
Produces: shared libraries built from exactly those sources (``clib``), the ctypes binding of the
controller API (``binding``), the plant's options (``plant``), the SIL loop (``sil``, C in ``csrc/``)
and the independent Python reference controller (``reference``, ``reference_law``, and ``selection``: C3
from eq. 6 and its lines 1-7, written apart from derive/'s allocation). Of the symbolic model it reads only
numbers (derive/model/plant_numbers.py, the adaptation's and the estimator's); its algebra comes from the
generated functions.
"""
