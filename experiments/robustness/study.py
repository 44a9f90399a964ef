"""Robustness of GPLC to disturbances and measurement errors (SPEC 9): Monte Carlo through `gplc sweep`.

    python experiments/robustness/study.py [--quick] [--out DIR] [--workers 2] [--keep-runs]

Two parts, every run on the sweep engine that `gplc sweep` uses (gplc_sym.sweep: one local Dask
cluster of --workers processes for all the sweep files, backend fmu-cs):

1. The paper's head-on pair (experiments/paper/headon.toml: 10 kg robots at 10 m/s, buffer 6 m)
   at the analytic omega_min of gplc_sym.analysis.select for D = 6 m, zeta 0.5 and 1.1,
   formulations 1 (norm-centralized) and 2 (component-centralized), against force noise and
   against position noise, 100 seeds per level. D is the analysis's distance: the centroid
   distance |dp| for the norm-based rows; for the component-based rows the x distance |dp_x|
   while the buffers overlap along y (|dp_y| < 12 m, the only samples where the x row can be
   active; a pair pushed laterally clear of each other may pass at any x distance). Formulations
   3 and 4 are checked against 2 and 1 seed by seed (they give the same law for a pair).
2. The 8-robot antipodal swap (experiments/scenarios/circle8.toml, norm-decentralized) with
   deadlock_resolution "none" and "right-hand", against force noise and against position noise,
   100 seeds per level; zero noise is seed-independent and runs on 3 seeds.

The sweep files are written (from analysis.select) to experiments/robustness/sweeps/ and can be
run alone with `gplc sweep FILE --out DIR --workers 2`. Outputs: DIR/<sweep>/summary.h5 (one row
per run), DIR/<sweep>/extra.h5 (what this script measures in the kept run files, which it then
deletes unless --keep-runs), and experiments/robustness/results.md + docs/robustness.png
(with --quick: DIR/results-quick.md and DIR/robustness-quick.png, 4 head-on seeds and a reduced
navigation grid, for a smoke run). A second invocation over the same DIR skips what is done.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))

from gplc_sym import sweep as S  # noqa: E402
from gplc_sym.analysis import omega_for_distance, select  # noqa: E402

HEADON = ROOT / "experiments" / "paper" / "headon.toml"
CIRCLE = ROOT / "experiments" / "scenarios" / "circle8.toml"
SWEEPS = HERE / "sweeps"
RESULTS = HERE / "results.md"
FIGURE = ROOT / "docs" / "robustness.png"
DEFAULT_OUT = HERE / "out"   # only HDF5 files (ignored by git) end up there
QUICK_OUT = Path(tempfile.gettempdir()) / "gplc-robustness-quick"

BACKEND = "fmu-cs"
SEEDS = 100
ZETAS = (0.5, 1.1)
FAMILIES = {"norm": ("norm-centralized", "norm-decentralized"),
            "component": ("component-centralized", "component-decentralized")}
FAMILY_LABEL = {"norm": "F1 norm", "component": "F2 component"}
HEADON_FORCE = [0.0, 10.0, 30.0, 100.0, 300.0, 1000.0]      # N, std per axis, on 10 kg robots
HEADON_POSITION = [0.05, 0.2, 0.5, 1.0, 2.0]                # m, std per axis (0 is in the force table)
CHECK_FORCE, CHECK_POSITION, CHECK_SEEDS = [0.0, 300.0], [0.0, 0.5], 10
MARGIN_FORCE = 100.0                                         # N: the level the margin check designs for
NAV_FORCE = [0.3, 1.0, 3.0, 10.0]                           # N, on 10 kg robots, navigation force <= 30 N
NAV_POSITION = [0.01, 0.03, 0.1, 0.3]                       # m, buffer 0.9 m, body radius 0.45 m
NAV_MODES = ["none", "right-hand"]
NAV_ZERO_SEEDS = 3

SPEED, BUFFER, D = 10.0, 6.0, 6.0   # the paper case (per-robot speed, buffer r, the chosen D)
MASS, STEP, ONSET = 10.0, 0.005, 0.4  # kg, s, s: onset of the head-on buffers at (20 - 12) / 20 m/s
TOL = 0.05
"""m below D still counted as keeping D. The noiseless runs come within +0.006..+0.013 m of D
(the onset falls inside a 5 ms step: 0.1 m of closing travel); 0.05 m is half a step's travel,
under 1 % of D, and four times that discretization error."""
NEAR = 0.45
"""m: a robot 'near its goal' at the end (its body radius, 10 x the goal tolerance of 0.045 m)."""
BLOWUP_SPEED = 30.0
"""m/s: a run whose robots ever exceed 20 x max_speed (1.5 m/s) diverged numerically."""
Z95 = 1.959963984540054


# ============================================================================ sweep files

@dataclass
class SweepSpec:
    name: str
    part: str            # headon | check | nav
    scenario: Path
    grid: dict
    seeds: int
    keep_runs: bool
    comment: str
    meta: dict = field(default_factory=dict)

    def text(self, folder: Path) -> str:
        rel = os.path.relpath(self.scenario, folder)
        head = "".join(f"# {line}\n" for line in self.comment.splitlines())
        grid = "".join(f"{key} = [{', '.join(S.toml_value(v) for v in values)}]\n" for key, values in self.grid.items())
        return (f"{head}scenario = {S.toml_value(rel)}\nbackend = {S.toml_value(BACKEND)}\n"
                f"keep_runs = {S.toml_value(self.keep_runs)}\n\n[grid]\n{grid}\n[random]\nseeds = {self.seeds}\n")


def omega_min(formulation: str, zeta: float) -> float:
    return select(formulation, zeta, SPEED, BUFFER, D).omega_min


def omega_robust(family: str, zeta: float, sigma: float) -> tuple[float, float]:
    """(omega, design distance): the omega whose noiseless D is 6 m + 1.645 sigma_D(omega), so that the
    first-order prediction keeps D = 6 m in 95 % of runs at force noise sigma (fixed point, 30 steps)."""
    formulation = FAMILIES[family][0]
    omega, design = omega_min(formulation, zeta), D
    for _ in range(30):
        design = D + 1.6448536269514722 * predicted_spread(family, zeta, omega, sigma)
        omega = omega_for_distance(formulation, zeta, SPEED, BUFFER, design)
    return omega, design


def specs(quick: bool) -> list[SweepSpec]:
    seeds = 4 if quick else SEEDS
    out = []
    for family, (central, decentral) in FAMILIES.items():
        for zeta in ZETAS:
            omega = omega_min(central, zeta)
            base = {"formulation": [central], "zeta": [zeta], "omega": [omega]}
            why = (f"Head-on pair (paper case) at the analytic omega_min = {omega!r} rad/s of\n"
                   f"gplc_sym.analysis.select({central!r}, zeta={zeta}, speed=10, buffer=6, min_distance=6).\n")
            keep = family == "component"  # the x distance is measured in the run files
            kept = ("\nkeep_runs: study.py measures the x distance in the run files, then deletes them."
                    if keep else "")
            for kind, levels in (("force", HEADON_FORCE), ("position", HEADON_POSITION)):
                out.append(SweepSpec(f"headon_{family}_z{zeta}_{kind}", "headon", HEADON,
                                     {**base, f"{kind}_noise": levels}, seeds, keep,
                                     why + f"{kind}_noise levels, {seeds} seeds each." + kept,
                                     {"family": family, "zeta": zeta, "omega": omega, "kind": kind}))
            robust, design = omega_robust(family, zeta, MARGIN_FORCE)
            out.append(SweepSpec(f"margin_{family}_z{zeta}", "margin", HEADON,
                                 {"formulation": [central], "zeta": [zeta], "omega": [robust],
                                  "force_noise": [MARGIN_FORCE]}, seeds, keep,
                                 f"Head-on pair at omega = {robust!r} rad/s: the analytic omega for D = {design:.4f} m\n"
                                 f"= 6 m + 1.645 x the first-order spread of D at {MARGIN_FORCE:g} N (study.py, "
                                 f"omega_robust); {seeds} seeds." + kept,
                                 {"family": family, "zeta": zeta, "omega": robust, "kind": "force",
                                  "design": design}))
            out.append(SweepSpec(f"check_{family}_z{zeta}", "check", HEADON,
                                 {"formulation": [central, decentral], "zeta": [zeta], "omega": [omega],
                                  "force_noise": CHECK_FORCE, "position_noise": CHECK_POSITION},
                                 2 if quick else CHECK_SEEDS, False,
                                 why + f"Check: {decentral} against {central}, seed by seed, with noise.",
                                 {"family": family, "zeta": zeta, "omega": omega}))
    nav_force = [1.0] if quick else NAV_FORCE
    nav_position = [0.1] if quick else NAV_POSITION
    nav_seeds = 2 if quick else SEEDS
    why = ("8-robot antipodal swap (experiments/scenarios/circle8.toml, norm-decentralized, 60 s,\n"
           "step 0.01 s) with and without the right-hand rule; keep_runs: study.py measures peak speeds\n"
           "and final goal errors in the run files, then deletes them.\n")
    out.append(SweepSpec("circle8_force", "nav", CIRCLE,
                         {"deadlock_resolution": NAV_MODES, "force_noise": nav_force}, nav_seeds, True,
                         why + f"Force_noise levels, {nav_seeds} seeds each.", {"kind": "force"}))
    out.append(SweepSpec("circle8_position", "nav", CIRCLE,
                         {"deadlock_resolution": NAV_MODES, "position_noise": nav_position}, nav_seeds, True,
                         why + f"Position_noise levels, {nav_seeds} seeds each.", {"kind": "position"}))
    out.append(SweepSpec("circle8_zero", "nav", CIRCLE,
                         {"deadlock_resolution": NAV_MODES, "force_noise": [0.0]}, 2 if quick else NAV_ZERO_SEEDS,
                         True, why + "No noise: the same run for every seed (checked on a few seeds).",
                         {"kind": "zero"}))
    return out


def write_sweeps(all_specs: list[SweepSpec], folder: Path) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for spec in all_specs:
        path = folder / f"{spec.name}.toml"
        text = spec.text(folder)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        paths[spec.name] = path
    return paths


# ============================================================================ measures of kept run files

def headon_extra(path: Path) -> dict:
    import h5py
    with h5py.File(path, "r") as handle:
        p = handle["position"][:]
        buffer = handle["parameters"]["buffer"][:]
    dp = p[:, 0] - p[:, 1]
    dx, dy = np.abs(dp[:, 0]), np.abs(dp[:, 1])
    overlap_y = dy < buffer[0, 1] + buffer[1, 1]
    return {"x_overlap": float(dx[overlap_y].min()) if overlap_y.any() else math.nan,
            "x_raw": float(dx.min()), "linf": float(np.maximum(dx, dy).min()),
            "centroid": float(np.linalg.norm(dp, axis=1).min())}


def nav_extra(path: Path) -> dict:
    import h5py
    with h5py.File(path, "r") as handle:
        p, v = handle["position"][:], handle["velocity"][:]
        fc = handle["control_force"][:]
        goal = handle["parameters"]["goal"][:]
        energy = handle["energy"][:]
    error = np.linalg.norm(p[-1] - goal, axis=1)
    return {"max_speed": float(np.linalg.norm(v, axis=2).max()),
            "max_control_force": float(np.linalg.norm(fc, axis=2).max()),
            "final_goal_error": float(error.max()), "energy": float(energy[-1])}


def extract(spec: SweepSpec, out: Path, keep_runs: bool) -> None:
    """DIR/extra.h5 from the kept run files of every ok row not yet extracted, then the files go."""
    import h5py
    folder = out / spec.name
    rows = [r for r in S.read_summary(folder / S.SUMMARY_NAME) if r["status"] == "ok"]
    extra_path = folder / "extra.h5"
    have = load_extra(extra_path)
    todo = [r["run"] for r in rows if r["run"] not in have]
    measure = nav_extra if spec.part == "nav" else headon_extra
    missing = [run for run in todo if not (folder / "runs" / f"{run}.h5").exists()]
    if missing:
        raise SystemExit(f"{folder}: {len(missing)} kept run files are missing (e.g. {missing[0]}); "
                         f"remove {folder} and run again")
    for run in todo:
        have[run] = measure(folder / "runs" / f"{run}.h5")
    if todo:
        names = sorted(next(iter(have.values())))
        runs = sorted(have)
        temporary = extra_path.with_suffix(".tmp.h5")
        with h5py.File(temporary, "w") as handle:
            handle["run"] = np.array(runs, dtype=object).astype(h5py.string_dtype())
            for name in names:
                handle[name] = np.array([have[r][name] for r in runs])
        os.replace(temporary, extra_path)
    if not keep_runs and (folder / "runs").exists():
        shutil.rmtree(folder / "runs")


def load_extra(path: Path) -> dict[str, dict]:
    import h5py
    if not path.exists():
        return {}
    with h5py.File(path, "r") as handle:
        runs = handle["run"].asstr()[:]
        names = [n for n in handle if n != "run"]
        data = {n: handle[n][:] for n in names}
    return {run: {n: float(data[n][i]) for n in names} for i, run in enumerate(runs)}


# ============================================================================ statistics

def wilson(k: int, n: int) -> tuple[float, float, float]:
    """Proportion k/n and its 95 % Wilson score interval."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    denominator = 1 + Z95 ** 2 / n
    centre = (p + Z95 ** 2 / (2 * n)) / denominator
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95 ** 2 / (4 * n * n)) / denominator
    return p, max(0.0, centre - half), min(1.0, centre + half)


def t_interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and its 95 % Student t interval."""
    from scipy import stats
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return math.nan, math.nan, math.nan
    mean = float(values.mean())
    if len(values) < 2 or values.std() == 0:
        return mean, mean, mean
    half = float(stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values)))
    return mean, mean - half, mean + half


def percentile_interval(values: np.ndarray, q: float = 5.0, resamples: int = 2000) -> tuple[float, float, float]:
    """The q-th percentile and its 95 % percentile-bootstrap interval (fixed generator: reproducible)."""
    values = np.asarray(values, float)
    values = np.sort(values[np.isfinite(values)])  # sorted: the same resamples whatever order rows arrived in
    if len(values) == 0:
        return math.nan, math.nan, math.nan
    point = float(np.percentile(values, q))
    rng = np.random.default_rng(12345)
    boot = np.percentile(rng.choice(values, (resamples, len(values))), q, axis=1)
    return point, float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))


# ============================================================================ the analysis's prediction

def impulse_response(zeta: float, omega: float, tau: np.ndarray) -> np.ndarray:
    """h(tau) of g'' + 2 zeta omega g' + omega^2 g = u: the response to a unit onset rate."""
    if zeta < 1:
        wd = omega * math.sqrt(1 - zeta ** 2)
        return np.exp(-zeta * omega * tau) * np.sin(wd * tau) / wd
    if zeta == 1:
        return tau * np.exp(-omega * tau)
    s = omega * math.sqrt(zeta ** 2 - 1)
    return np.exp(-zeta * omega * tau) * np.sinh(s * tau) / s


def predicted_spread(family: str, zeta: float, omega: float, sigma: float) -> float:
    """Standard deviation of D to first order in the force noise sigma (N per axis, white, held per step).

    g' at the onset is off by the relative velocity the disturbance built up before it (a random
    walk: variance t_o h sigma_u^2, sigma_u^2 = 2 sigma^2 / m^2), and after the onset the active
    row obeys g'' + 2 zeta omega g' + omega^2 (g - c) = u_g (the law does not see the
    disturbance). At the peak tau_p (h'(tau_p) = 0, h(tau_p) = F(zeta) / omega):
        delta g_max = h(tau_p) delta g'(t_o) + integral_0^tau_p h(tau_p - s) u_g(s) ds.
    Component rows: g = dp_x, u_g = u_x, D = d - g_max. Norm rows: g = d^2 - |dp|^2, delta g'(t_o)
    = 2 d delta v, u_g = 2 r(s) u_x along the nominal distance r(s) = sqrt(d^2 - g'(t_o) h(s)),
    and delta D = delta g_max / (2 D).
    """
    if sigma == 0:
        return 0.0
    d, v = 2 * BUFFER, 2 * SPEED
    tau = np.linspace(0.0, 20.0 / omega, 200001)
    h = impulse_response(zeta, omega, tau)
    k = int(np.argmax(h))
    tau_p, h_p, hs = tau[k], h[k], h[: k + 1]
    sigma_u2 = 2 * sigma ** 2 / MASS ** 2
    kernel = hs[::-1]  # h(tau_p - s) for s = tau[:k+1]
    if family == "component":
        variance = STEP * sigma_u2 * (ONSET * h_p ** 2 + np.trapezoid(kernel ** 2, tau[: k + 1]))
        return float(math.sqrt(variance))
    rate = 2 * d * v
    r = np.sqrt(np.maximum(d * d - rate * hs, 0.0))
    variance = STEP * sigma_u2 * ((2 * d) ** 2 * ONSET * h_p ** 2
                                  + np.trapezoid((kernel * 2 * r) ** 2, tau[: k + 1]))
    return float(math.sqrt(variance) / (2 * D))


def normal_cdf(x: float) -> float:
    return 0.5 * (1 + math.erf(x / math.sqrt(2)))


# ============================================================================ tables

def fmt(x: float, digits: int = 3) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def fmt_ci(t: tuple, digits: int = 3) -> str:
    point, low, high = t
    if not math.isfinite(point):
        return "–"
    return f"{point:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def pct_ci(t: tuple) -> str:
    point, low, high = t
    return "–" if not math.isfinite(point) else f"{100 * point:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def headon_rows(spec: SweepSpec, out: Path) -> list[dict]:
    """Per noise level of one head-on sweep: the statistics of D."""
    rows = S.read_summary(out / spec.name / S.SUMMARY_NAME)
    extra = load_extra(out / spec.name / "extra.h5")
    family, kind = spec.meta["family"], spec.meta["kind"]
    key = f"{kind}_noise"
    result = []
    for level in spec.grid[key]:
        chosen = [r for r in rows if r["grid"][key] == level]
        ok = [r for r in chosen if r["status"] == "ok"]
        if family == "norm":
            dist = np.array([r["metrics"]["min_distance"] for r in ok])
        else:
            dist = np.array([extra[r["run"]]["x_overlap"] for r in ok])
        raw = np.array([extra[r["run"]]["x_raw"] for r in ok]) if family == "component" else dist
        centroid = np.array([r["metrics"]["min_distance"] for r in ok])
        collided = sum(1 for r in ok if r["metrics"]["collisions"] > 0)
        kept = int(np.sum(dist >= D - TOL))
        strict = int(np.sum(dist >= D))
        entry = {"level": level, "n": len(chosen), "failed": len(chosen) - len(ok), "mean": t_interval(dist),
                 "p5": percentile_interval(dist), "std": float(np.std(dist, ddof=1)) if len(dist) > 1 else math.nan,
                 "keep": wilson(kept, len(dist)), "keep_strict": wilson(strict, len(dist)), "keep_raw": wilson(int(np.sum(raw >= D - TOL)), len(raw)),
                 "collision": wilson(collided, len(ok)), "centroid": t_interval(centroid),
                 "below_half": int(np.sum(dist < D / 2)), "values": dist}
        if kind == "force":
            entry["pred_std"] = predicted_spread(family, spec.meta["zeta"], spec.meta["omega"], level)
        result.append(entry)
    zero = next((e for e in result if e["level"] == 0.0), None)
    for entry in result:
        if "pred_std" in entry and zero is not None:
            base, s = zero["mean"][0], entry["pred_std"]
            entry["pred_p5"] = base - 1.6448536269514722 * s
            entry["pred_keep"] = 1.0 if s == 0 else normal_cdf((base - (D - TOL)) / s)
    return result


def headon_table(rows: list[dict], kind: str) -> str:
    unit = "N" if kind == "force" else "m"
    head = [f"{kind} noise ({unit})", "runs", "D mean [95 % t]", "D 5th pct [95 % boot]", "D std"]
    if kind == "force":
        head += ["std pred.", "5th pct pred."]
    head += ["keep D (>= 5.95 m) [Wilson]", "D < 3 m", "body contact [Wilson]", "centroid min mean"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in rows:
        cells = [f"{e['level']:g}", f"{e['n']}" + (f" ({e['failed']} failed)" if e["failed"] else ""),
                 fmt_ci(e["mean"]), fmt_ci(e["p5"]), fmt(e["std"])]
        if kind == "force":
            cells += [fmt(e.get("pred_std", math.nan)), fmt(e.get("pred_p5", math.nan))]
        cells += [pct_ci(e["keep"]), str(e["below_half"]), pct_ci(e["collision"]), fmt(e["centroid"][0])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def check_rows(spec: SweepSpec, out: Path) -> dict:
    """Largest difference between the decentralized and the centralized formulation, seed by seed."""
    rows = S.read_summary(out / spec.name / S.SUMMARY_NAME)
    central, decentral = spec.grid["formulation"]
    by = {}
    for r in rows:
        if r["status"] != "ok":
            continue
        by[(r["grid"]["formulation"], r["grid"]["force_noise"], r["grid"]["position_noise"], r["seed"])] = r["metrics"]
    worst, pairs, same_contacts = 0.0, 0, True
    for (formulation, fn, pn, seed), m in by.items():
        if formulation != central or (decentral, fn, pn, seed) not in by:
            continue
        other = by[(decentral, fn, pn, seed)]
        worst = max(worst, abs(m["min_distance"] - other["min_distance"]))
        same_contacts &= m["collisions"] == other["collisions"]
        pairs += 1
    return {"pairs": pairs, "worst": worst, "same_contacts": same_contacts, "failed": sum(r["status"] != "ok" for r in rows)}


def nav_rows(spec: SweepSpec, out: Path) -> list[dict]:
    rows = S.read_summary(out / spec.name / S.SUMMARY_NAME)
    extra = load_extra(out / spec.name / "extra.h5")
    key = next(k for k in spec.grid if k.endswith("_noise"))
    result = []
    for mode in spec.grid["deadlock_resolution"]:
        for level in spec.grid[key]:
            chosen = [r for r in rows if r["grid"]["deadlock_resolution"] == mode and r["grid"][key] == level]
            ok = [r for r in chosen if r["status"] == "ok"]
            m = [r["metrics"] for r in ok]
            x = [extra[r["run"]] for r in ok]
            success = [mm["arrived"] == mm["with_goal"] for mm in m]
            diverged = [e["max_speed"] > BLOWUP_SPEED for e in x]
            makespans = np.array([mm["makespan"] for mm, s in zip(m, success) if s], float)
            result.append({
                "mode": mode, "level": level, "n": len(chosen), "failed": len(chosen) - len(ok),
                "success": wilson(sum(success), len(m)),
                "success_sound": wilson(sum(a and not b for a, b in zip(success, diverged)), len(m) - sum(diverged)),
                "diverged": wilson(sum(diverged), len(m)),
                "near": wilson(sum(e["final_goal_error"] < NEAR for e in x), len(x)),
                "arrived_mean": float(np.mean([mm["arrived"] for mm in m])) if m else math.nan,
                "collision": wilson(sum(mm["collisions"] > 0 for mm in m), len(m)),
                "contact_diverged": sum(mm["collisions"] > 0 and d for mm, d in zip(m, diverged)),
                "pairs": float(np.mean([mm["collisions"] for mm in m])) if m else math.nan,
                "min_distance": t_interval(np.array([mm["min_distance"] for mm in m])),
                "makespan": (float(np.median(makespans)) if len(makespans) else math.nan,
                             float(np.percentile(makespans, 10)) if len(makespans) else math.nan,
                             float(np.percentile(makespans, 90)) if len(makespans) else math.nan),
                "blowups": sum(e["max_speed"] > BLOWUP_SPEED for e in x),
                "peak_speed": max((e["max_speed"] for e in x), default=math.nan),
                "over_1km": sum(e["max_speed"] > 1000.0 for e in x),
                "blowup_seeds": [r["seed"] for r, e in zip(ok, x) if e["max_speed"] > BLOWUP_SPEED],
                "distinct": len({(round(mm["min_distance"], 12), mm["arrived"], mm["makespan"]) for mm in m}),
            })
    return result


def nav_table(rows: list[dict], kind: str) -> str:
    unit = {"force": "N", "position": "m", "zero": ""}[kind]
    head = ["deadlock_resolution", f"{kind} noise ({unit})" if kind != "zero" else "noise", "runs",
            "success: all 8 arrived [Wilson]", "success of the runs that did not diverge [Wilson]",
            "all 8 within 0.45 m at 60 s [Wilson]", "arrived (mean of 8)",
            "runs with body contact [Wilson] (of them diverged)", "contact pairs (mean)", "min distance mean [95 % t] (m)",
            "makespan median (10-90 %) (s)", "diverged (speed > 30 m/s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in rows:
        ms = e["makespan"]
        span = "–" if not math.isfinite(ms[0]) else f"{ms[0]:.1f} ({ms[1]:.1f}-{ms[2]:.1f})"
        cells = [e["mode"], f"{e['level']:g}" if kind != "zero" else "0",
                 f"{e['n']}" + (f" ({e['failed']} failed)" if e["failed"] else ""),
                 pct_ci(e["success"]), pct_ci(e["success_sound"]) + f" of {e['n'] - e['blowups']}", pct_ci(e["near"]), fmt(e["arrived_mean"], 2), pct_ci(e["collision"]) + (f" ({e['contact_diverged']})" if e["collision"][0] else ""),
                 fmt(e["pairs"], 2), fmt_ci(e["min_distance"]), span,
                 str(e["blowups"]) + (f" (seeds {', '.join(map(str, e['blowup_seeds'][:5]))}"
                                      f"{', ...' if len(e['blowup_seeds']) > 5 else ''})" if e["blowups"] else "")]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ============================================================================ figure

def symlog_axis(ax, levels: list[float]) -> None:
    positive = [x for x in levels if x > 0]
    ax.set_xscale("symlog", linthresh=min(positive), linscale=0.5)
    ax.set_xticks(levels)
    ax.set_xticklabels([f"{x:g}" for x in levels], fontsize=7)
    ax.minorticks_off()
    ax.grid(alpha=0.3)


def errorbar(ax, x, triples, exact_first: bool = False, **kw):
    """Points with their 95 % intervals; exact_first: the first point is deterministic (no interval)."""
    y = np.array([t[0] for t in triples])
    low = np.array([t[1] for t in triples])
    high = np.array([t[2] for t in triples])
    if exact_first:
        low[0] = high[0] = y[0]
    return ax.errorbar(x, y, yerr=[np.maximum(y - low, 0), np.maximum(high - y, 0)], capsize=2.5,
                       markersize=4, lw=1.2, **kw)


def figure(headon: dict, nav: dict, path: Path, seeds: int) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.6))
    colors = {("norm", 0.5): "C0", ("norm", 1.1): "C9", ("component", 0.5): "C3", ("component", 1.1): "C1"}
    for col, kind in ((0, "force"), (2, "position")):
        ax_d, ax_k = axes[0, col], axes[0, col + 1]
        for (family, zeta), kinds in headon.items():
            rows = kinds[kind]
            if kind == "position":  # the zero level of the force sweep starts the position axis
                rows = [kinds["force"][0]] + rows
            x = [e["level"] for e in rows]
            c = colors[(family, zeta)]
            label = f"{FAMILY_LABEL[family]}, ζ {zeta}"
            errorbar(ax_d, x, [e["mean"] for e in rows], color=c, marker="o", label=f"{label}: mean")
            errorbar(ax_d, x, [e["p5"] for e in rows], color=c, marker="v", ls="--", alpha=0.8,
                     label=f"{label}: 5th pct")
            if kind == "force":
                ax_d.plot(x, [e.get("pred_p5", np.nan) for e in rows], color=c, ls=":", lw=1)
                ax_k.plot(x, [e.get("pred_keep", np.nan) for e in rows], color=c, ls=":", lw=1)
            errorbar(ax_k, x, [e["keep"] for e in rows], color=c, marker="o", label=label)
        for ax in (ax_d, ax_k):
            symlog_axis(ax, [0.0] + (HEADON_FORCE[1:] if kind == "force" else HEADON_POSITION))
            ax.set_xlabel(f"{kind} noise σ ({'N per axis' if kind == 'force' else 'm per axis'})")
        ax_d.axhline(D, color="k", lw=0.8)
        ax_d.set_ylim(0, 8)
        ax_d.set_ylabel("minimum distance D (m)")
        ax_k.set_ylim(-0.03, 1.03)
        ax_k.set_ylabel(f"fraction keeping D = 6 m (−{TOL:g} m)")
        ax_d.set_title(f"head-on at ω_min: D vs {kind} noise", fontsize=10)
        ax_k.set_title(f"head-on at ω_min: D kept vs {kind} noise", fontsize=10)
    axes[0, 0].legend(fontsize=6, ncol=2, loc="lower left")
    axes[0, 1].legend(fontsize=7, loc="lower left", title="dotted: first-order prediction", title_fontsize=7)
    zero = {e["mode"]: e for e in nav["zero"]}
    for col, kind in ((0, "force"), (2, "position")):
        ax_s, ax_c = axes[1, col], axes[1, col + 1]
        for mode, c in zip(NAV_MODES, ("C3", "C2")):
            rows = [zero[mode]] + [e for e in nav[kind] if e["mode"] == mode]
            x = [0.0] + [e["level"] for e in rows[1:]]
            errorbar(ax_s, x, [e["success"] for e in rows], True, color=c, marker="o", label=f"{mode}: all arrived")
            errorbar(ax_s, x, [e["near"] for e in rows], True, color=c, marker="s", ls="--", alpha=0.7,
                     label=f"{mode}: all within 0.45 m")
            errorbar(ax_c, x, [e["collision"] for e in rows], True, color=c, marker="o", label=f"{mode}: body contact")
            errorbar(ax_c, x, [e["diverged"] for e in rows], True, color=c, marker="x", ls=":",
                     label=f"{mode}: diverged (> 30 m/s)")
        levels = [0.0] + (NAV_FORCE if kind == "force" else NAV_POSITION)
        for ax in (ax_s, ax_c):
            symlog_axis(ax, levels)
            ax.set_xlabel(f"{kind} noise σ ({'N per axis' if kind == 'force' else 'm per axis'})")
            ax.set_ylim(-0.03, 1.03)
        ax_s.set_ylabel("fraction of runs")
        ax_c.set_ylabel("fraction of runs")
        ax_s.set_title(f"8-robot swap (F4): success vs {kind} noise", fontsize=10)
        ax_c.set_title(f"8-robot swap (F4): contact, divergence ({kind})", fontsize=10)
    axes[1, 0].legend(fontsize=7, loc="center left")
    axes[1, 1].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"GPLC under disturbance and measurement noise: {seeds} seeds per level, 95 % intervals "
                 f"(Wilson for fractions, t / bootstrap for mean / 5th percentile); the noiseless swap is "
                 f"deterministic", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=72)
    plt.close(fig)


# ============================================================================ main

def read_timing(path: Path) -> dict:
    """The wall time of the study's run from scratch, kept beside the summaries (HDF5, like them)."""
    import h5py
    if not path.exists():
        return {}
    with h5py.File(path, "r") as handle:
        return json.loads(handle.attrs["timing"])


def write_timing(path: Path, timing: dict) -> None:
    import h5py
    with h5py.File(path, "w") as handle:
        handle.attrs["timing"] = json.dumps(timing)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smoke run: few seeds, reduced navigation grid")
    parser.add_argument("--out", type=Path, default=None, help=f"output folder (default {DEFAULT_OUT})")
    parser.add_argument("--workers", type=int, default=2, help="local Dask worker processes (default 2)")
    parser.add_argument("--keep-runs", action="store_true", help="keep the run files after measuring them")
    args = parser.parse_args(argv)
    out = (args.out or (QUICK_OUT if args.quick else DEFAULT_OUT)).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if not CIRCLE.exists():
        raise SystemExit(f"{CIRCLE}: missing (the 8-robot swap of part 2)")

    all_specs = specs(args.quick)
    folder = SWEEPS if not args.quick else out / "sweeps"
    paths = write_sweeps(all_specs, folder)
    planned = 0
    loaded = {}
    for spec in all_specs:
        loaded[spec.name] = S.load_sweep(paths[spec.name])
        planned += len(loaded[spec.name].runs)
    print(f"robustness study: {len(all_specs)} sweep files in {folder}, {planned} runs, output in {out}, "
          f"{args.workers} workers, backend {BACKEND}", flush=True)

    start = time.perf_counter()
    load_before = os.getloadavg()
    timings: dict[str, tuple[float, int, int]] = {}
    with S.local_client(args.workers) as client:
        for i, spec in enumerate(all_specs, 1):
            sweep = loaded[spec.name]
            t0 = time.perf_counter()
            print(f"[{i}/{len(all_specs)}] {spec.name}: {len(sweep.runs)} runs "
                  f"({time.perf_counter() - start:.0f} s into the study)", flush=True)
            stats = S.execute_sweep(sweep, out / spec.name, client, progress=True)
            if spec.keep_runs:
                extract(spec, out, args.keep_runs)
            timings[spec.name] = (time.perf_counter() - t0, stats.executed, stats.failed)
            print(f"    {stats.line()}; measured in {time.perf_counter() - t0:.1f} s", flush=True)
    wall = time.perf_counter() - start
    load_after = os.getloadavg()
    executed = sum(t[1] for t in timings.values())
    print(f"all sweeps: {executed} runs executed now ({planned} in the study) in {wall:.0f} s", flush=True)

    headon: dict = {}
    checks: dict = {}
    margins: dict = {}
    nav: dict = {}
    for spec in all_specs:
        if spec.part == "headon":
            headon.setdefault((spec.meta["family"], spec.meta["zeta"]), {})[spec.meta["kind"]] = headon_rows(spec, out)
        elif spec.part == "margin":
            margins[(spec.meta["family"], spec.meta["zeta"])] = (spec, headon_rows(spec, out)[0])
        elif spec.part == "check":
            checks[(spec.meta["family"], spec.meta["zeta"])] = check_rows(spec, out)
        else:
            nav[spec.meta["kind"]] = nav_rows(spec, out)

    previous = read_timing(out / "timing.h5")
    if executed == planned or not previous:  # a run from scratch is the one to report
        previous = {"wall": wall, "runs": executed, "load_before": load_before, "load_after": load_after,
                    "per_sweep": {k: v[0] for k, v in timings.items()}, "when": time.strftime("%Y-%m-%d %H:%M")}
        write_timing(out / "timing.h5", previous)

    figure_path = FIGURE if not args.quick else out / "robustness-quick.png"
    figure(headon, nav, figure_path, 4 if args.quick else SEEDS)
    markdown_path = RESULTS if not args.quick else out / "results-quick.md"
    markdown_path.write_text(report(all_specs, paths, headon, checks, margins, nav, previous, planned, args, folder))
    print(f"wrote {markdown_path} and {figure_path} ({figure_path.stat().st_size / 1024:.0f} KiB)", flush=True)
    return 0


# ============================================================================ the report

def report(all_specs, paths, headon, checks, margins, nav, timing, planned, args, folder) -> str:
    rel = lambda p: os.path.relpath(p, ROOT)  # noqa: E731
    n_head = sum(len(S.load_sweep(paths[s.name]).runs) for s in all_specs if s.part == "headon")
    n_check = sum(len(S.load_sweep(paths[s.name]).runs) for s in all_specs if s.part == "check")
    n_margin = sum(len(S.load_sweep(paths[s.name]).runs) for s in all_specs if s.part == "margin")
    n_nav = sum(len(S.load_sweep(paths[s.name]).runs) for s in all_specs if s.part == "nav")
    omegas = "\n".join(f"| {FAMILY_LABEL[f]} | {z} | {select(FAMILIES[f][0], z, SPEED, BUFFER, 0.0).omega_min:.4f} | "
                       f"{omega_min(FAMILIES[f][0], z):.4f} | {fmt(headon[(f, z)]['force'][0]['mean'][0], 4)} |"
                       for f in FAMILIES for z in ZETAS)
    lines = [
        "# Robustness of GPLC to disturbances and measurement noise",
        "",
        "Generated by `python experiments/robustness/study.py` (do not edit by hand). The paper's future work",
        "(Section 5): robustness to disturbances and to measurement errors, measured with the noise and",
        "model-error keys of SPEC 9 and the sweep engine of `gplc sweep` (backend fmu-cs).",
        "",
        "![robustness](../../docs/robustness.png)",
        "",
        "## Reproduce",
        "",
        "```",
        "python experiments/robustness/study.py            # everything: sweeps, tables, figure (this file)",
        "python experiments/robustness/study.py --quick    # smoke run (a few seeds) into $TMPDIR/gplc-robustness-quick",
        "```",
        "",
        f"The script writes the sweep files to `{rel(folder)}/` (omega from `gplc_sym.analysis.select`) and runs",
        "them all on one local Dask cluster of 2 workers through `gplc_sym.sweep.execute_sweep`, the engine",
        "of `gplc sweep`. Each file also runs alone, with the same rows:",
        "",
        "```",
        *[f"gplc sweep {rel(paths[s.name])} --out experiments/robustness/out/{s.name} --workers 2" for s in all_specs],
        "```",
        "",
        f"Runs: {planned} in total: {n_head} head-on (part 1), {n_margin} head-on with a noise margin, {n_check} "
        f"head-on checks of F3/F4, {n_nav} of the 8-robot swap (part 2). Wall time of the whole study from scratch: **{timing['wall']:.0f} s "
        f"({timing['wall'] / 60:.1f} min)** for {timing['runs']} runs on 2 workers ({platform.machine()}, "
        f"{os.cpu_count()} cores; load average {timing['load_before'][0]:.1f} before, {timing['load_after'][0]:.1f} "
        f"after: other work shared the machine), measured {timing['when']}. Per sweep (s): "
        + ", ".join(f"{k} {v:.0f}" for k, v in timing["per_sweep"].items()) + ".",
        "",
        f"Scenarios: `experiments/paper/headon.toml` (sha256 {sha256(HEADON)}...), "
        f"`experiments/scenarios/circle8.toml` (sha256 {sha256(CIRCLE)}...), unchanged: the full durations and",
        "steps (head-on 4 s at 5 ms, swap 60 s at 10 ms); noise is held over each integration step, so a",
        "level's effect belongs to that step (the variance a white disturbance injects per second scales",
        "with sigma^2 x step).",
        "",
        "## Part 1: the head-on pair at the analytic omega_min",
        "",
        "The paper case (two 10 kg robots at 10 m/s, buffer 6 m) at the omega_min that",
        "`gplc_sym.analysis.select` gives for D = 6 m. D is the distance the analysis is about: the",
        "centroid distance for the norm-based rows, the x distance for the component-based ones (taken",
        "while the buffers overlap along y, |dp_y| < 12 m: only then can the x row be active; once a pair",
        "is laterally clear of each other it may pass at any x distance). 'Keep D' counts runs with",
        f"D >= 6 m - {TOL:g} m: the noiseless runs come within +0.006..+0.013 m of the analytic 6 m (the onset",
        f"falls inside a 5 ms step, 0.1 m of closing travel); {TOL:g} m is half a step's travel, four times that",
        "error and under 1 % of D. 'Body contact' is `collisions` of `gplc metrics` (centroid distance",
        "below the sum of the body radii, 3 + 3 m = D: for the norm-based rows, exactly D < 6 m).",
        "",
        "| formulation | zeta | omega_crit | omega_min (rad/s) | D without noise (m) |",
        "|---|---|---|---|---|",
        omegas,
        "",
        "'std pred.' and '5th pct pred.': the first-order prediction from the analysis (below), with the",
        "noiseless D as centre; 'D < 3 m': runs that lost more than half of D.",
        "",
    ]
    for (family, zeta), kinds in headon.items():
        for kind in ("force", "position"):
            lines += [f"### {FAMILY_LABEL[family]}, zeta {zeta}, {kind} noise "
                      f"(omega = {omega_min(FAMILIES[family][0], zeta):.4f} rad/s)", "",
                      headon_table(kinds[kind], kind), ""]
    lines += ["### A margin for the noise", "",
              "The first-order spread sigma_D (see 'What it shows') gives the omega that keeps D against a",
              "known disturbance: choose omega for the distance D + 1.645 sigma_D instead of D (sigma_D depends",
              "on omega: a fixed point, `omega_robust` in study.py). Checked at "
              f"{MARGIN_FORCE:g} N, {len(next(iter(margins.values()))[1]['values'])} seeds:", "",
              "| formulation | zeta | omega_min | omega for D + 1.645 sigma_D | design distance (m) | D mean [95 % t] | "
              "D 5th pct [95 % boot] | D >= 6 m [Wilson] | D >= 5.95 m [Wilson] |",
              "|---|---|---|---|---|---|---|---|---|"]
    for (family, zeta), (spec, e) in margins.items():
        lines.append(f"| {FAMILY_LABEL[family]} | {zeta} | {omega_min(FAMILIES[family][0], zeta):.4f} | "
                     f"{spec.meta['omega']:.4f} | {spec.meta['design']:.3f} | {fmt_ci(e['mean'])} | {fmt_ci(e['p5'])} | "
                     f"{pct_ci(e['keep_strict'])} | {pct_ci(e['keep'])} |")
    lines += ["", "### Formulations 3 and 4", "",
              "In a symmetric pair the partitioned rows give each robot exactly the acceleration of the",
              "centralized step (SPEC 2: pdd_i = b_hat / 2 in both), and the law never sees the disturbance,",
              "so noise does not break the equality: F3 runs like F2 and F4 like F1, seed by seed, with",
              "force noise, position noise and both (grid force_noise x position_noise = "
              f"{CHECK_FORCE} x {CHECK_POSITION}, {CHECK_SEEDS} seeds each):", "",
              "| pair | zeta | seed-by-seed pairs | largest difference in min distance (m) | same body contacts | failed runs |",
              "|---|---|---|---|---|---|"]
    for (family, zeta), c in checks.items():
        a, b = FAMILIES[family]
        lines.append(f"| {b} vs {a} | {zeta} | {c['pairs']} | {c['worst']:.1e} | {'yes' if c['same_contacts'] else 'NO'} | {c['failed']} |")
    lines += ["", "## Part 2: the 8-robot antipodal swap", "",
              "`experiments/scenarios/circle8.toml`: 8 robots on a circle of radius 10 m, goals at the antipodes,",
              "norm-decentralized (F4), buffer 0.9 m, body radius 0.45 m, omega 4, zeta 1, max_speed 1.5 m/s,",
              "60 s. Success = every robot within its goal tolerance (0.045 m) at the end (`arrived` = 8 of",
              "`gplc metrics`). Because that tolerance is tight, the table also counts runs whose robots all end",
              f"within {NEAR} m of their goals. 'Diverged': runs in which a robot ever exceeds {BLOWUP_SPEED:g} m/s",
              "(20 x max_speed): a numerical blow-up of the law (see the notes).", ""]
    for kind in ("zero", "force", "position"):
        lines += [f"### {'no noise' if kind == 'zero' else kind + ' noise'}", "", nav_table(nav[kind], kind), ""]
    zero_distinct = [e["distinct"] for e in nav["zero"]]
    lines += [f"Without noise every seed gives the same run (distinct outcomes per mode: {zero_distinct}).", ""]
    if not args.quick:
        lines += writeup(headon, margins, nav) + notes()
    return "\n".join(lines) + "\n"


def writeup(headon, margins, nav) -> list[str]:
    """The write-up: its reasoning is fixed, its numbers come from this run of the study."""
    def level(family, zeta, kind, value):
        return next(e for e in headon[(family, zeta)][kind] if e["level"] == value)

    def pct(t):
        return f"{100 * t[0]:.0f} %"

    def pci(t):
        return f"{100 * t[0]:.0f} % [{100 * t[1]:.0f}, {100 * t[2]:.0f}]"

    configs = [(f, z) for f in FAMILIES for z in ZETAS]
    ratios = [e["std"] / e["pred_std"] for c in configs for e in headon[c]["force"] if 0 < e["level"] <= 300]
    keep10 = [level(*c, "force", 10.0)["keep"][0] for c in configs]
    keep30 = [level(*c, "force", 30.0)["keep"][0] for c in configs]
    short100 = [D - level(*c, "force", 100.0)["p5"][0] for c in configs]
    short300 = [D - level(*c, "force", 300.0)["p5"][0] for c in configs]
    lost1000 = [level(*c, "force", 1000.0)["below_half"] for c in configs]
    margin_keep = [e["keep_strict"][0] for _, e in margins.values()]
    omega_up = [spec.meta["omega"] / omega_min(FAMILIES[f][0], z) - 1 for (f, z), (spec, _) in margins.items()]
    p005 = [level(*c, "position", 0.05)["keep"][0] for c in configs]
    std_pos = {c: [e["std"] for e in headon[c]["position"]] for c in configs}
    growth = [b / a for c in configs if c[0] == "component"
              for a, b in zip(std_pos[c][2:], std_pos[c][3:])]  # 0.5 -> 1 -> 2 m
    n2 = {z: level("norm", z, "position", 2.0) for z in ZETAS}
    c2 = {z: level("component", z, "position", 2.0) for z in ZETAS}
    c0 = {z: level("component", z, "force", 0.0) for z in ZETAS}
    contact_c = [level("component", z, "position", s)["collision"][0] for z in ZETAS for s in (0.5, 1.0, 2.0)]

    def nav_e(kind, mode, value):
        return next(e for e in nav[kind] if e["mode"] == mode and e["level"] == value)

    zero = {e["mode"]: e for e in nav["zero"]}
    nf = {v: nav_e("force", "none", v) for v in NAV_FORCE}
    rf = {v: nav_e("force", "right-hand", v) for v in NAV_FORCE}
    npos = {v: nav_e("position", "none", v) for v in NAV_POSITION}
    rpos = {v: nav_e("position", "right-hand", v) for v in NAV_POSITION}
    rf_fail_div = [(round((1 - rf[v]["success"][0]) * rf[v]["n"]), rf[v]["blowups"]) for v in NAV_FORCE[:3]]

    out = ["## What it shows", ""]
    out.append(
        "**Head-on pair: where omega_min still keeps D.** The analytic omega_min is chosen so that the overshoot "
        "(g'(t_o)/omega) F(zeta) of the onset brings the pair exactly to D: D is an edge, not a margin. Noise "
        "moves D both ways, so about half of the noisy runs end a little below D, and the question is by how "
        "much. Force noise enters twice: before the onset the disturbance changes the onset rate g'(t_o) (the "
        "relative velocity is a random walk, variance t_o h sigma_u^2 with sigma_u^2 = 2 sigma^2 / m^2), and "
        "after it the law, which does not see the disturbance, imposes g'' + 2 zeta omega g' + omega^2 (g - c) = 0 "
        "on its own part only, so the disturbance drives the row's oscillator. With h(tau) the oscillator's "
        "response to a unit rate and tau_p its peak (h(tau_p) = F(zeta)/omega), to first order "
        "sigma_D^2 = h sigma_u^2 [t_o (F/omega)^2 + integral_0^tau_p h(tau_p - s)^2 ds] for the component rows "
        "(the norm rows weigh the onset term by (2 d)^2 and the forcing by (2 r(s))^2 and divide by (2 D)^2): "
        f"sigma_D grows linearly with sigma, and the measured spread is {min(ratios):.2f}-{max(ratios):.2f} times "
        "the predicted one from 10 to 300 N in all four cases (a standard deviation from 100 runs is known to "
        "+-14 %, and the four cases share their seeds). So omega_min keeps D, within 5 cm, in 95 % of runs "
        f"only while sigma_D stays below about 3 cm: up to 10 N here ({', '.join(pct((k, 0, 0)) for k in keep10)} "
        f"of the runs for F1 / F2 at zeta 0.5, 1.1), no longer at 30 N ({min(keep30) * 100:.0f}-"
        f"{max(keep30) * 100:.0f} %). Beyond, the 5th percentile falls short of D by 1.645 sigma_D: "
        f"{min(short100):.2f}-{max(short100):.2f} m at 100 N, {min(short300):.1f}-{max(short300):.1f} m at 300 N; "
        f"at 1000 N (sigma_D ~ 3 m, the linear picture no longer holds) {min(lost1000)}-{max(lost1000)} of 100 pairs "
        "lose more than half of D, some pass through. For scale: 100 N is a quarter to a third of the control "
        "force itself (its peak in the noiseless runs is 270-470 N per robot), yet D moves only +-0.3 m, because a disturbance that is "
        "white from step to step builds velocity only as sigma sqrt(h t)/m. The same formula gives the margin: "
        f"choosing omega for D + 1.645 sigma_D ({min(omega_up) * 100:.0f}-{max(omega_up) * 100:.0f} % above omega_min "
        f"at 100 N) keeps D = 6 m in {min(margin_keep) * 100:.0f}-{max(margin_keep) * 100:.0f} % of the runs. "
        "Norm and component rows, zeta 0.5 and 1.1, behave alike at equal force.")
    out.append("")
    out.append(
        "Position noise acts differently: the law sees p~ = p + e, a new error every step, and the plant "
        "integrates none of it. Its main effect is at the onset: while g is within a few e of c the activity "
        "g~ > c flickers, and every step the row is wrongly on or off adds or misses the damping term "
        "2 zeta omega g' (36 m/s^2 at 20 m/s closing for F2, zeta 0.5), a kick of up to 0.18 m/s in g', 5 cm "
        "in D. More noise widens that window, so the spread grows only about like the square root of the "
        f"noise (component rows: {min(growth):.2f}-{max(growth):.2f} x per doubling from 0.5 to 2 m), and 5 cm of noise already keeps D "
        f"in only {min(p005) * 100:.0f}-{max(p005) * 100:.0f} % of runs. The norm rows are quadratic in p: the law "
        "sees |dp + e|^2, on average |dp|^2 + 4 s^2, believes the pair farther apart than it is, and D drops on "
        f"average (s = 2 m: mean {fmt(n2[0.5]['mean'][0], 2)} m at zeta 0.5, {fmt(n2[1.1]['mean'][0], 2)} m at 1.1, "
        f"{pct(n2[1.1]['keep'])} keep D). The component rows are linear in p and stay centred on 6 m "
        f"(s = 2 m: mean {fmt(c2[0.5]['mean'][0], 2)} / {fmt(c2[1.1]['mean'][0], 2)} m), but their branch is "
        "decided on the measured dp_y, which at a head-on tie is pure noise: the pair turns left or right at "
        "random, and while the branch flips the y rows push both ways, so the lateral clearance that kept the "
        f"bodies apart (centroid minimum {fmt(c0[0.5]['centroid'][0], 2)} m without noise at zeta 0.5) shrinks, and "
        f"body contacts go from none to {min(contact_c) * 100:.0f}-{max(contact_c) * 100:.0f} % of runs at 0.5-2 m.")
    out.append("")
    out.append(
        f"**8-robot swap.** Without noise the pure law deadlocks (none: {pct(zero['none']['success'])}) and the "
        f"right-hand rule swaps in {fmt(zero['right-hand']['makespan'][0], 1)} s. Noise breaks the symmetry that "
        f"holds the deadlock. Position noise does it best: 3 cm frees {pci(npos[0.03]['success'])} of the runs "
        f"(median makespan {fmt(npos[0.03]['makespan'][0], 1)} s), 10 cm {pci(npos[0.1]['success'])} "
        f"({fmt(npos[0.1]['makespan'][0], 1)} s), without a body contact; 1 cm frees it too, but slowly "
        f"({pct(npos[0.01]['success'])} within 60 s, {pct(npos[0.01]['near'])} of the runs near the goals at the end). "
        f"Force noise of 0.3 N frees none within "
        f"60 s here ({pci(nf[0.3]['success'])}; the independent implementation's 0.3 N / ~40 s is not reproduced "
        f"in this scenario, see the notes); 1 N and 3 N free {pct(nf[1.0]['success'])} and {pct(nf[3.0]['success'])}, "
        f"and {pct(nf[3.0]['success_sound'])} of the 3 N runs that stay numerically sound. The right-hand rule keeps "
        f"{pct(rf[0.3]['success'])} at 0.3 N and 100 % up to 10 cm, and its failures under force noise are the "
        "numerical divergences below (failed / diverged runs at 0.3, 1, 3 N: "
        + ", ".join(f"{a} / {b}" for a, b in rf_fail_div) + "). At the largest levels (10 N, 0.3 m) almost no run "
        "is a success in the metric's sense although most robots end near their goals "
        f"(0.3 m, right-hand: {pct(rpos[0.3]['success'])} success, {pct(rpos[0.3]['near'])} within 0.45 m): "
        "navigation steers on the measured position, and the jitter it causes at the goal exceeds the 4.5 cm "
        "tolerance. Body contacts are rare and come with the divergences below: "
        f"{sum(round(e['collision'][0] * e['n']) for k in ('force', 'position') for e in nav[k])} of the "
        f"{len(nav['force']) + len(nav['position'])} x 100 noisy runs have one, {sum(e['contact_diverged'] for k in ('force', 'position') for e in nav[k])} of them "
        "in runs that diverged; none below 1 N or 0.3 m.")
    out.append("")
    out.append(
        "**Numerical divergence (decentralized norm rows).** "
        f"{nf[1.0]['blowups']}, {nf[3.0]['blowups']} and {nf[10.0]['blowups']} of 100 runs of the pure law at 1, 3 "
        f"and 10 N, {rf[3.0]['blowups']} and {rf[10.0]['blowups']} with the right-hand rule at 3 and 10 N, and "
        f"{npos[0.3]['blowups']} / {rpos[0.3]['blowups']} at 0.3 m, reach speeds above 30 m/s, "
        f"{sum(e['over_1km'] for k in ('force', 'position') for e in nav[k])} of these "
        f"{sum(e['blowups'] for k in ('force', 'position') for e in nav[k])} above 1 km/s (up to "
        f"{max(e['peak_speed'] for k in ('force', 'position') for e in nav[k]):.0e} m/s): a robot squeezed between two neighbours on nearly opposite sides gets, in its own "
        "KKT step, two nearly antiparallel rows that both ask to separate; their solution pushes it sideways with "
        "an acceleration that grows like 1/(angle between the rows), a stiffness the fixed 10 ms RK4 step cannot "
        "follow: it runs away (with 5 ms or 1 ms steps the same squeeze alone ejects the robot at about 4 m/s "
        "instead, see the notes). The centralized F1 has no such near-singularity (the "
        "two rows involve different neighbours). These runs end with exit 0 and complete = true; their measures (min distance, contacts "
        "between 0.1 s samples) mean little, so the tables count them apart.")
    out.append("")
    return out


def notes() -> list[str]:
    return ["## Notes", "",
            "- **Divergence, minimal reproduction** (no noise): `gplc simulate experiments/robustness/squeeze.toml "
            "--backend fmu-cs --out squeeze.h5` (three robots, the outer two closing on the middle one at 1.5 m/s, "
            "1 cm off line): peak speed 2.4e4 m/s, energy -1.1e9 J, exit 0, `complete` true, `gplc metrics` an "
            "ordinary row; python gives the same. `--formulation 1` stays at 1.5 m/s and dissipates; steps of 5 ms "
            "or 1 ms instead of 10 ms squirt the middle robot out at about 4 m/s (already more than the robots "
            "brought in: the partition injects energy) without a blow-up. In the swap, halving the step at equal "
            "noise intensity (1.41 N at 5 ms) still diverged in 6 of 20 runs. Nothing in SPEC 1 is broken "
            "(finite, flagged), but a run that leaves its physics behind looks like any other: a divergence "
            "check (speed or energy far beyond the scenario's) or a peak-speed measure in `gplc metrics` would "
            "let sweeps see it.",
            "- **Other formulation**: a side check outside this study (circle8.toml with formulation "
            "component-decentralized, deadlock_resolution none, force noise 1 and 3 N, 20 seeds each) had no "
            "divergence but freed only 4 of 40 runs: the component rows trap robots at buffer corners (SPEC 7), "
            "and 60 s of noise rarely gets them out. The same side check on F4 diverged in 9 of 40.",
            "- **Body contact of the head-on pair**: the body radius is half the buffer (3 m), so a contact is "
            "exactly a centroid distance below 6 m = D; for the norm rows it is 'D < 6 m' without tolerance, and "
            "about half of every noisy level has one by millimetres.",
            "- **Makespan under strong noise**: `arrival_time` is the first sample from which the robot stays "
            "within tolerance to the end; where the goal jitter exceeds the tolerance the few successes arrive "
            "by chance at the last samples (median makespan ~ 60 s at 10 N and 0.3 m): read those as not arrived.",
            "- **0.3 N vs the independent implementation**: this scenario's circle has radius 10 m (the brief "
            "mentions 4-5 m), and the noise is held over the 10 ms integration step (its intensity scales with "
            "sigma^2 x step); either changes how long a weak disturbance needs to unlock the crowd. Within 60 s, "
            "0.3 N frees no run here.",
            "- **Zero noise** is seed-independent on every backend (the draws are multiplied by 0): the "
            f"noiseless swap runs on {NAV_ZERO_SEEDS} seeds (identical), the noiseless head-on on 100.",
            "- `experiments/scenarios/circle8.toml` belongs to the navigation work; its sha256 above names the "
            "version measured, and a changed file makes the next run refuse the old summaries (a sweep summary "
            "records its scenario).",
            ""]


if __name__ == "__main__":
    raise SystemExit(main())
