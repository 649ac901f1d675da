"""Figures in the style of the paper's Fig. 15-19: orientation against setpoint,
the three tensions, the motor angles; and the f_min sweep of Fig. 17."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STRINGS = ("top", "left", "right")
COLOURS = ("#1f77b4", "#d62728", "#2ca02c")


def closed_loop_figure(result, path: Path, motor_angle_max: float | None = None) -> Path:
    """Three stacked panels sharing time: angles (deg), tensions (N), motor angles (rad)."""
    log, m, p = result.log, result.metrics, result.params
    t = log["t"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.2), sharex=True, constrained_layout=True)
    ax = axes[0]
    for i, (name, c) in enumerate(zip(("roll $\\theta_1$", "pitch $\\theta_2$"), COLOURS[:2])):
        ax.plot(t, np.degrees(log[f"q{i}"]), color=c, ls="--", lw=1.2, label=f"setpoint {name}")
        ax.plot(t, np.degrees(log[f"theta{i}"]), color=c, lw=1.4, label=f"simulated {name}")
    ax.set_ylabel("joint angle [deg]")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    for i, ts in enumerate(m["tracking_switch_s"]):
        if ts is not None and ts < t[-1]:
            for a in axes:
                a.axvline(ts, color=COLOURS[i], ls=":", lw=1)
    if m["first_fault_s"] is not None:
        for a in axes:
            a.axvspan(m["first_fault_s"], t[-1], color="#ffcccc", alpha=0.5, lw=0)
        axes[0].text(m["first_fault_s"], axes[0].get_ylim()[1], f" fault 0x{m['faults']:x}", va="top",
                     fontsize=8, color="#aa0000")
    ax = axes[1]
    for n in range(3):
        ax.plot(t, log[f"f{n}"], color=COLOURS[n], lw=1.2, label=f"{STRINGS[n]} measured")
        ax.plot(t, log[f"fs{n}"], color=COLOURS[n], lw=0.8, ls="--", label=f"{STRINGS[n]} setpoint")
    ax.axhline(p.string.f_min, color="grey", lw=0.8, ls=":", label="$f_{min}$")
    ax.set_ylabel("tension [N]")
    ax.legend(loc="upper right", fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    ax = axes[2]
    for n in range(3):
        ax.plot(t, log[f"motor_angle{n}"], color=COLOURS[n], lw=1.2, label=STRINGS[n])
    ax.axhline(2 * math.pi, color="grey", lw=0.8, ls=":", label="$2\\pi$ floor")
    if motor_angle_max:
        ax.axhline(motor_angle_max, color="k", lw=0.8, ls=":", label="stroke limit ($l_{min}$)")
    ax.set_ylabel("motor angle [rad]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=8, ncol=5)
    ax.grid(alpha=0.3)
    err = m["max_abs_error_deg"]
    fig.suptitle(f"{result.scenario.title} [{result.key}]\nmax |error| after {m['error_measured_after_s']:g} s: "
                 f"roll {err[0]:.2f} deg, pitch {err[1]:.2f} deg", fontsize=11)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def fmin_figure(sweep: dict, paper_slopes: dict, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for label, c in (("upper", COLOURS[0]), ("lower", COLOURS[1])):
        rows = [r for r in sweep["rows"] if r["direction"] == label]
        x = [r["f_min"] for r in rows]
        y = [r["roll_at_stop_deg"] for r in rows]
        ax.plot(x, y, "o", color=c, label=f"{label} limit (simulated)")
        slope = sweep.get(f"{label}_slope_deg_per_N")
        if slope is not None and len(x) >= 2:
            fit = np.polyfit(x, y, 1)
            xs = np.linspace(min(x), max(x), 10)
            ax.plot(xs, np.polyval(fit, xs), color=c, lw=1,
                    label=f"fit {slope:+.2f} deg/N (paper {paper_slopes[label]:+.3f} deg/N)")
    ax.set_xlabel("$f_{min}$ [N]")
    ax.set_ylabel("roll angle when the smallest motor angle reaches $2\\pi$ [deg]")
    ax.set_title("Effect of $f_{min}$ on the roll range limits (Fig. 17)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def fault_figure(key: str, r: dict, log, path: Path) -> Path:
    """Around the injection: angles, tensions and motor commands, with the fault instant marked."""
    t = log["t"]
    t0 = r["inject_at_s"]
    win = (t > t0 - 0.3) & (t < t0 + 1.0)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for i, name in enumerate(("roll", "pitch")):
        axes[0].plot(t[win], np.degrees(log[f"theta{i}"][win]), color=COLOURS[i], label=f"{name}")
        axes[0].plot(t[win], np.degrees(log[f"q{i}"][win]), color=COLOURS[i], ls="--", lw=0.8, label=f"{name} setpoint")
    axes[0].set_ylabel("joint angle [deg]")
    for n in range(3):
        axes[1].plot(t[win], log[f"f{n}"][win], color=COLOURS[n], label=f"{STRINGS[n]} tension")
        axes[2].plot(t[win], log[f"cmd{n}"][win], color=COLOURS[n], label=f"{STRINGS[n]} command")
    axes[1].set_ylabel("tension [N]")
    axes[2].set_ylabel("motor command [rad/s]")
    axes[2].set_xlabel("time [s]")
    for a in axes:
        a.axvline(t0, color="k", ls=":", lw=1)
        if r.get("detected_at_s") is not None:
            a.axvline(r["detected_at_s"], color="#aa0000", ls="--", lw=1)
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right", ncol=3)
    lat = r.get("latency_s")
    fig.suptitle(f"fault {key}: {r['what']}\ninjected at {t0:g} s (dotted)"
                 + (f", detected after {lat * 1000:.0f} ms (dashed)" if lat is not None else ""), fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
