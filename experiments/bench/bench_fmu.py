"""Benchmark of the generated C and the FMUs against the Python paths, measured side by side.

    python experiments/bench/bench_fmu.py [--calls N] [--repeats R] [--json OUT.json]

Per formulation, on the paper's two-robot system:
  (a) C step     the KKT step's generated C (codegen.generate_bundle of controller.step, -O2 and
                 the FMU's own flags) called N times from a C loop, kkt_loop.c;
  (b) CasADi     the same CasADi Function called from Python, controller.step(q, qd, t, p);
  (c) numpy      the numpy twin: the CasADi rows_function for M, f, A, b_hat (writing the rows by
                 hand in numpy would be a different program), then kkt_step_numpy on the active
                 rows (per agent, on the partitioned rows, for the decentralized laws);
  paper case     the whole 4 s run: fmu-cs (FMU built and loaded before, so build excluded)
                 against the python backend (RK4 calling the CasADi Function);
  build          products.model_for + package.build_fmu of the cs FMU into a fresh directory.
All three step timings cycle through the same states: the paper case's Python trajectory, so
rows are inactive before the onset and active after. The C loop's checksum (a weighted sum of
qdd and f_c over those states) is compared with CasADi's and the numpy twin's qdd with the CasADi step's,
so every timing is of code that computes the right thing. Times are the best of R repeats (the
least disturbed on a shared machine); the C loop also reports its median.

Targets from the issue: C step <= 1 us and >= 50x the CasADi call; fmu-cs >= 20x python;
build < 5 s. The FMU cache is a fresh temporary folder (XDG_CACHE_HOME), so the FMUs timed are
built from the current sources and the user's cache is left alone.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from bench_core import best_of  # the scripts of experiments/bench/ share one timing rule
from gplc_sym.codegen import generate_bundle
from gplc_sym.formulations import AgentController, build_controller
from gplc_sym.fmu import compile_flags, products
from gplc_sym.fmu.package import build_fmu
from gplc_sym.kkt import kkt_step_numpy
from gplc_sym.laws import law_of
from gplc_sym.run import samples_for
from gplc_sym.formulations import NAMES as FORMULATIONS
from gplc_sym.scenario import load_scenario
from gplc_sym.record import Samples

HERE = Path(__file__).resolve().parent
PAPER = HERE.parent / "paper" / "headon.toml"
TARGETS = {"c_step_ns": 1000.0, "c_vs_casadi": 50.0, "fmu_vs_python": 20.0, "build_s": 5.0}


def trajectory_states(scenario) -> tuple[Samples, np.ndarray]:
    """The Python reference run and its states, one row [q, qd] per sample."""
    run = Samples.concatenate(samples_for(scenario, "python")[1])
    return run, np.hstack([run.q, run.qd])


def casadi_sums(controller: AgentController, p: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, float]:
    """qdd of the CasADi step per state, and the checksum kkt_loop prints (see kkt_loop.c)."""
    n = states.shape[1] // 2
    qdd, total = [], 0.0
    weights = np.arange(1, n + 1)
    for x in states:
        r = controller(x[:n], x[n:], 0.0, p)
        qdd.append(r.qdd)
        total += weights @ (r.qdd + r.f_c)
    return np.array(qdd), total


def c_step(controller: AgentController, p: np.ndarray, states: np.ndarray, expected_checksum: float,
           calls: int, repeats: int, workdir: Path) -> dict:
    """(a): compile kkt_loop.c with the step's bundle and run it; ns per call."""
    step = controller.step.name()
    bundle = f"{step}_bundle"
    for name, text in generate_bundle([controller.step], bundle, "bench_fmu.py: the KKT step alone").items():
        (workdir / name).write_text(text)
    data = workdir / "states.bin"
    np.concatenate([p, states.ravel()]).astype(np.float64).tofile(data)
    exe = workdir / f"{step}_loop"
    subprocess.run(["cc", *compile_flags(bundle=True), f"-DKKT_STEP={step}", f'-DKKT_HEADER="{bundle}.h"',
                    "-I", str(workdir), str(HERE / "kkt_loop.c"), str(workdir / f"{bundle}.c"),
                    "-o", str(exe), "-lm"], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe), str(data), str(calls), str(repeats)], check=True, capture_output=True,
                         text=True).stdout
    fields = dict(item.split("=") for item in out.split())
    checksum = float(fields["checksum"])
    if not np.isclose(checksum, expected_checksum, rtol=1e-9, atol=0):
        raise RuntimeError(f"{step}: C checksum {checksum!r} != CasADi {expected_checksum!r}")
    return {"ns": float(fields["ns_per_call_min"]), "ns_median": float(fields["ns_per_call_median"]),
            "instructions": instructions_per_call(exe, data)}


def instructions_per_call(exe: Path, data: Path) -> float:
    """Instructions per step call counted by callgrind: unlike seconds, the same on a busy machine.

    Two runs with different call counts; their difference removes the loop's setup.
    """
    if shutil.which("valgrind") is None:
        return float("nan")
    counts = []
    for calls in (2000, 4000):
        out = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", str(exe), str(data),
                              str(calls), "1"], capture_output=True, text=True, check=True).stderr
        counts.append(int(re.search(r"Collected : (\d+)", out).group(1)))
    return (counts[1] - counts[0]) / 2000


def casadi_call_us(controller: AgentController, p: np.ndarray, states: np.ndarray, repeats: int) -> float:
    """(b): one CasADi Function call from Python, us."""
    n = states.shape[1] // 2
    step = controller.step
    seconds = best_of(lambda: [step(x[:n], x[n:], 0.0, p) for x in states], repeats)
    return seconds / len(states) * 1e6


def numpy_twin(formulation: str, n_agents: int) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """(c): (q, qd, p) -> qdd by the CasADi rows and kkt_step_numpy.

    Decentralized: the centralized twin's pair rows, partitioned per agent as in Section 3.3
    (A_own = dg/dp_own - dg/dp_other, same b_hat), one small KKT per agent.
    """
    central = build_controller(formulation.replace("decentralized", "centralized"), n_agents)
    pairs = [tuple(int(v) for v in name[name.index("[") + 1:name.index("]")].split(",")) for name in central.names]

    def centralized(q, qd, p):
        M, f, A, b, _, _, active = (np.array(x, float) for x in central.rows_function(q, qd, 0.0, p))
        on = active.ravel() > 0.5
        return kkt_step_numpy(M, f.ravel(), A.reshape(len(on), -1)[on], b.ravel()[on])[0]

    def decentralized(q, qd, p):
        M, f, A, b, _, _, active = (np.array(x, float) for x in central.rows_function(q, qd, 0.0, p))
        A, b, on = A.reshape(len(pairs), -1), b.ravel(), active.ravel() > 0.5
        qdd = np.zeros(2 * n_agents)
        for a in range(n_agents):
            own, mine = slice(2 * a, 2 * a + 2), [k for k, ij in enumerate(pairs) if on[k] and a in ij]
            rows = [A[k, own] - A[k, 2 * other:2 * other + 2] for k in mine for other in set(pairs[k]) - {a}]
            qdd[own] = kkt_step_numpy(M[own, own], f.ravel()[own], np.array(rows).reshape(-1, 2), b[mine])[0]
        return qdd

    return decentralized if formulation.endswith("decentralized") else centralized


def numpy_twin_us(formulation: str, p: np.ndarray, states: np.ndarray, casadi_qdd: np.ndarray,
                  repeats: int) -> float:
    """(c) timed, after checking it against the CasADi step on every state, us per call."""
    n = states.shape[1] // 2
    twin = numpy_twin(formulation, n // 2)
    qdd = np.array([twin(x[:n], x[n:], p) for x in states])
    np.testing.assert_allclose(qdd, casadi_qdd, rtol=1e-6, atol=1e-8, err_msg=f"{formulation} numpy twin")
    seconds = best_of(lambda: [twin(x[:n], x[n:], p) for x in states], repeats)
    return seconds / len(states) * 1e6


def paper_case_s(scenario, repeats: int) -> dict:
    """The whole paper case: fmu-cs (first run: build + extract + run; then reused) and python."""
    start = time.perf_counter()
    Samples.concatenate(samples_for(scenario, "fmu-cs")[1])
    first = time.perf_counter() - start
    # A run takes ~20 ms, so a neighbour's burst spoils single ones: more repeats, same cost.
    fmu = best_of(lambda: Samples.concatenate(samples_for(scenario, "fmu-cs")[1]), 4 * repeats)
    python = best_of(lambda: Samples.concatenate(samples_for(scenario, "python")[1]), max(1, repeats // 2))
    return {"fmu_cs_s": fmu, "fmu_cs_first_run_s": first, "python_s": python}


def build_s(formulation: str, workdir: Path) -> dict:
    """products.model_for + package.build_fmu of the cs FMU, into a fresh directory."""
    start = time.perf_counter()
    info, functions = products.model_for(products.agent_law(formulation, 2), "cs")
    middle = time.perf_counter()
    build_fmu(info, functions, workdir / f"{info.identifier}.fmu")
    end = time.perf_counter()
    return {"model_for_s": middle - start, "build_fmu_s": end - middle, "build_s": end - start}


def measure(formulation: str, calls: int, repeats: int, workdir: Path) -> dict:
    scenario = load_scenario(PAPER, formulation)
    law = law_of(scenario)
    controller, p = law.controller, law.p
    _, states = trajectory_states(scenario)
    casadi_qdd, checksum = casadi_sums(controller, p, states)
    row = {"states": len(states), "active_fraction": float(np.mean([controller(x[:4], x[4:], 0.0, p).active.sum() > 0
                                                                    for x in states]))}
    row.update({f"c_step_{k}": v for k, v in c_step(controller, p, states, checksum, calls, repeats, workdir).items()})
    row["casadi_call_us"] = casadi_call_us(controller, p, states, repeats)
    row["numpy_twin_us"] = numpy_twin_us(formulation, p, states, casadi_qdd, repeats)
    row.update(paper_case_s(scenario, repeats))
    row.update(build_s(formulation, workdir))
    row["c_vs_casadi"] = row["casadi_call_us"] * 1e3 / row["c_step_ns"]
    row["c_vs_numpy"] = row["numpy_twin_us"] * 1e3 / row["c_step_ns"]
    row["fmu_vs_python"] = row["python_s"] / row["fmu_cs_s"]
    return row


def print_table(table: dict[str, dict]) -> None:
    columns = [("active", "active_fraction", "{:.0%}"), ("C step [ns]", "c_step_ns", "{:.0f}"), ("C median", "c_step_ns_median", "{:.0f}"),
               ("C [instr]", "c_step_instructions", "{:.0f}"),
               ("CasADi [us]", "casadi_call_us", "{:.1f}"), ("numpy [us]", "numpy_twin_us", "{:.1f}"),
               ("C/CasADi", "c_vs_casadi", "{:.0f}x"), ("C/numpy", "c_vs_numpy", "{:.0f}x"),
               ("fmu-cs [s]", "fmu_cs_s", "{:.4f}"), ("python [s]", "python_s", "{:.3f}"),
               ("py/fmu", "fmu_vs_python", "{:.0f}x"), ("model_for", "model_for_s", "{:.2f}"),
               ("build_fmu", "build_fmu_s", "{:.2f}"), ("build [s]", "build_s", "{:.2f}")]
    print(f"{'formulation':24s}" + "".join(f"{title:>12s}" for title, _, _ in columns))
    for formulation, row in table.items():
        print(f"{formulation:24s}" + "".join(f"{fmt.format(row[key]):>12s}" for _, key, fmt in columns))
    worst = {"c_step_ns": max(r["c_step_ns"] for r in table.values()),
             "c_vs_casadi": min(r["c_vs_casadi"] for r in table.values()),
             "fmu_vs_python": min(r["fmu_vs_python"] for r in table.values()),
             "build_s": max(r["build_s"] for r in table.values())}
    print("targets (worst formulation):")
    for key, target in TARGETS.items():
        met = worst[key] <= target if key in ("c_step_ns", "build_s") else worst[key] >= target
        print(f"  {key:14s} {worst[key]:10.2f}  target {'<=' if key in ('c_step_ns', 'build_s') else '>='} "
              f"{target:g}  {'met' if met else 'NOT met'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=1_000_000, help="C step calls per repeat (default 1e6)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of each timing (default 5)")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="gplc-bench-") as scratch:
        os.environ["XDG_CACHE_HOME"] = str(Path(scratch) / "cache")
        table = {}
        for formulation in FORMULATIONS:
            workdir = Path(scratch) / formulation
            workdir.mkdir()
            table[formulation] = measure(formulation, args.calls, args.repeats, workdir)
    print_table(table)
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2))


if __name__ == "__main__":
    main()
