"""GPLC's own settings for the circle swap: a grid of them on one swap, side by side.

    python experiments/bench/circle_swap_tuning.py [--n 256] [--angle 30 45 75]
        [--relax-time 0.5 1 2] [--buffer 0.9 1.2] [--range 11.7] [--out DIR]

Why: the benchmark (circle_swap.py) compares methods, each with its own settings; ORCA's come
from its documentation, GPLC's from this grid. The right-hand rule's angle, the navigation
force's relax_time and the buffer are the knobs a GPLC user turns; the geometry, the speed and
the time step are the task's and stay fixed. Each setting runs circle_swap.simulate_gplc (the
benchmark's own run and measures, fmu-cs) with those three parameters overriding
GPLC_PARAMETERS; a run whose state became non-finite is a row too (the FMU's error). Writes
DIR/circle_swap_tuning.json and .md (default experiments/bench/results/).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # circle_swap.py and baselines.py beside this file

from baselines import circle_swap  # noqa: E402
from circle_swap import GPLC_PARAMETERS, simulate_gplc  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402

from gplc_sym.fmu.simulate import FMUError  # noqa: E402


def tune(n: int, angles: list[float], relax_times: list[float], buffers: list[float],
         ranges: list[float | None]) -> list[dict]:
    rows = []
    for angle, relax_time, buffer, reach in itertools.product(angles, relax_times, buffers, ranges):
        parameters = {"right_hand_angle": angle, "relax_time": relax_time, "buffer": buffer,
                      "right_hand_range": 13.0 * buffer if reach is None else reach}
        try:
            result = simulate_gplc(circle_swap(n), progress=False, parameters=parameters)
        except (FMICallException, FMUError) as exc:  # the state became non-finite: a result too
            rows.append({**parameters, "n": n, "failed": str(exc).splitlines()[0][:160]})
        else:
            rows.append({**parameters, "n": n, "arrived": result.arrived, "collisions": result.collisions,
                         "min_distance_ratio": result.min_distance_ratio, "core_ms": 1e3 * result.core_per_step})
        print(table(rows)[-1], file=sys.stderr, flush=True)
    return rows


def table(rows: list[dict]) -> list[str]:
    lines = ["| right_hand_angle | relax_time | buffer | right_hand_range | arrived | body collisions | min d / 2r "
             "| core ms / step |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        settings = (f"| {r['right_hand_angle']:g} | {r['relax_time']:g} | {r['buffer']:g} "
                    f"| {r['right_hand_range']:g} ")
        if "failed" in r:
            lines.append(settings + f"| failed: {r['failed']} | | | |")
        else:
            lines.append(settings + f"| {r['arrived']} / {r['n']} | {r['collisions']} | {r['min_distance_ratio']:.3f} "
                                    f"| {r['core_ms']:.3f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--angle", type=float, nargs="+", default=[30.0, 45.0, 75.0], help="right_hand_angle, degrees")
    ap.add_argument("--relax-time", type=float, nargs="+", default=[0.5, 1.0, 2.0], help="s")
    ap.add_argument("--buffer", type=float, nargs="+", default=[0.9, 1.2], help="m")
    ap.add_argument("--range", type=float, nargs="+", default=[None],
                    help="right_hand_range, m (default 13 x the buffer)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    rows = tune(args.n, args.angle, args.relax_time, args.buffer, args.range)
    args.out.mkdir(parents=True, exist_ok=True)
    fixed = {k: v for k, v in GPLC_PARAMETERS.items() if k not in ("right_hand_angle", "relax_time", "buffer",
                                                                    "right_hand_range")}
    text = "\n".join([f"Written by `experiments/bench/circle_swap_tuning.py`: the circle swap of N = {args.n}, "
                      f"GPLC fmu-cs, the other parameters {json.dumps(fixed)}.", "", *table(rows), ""])
    (args.out / "circle_swap_tuning.json").write_text(json.dumps(rows, indent=2) + "\n")
    (args.out / "circle_swap_tuning.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
