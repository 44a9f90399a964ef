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
Then the ratio of 2-worker to 1-worker throughput (target >= 1.7 on 2 cores). The best of R
repeats per worker count (the least disturbed on a shared machine); the load average is printed
with the results because other work on the machine takes cores from the workers.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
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


def timed_sweep(sweep: S.Sweep, folder: Path, workers: int, repeats: int) -> dict:
    """The best of `repeats` sweeps on one warmed LocalCluster of `workers` processes."""
    best = None
    with S.local_client(workers) as client:
        client.run(S.run_one, sweep.task(sweep.runs[0], folder))  # every worker: derive, build, load
        for repeat in range(repeats):
            out = folder / f"w{workers}_{repeat}"
            before, mine = client.run(time.process_time), time.process_time()
            stats = S.execute_sweep(sweep, out, client, progress=False)
            after, mine = client.run(time.process_time), time.process_time() - mine
            rows = S.read_summary(out / S.SUMMARY_NAME)
            assert stats.ok == len(sweep.runs) and len(rows) == len(sweep.runs), stats.line()
            result = {"workers": workers, "wall": stats.elapsed, "runs": len(rows),
                      "in_worker": statistics.fmean(r["elapsed"] for r in rows),
                      "cpu_share": sum(after[w] - before[w] for w in after) / (stats.elapsed * workers),
                      "client_cpu": mine / len(rows)}
            if best is None or result["wall"] < best["wall"]:
                best = result
    best["runs_per_s"] = best["runs"] / best["wall"]
    best["per_run"] = best["wall"] * workers / best["runs"]
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="python", choices=("python", "fmu-cs", "fmu-me"))
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="gplc-sweep-bench-") as scratch:
        folder = Path(scratch)
        os.environ["XDG_CACHE_HOME"] = str(folder / "cache")  # FMUs from the current sources; workers inherit it
        sweep = S.load_sweep(sweep_file(folder, args.backend, args.runs))
        single = alone(sweep, folder, max(3, args.repeats))
        results = [timed_sweep(sweep, folder, workers, args.repeats) for workers in (1, 2)]
    ratio = results[1]["runs_per_s"] / results[0]["runs_per_s"]
    print(f"sweep engine, {len(sweep.runs)} runs of the paper case (4 s, step 0.005 s) on {args.backend}, "
          f"{S.available_workers()} cores, load average {os.getloadavg()[0]:.2f}")
    print(f"one run alone in this process: {single * 1e3:.1f} ms")
    print(f"| workers | wall [s] | runs/s | per run [ms] | in worker [ms] | overhead vs in worker [ms] "
          f"| overhead vs alone [ms] | worker CPU / wall | client CPU per run [ms] |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in results:
        print(f"| {r['workers']} | {r['wall']:.2f} | {r['runs_per_s']:.2f} | {r['per_run'] * 1e3:.1f} | "
              f"{r['in_worker'] * 1e3:.1f} | {(r['per_run'] - r['in_worker']) * 1e3:.1f} | "
              f"{(r['per_run'] - single) * 1e3:.1f} | {r['cpu_share']:.0%} | {r['client_cpu'] * 1e3:.1f} |")
    verdict = "meets" if ratio >= TARGET_RATIO else "misses"
    print(f"throughput ratio 2 / 1 workers: {ratio:.2f}x ({verdict} the target {TARGET_RATIO}x)")
    if args.json:
        args.json.write_text(json.dumps({"backend": args.backend, "alone": single, "results": results,
                                         "ratio": ratio, "load_average": os.getloadavg()[0]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
