"""Memory of a long crowd run: the peak RSS of whole runs of growing duration, side by side.

    python experiments/bench/memory_growth.py [--n 10000] [--durations 20 40 80]
        [--interval 0.5] [--backend fmu-cs] [--out DIR]

Why: a result file of 10 000 robots grows by ~0.6 MB per output sample; a run that kept its
samples in memory before writing would grow with its duration until the machine runs out. The
claim to check is that memory stays bounded: the same scenario run for T, 2 T, 4 T must peak at
the same RSS, while the file grows in proportion.

The scenario is circle_swap.py's GPLC circle swap of N robots (baselines.py's geometry, the
benchmark's GPLC parameters), cut to each duration, with an output sample every `interval` s
(finer than the swap benchmark's, so the recording has something to hold). Each duration runs
in a fresh child process through gplc_sym.run.run_scenario (the constraints group off, as the
swap benchmark), which reports the peak RSS of the run itself: the FMU embeds the duration
(its default experiment), so each child builds or finds its FMU first, then resets Linux's
high-water mark (/proc/self/clear_refs) to the RSS it has then (reported too: Python, CasADi,
the law) and reads VmHWM after the run; also its wall time (the run only) and file size. The parent
prints a table and writes DIR/memory_growth.json and .md (default experiments/bench/results/).
"""

from __future__ import annotations

import argparse
import json
import math
import gc
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # circle_swap.py and baselines.py beside this file


def status_kb(field: str) -> float:
    """A memory field of /proc/self/status in kB (VmRSS: now, VmHWM: the high-water mark)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def child(n: int, duration: float, interval: float, backend: str, folder: Path) -> dict:
    """One run of `duration` s in this process: what the parent tabulates."""
    from baselines import circle_swap
    from circle_swap import gplc_scenario, write_toml
    from gplc_sym.fmu.products import cached_fmu
    from gplc_sym.laws import law_of
    from gplc_sym.run import run_scenario
    from gplc_sym.scenario import load_scenario
    data = gplc_scenario(circle_swap(n), f"memory_{n}_{duration:g}")
    samples = math.ceil(duration / interval - 1e-9)
    data.update(duration=round(samples * interval, 9), output_interval=interval)
    scenario = load_scenario(write_toml(data, folder / f"{data['name']}.toml"))
    out = folder / f"{data['name']}.h5"
    if backend in ("fmu-cs", "fmu-me"):  # the FMU embeds the duration: built (or found) before the reset
        cached_fmu(law_of(scenario), backend[len("fmu-"):])
    gc.collect()
    Path("/proc/self/clear_refs").write_text("5")  # Linux: VmHWM := the current RSS
    rss_before = status_kb("VmRSS") / 1024.0
    start = time.perf_counter()
    run_scenario(scenario, out, backend=backend, force=True, constraints=False)
    wall = time.perf_counter() - start
    result = {"n": n, "duration": data["duration"], "steps": round(data["duration"] / scenario.step),
              "samples": samples + 1, "wall_s": wall, "file_mb": out.stat().st_size / 1e6,
              "rss_before_mb": rss_before, "peak_rss_mb": status_kb("VmHWM") / 1024.0}
    out.unlink()
    return result


def run_child(n: int, duration: float, interval: float, backend: str, folder: Path) -> dict:
    command = [sys.executable, __file__, "--child", "--n", str(n), "--durations", str(duration),
               "--interval", str(interval), "--backend", backend, "--out", str(folder)]
    done = subprocess.run(command, check=True, stdout=subprocess.PIPE, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def table(results: list[dict]) -> list[str]:
    lines = ["| N | duration | steps | samples | wall | result file | RSS before the run | peak RSS of the run |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['n']} | {r['duration']:g} s | {r['steps']} | {r['samples']} | {r['wall_s']:.1f} s "
              f"| {r['file_mb']:.1f} MB | {r['rss_before_mb']:.0f} MB | {r['peak_rss_mb']:.0f} MB |" for r in results]
    return lines


def growth_line(results: list[dict]) -> str:
    first, last = results[0], results[-1]
    return (f"Duration x{last['duration'] / first['duration']:g}: result file x{last['file_mb'] / first['file_mb']:.2f}, "
            f"peak RSS x{last['peak_rss_mb'] / first['peak_rss_mb']:.3f} "
            f"({last['peak_rss_mb'] - first['peak_rss_mb']:+.0f} MB).")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--durations", type=float, nargs="+", default=[20.0, 40.0, 80.0])
    ap.add_argument("--interval", type=float, default=0.5, help="output interval, s")
    ap.add_argument("--backend", default="fmu-cs")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.n, args.durations[0], args.interval, args.backend, args.out)))
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    with tempfile.TemporaryDirectory(prefix="memory_growth_") as folder:
        for duration in sorted(args.durations):
            print(f"N = {args.n}, {duration:g} s simulated ({args.backend}) ...", file=sys.stderr, flush=True)
            results.append(run_child(args.n, duration, args.interval, args.backend, Path(folder)))
            print("  " + table(results)[-1], file=sys.stderr, flush=True)
    text = "\n".join(["Written by `experiments/bench/memory_growth.py`.", "", *table(results), "",
                      growth_line(results), ""])
    (args.out / "memory_growth.json").write_text(json.dumps(results, indent=2) + "\n")
    (args.out / "memory_growth.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
