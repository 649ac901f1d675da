"""The simulation loop: the generated bundle compiled and stepped against the compiled plant.

Consumes: a generated folder (``OUT/c`` the controller bundle, ``OUT/plant`` the host plant).
Produces: shared libraries built from exactly those sources (``clib``), the ctypes binding of the
controller API (``binding``), the plant's options (``plant``), the SIL loop (``sil``, C in ``csrc/``)
and the independent Python reference controller (``reference``).
"""
