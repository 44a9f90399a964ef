"""The GPLC circle swap through the FMU's stepping alone, checked every few steps: for N too
large for circle_swap.py's recorded run in one sitting.

    python experiments/bench/swap_core.py [--n 10000] [--formulation norm-decentralized]
        [--check-every 20] [--progress-every 5000] [--steps S] [--set KEY=VALUE ...]

Why: at N = 10 000 the swap is 212 807 steps; circle_swap.py runs it twice (stepping alone, then
recorded through fmpy and HDF5), which this machine cannot fit into one session. This runs it
once (or its first S steps): circle_swap.py's scenario and GPLC parameters (another formulation
if asked), its FMU (gplc_sym.fmu.products.cached_fmu, timed: build_s, a first-use build unless
cached; then setup_s: extracting it, reading its description, instantiating and initializing,
circle_swap.started_cs), fmi2DoStep one 0.05 s step after another (timed: core ms / step, as
circle_swap.py's core), and every `check_every` steps reads the positions and velocities: the
smallest centre distance of any two robots (scipy's k-d tree; so a contact shorter than the
check interval can be missed) and the largest speed. At the end: robots within goal_tolerance
of their goals, a SHA-256 of the final positions and velocities (two runs, e.g. with
and without a `--set` override, compare bit for bit), and the process's peak RSS. A progress line goes to stderr every
`progress_every` steps (the core time of those steps: a phase that slows shows); the result is
one JSON line on stdout.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))  # circle_swap.py and baselines.py beside this file

from baselines import circle_swap  # noqa: E402
from circle_swap import gplc_scenario, started_cs, write_toml  # noqa: E402


def run(n: int, formulation: str, check_every: int, progress_every: int, steps: int | None = None,
        parameters: dict | None = None) -> dict:
    from gplc_sym.fmu.products import cached_fmu
    from gplc_sym.laws import law_of
    from gplc_sym.scenario import load_scenario
    swap = circle_swap(n)
    steps = swap.n_steps if steps is None else min(steps, swap.n_steps)
    with tempfile.TemporaryDirectory(prefix="swap_core_") as folder:
        data = {**gplc_scenario(swap, f"swap_core_{n}", parameters=parameters), "formulation": formulation}
        law = law_of(load_scenario(write_toml(data, Path(folder) / "swap.toml")))
        start = time.perf_counter()
        cached_fmu(law, "cs")
        build_s = time.perf_counter() - start
        slave, vr = started_cs(law, swap.dt)
        setup_s = time.perf_counter() - start - build_s
        positions = [vr[f"agent[{i}].{c}"] for i in range(n) for c in "xy"]
        velocities = [vr[f"agent[{i}].v{c}"] for i in range(n) for c in "xy"]
        core, last, min_distance, max_speed = 0.0, 0.0, np.inf, 0.0
        for k in range(steps):
            start = time.perf_counter()
            slave.doStep(k * swap.dt, swap.dt)
            core += time.perf_counter() - start
            if (k + 1) % check_every == 0 or k + 1 == steps:
                q = np.array(slave.getReal(positions)).reshape(n, 2)
                v = np.array(slave.getReal(velocities)).reshape(n, 2)
                min_distance = min(min_distance, float(cKDTree(q).query(q, 2)[0][:, 1].min()))
                max_speed = max(max_speed, float(np.hypot(*v.T).max()))
            if (k + 1) % progress_every == 0:
                print(f"step {k + 1}/{steps}: core {1e3 * (core - last) / progress_every:.2f} ms/step over the last "
                      f"{progress_every} ({1e3 * core / (k + 1):.2f} since the start), min d / 2r "
                      f"{min_distance / (2 * swap.body_radius):.3f}, max speed {max_speed:.3g} m/s",
                      file=sys.stderr, flush=True)
                last = core
    return {"n": n, "formulation": formulation, "parameters": parameters or {}, "build_s": build_s, "setup_s": setup_s, "steps": steps,
            "steps_planned": swap.n_steps, "core_ms_per_step": 1e3 * core / steps,
            "arrived": int((np.hypot(*(q - swap.goals).T) < swap.goal_tolerance).sum()),
            "min_distance_ratio": min_distance / (2 * swap.body_radius), "max_speed": max_speed,
            "final_state_sha256": hashlib.sha256(np.concatenate([q.ravel(), v.ravel()]).tobytes()).hexdigest(),
            "check_every": check_every, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def _value(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--formulation", default="norm-decentralized")
    ap.add_argument("--check-every", type=int, default=20, help="steps between distance and speed checks")
    ap.add_argument("--progress-every", type=int, default=5000, help="steps between progress lines")
    ap.add_argument("--steps", type=int, default=None, help="stop after this many steps (default: the whole swap)")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override circle_swap.py's GPLC parameters (a number or a word), e.g. sensing_radius=5 "
                         "or deadlock_resolution=right-hand")
    args = ap.parse_args(argv)
    parameters = {k: _value(v) for k, v in (item.split("=", 1) for item in args.set)}
    print(json.dumps(run(args.n, args.formulation, args.check_every, args.progress_every, args.steps, parameters)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
