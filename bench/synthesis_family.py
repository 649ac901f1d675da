"""Exploration (a report, not a test): how a wider gain family than the synthesis's fares on one design.

For each (ζ_m, C1's ζ, windup ratio) given, the coarse (k_ps, ω) grid of derive/synthesis/tuning.py on its
coarse joint grid: the least robust spectral radius among candidates within the sensor-noise bound
(criterion 3), and among those that also keep the large-signal release (criterion 4); with --beyond, the
radius of every candidate regardless of the noise bound, with its noise as a multiple of the bound (which
shows whether the noise bound or the joint is what limits a refused design). Issue 27's measurements
(the fallback's grids in tuning.py) were made with it.

    python bench/synthesis_family.py --params /work/zoo-cases/zoo_1_6.toml --zeta-m 0.15,0.3,0.7 --zeta 1,2,3
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from derive.functions import build_functions
from derive.params import load
from derive.synthesis.closed_loop import ClosedLoopModel
from derive.synthesis.criteria import Evaluator, SynthesisConfig, command_noise, gain_sets, noise_limit
from derive.synthesis.operating import coarse_points, grid, reach
from derive.synthesis.tuning import kps_range


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", required=True)
    ap.add_argument("--zeta-m", default="0.7", help="current mode's ζ_m values (comma-separated)")
    ap.add_argument("--zeta", default="1", help="C1's pole-pair ζ values (1 = the triple pole)")
    ap.add_argument("--ratios", default="1.0", help="windup ratios")
    ap.add_argument("--beyond", action="store_true", help="print every candidate's radius and noise multiple")
    a = ap.parse_args(argv)
    p = load(a.params)
    base = SynthesisConfig()
    model = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    w = reach(model, base)
    coarse = coarse_points(grid(model, base), w, base)
    ev = Evaluator(model, coarse, base)
    limit = noise_limit(p, base)
    ks = np.geomspace(*kps_range(p), base.coarse_steps)
    oms = np.geomspace(*base.omega_range, base.coarse_steps)
    print(f"{p.name}: reach {w} rad, {len(coarse)} coarse points, noise bound {limit:.3g}")
    for zm in _floats(a.zeta_m):
        for zc in _floats(a.zeta):
            for ratio in _floats(a.ratios):
                cfg = replace(base, motor_damping=zm, c1_damping=zc, windup_ratio=ratio)
                best_small, best_ok = (math.inf,), (math.inf,)
                for k in ks:
                    for om in oms:
                        sets = gain_sets(p, k, om, cfg)
                        try:
                            n = command_noise(model, coarse, sets[1], cfg) / limit
                            if n > 1 and not a.beyond:
                                continue
                            r = max(ev.radius(g) for g in sets)
                            ok = ev.large_signal_ok(*sets)
                        except (ValueError, np.linalg.LinAlgError):
                            continue
                        if a.beyond:
                            print(
                                f"  zeta_m {zm} zeta {zc} ratio {ratio} k_ps {k:.4g} omega {om:.4g}: radius "
                                f"{r:.5f} noise {n:.3g} x release {'kept' if ok else 'lost'}"
                            )
                        if n <= 1 and r < best_small[0]:
                            best_small = (r, k, om)
                        if n <= 1 and ok and r < best_ok[0]:
                            best_ok = (r, k, om)
                print(
                    f"zeta_m {zm} zeta {zc} ratio {ratio}: within the noise bound least radius "
                    f"{np.round(best_small, 5).tolist()}, with the release kept "
                    f"{np.round(best_ok, 5).tolist()}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
