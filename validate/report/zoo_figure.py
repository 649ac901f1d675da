"""The design zoo's figure: tracking error against the design parameters that explain it most."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

# (label, unit, value of a design's parameter document)
FEATURES = {
    "triad radius r": ("mm", lambda d: 1e3 * d["geometry"]["r"]),
    "l1": ("mm", lambda d: 1e3 * d["geometry"]["l1"]),
    "l2": ("mm", lambda d: 1e3 * d["geometry"]["l2"]),
    "string stiffness K_L": ("N/m", lambda d: d["string"]["stiffness"]),
    "string radius r_s": ("mm", lambda d: 1e3 * d["string"]["radius"]),
    "f_min": ("N", lambda d: d["string"]["f_min"]),
    "follower mass": ("g", lambda d: 1e3 * d["follower"]["mass"]),
    "centre of mass height": ("mm", lambda d: 1e3 * d["follower"]["com"][2]),
    "gravity tilt": (
        "deg",
        lambda d: math.degrees(
            math.acos(
                max(-1.0, min(1.0, -d["follower"]["gravity"][2] / math.hypot(*d["follower"]["gravity"])))
            )
        ),
    ),
    "motor inertia": ("kg m²", lambda d: d["motor"]["inertia"]),
    "drive bandwidth": ("Hz", lambda d: d.get("drive", {}).get("velocity_bandwidth_hz", 100.0)),
    "control rate": ("Hz", lambda d: d["control"]["rate"]),
}


def explaining_features(rows: list[dict], k: int = 3) -> list[tuple[str, float]]:
    """The k features with the largest |Spearman rank correlation| with the `both` tracking error."""
    gen = [r for r in rows if r["metrics"].get("both", {}).get("max_error_deg") is not None]
    if len(gen) < 3:
        return [(name, float("nan")) for name in list(FEATURES)[:k]]
    err = np.array([r["metrics"]["both"]["max_error_deg"] for r in gen])
    scores = []
    for name, (_, f) in FEATURES.items():
        x = np.array([f(r["params"]) for r in gen])
        rho = spearmanr(x, err).statistic if np.ptp(x) > 0 else 0.0
        scores.append((name, float(0.0 if not np.isfinite(rho) else rho)))
    return sorted(scores, key=lambda s: -abs(s[1]))[:k]


def zoo_figure(doc: dict, path: Path) -> Path:
    """One panel per explaining feature: each design's `both` maximum error (log scale), by status;
    refused designs and tracebacks as marks on the lower edge."""
    rows = doc["designs"]
    feats = explaining_features(rows)
    fig, axes = plt.subplots(1, len(feats), figsize=(4.3 * len(feats), 4.0), squeeze=False)
    styles = {
        "held": ("tab:green", "o"),
        "generated": ("tab:orange", "s"),
        "refused": ("tab:red", "x"),
        "traceback": ("k", "*"),
    }
    errs = [r["metrics"].get("both", {}).get("max_error_deg") for r in rows]
    floor = 0.5 * min([e for e in errs if e is not None and e > 0], default=0.01)
    for ax, (name, rho) in zip(axes[0], feats, strict=True):
        unit, f = FEATURES[name]
        for status, (color, marker) in styles.items():
            sel = [r for r in rows if r["status"] == status]
            if not sel:
                continue
            x = [f(r["params"]) for r in sel]
            y = [
                e if (e := r["metrics"].get("both", {}).get("max_error_deg")) is not None else floor
                for r in sel
            ]
            label = {"generated": "generated, a goal missed"}.get(status, status)
            ax.scatter(x, y, c=color, marker=marker, s=22, label=f"{label} ({len(sel)})")
        ax.axhline(0.5, color="k", ls=":", lw=1, label="goal 0.5 deg")
        ax.set(
            xlabel=f"{name} ({unit})",
            ylabel="both: maximum tracking error (deg)",
            yscale="log",
            title=f"rank correlation {rho:+.2f}",
        )
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle(
        f"Design zoo: {doc['samples']} designs of {Path(doc['space']['file']).name}, seed {doc['seed']}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def arm_zoo_figure(doc: dict, path: Path) -> Path:
    """The arm zoo: each arm's tip error on the circle (log scale) against its followers' total mass, by
    status (refused arms as marks on the lower edge), and the coupled certificate's radius with the
    segments' own gains against the gains derive chain generated (arms it generated)."""
    rows = doc["rows"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.0, 4.0))
    styles = {
        "held": ("tab:green", "o"),
        "generated": ("tab:orange", "s"),
        "refused": ("tab:red", "x"),
        "traceback": ("k", "*"),
    }
    tips = [r["metrics"].get("tip_max_error_mm") for r in rows]
    floor = 0.5 * min([t for t in tips if t], default=0.1)
    for status, (color, marker) in styles.items():
        sel = [r for r in rows if r["status"] == status]
        if not sel:
            continue
        x = [sum(s["mass_g"] for s in r["segments"]) for r in sel]
        y = [t if (t := r["metrics"].get("tip_max_error_mm")) else floor for r in sel]
        label = {"generated": "generated, a goal missed"}.get(status, status)
        ax.scatter(x, y, c=color, marker=marker, s=24, label=f"{label} ({len(sel)})")
        coupled = [r["coupled"] for r in sel if r.get("coupled")]
        if coupled:
            bx.scatter(
                [c["tracking_radius_alone"] for c in coupled],
                [c["tracking_radius"] for c in coupled],
                c=color,
                marker=marker,
                s=24,
                label=label,
            )
    goal = doc.get("goals", {}).get("tip_max_error_mm", 2.0)
    ax.axhline(goal, color="k", ls=":", lw=1, label=f"goal {goal:g} mm")
    ax.set(
        xlabel="followers' total mass (g)",
        ylabel="tip circle: maximum error (mm)",
        yscale="log",
        title="tracking (refused arms on the lower edge)",
    )
    ax.legend(fontsize=7, loc="upper left")
    bx.axvline(1.0, color="k", lw=0.8)
    bx.axhline(1.0, color="k", lw=0.8)
    bx.set(
        xlabel="coupled spectral radius, the segments' own gains",
        ylabel="coupled spectral radius, generated",
        title="the coupled certificate (derive chain)",
    )
    for a in (ax, bx):
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Arm zoo: {doc['arms']} arms of {doc['segments']} sampled segments, seed {doc['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
