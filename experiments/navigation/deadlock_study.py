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
import os
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import tomli_w

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gplc_sym import __version__  # noqa: E402
from gplc_sym.fmu.simulate import FMUError  # noqa: E402
from gplc_sym.formulations import NAMES, NORM_BASED  # noqa: E402
from gplc_sym.metrics import metrics_of  # noqa: E402
from gplc_sym.results import read_run  # noqa: E402
from gplc_sym.run import run_scenario  # noqa: E402
from gplc_sym.scenario import load_scenario  # noqa: E402
from gplc_sym.simulate import SimulationError  # noqa: E402

SCENARIOS = {n: ROOT / "experiments" / "scenarios" / f"circle{n}.toml" for n in (8, 16)}
RESOLUTIONS = ("none", "right-hand")
JITTER = 0.3
"""Largest displacement [m] per axis of a start in the jittered swaps (seeds SEEDS)."""
SEEDS = (1, 2, 3, 4, 5)
SETTINGS = {"60 degrees, 4 buffer extents (former defaults)": ("right_hand_angle=60", "right_hand_range=3.6"),
            "75 degrees, 13 buffer extents (defaults)": ("right_hand_angle=75", "right_hand_range=11.7")}
"""The right-hand settings the defaults were chosen between (the 0.9 m buffer: 3.6 and 11.7 m),
both with today's rule."""
LOCK_DEPTH = 0.05
"""Corner locks shown in the notes: those whose earlier axis overlapped by at least this [m]."""
REACHES = (3.6, 5.4, 7.2, 9.0, 11.7)
"""right_hand_range [m] of the head-on pair table (4, 6, 8, 10, 13 buffer extents)."""
TOUCH = 1e-3
"""Buffers closer than their sum plus this [m] touch (norm: |dp|; component: both axes)."""


def case_list() -> list[tuple[int, str, str]]:
    return [(n, formulation, resolution) for n in SCENARIOS for formulation in NAMES for resolution in RESOLUTIONS]


def run_case(n: int, formulation: str, resolution: str, backend: str, runs: str, path: str | None = None,
             overrides: tuple[str, ...] = (), label: str = "") -> dict:
    """One run, written and measured; the build of a first-use FMU is timed apart."""
    source = Path(path) if path else SCENARIOS[n]
    scenario = load_scenario(source, formulation, [f"deadlock_resolution={resolution}", *overrides])
    build = 0.0
    if backend.startswith("fmu"):
        from gplc_sym.fmu.products import cached_fmu
        from gplc_sym.laws import law_of
        start = time.perf_counter()
        cached_fmu(law_of(scenario), backend.removeprefix("fmu-"))
        build = time.perf_counter() - start
    tag = "_".join(x.replace("=", "") for x in overrides)
    out = Path(runs) / f"{source.stem}_{formulation}_{resolution}_{tag}_{backend}.h5"
    start = time.perf_counter()
    base = {"n": n, "formulation": formulation, "resolution": resolution, "build": build, "label": label,
            "overrides": overrides}
    try:
        run_scenario(scenario, out, backend, force=True)
    except (SimulationError, FMUError) as exc:  # the state became non-finite: no result file
        return base | {"seconds": time.perf_counter() - start, "failed": str(exc).split(": ")[-1], "lock": None,
                       "max_speed": float("inf"), "touching": None, "arrived": 0,
                       "with_goal": len(scenario.agents), "makespan": None, "min_distance": None, "collisions": None}
    seconds = time.perf_counter() - start
    run = read_run(out)
    m = metrics_of(run)
    speed = float(np.linalg.norm(run.velocity, axis=-1).max())
    return base | {"seconds": seconds, "max_speed": speed, "touching": touching_pairs(run, formulation),
                   "lock": corner_lock(run, formulation), "failed": None,
                   **{k: m[k] for k in ("arrived", "with_goal", "makespan", "min_distance", "collisions")}}


def jittered(n: int, seed: int, folder: Path) -> Path:
    """circle{n} with every start moved by up to JITTER m per axis (uniform, seeded); goals kept."""
    data = tomllib.loads(SCENARIOS[n].read_text())
    rng = np.random.default_rng(seed)
    for agent in data["agents"]:
        agent["position"] = [float(x + rng.uniform(-JITTER, JITTER)) for x in agent["position"]]
    data["name"] = f"circle{n}_jitter{seed}"
    path = folder / f"{data['name']}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def head_on(folder: Path) -> Path:
    """Two robots of the circle swaps 10 m apart at rest, each with its goal at the other's start."""
    data = tomllib.loads(SCENARIOS[8].read_text())
    data.update(name="headon_pair", duration=30.0)
    data["agents"] = [{"position": [-5.0, 0.0], "velocity": [0.0, 0.0], "goal": [5.0, 0.0]},
                      {"position": [5.0, 0.0], "velocity": [0.0, 0.0], "goal": [-5.0, 0.0]}]
    path = folder / "headon_pair.toml"
    path.write_text(tomli_w.dumps(data))
    return path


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
    A = delta, B = omega delta - u). delta and u at the last sample before the lock (at most one
    output interval before its onset).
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
            before = max(k - 1, 0)  # the last sample before the lock: one axis overlaps, the other closes
            dp, dv = p[before, i] - p[before, j], v[before, i] - v[before, j]
            gap = reach - np.abs(dp)  # overlap per axis
            other = int(np.argmax(gap))  # the axis that already overlapped (the deeper one)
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
        if r["failed"]:
            rows.append(f"| {r['n']} | {r['formulation']} | {r['resolution']} | blew up: {r['failed']} "
                        "| - | - | - | inf | - | - |")
            continue
        makespan = "-" if r["makespan"] is None else f"{r['makespan']:.1f}"
        seconds = f"{r['seconds']:.1f}" + (f" (+{r['build']:.0f} build)" if r["build"] > 5 else "")
        speed = _speed(r["max_speed"])
        rows.append(f"| {r['n']} | {r['formulation']} | {r['resolution']} | {r['arrived']} / {r['with_goal']} "
                    f"| {makespan} | {r['min_distance']:.3f} | {r['collisions']} | {speed} | {r['touching']} "
                    f"| {seconds} |")
    return "\n".join(rows)


def robustness_table(results: list[dict]) -> str:
    rows = ["| setting | robots | formulation | runs where all arrived | makespan [s] (worst) | min distance [m] (worst) "
            "| body collisions (total) | max speed [m/s] (worst) |", "|" + "---|" * 8]
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["label"], r["n"], r["formulation"]), []).append(r)
    for (label, n, formulation), rs in groups.items():
        done = [r for r in rs if r["arrived"] == r["with_goal"]]
        worst = max((r["makespan"] for r in done), default=None)
        ran = [r for r in rs if not r["failed"]]
        failed = len(rs) - len(ran)
        closest = min((r["min_distance"] for r in ran), default=None)
        rows.append(f"| {label} | {n} | {formulation} | {len(done)} / {len(rs)} | "
                    f"{'-' if worst is None else f'{worst:.1f}'} | {'-' if closest is None else f'{closest:.3f}'} | "
                    f"{sum(r['collisions'] for r in ran)} | {_speed(max(r['max_speed'] for r in ran))}"
                    + (f" ({failed} blew up to non-finite)" if failed else "") + " |")
    return "\n".join(rows)


def _speed(value: float) -> str:
    return f"{value:.2f}" if value < 1e3 else f"{value:.1e}"


def head_on_table(results: list[dict]) -> str:
    rows = ["| right_hand_range [m] | formulation | arrived | makespan [s] | min distance [m] | lock at the corner |",
            "|---|---|---|---|---|---|"]
    for r in results:
        makespan = "-" if r["makespan"] is None else f"{r['makespan']:.1f}"
        if r["failed"]:
            rows.append(f"| {r['label']} | {r['formulation']} | blew up: {r['failed']} | - | - |")
            continue
        lock = r["lock"]
        locked = ("-" if lock is None or r["touching"] == 0 else
                  f"from t = {lock['t']:.1f} s: delta = {lock['delta']:.2f} m, u = {lock['u']:.2f} m/s, "
                  f"omega delta = {lock['omega_delta']:.2f} m/s")
        rows.append(f"| {r['label'] if r['resolution'] != 'none' else 'no rule'} | {r['formulation']} "
                    f"| {r['arrived']} / {r['with_goal']} | {makespan} | {r['min_distance']:.3f} | {locked} |")
    return "\n".join(rows)


def notes(results: list[dict]) -> str:
    lines = []
    for r in results:
        lock = r["lock"]
        if lock is None or r["arrived"] == r["with_goal"] or lock["delta"] < LOCK_DEPTH:
            continue
        i, j = lock["pair"]
        verdict = "<" if lock["u"] < lock["omega_delta"] else ">="
        lines.append(
            f"- {r['n']} robots, {r['formulation']}, {r['resolution']}: robots {i} and {j} lock at t = "
            f"{lock['t']:.1f} s; just before, the earlier axis overlapped by delta = {lock['delta']:.3f} m, separating at "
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
    parser.add_argument("--cached", action="store_true",
                        help="reuse FMUs already built (default: build every FMU afresh, so build times are measured)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        if args.backend.startswith("fmu") and not args.cached:
            os.environ["XDG_CACHE_HOME"] = str(Path(scratch) / "cache")  # inherited by the workers
        runs = args.runs or Path(scratch)
        runs.mkdir(parents=True, exist_ok=True)
        jobs = {"swap": [dict(n=n, formulation=f, resolution=d) for n, f, d in case_list()],
                "robust": [dict(n=n, formulation=f, resolution="right-hand", path=str(jittered(n, seed, runs)),
                                overrides=overrides, label=label)
                           for label, overrides in SETTINGS.items() for n in SCENARIOS
                           for f in ("component-decentralized", "norm-decentralized") for seed in SEEDS],
                "headon": [dict(n=2, formulation=f, resolution="none", path=str(head_on(runs)), label="none")
                           for f in ("component-decentralized", "norm-decentralized")]
                + [dict(n=2, formulation=f, resolution="right-hand", path=str(head_on(runs)),
                        overrides=(f"right_hand_range={reach}",), label=f"{reach:g}")
                   for reach in REACHES for f in ("component-decentralized", "norm-decentralized")]}
        start = time.perf_counter()
        results: dict[str, list[dict]] = {}
        with ProcessPoolExecutor(args.workers) as pool:
            futures = {group: [pool.submit(run_case, backend=args.backend, runs=str(runs), **job) for job in group_jobs]
                       for group, group_jobs in jobs.items()}
            for group, group_futures in futures.items():
                results[group] = []
                for future in group_futures:
                    r = future.result()
                    results[group].append(r)
                    print(f"{group:<6} {r['label']:<40} {r['n']:>2} {r['formulation']:<24} {r['resolution']:<10} "
                          f"{r['arrived']:>2}/{r['with_goal']} makespan {r['makespan']} min {r['min_distance']} "
                          f"collisions {r['collisions']} vmax {r['max_speed']:.3g} ({r['seconds']:.1f} s)"
                          + (f" FAILED {r['failed']}" if r["failed"] else ""), flush=True)
        total = time.perf_counter() - start
    args.out.write_text(report(results, args, total))
    print(f"wrote {args.out}")
    return 0


def report(results: dict[str, list[dict]], args, total: float) -> str:
    scenario = load_scenario(SCENARIOS[8])
    agent = scenario.agents[0]
    n_runs = sum(len(r) for r in results.values())
    text = [
        "# Deadlock study: antipodal circle swaps",
        "",
        f"Generated by `python experiments/navigation/deadlock_study.py --backend {args.backend} "
        f"--workers {args.workers}` (gplc-sym {__version__}, {datetime.now(timezone.utc):%Y-%m-%d}); "
        f"{n_runs} runs in {total:.0f} s of wall-clock time on a shared machine.",
        "",
        f"Scenarios `experiments/scenarios/circle8.toml` and `circle16.toml`: robots on a circle of radius 10 m, "
        f"at rest, each with its goal at the antipode; buffer {agent.buffer[0]:g} m, body radius "
        f"{agent.radius:g} m, omega {scenario.omega:g} rad/s, zeta {scenario.zeta:g}, max_speed "
        f"{agent.max_speed:g} m/s, relax_time {agent.relax_time:g} s, "
        f"{scenario.duration:g} s with RK4 step {scenario.step:g} s, sampled every {scenario.output_interval:g} s; "
        f"right-hand: right_hand_angle {scenario.right_hand_angle:g} degrees, right_hand_range "
        f"{agent.right_hand_range:g} m (the defaults). Decentralized robots take up to "
        f"{scenario.max_neighbours} neighbours (all 7 others in the 8-robot swap, the 8 nearest of 15 in the "
        "16-robot one).",
        "",
        "Measures from the result files (`gplc metrics`): arrived = within goal_tolerance "
        f"({agent.goal_tolerance:g} m) at the end, makespan = the last arrival when all arrived, "
        "min distance = the smallest centre distance over all pairs and samples, body collisions = pairs whose "
        "bodies ever overlapped. Max speed flags a law that blew up (finite, so the run went on). "
        "Pairs touching at end: buffers within 1 mm of contact at the last sample (norm: centre distance; "
        "component: both axes). Run time: the run alone; a first-use FMU build is given apart.",
        "",
        "## Every formulation, with and without the right-hand rule",
        "",
        table(results["swap"]),
        "",
    ]
    builds = [r for group in results.values() for r in group if r["build"] > 5]
    if builds:
        text += ["First-use FMU builds (fmu-cs, C compiled once per law structure, then cached): "
                 + "; ".join(f"{r['n']} robots {r['formulation']} {r['resolution']}: {r['build']:.0f} s" for r in builds)
                 + ".", ""]
    escaped = [r for r in results["swap"] if r["resolution"] == "none" and r["arrived"] == r["with_goal"]]
    if escaped:
        text += ["Without the rule, norm-centralized does get everyone home, late ("
                 + ", ".join(f"{r['n']} robots: {r['makespan']:.1f} s" for r in escaped)
                 + "): its symmetric deadlock is an equilibrium but an unstable one. Rounding errors grow "
                 "exponentially (in the head-on pair by e^(0.96 t), tests/test_navigation.py) until the crowd "
                 "slips sideways; the decentralized formulations hold it for the whole minute.", ""]
    locks = notes(results["swap"])
    text += ["Without the rule the component crowds end with every robot at a buffer corner (pairs touching at "
             "end). With zeta = 1 such a lock is permanent: once the buffers overlap on both axes, both rows obey "
             "g'' + 2 omega g' + omega^2 (g - c) = 0, so g - c = (A + B t) e^(-omega t) never changes sign for the "
             "axis that closed last (A = 0, B = g'(t_o) > 0), and the axis that overlapped before by delta, "
             "separating at u, leaves only if u > omega delta (A = delta, B = omega delta - u < 0). In the "
             "decentralized formulation two active rows on an agent's 2 coordinates fix its acceleration "
             "whatever its navigation force; in the centralized one they fix the pair's relative motion and the "
             "navigation only moves its centre. No navigation force can undo a lock; the right-hand rule works by "
             "never letting buffers touch."
             + (" The locks of this study:" if locks else ""), ""]
    if locks:
        text += [locks, "", "(The decentralized component crowds lock as well, but their locks re-form in "
                 "millimetre steps as the least-squares compromise of the crowd moves them, so no single onset "
                 "is shown.)", ""]
    text += [
        "## Choosing the defaults: jittered starts",
        "",
        f"The same swaps with every start moved by up to {JITTER:g} m per axis (uniform, seeds "
        f"{', '.join(map(str, SEEDS))}), goals unchanged, right-hand rule, in the two decentralized formulations "
        "(the fast ones; the study above shows the centralized ones behave alike once no row is active).",
        "",
        robustness_table(results["robust"]),
        "",
        "## Choosing the reach: a head-on pair",
        "",
        "Two of these robots 10 m apart at rest, each with its goal at the other's start, right_hand_angle at "
        "its default: the reach decides whether they turn early enough to pass with their buffers apart "
        f"(buffer sum {2 * agent.buffer[0]:g} m; a component pair whose buffers overlap on both axes locks).",
        "",
        head_on_table(results["headon"]),
        "",
    ]
    return "\n".join(text)


if __name__ == "__main__":
    raise SystemExit(main())
