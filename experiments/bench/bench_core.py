"""Benchmark of the symbolic core (Python backend): KKT step call time, paper-case wall time,
and controller build time against the number of agents. Numbers go to the README.

    python experiments/bench/bench_core.py [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gplc_sym.formulations import build_controller
from gplc_sym.run import samples_for
from gplc_sym.formulations import NAMES as FORMULATIONS
from gplc_sym.scenario import load_scenario
from gplc_sym.record import Samples

from pathlib import Path

PAPER = Path(__file__).resolve().parents[1] / "paper" / "headon.toml"


def best_of(fn, repeat: int = 5) -> float:
    """Best wall time of `repeat` calls: the least disturbed by this noisy machine."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def step_call_us(formulation: str, calls: int = 2000) -> float:
    c = build_controller(formulation, 2)
    q, qd, p = np.array([-5.0, 0.0, 5.0, 0.0]), np.array([10.0, 0, -10, 0]), c.system.parameter_vector()
    return best_of(lambda: [c.step(q, qd, 0.0, p) for _ in range(calls)]) / calls * 1e6


def paper_case_s(formulation: str) -> float:
    scenario = load_scenario(PAPER, formulation)
    return best_of(lambda: Samples.concatenate(samples_for(scenario, "python")[1]), repeat=3)


def build_s(formulation: str, n_agents: int) -> float:
    return best_of(lambda: build_controller(formulation, n_agents), repeat=3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args()
    table = {}
    print(f"{'formulation':26s} {'step call [us]':>15s} {'paper case [s]':>15s} {'build N=16 [s]':>15s}")
    for f in FORMULATIONS:
        row = {"step_call_us": step_call_us(f), "paper_case_s": paper_case_s(f), "build_16_s": build_s(f, 16)}
        table[f] = row
        print(f"{f:26s} {row['step_call_us']:15.1f} {row['paper_case_s']:15.3f} {row['build_16_s']:15.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2))


if __name__ == "__main__":
    main()
