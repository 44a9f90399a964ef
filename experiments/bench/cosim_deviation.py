"""How far the controller FMU + plant FMU co-simulation strays from the closed loop, and why.

    python experiments/bench/cosim_deviation.py [--json OUT.json]

The co-simulation holds the controller's force over each communication step h (sample and
hold); the closed-loop FMU re-evaluates the law at every RK4 stage. While every branch of the
law (row activity, component branches, saturation) is decided the same way in both, the
difference is an O(h) drift: halving h halves it. Where a decision is close (crowds, symmetric
encounters), the hold can flip it, and from then on the two runs follow different, equally
lawful trajectories: no bound in metres holds there. This script measures both regimes: the
largest position deviation over the run at h and h/2 (their ratio ~2 says O(h)), and the
first time the deviation passes 0.15 m.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gplc_sym.cosim import cosimulate
from gplc_sym.record import Samples
from gplc_sym.run import samples_for
from gplc_sym.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CASES = [("paper/headon.toml", f, z) for f in ("1", "2", "3", "4") for z in ("0.5", "1.1")]
CASES += [("scenarios/crossing6.toml", f, "0.5") for f in ("1", "2", "3", "4")]
CASES += [("systems/pendulum.toml", None, None)]
THRESHOLD = 0.15


def deviation(path: str, formulation: str | None, zeta: str | None, h: float) -> dict:
    overrides = [f"zeta={zeta}"] if zeta else []
    scenario = load_scenario(ROOT / path, formulation, overrides + [f"step={h}", f"output_interval={h}"])
    closed = Samples.concatenate(samples_for(scenario, "fmu-cs")[1])
    co = cosimulate(scenario, h)
    gap = np.abs(co.q - closed.q).max(axis=1)
    over = np.flatnonzero(gap > THRESHOLD)
    return {"max_m": float(gap.max()), "first_over_s": float(co.time[over[0]]) if over.size else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the table as JSON")
    args = parser.parse_args()
    rows = []
    print(f"{'scenario':28} {'F':>2} {'zeta':>4} {'max h=0.005':>12} {'max h=0.0025':>13} {'ratio':>6} "
          f"{'> 0.15 m from':>14}")
    for path, formulation, zeta in CASES:
        coarse, fine = deviation(path, formulation, zeta, 0.005), deviation(path, formulation, zeta, 0.0025)
        row = {"scenario": path, "formulation": formulation, "zeta": zeta, "h": coarse, "h/2": fine,
               "ratio": coarse["max_m"] / fine["max_m"] if fine["max_m"] else None}
        rows.append(row)
        first = f"{coarse['first_over_s']:.3g} s" if coarse["first_over_s"] is not None else "never"
        print(f"{path:28} {formulation or '-':>2} {zeta or '-':>4} {coarse['max_m']:12.3g} {fine['max_m']:13.3g} "
              f"{row['ratio']:6.2f} {first:>14}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
