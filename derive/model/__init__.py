"""The symbolic model: the joint's transform chain, Lagrangian dynamics, the TSA and the
allocation, every parameter a SymPy symbol.

Consumes: the parameter file's numbers only at the end (:func:`symbols.values`, and the
numeric helpers of :mod:`.plant_numbers`).
Produces: :class:`SymbolicModel` (Lambda, J_Lambda, D, C, G, tau, F, l_s, h; eq. 1-7),
the allocation's column logic (C3), the control law's deadband (eq. 12), the setpoint
feedforward's expressions and Section V-A's comparison curves (eq. 13-18).
It never imports code generation (``derive.codegen``, ``derive.targets``).
"""

from .assemble import SymbolicModel, build

__all__ = ["SymbolicModel", "build"]
