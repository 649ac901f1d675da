"""SymPy symbols for the model's variables and parameters, and their numeric values.

Every parameter stays symbolic through the derivation; numbers are substituted
only at code generation (:func:`values`).
"""

from __future__ import annotations

import sympy as sp

from ..params import Params

# Joint state (roll theta_1 about y, pitch theta_2 about x, Fig. 4) and rates.
theta = sp.Matrix(sp.symbols("theta_1 theta_2", real=True))
theta_dot = sp.Matrix(sp.symbols("thetadot_1 thetadot_2", real=True))
tau = sp.Matrix(sp.symbols("tau_1 tau_2", real=True))
u = sp.Matrix(sp.symbols("u_1 u_2", real=True))
theta_s = sp.Symbol("theta_s", real=True)  # one TSA motor angle
theta_s_dot = sp.Symbol("thetadot_s", real=True)
l_s = sp.Symbol("l_s", positive=True)  # one TSA's string (bundle) length
contraction = sp.Symbol("p", nonnegative=True)  # TSA contraction l_u - l_s

# Geometry and follower (Fig. 4, Fig. 6).
l1, r = sp.symbols("l_1 r", positive=True)
l2 = sp.Symbol("l_2", nonnegative=True)
m = sp.Symbol("m", positive=True)
rho = sp.Matrix(sp.symbols("rho_1 rho_2 rho_3", real=True))
I11, I22, I33 = sp.symbols("I_11 I_22 I_33", positive=True)
I12, I13, I23 = sp.symbols("I_12 I_13 I_23", real=True)
inertia = sp.Matrix([[I11, I12, I13], [I12, I22, I23], [I13, I23, I33]])
gravity = sp.Matrix(sp.symbols("g_x g_y g_z", real=True))
g = sp.Symbol("g", positive=True)  # magnitude, for the paper's -z gravity

# String and motor (Table I).
l_u, r_s = sp.symbols("l_u r_s", positive=True)
n_strings = sp.Symbol("n", positive=True, integer=True)
K_L, f_min = sp.symbols("K_L f_min", positive=True)
J_m, C_m, K_t = sp.symbols("J C K_t", positive=True)


def values(p: Params) -> dict[sp.Symbol, float]:
    """Numeric substitution map for one parameter file (SI units)."""
    gm, f, s, mo = p.geometry, p.follower, p.string, p.motor
    out = {
        l1: gm.l1,
        l2: gm.l2,
        r: gm.r,
        m: f.mass,
        l_u: s.unwound_length,
        r_s: s.radius,
        n_strings: s.count,
        K_L: s.stiffness,
        f_min: s.f_min,
        J_m: mo.inertia,
        C_m: mo.coulomb_friction,
        K_t: mo.torque_constant,
    }
    out.update({rho[i]: f.com[i] for i in range(3)})
    out.update({gravity[i]: f.gravity[i] for i in range(3)})
    for i in range(3):
        for j in range(i, 3):
            out[inertia[i, j]] = f.inertia[i][j]
    return out
