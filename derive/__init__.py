"""Symbolic model generation for the TSA antagonistic-triad universal joint.

Data flows one way: params (TOML) -> symbolic model (SymPy) -> CasADi functions
-> C and Python code + rendered controller templates.
"""

__version__ = "0.1.0"
