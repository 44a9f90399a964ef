"""Throughput of the sweep engine (gplc_sym/sweep.py) with 1 and with 2 workers, and its per-run cost.

    python experiments/bench/sweep_throughput.py [--backend python|fmu-cs] [--runs 40] [--repeats R] [--json OUT.json]

The same sweep each time: the paper case (experiments/paper/headon.toml, 4 s, step 0.005 s) over
an omega x zeta grid of `--runs` points, run in memory (keep_runs = false), into a fresh
DIR/summary.h5. For each worker count:
  alone       one run in this process (`sweep.run_one`, warm: controller derived, FMU loaded): the
              cost of the run itself, the best of R;
  sweep       the wall time of `execute_sweep` on a LocalCluster of N workers (started and warmed
              before the clock starts: every worker has run one run, so no derivation, build or
              FMU extraction is timed); runs/s = runs / wall;
  per run     wall * N / runs: what one run costs a worker inside the sweep;
  in worker   the mean run time the workers measured (the `elapsed` column of the summary);
  overhead    per run - in worker: scheduling, transfer of the task and its metrics, the summary
              row, the idle tail at the end; and per run - alone: everything the sweep adds;
  CPU / wall  CPU seconds the worker processes used over wall x N: below 100 %, the workers
              waited (for the scheduler, or for cores that other work on the machine took);
  client CPU  CPU time of this process (the scheduler of the local cluster, the client, the
              summary writer) per run: it shares the cores with the workers.
  plain       the control: 1 and 2 plain processes (no Dask, no summary) running the same runs
              at the same time; their ratio is what the machine gives right now.
Then the ratio of 2-worker to 1-worker throughput (target >= 1.7 on 2 cores). The best of R
repeats per worker count (the least disturbed on a shared machine), the two counts taking turns;
the load average is printed with the results because other work on the machine takes cores from
the workers (the CPU / wall column shows how much). With the kernel's autogroup scheduling
(/proc/sys/kernel/sched_autogroup_enabled = 1) every session gets an equal share of the cores
whatever the nice values, so while another session keeps one core busy, both workers share the
other (the plain control then shows ~1x too). To measure the engine rather than the neighbours,
give the benchmark's session more weight for its minute or two:
    setsid python experiments/bench/sweep_throughput.py & echo -10 > /proc/$!/autogroup; wait
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gplc_sym import sweep as S  # noqa: E402

PAPER = ROOT / "experiments" / "paper" / "headon.toml"
TARGET_RATIO = 1.7


def sweep_file(folder: Path, backend: str, runs: int) -> Path:
    zetas = [0.5, 1.1]
    omegas = np.round(np.linspace(1.0, 3.0, max(1, runs // len(zetas))), 6).tolist()
    (folder / "headon.toml").write_text(PAPER.read_text())
    path = folder / "sweep.toml"
    path.write_text(f'scenario = "headon.toml"\nbackend = "{backend}"\nkeep_runs = false\n'
                    f"[grid]\nomega = {json.dumps(omegas)}\nzeta = {json.dumps(zetas)}\n")
    return path


def alone(sweep: S.Sweep, folder: Path, repeats: int) -> float:
    """Seconds of one run in this process, warm (the best of `repeats`, after a first run)."""
    task = sweep.task(sweep.runs[0], folder)
    assert S.run_one(task)["status"] == "ok"
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        S.run_one(task)
        times.append(time.perf_counter() - start)
    return min(times)


def timed_sweep(sweep: S.Sweep, folder: Path, client, workers: int, repeat: int) -> dict:
    """One sweep on a warmed LocalCluster of `workers` processes, into a fresh folder."""
    out = folder / f"w{workers}_{repeat}"
    before, mine = client.run(time.process_time), time.process_time()
    stats = S.execute_sweep(sweep, out, client, progress=False)
    after, mine = client.run(time.process_time), time.process_time() - mine
    rows = S.read_summary(out / S.SUMMARY_NAME)
    assert stats.ok == len(sweep.runs) and len(rows) == len(sweep.runs), stats.line()
    return {"workers": workers, "wall": stats.elapsed, "runs": len(rows),
            "in_worker": statistics.fmean(r["elapsed"] for r in rows),
            "cpu_share": sum(after[w] - before[w] for w in after) / (stats.elapsed * workers),
            "client_cpu": mine / len(rows), "runs_per_s": len(rows) / stats.elapsed,
            "per_run": stats.elapsed * workers / len(rows)}


def timed_sweeps(sweep: S.Sweep, folder: Path, counts: tuple[int, ...], repeats: int) -> list[dict]:
    """The best of `repeats` sweeps per worker count, the counts taking turns so that a change of
    load on the machine meets them alike; every cluster started and warmed before any clock runs."""
    with ExitStack() as stack:
        clients = {n: stack.enter_context(S.local_client(n)) for n in counts}
        for client in clients.values():
            client.run(S.run_one, sweep.task(sweep.runs[0], folder))  # every worker: derive, build, load
        best: dict[int, dict] = {}
        for repeat in range(repeats):
            for n, client in clients.items():
                result = timed_sweep(sweep, folder, client, n, repeat)
                if n not in best or result["wall"] < best[n]["wall"]:
                    best[n] = result
    return [best[n] for n in counts]


def plain_processes(sweep_path: Path, folder: Path, n: int, runs: int) -> dict:
    """The machine's own parallelism, no engine: `n` plain processes, each warmed, then all at
    once running its share of the sweep's runs in a loop (`--plain`); wall = the slowest loop."""
    shares = [range(k, runs, n) for k in range(n)]
    children = [subprocess.Popen([sys.executable, __file__, "--plain", str(sweep_path), str(folder),
                                  ",".join(map(str, share))], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                for share in shares]
    for child in children:
        assert child.stdout.readline().strip() == "ready"
    for child in children:
        child.stdin.write("go\n")
        child.stdin.flush()
    wall = max(float(child.communicate()[0]) for child in children)
    return {"workers": n, "wall": wall, "runs": runs, "runs_per_s": runs / wall, "per_run": wall * n / runs}


def plain_child(sweep_path: str, folder: str, indices: str) -> None:
    sweep = S.load_sweep(sweep_path)
    tasks = [sweep.task(sweep.runs[int(i)], Path(folder)) for i in indices.split(",")]
    S.run_one(tasks[0])  # warm: derive, build, load
    print("ready", flush=True)
    sys.stdin.readline()
    start = time.perf_counter()
    for task in tasks:
        assert S.run_one(task)["status"] == "ok"
    print(time.perf_counter() - start, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="python", choices=("python", "fmu-cs", "fmu-me"))
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plain", nargs=3, metavar=("SWEEP", "FOLDER", "INDICES"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.plain:
        plain_child(*args.plain)
        return 0
    with tempfile.TemporaryDirectory(prefix="gplc-sweep-bench-") as scratch:
        folder = Path(scratch)
        os.environ["XDG_CACHE_HOME"] = str(folder / "cache")  # FMUs from the current sources; workers inherit it
        path = sweep_file(folder, args.backend, args.runs)
        sweep = S.load_sweep(path)
        single = alone(sweep, folder, max(3, args.repeats))
        results = timed_sweeps(sweep, folder, (1, 2), args.repeats)
        plain = [plain_processes(path, folder, n, len(sweep.runs)) for n in (1, 2)]
    ratio = results[1]["runs_per_s"] / results[0]["runs_per_s"]
    machine = plain[1]["runs_per_s"] / plain[0]["runs_per_s"]
    print(f"sweep engine, {len(sweep.runs)} runs of the paper case (4 s, step 0.005 s) on {args.backend}, "
          f"{S.available_workers()} cores, load average {os.getloadavg()[0]:.2f}")
    print(f"one run alone in this process: {single * 1e3:.1f} ms")
    print("| workers | wall [s] | runs/s | per run [ms] | in worker [ms] | overhead vs in worker [ms] "
          "| overhead vs alone [ms] | worker CPU / wall | client CPU per run [ms] |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in results:
        print(f"| {r['workers']} | {r['wall']:.2f} | {r['runs_per_s']:.2f} | {r['per_run'] * 1e3:.1f} | "
              f"{r['in_worker'] * 1e3:.1f} | {(r['per_run'] - r['in_worker']) * 1e3:.1f} | "
              f"{(r['per_run'] - single) * 1e3:.1f} | {r['cpu_share']:.0%} | {r['client_cpu'] * 1e3:.1f} |")
    for r in plain:
        print(f"| {r['workers']} plain | {r['wall']:.2f} | {r['runs_per_s']:.2f} | {r['per_run'] * 1e3:.1f} | | | "
              f"{(r['per_run'] - single) * 1e3:.1f} | | |")
    verdict = "meets" if ratio >= TARGET_RATIO else "misses"
    print(f"throughput ratio 2 / 1 workers: {ratio:.2f}x ({verdict} the target {TARGET_RATIO}x); "
          f"2 / 1 plain processes at the same time, no engine: {machine:.2f}x")
    if args.json:
        args.json.write_text(json.dumps({"backend": args.backend, "alone": single, "results": results,
                                         "plain": plain, "ratio": ratio, "plain_ratio": machine,
                                         "load_average": os.getloadavg()[0]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
