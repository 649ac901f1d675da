"""Figures in the style of the paper's Fig. 15-19: orientation against setpoint,
the three tensions, the motor angles; the f_min sweep of Fig. 17; the injected faults; and the
studies beyond the paper: feedforward against the cascade, the arm's tip circle, the Monte Carlo
plants and the design sweep. The design analysis of Section V is drawn in ``design_figures``."""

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
    """Three stacked panels sharing time: angles (deg), tensions (N), motor angles (rad); scenario.figure's
    title."""
    log, m, p = result.log, result.metrics, result.params
    t = log["t"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.2), sharex=True, constrained_layout=True)
    ax = axes[0]
    for i, (name, c) in enumerate(zip(("roll $\\theta_1$", "pitch $\\theta_2$"), COLOURS[:2], strict=True)):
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
        axes[0].text(
            m["first_fault_s"],
            axes[0].get_ylim()[1],
            f" fault 0x{m['faults']:x}",
            va="top",
            fontsize=8,
            color="#aa0000",
        )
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
    err, switch = m["max_abs_error_deg"], m["tracking_switch_s"]
    line = (
        f"max |error| after {m['error_measured_after_s']:g} s: roll {err[0]:.2f} deg, pitch {err[1]:.2f} deg"
        if err is not None
        else f"no error measured after {m['error_measured_after_s']:g} s (faulted before)"
    )
    if result.scenario.figure == "startup":  # Fig. 15's style: when each axis leaves the windup gains
        at = " / ".join("never" if s is None else f"{s:.3f} s" for s in switch)
        line = f"windup -> tracking at {at}; {line}"
    fig.suptitle(f"{result.scenario.title} [{result.key}]\n{line}", fontsize=11)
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
            ax.plot(
                xs,
                np.polyval(fit, xs),
                color=c,
                lw=1,
                label=f"fit {slope:+.2f} deg/N (paper {paper_slopes[label]:+.3f} deg/N)",
            )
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
        axes[0].plot(
            t[win], np.degrees(log[f"q{i}"][win]), color=COLOURS[i], ls="--", lw=0.8, label=f"{name} setpoint"
        )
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
    fig.suptitle(
        f"fault {key}: {r['what']}\ninjected at {t0:g} s (dotted)"
        + (f", detected after {lat * 1000:.0f} ms (dashed)" if lat is not None else ""),
        fontsize=10,
    )
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def feedforward_bars(rows: dict, path: Path) -> Path:
    """Maximum tracking error per tracking scenario and condition, cascade against feedforward (log scale)."""
    keys = list(rows)
    conds = list(next(iter(rows.values())))
    fig, axes = plt.subplots(1, len(conds), figsize=(5 * len(conds), 4.5), sharey=True)
    x = np.arange(len(keys))
    for ax, cond in zip(np.atleast_1d(axes), conds, strict=False):
        a = [rows[k][cond]["cascade_max_error_deg"] for k in keys]
        b = [rows[k][cond]["feedforward_max_error_deg"] for k in keys]
        ax.bar(x - 0.2, a, 0.4, label="paper's cascade")
        ax.bar(x + 0.2, b, 0.4, label="with feedforward")
        ax.set_yscale("log")
        ax.set_xticks(x, keys, rotation=60, ha="right", fontsize=8)
        ax.set_title(cond)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("maximum tracking error [deg]")
    np.atleast_1d(axes)[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def feedforward_traces(comparison, path: Path) -> Path:
    """Tracking error and string tensions over time, cascade against feedforward, one scenario and
    condition."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for label, r in (("paper's cascade", comparison.cascade), ("with feedforward", comparison.feedforward)):
        log = r.log
        err = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2))).max(axis=1)
        ax1.plot(log["t"], err, label=label, lw=0.8)
        ax2.plot(log["t"], log.stack("f", 3)[:, 0] - log.stack("fs", 3)[:, 0], label=label, lw=0.8)
    ax1.set_yscale("log")
    ax1.set_ylabel("max |q - theta| over axes [deg]")
    ax2.set_ylabel("top string: tension - setpoint [N]")
    ax2.set_xlabel("time [s]")
    ax1.set_title(f"{comparison.key}, {comparison.condition}")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def chain_figure(coupled, uncoupled, path: Path) -> Path:
    """The arm on its tip circle: tip path against the setpoint (top view), per-joint errors and
    segment 1's tensions over time, with the coupling torques and without."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    ax.plot(coupled.log[:, 1] * 1e3, coupled.log[:, 2] * 1e3, "k--", lw=1, label="tip setpoint")
    ax.plot(coupled.tip[:, 0] * 1e3, coupled.tip[:, 1] * 1e3, lw=1.2, label="tip, with coupling")
    t_u = uncoupled.log[:, 0]
    ok = np.all(
        uncoupled.log[:, [uncoupled.columns.index(c) for c in uncoupled.columns if c.startswith("faults_")]]
        == 0,
        axis=1,
    )
    ax.plot(
        uncoupled.tip[ok, 0] * 1e3,
        uncoupled.tip[ok, 1] * 1e3,
        lw=1,
        alpha=0.7,
        label="tip, without (until a fault)",
    )
    ax.set(xlabel="x (mm)", ylabel="y (mm)", title="Tip path, top view (base frame)", aspect="equal")
    lim = 1.6 * max(np.abs(coupled.log[:, 1:3]).max() * 1e3, 1.0)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.legend(fontsize=8)
    ax = axes[1]
    t = coupled.log[:, 0]
    n = coupled.metrics["segments"]
    for k in range(n):
        for a in ("roll", "pitch"):
            e = np.degrees(coupled[f"q_sp_{k + 1}{a}"] - coupled[f"q_{k + 1}{a}"])
            ax.plot(t, e, lw=0.9, label=f"joint {k + 1} {a}")
    ax.set(xlabel="time (s)", ylabel="setpoint - angle (deg)", title="Joint errors, with coupling")
    ax.legend(fontsize=7, ncol=2)
    ax = axes[2]
    for s in ("top", "left", "right"):
        ax.plot(t, coupled[f"force_1{s}"], lw=0.9, label=f"segment 1 {s}, with coupling")
    ax.plot(t_u, uncoupled["force_1top"], "k:", lw=0.9, label="segment 1 top, without")
    ax.set(xlabel="time (s)", ylabel="tension (N)", title="String tensions")
    ax.legend(fontsize=7)
    m = coupled.metrics
    fig.suptitle(
        f"{n}-segment arm, {m['trajectory']['radius_m'] * 1e3:g} mm tip circle "
        f"at {m['trajectory']['hz']:g} Hz: "
        f"tip max {m['tip_max_error_mm']:.3f} mm, joints max {m['joint_max_error_deg']:.3f} deg"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def montecarlo_cdf_figure(doc: dict, path: Path) -> Path:
    """Empirical CDF of each configuration's maximum tracking error over the sampled plants."""
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    for config, r in doc["results"].items():
        err = np.array([np.inf if v is None else v for v in r["max_error_deg"]])
        ok = np.sort(err[np.isfinite(err)])
        if len(ok):
            y = np.arange(1, len(ok) + 1) / len(err)
            ax.step(
                ok,
                y,
                where="post",
                label=f"{config}: p_fault {r['p_fault']:.2f}, median {np.median(ok):.3g} deg",
            )
        else:
            ax.plot([], [], label=f"{config}: every sample faults")
    ax.axvline(1.0, color="k", ls=":", lw=1, label="1 deg")
    ax.set(
        xscale="log",
        xlabel="maximum tracking error (deg)",
        ylabel="fraction of sampled plants (fault-free, ≤ x)",
        title=f"Monte Carlo: {doc['samples']} plants, {doc['scenario']}, seed {doc['seed']}",
        ylim=(0, 1.02),
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def montecarlo_replay_figure(i: int, plant: dict, runs: dict, path: Path) -> Path:
    """One sampled plant under every configuration: tracking error and string tensions over time."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for config, (log, m) in runs.items():
        t = log["t"]
        err = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2))).max(axis=1)
        axes[0].plot(t, err, lw=0.9, label=f"{config} (faults {m['faults']})")
        axes[1].plot(t, log.stack("f", 3).max(axis=1), lw=0.9, label=config)
    axes[0].set(
        xlabel="time (s)",
        ylabel="|setpoint - angle|, larger axis (deg)",
        yscale="log",
        title=f"Sample {i}: K_L {plant['K_L']:.0f} N/m, m {plant['m'] * 1e3:.0f} g, "
        f"friction x{plant['friction_factor']:.2f}",
    )
    axes[1].set(xlabel="time (s)", ylabel="largest tension (N)", title="String tension")
    for a in axes:
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sweep_figure(doc: dict, path: Path) -> Path:
    """The design sweep's Pareto view: joint range against tracking error, coloured by peak tension."""
    pts = [p for p in doc["points"] if "error" not in p]
    fig, ax = plt.subplots(figsize=(7.5, 5))
    if pts:
        sc = ax.scatter(
            [p["max_error_deg"] for p in pts],
            [p["range_deg"] for p in pts],
            c=[p["max_tension_N"] for p in pts],
            cmap="viridis",
            s=40,
            marker="o",
            edgecolors=["r" if p["faults"] else "none" for p in pts],
        )
        fig.colorbar(sc, ax=ax, label="peak tension on both (N)")
        front = sorted((p for p in pts if p["index"] in doc["pareto"]), key=lambda p: p["max_error_deg"])
        ax.plot(
            [p["max_error_deg"] for p in front],
            [p["range_deg"] for p in front],
            "k--",
            lw=1,
            label="Pareto front",
        )
        for p in pts:
            ax.annotate(
                ", ".join(f"{v:g}" for v in p["values"].values()),
                (p["max_error_deg"], p["range_deg"]),
                fontsize=6,
                xytext=(3, 3),
                textcoords="offset points",
            )
        ax.set_xscale("log")
        ax.legend(fontsize=8)
    ax.set(
        xlabel="maximum tracking error on both (deg)",
        ylabel="roll range at the stop rule (deg)",
        title="Design sweep: " + ", ".join(doc["axes"]) + " (labels: the values)",
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
