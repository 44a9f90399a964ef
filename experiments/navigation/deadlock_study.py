"""Deadlock study (issue "Navigation"): antipodal circle swaps of 8 and 16 robots in every
formulation, with deadlock_resolution "none" (the paper's law) and "right-hand".

    python experiments/navigation/deadlock_study.py [--backend python|fmu-cs] [--workers 2]
                                                    [--out experiments/navigation/deadlock_study.md]

Each case is experiments/scenarios/circle{8,16}.toml with --formulation and
--set deadlock_resolution=...; it runs through gplc_sym.run.run_scenario into a result file (in
--runs, a temporary folder by default) and is measured by gplc_sym.metrics.metrics_of from that
file, exactly as `gplc simulate` + `gplc metrics` would. Besides the SPEC 7 measures the table
shows the largest speed (a law that blew up shows here, however finite), the pairs whose buffers
still touch at the end (a deadlock, or the buffer-corner lock of the component formulations) and
the wall-clock time of the run (for fmu-cs: with the first-use build of its FMU, given apart).

The notes under the table are computed from the runs as well: for a component run that did not
finish they take the longest-held corner lock and give the numbers of the release
condition of a critically damped pair (see the README's navigation section).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gplc_sym import __version__  # noqa: E402
from gplc_sym.formulations import NAMES, NORM_BASED  # noqa: E402
from gplc_sym.metrics import metrics_of  # noqa: E402
from gplc_sym.results import read_run  # noqa: E402
from gplc_sym.run import run_scenario  # noqa: E402
from gplc_sym.scenario import load_scenario  # noqa: E402

SCENARIOS = {n: ROOT / "experiments" / "scenarios" / f"circle{n}.toml" for n in (8, 16)}
RESOLUTIONS = ("none", "right-hand")
TOUCH = 1e-3
"""Buffers closer than their sum plus this [m] touch (norm: |dp|; component: both axes)."""


def case_list() -> list[tuple[int, str, str]]:
    return [(n, formulation, resolution) for n in SCENARIOS for formulation in NAMES for resolution in RESOLUTIONS]


def run_case(n: int, formulation: str, resolution: str, backend: str, runs: str) -> dict:
    """One run, written and measured; the build of a first-use FMU is timed apart."""
    scenario = load_scenario(SCENARIOS[n], formulation, [f"deadlock_resolution={resolution}"])
    build = 0.0
    if backend.startswith("fmu"):
        from gplc_sym.fmu.products import cached_fmu
        from gplc_sym.laws import law_of
        start = time.perf_counter()
        cached_fmu(law_of(scenario), backend.removeprefix("fmu-"))
        build = time.perf_counter() - start
    out = Path(runs) / f"circle{n}_{formulation}_{resolution}_{backend}.h5"
    start = time.perf_counter()
    run_scenario(scenario, out, backend, force=True)
    seconds = time.perf_counter() - start
    run = read_run(out)
    m = metrics_of(run)
    speed = float(np.linalg.norm(run.velocity, axis=-1).max())
    return {"n": n, "formulation": formulation, "resolution": resolution, "seconds": seconds, "build": build,
            "max_speed": speed, "touching": touching_pairs(run, formulation), "lock": corner_lock(run, formulation),
            "path": str(out), **{k: m[k] for k in ("arrived", "with_goal", "makespan", "min_distance", "collisions")}}


def touching_pairs(run, formulation: str) -> int:
    """Pairs whose buffers touch or overlap at the last sample."""
    p, r = run.position[-1], np.asarray(run.parameters["buffer"], float)
    i, j = np.triu_indices(len(p), 1)
    delta, reach = np.abs(p[i] - p[j]), r[i] + r[j]
    if formulation in NORM_BASED:
        return int(np.sum(np.linalg.norm(p[i] - p[j], axis=1) < reach[:, 0] + TOUCH))
    return int(np.sum(np.all(delta < reach + TOUCH, axis=1)))


def corner_lock(run, formulation: str) -> dict | None:
    """The longest-held corner lock of a component run: its onset and the release condition.

    A pair's rows switch on when the last separated axis closes (value c, rate g' > 0 on that
    axis: it never comes back with zeta >= 1), while the other axis already overlaps by delta
    and separates at u. Both rows then obey g'' + 2 zeta omega g' + omega^2 (g - c) = 0, so the
    other axis leaves the overlap only if u > omega * delta (zeta = 1: g - c = (A + B t) e^(-omega t),
    A = delta, B = omega delta - u). The numbers at the first sample inside the lock.
    """
    if formulation in NORM_BASED:
        return None
    p, v, t = run.position, run.velocity, run.time
    r = np.asarray(run.parameters["buffer"], float)
    omega = float(run.parameters["omega"])
    n = p.shape[1]
    best = None
    for i in range(n):
        for j in range(i + 1, n):
            reach = r[i] + r[j]
            inside = np.all(np.abs(p[:, i] - p[:, j]) < reach, axis=1)
            if not inside[-1]:
                continue
            k = len(t) - 1 - int(np.argmax(~inside[::-1])) + 1 if not inside.all() else 0
            if best is not None and k >= best["k"]:
                continue
            dp, dv = p[k, i] - p[k, j], v[k, i] - v[k, j]
            gap = reach - np.abs(dp)  # overlap per axis at the first sample inside
            other = int(np.argmax(gap))  # the axis that overlapped before (the deeper one)
            u = float(np.sign(dp[other]) * dv[other])  # rate at which that overlap shrinks
            best = {"k": k, "pair": (i, j), "t": float(t[k]), "delta": float(gap[other]), "u": u,
                    "omega_delta": omega * float(gap[other]), "end_gap": (reach - np.abs(p[-1, i] - p[-1, j])).tolist(),
                    "drift": float(np.linalg.norm(p[-1, i] - p[k, i]))}
    return best


def table(results: list[dict]) -> str:
    head = ("| robots | formulation | deadlock_resolution | arrived / with_goal | makespan [s] | min distance [m] "
            "| body collisions | max speed [m/s] | pairs touching at end | run time [s] |")
    rows = [head, "|" + "---|" * 10]
    for r in results:
        makespan = "-" if r["makespan"] is None else f"{r['makespan']:.1f}"
        seconds = f"{r['seconds']:.1f}" + (f" (+{r['build']:.0f} build)" if r["build"] > 0.5 else "")
        speed = f"{r['max_speed']:.2f}" if r["max_speed"] < 1e3 else f"{r['max_speed']:.1e}"
        rows.append(f"| {r['n']} | {r['formulation']} | {r['resolution']} | {r['arrived']} / {r['with_goal']} "
                    f"| {makespan} | {r['min_distance']:.3f} | {r['collisions']} | {speed} | {r['touching']} "
                    f"| {seconds} |")
    return "\n".join(rows)


def notes(results: list[dict]) -> str:
    lines = []
    for r in results:
        lock = r["lock"]
        if lock is None or r["arrived"] == r["with_goal"]:
            continue
        i, j = lock["pair"]
        verdict = "<" if lock["u"] < lock["omega_delta"] else ">="
        lines.append(
            f"- {r['n']} robots, {r['formulation']}, {r['resolution']}: robots {i} and {j} lock at t = "
            f"{lock['t']:.1f} s with the earlier axis overlapping by delta = {lock['delta']:.3f} m and separating at "
            f"u = {lock['u']:.3f} m/s {verdict} omega delta = {lock['omega_delta']:.3f} m/s; at the end their "
            f"overlaps are {lock['end_gap'][0]:.1e} m and {lock['end_gap'][1]:.1e} m and robot {i} has moved "
            f"{lock['drift']:.1f} m since the lock.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--backend", default="python", choices=["python", "fmu-cs"])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--runs", type=Path, default=None, help="folder for the result files (default: temporary)")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("deadlock_study.md"))
    parser.add_argument("--only", type=int, choices=sorted(SCENARIOS), default=None, help="one crowd size only")
    args = parser.parse_args(argv)
    cases = [c for c in case_list() if args.only is None or c[0] == args.only]
    with tempfile.TemporaryDirectory() as scratch:
        runs = args.runs or Path(scratch)
        runs.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        with ProcessPoolExecutor(args.workers) as pool:
            futures = [pool.submit(run_case, *case, args.backend, str(runs)) for case in cases]
            results = []
            for future in futures:
                results.append(future.result())
                r = results[-1]
                print(f"{r['n']:>2} {r['formulation']:<24} {r['resolution']:<10} {r['arrived']:>2}/{r['with_goal']} "
                      f"makespan {r['makespan']} min {r['min_distance']:.3f} collisions {r['collisions']} "
                      f"vmax {r['max_speed']:.3g} ({r['seconds']:.1f} s)", flush=True)
        total = time.perf_counter() - start
    scenario = load_scenario(SCENARIOS[8])
    text = [
        "# Deadlock study: antipodal circle swaps",
        "",
        f"Generated by `python experiments/navigation/deadlock_study.py --backend {args.backend} "
        f"--workers {args.workers}` (gplc-sym {__version__}, {datetime.now(timezone.utc):%Y-%m-%d}); "
        f"{len(results)} runs in {total:.0f} s of wall-clock time.",
        "",
        f"Scenarios `experiments/scenarios/circle8.toml` and `circle16.toml`: robots on a circle of radius 10 m, "
        f"at rest, each with its goal at the antipode; buffer {scenario.agents[0].buffer[0]:g} m, body radius "
        f"{scenario.agents[0].radius:g} m, omega {scenario.omega:g} rad/s, zeta {scenario.zeta:g}, max_speed "
        f"{scenario.agents[0].max_speed:g} m/s, relax_time {scenario.agents[0].relax_time:g} s, "
        f"{scenario.duration:g} s with RK4 step {scenario.step:g} s, sampled every {scenario.output_interval:g} s; "
        f"right-hand: right_hand_angle {scenario.right_hand_angle:g} degrees, right_hand_range "
        f"{scenario.agents[0].right_hand_range:g} m (the defaults). Decentralized robots take up to "
        f"{scenario.max_neighbours} neighbours (all 7 of the 8-robot swap, the 8 nearest of 15 in the 16-robot one).",
        "",
        "Measures from the result files (`gplc metrics`): arrived = within goal_tolerance "
        f"({scenario.agents[0].goal_tolerance:g} m) at the end, makespan = the last arrival when all arrived, "
        "min distance = the smallest centre distance over all pairs and samples, body collisions = pairs whose "
        "bodies ever overlapped. Max speed flags a law that blew up (finite, so the run went on). "
        "Pairs touching at end: buffers within 1 mm of contact at the last sample (norm: centre distance; "
        "component: both axes).",
        "",
        table(results),
        "",
    ]
    locks = notes(results)
    if locks:
        text += ["Corner locks of the component formulations that did not finish (release needs u > omega delta, "
                 "README navigation section):", "", locks, ""]
    args.out.write_text("\n".join(text))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
