"""The design analysis figures (Section V), drawn from validate/experiments/design.py's models and
numbers: the TSA string length l_s(theta_s) of eq. 1 against the derived stroke limit (Fig. 3), the
string lengths Lambda(theta) over the joint's range (Fig. 5) and for three triad radii (Fig. 23), the
TSA against leadscrews and direct drive (Fig. 21), and its active stroke window for each f_min (Fig. 24).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .figures import COLOURS, STRINGS  # noqa: E402


def fig3_string_length(m, l_min: float, path: Path) -> Path:
    """Fig. 3: l_s against theta_s (eq. 1) with the derived stroke limit and eq. 2's printed value."""
    p = m.params
    lu, rs = p.string.unwound_length, p.string.radius
    th = np.linspace(0, 0.999 * lu / rs, 600)
    ls = m.string_length(th)
    fig, ax = plt.subplots(figsize=(7.5, 4.5), constrained_layout=True)
    ax.plot(th, ls * 1e3, color=COLOURS[0], label="$l_s(\\theta_s)$ (eq. 1)")
    printed = lu / math.sqrt(math.pi**2 / 2 + 1)
    ax.axhline(
        l_min * 1e3,
        color=COLOURS[1],
        ls="--",
        label=f"$l_{{min}}$ derived: {l_min * 1e3:.2f} mm ({l_min / lu:.3f} $l_u$)",
    )
    ax.axhline(
        printed * 1e3,
        color="grey",
        ls=":",
        label=f"eq. 2 as printed: {printed * 1e3:.2f} mm ({printed / lu:.3f} $l_u$)",
    )
    th_lim = math.sqrt(lu**2 - l_min**2) / rs
    ax.axvline(th_lim, color=COLOURS[1], ls="--", lw=0.8)
    ax.annotate(
        f"{th_lim:.1f} rad", (th_lim, l_min * 1e3), textcoords="offset points", xytext=(5, 8), fontsize=8
    )
    ax.set_xlabel("motor angle $\\theta_s$ [rad]")
    ax.set_ylabel("string length $l_s$ [mm]")
    ax.set_title(
        f"TSA string length ($l_u$ = {lu * 1e3:g} mm, $r_s$ = {rs * 1e6:g} µm, {p.string.count} strings)"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _surface(ax, T1, T2, Z, title):
    ax.plot_surface(np.degrees(T1), np.degrees(T2), Z * 1e3, cmap="viridis", linewidth=0, antialiased=True)
    ax.view_init(elev=32, azim=-115)
    ax.set_xlabel("$\\theta_1$ [deg]", fontsize=8)
    ax.set_ylabel("$\\theta_2$ [deg]", fontsize=8)
    ax.set_zlabel("length [mm]", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def fig5_lambda_surfaces(m, path: Path, bound: float = math.pi / 2) -> Path:
    t = np.linspace(-bound, bound, 61)
    T1, T2 = np.meshgrid(t, t, indexing="ij")
    L = m.lam_grid(T1, T2)
    fig = plt.figure(figsize=(13, 4.4), constrained_layout=True)
    for n in range(3):
        ax = fig.add_subplot(1, 3, n + 1, projection="3d")
        _surface(ax, T1, T2, L[n], f"$\\lambda_{n + 1}$ ({STRINGS[n]})")
    fig.suptitle(
        f"String lengths $\\Lambda(\\theta)$ over $[-\\pi/2, \\pi/2]^2$ (Fig. 5), "
        f"r = {m.params.geometry.r * 1e3:g} mm"
    )
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def fig23_radius(models: dict, extrema: dict, path: Path, bound: float) -> Path:
    t = np.linspace(-bound, bound, 41)
    T1, T2 = np.meshgrid(t, t, indexing="ij")
    fig = plt.figure(figsize=(13, 12), constrained_layout=True)
    for row, (r, m) in enumerate(models.items()):
        L = m.lam_grid(T1, T2)
        ext = extrema[f"{r:g}"]
        for n in range(3):
            ax = fig.add_subplot(len(models), 3, 3 * row + n + 1, projection="3d")
            _surface(
                ax,
                T1,
                T2,
                L[n],
                f"r = {r * 1e3:g} mm, $\\lambda_{n + 1}$: min {ext['min'][n] * 1e3:.2f}, "
                f"max {ext['max'][n] * 1e3:.2f} mm",
            )
            for key, c in (("argmin", "red"), ("argmax", "k")):
                a = ext[key][n]
                val = ext[key[3:]][n]
                ax.scatter(
                    [math.degrees(a[0])], [math.degrees(a[1])], [val * 1e3], color=c, s=25, depthshade=False
                )
    fig.suptitle(
        "$\\lambda_{1,2,3}$ over $[-\\pi/5, \\pi/5]^2$ for three triad radii, "
        "minima (red) and maxima (black) (Fig. 23)"
    )
    fig.savefig(path, dpi=75)
    plt.close(fig)
    return path


def fig21_comparison(m, numbers: dict, p_max: float, path: Path) -> Path:
    ps = np.linspace(p_max * 1e-3, p_max, 500)
    fm, pd = m.performance(ps)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    axes[0].plot(ps * 1e3, fm, color="k", lw=2, label="TSA")
    axes[1].plot(ps * 1e3, pd, color="k", lw=2, label="TSA")
    for i, (name, e) in enumerate(numbers["crossover"].items()):
        c = plt.cm.tab10(i)
        axes[0].axhline(e["f_max"], color=c, ls="--", lw=1, label=f"leadscrew {name}")
        axes[1].axhline(e["p_dot_max"], color=c, ls="--", lw=1, label=f"leadscrew {name}")
    fd, vd = numbers["direct_drive"]["f_max"], numbers["direct_drive"]["p_dot_max"]
    axes[0].axhline(fd, color="grey", ls=":", lw=1.5, label="direct drive")
    axes[1].axhline(vd, color="grey", ls=":", lw=1.5, label="direct drive")
    p = m.params
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[0].set_ylabel("maximum tension force $f_{max}$ [N]")
    axes[1].set_ylabel("maximum stroke velocity $\\dot p_{max}$ [m/s]")
    for a in axes:
        a.set_xlabel("contraction $p$ [mm]")
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    fig.suptitle(
        f"TSA vs leadscrews ($\\mu$ = 0.1) and direct drive, same motor: "
        f"$\\tau_{{max}}$ = {p.motor.stall_torque * 1e3:g} mN m, "
        f"$\\dot\\theta_{{max}}$ = {p.motor.max_velocity:g} rad/s (Fig. 21)"
    )
    fig.savefig(path, dpi=85)
    plt.close(fig)
    return path


def fig24_window(models: list, windows: list[dict], p_max: float, path: Path) -> Path:
    """Rows: one triad radius each; the stroke window over theta in [-pi/5, pi/5]^2 for each f_min,
    drawn on the f_max and p_dot_max curves; outside [0, p at l_min] the TSA cannot go."""
    fig, axes = plt.subplots(
        len(models), 2, figsize=(12, 4.2 * len(models)), constrained_layout=True, squeeze=False
    )
    lo_all = min(min(w[0] for w in win.values()) for win in windows)
    for row, (m, win) in enumerate(zip(models, windows, strict=False)):
        ps = np.linspace(p_max * 1e-3, p_max, 500)
        fm, pd = m.performance(ps)
        for a, y, label in ((axes[row][0], fm, "$f_{max}$ [N]"), (axes[row][1], pd, "$\\dot p_{max}$ [m/s]")):
            a.plot(ps * 1e3, y, color="k", lw=1.8, label="TSA")
            a.axvspan(min(lo_all, 0) * 1e3 - 1, 0, facecolor="none", hatch="//", edgecolor="#bbbbbb", lw=0)
            a.axvspan(
                p_max * 1e3,
                p_max * 1e3 + 3,
                facecolor="none",
                hatch="//",
                edgecolor="#bbbbbb",
                lw=0,
                label="beyond the stroke (p < 0 or l < $l_{min}$)",
            )
            for i, (fmin, (lo, hi)) in enumerate(win.items()):
                c = plt.cm.tab10(i + 1)
                a.axvspan(lo * 1e3, hi * 1e3, color=c, alpha=0.15)
                a.axvline(lo * 1e3, color=c, lw=1.2)
                a.axvline(
                    hi * 1e3,
                    color=c,
                    lw=1.2,
                    label=f"$f_{{min}}$ = {fmin} N: p in [{lo * 1e3:.2f}, {hi * 1e3:.2f}] mm",
                )
            a.set_yscale("log")
            a.set_xlabel("contraction $p$ [mm]")
            a.set_ylabel(label)
            a.set_title(f"r = {m.params.geometry.r * 1e3:g} mm", fontsize=10)
            a.grid(alpha=0.3, which="both")
            a.legend(fontsize=7, loc="best")
    fig.suptitle(
        "Active TSA stroke window over $\\theta \\in [-\\pi/5, \\pi/5]^2$ "
        "and how $f_{min}$ shifts it (Fig. 24)"
    )
    fig.savefig(path, dpi=85)
    plt.close(fig)
    return path
