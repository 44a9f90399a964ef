"""Benchmark of the neighbour search (gplc_sym/neighbours.py and gplc_sym/fmu/neighbours.c):
time per search against the number of agents, numpy and C, with the fitted exponent of
time ~ N^slope (1: O(N)).

Crowds like an antipodal circle swap of robots with 0.5 m buffers (circles): "circle", the
start, N robots 1.5 m apart on a circle of circumference N x 1.5 m; "crowd", mid-swap, a third
of them packed in the middle (a jittered hexagonal lattice of 1.05 m, buffers almost touching),
the others still on the circle. K = 8 neighbours, unlimited sensing (SPEC 7's defaults).

    python experiments/bench/bench_neighbours.py [--k 8] [--sensing R] [--overlap norm|component]
                                                 [--sizes 256 1024 ...] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import tempfile
import time

import numpy as np

from gplc_sym import neighbours as nb

SIZES = (256, 512, 1024, 2048, 4096, 8192, 10000)
BUFFER = 0.5
SPACING = 1.5


def circle(n: int) -> np.ndarray:
    radius = n * SPACING / (2 * np.pi)
    angle = 2 * np.pi * np.arange(n) / n
    return np.c_[radius * np.cos(angle), radius * np.sin(angle)]


def crowd(n: int, seed: int = 0, fraction: float = 1 / 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = circle(n)
    m = int(fraction * n)
    moved = rng.choice(n, m, replace=False)
    a = 1.05
    side = int(np.ceil(np.sqrt(m))) + 2
    i, j = np.meshgrid(np.arange(-side, side + 1), np.arange(-side, side + 1))
    lattice = np.c_[(i + 0.5 * (j % 2)).ravel() * a, j.ravel() * a * np.sqrt(3) / 2]
    lattice = lattice[np.argsort(np.hypot(*lattice.T), kind="stable")][:m]
    p[moved] = lattice + rng.normal(0, 0.02, lattice.shape)
    return p


SCENARIOS = {"circle": circle, "crowd": crowd}


def best_of(fn, budget: float = 0.5, repeat: int = 3) -> float:
    """Best wall time over at least `repeat` calls and about `budget` seconds."""
    times, start = [], time.perf_counter()
    while len(times) < repeat or time.perf_counter() - start < budget:
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        if len(times) >= 200:
            break
    return min(times)


class CCall:
    """gplc_nb_search on preallocated buffers: the time of the C itself, not of ctypes' checks."""

    def __init__(self, search: nb.CSearch, p, r, k, sensing, overlap):
        lib, n = search.lib, len(p)
        self.p, self.r = np.ascontiguousarray(p, float), np.ascontiguousarray(np.broadcast_to(r, p.shape), float)
        self.index, self.count, self.dropped = np.zeros(n * k, np.intc), np.zeros(n, np.intc), np.zeros(n, np.intc)
        self.total = ctypes.c_longlong()
        size = lib.gplc_nb_workspace_size(n, k)
        self.work = ctypes.create_string_buffer(size)
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        self.args = (n, self.p.ctypes.data_as(dp), self.r.ctypes.data_as(dp), nb.OVERLAPS.index(overlap), k,
                     np.inf if sensing is None else sensing, 0.0, self.work, size, self.index.ctypes.data_as(ip),
                     self.count.ctypes.data_as(ip), self.dropped.ctypes.data_as(ip), ctypes.byref(self.total))
        self.fn = lib.gplc_nb_search

    def __call__(self) -> None:
        if self.fn(*self.args) != 0:
            raise RuntimeError("gplc_nb_search failed")


def slope(sizes, times) -> float:
    """Least-squares exponent of time ~ N^slope."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--k", type=int, default=8)
    parser.add_argument("--sensing", type=float, default=None, help="sensing radius, m (default unlimited)")
    parser.add_argument("--overlap", choices=nb.OVERLAPS, default="norm")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--brute-max", type=int, default=2048, help="largest N timed by brute force too")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        c_search = nb.CSearch(nb.build_library(tmp))
        rows = []
        print(f"K = {args.k}, sensing {'unlimited' if args.sensing is None else f'{args.sensing} m'}, "
              f"overlap {args.overlap}, buffers {BUFFER} m")
        print(f"{'crowd':>7} {'N':>6} {'cell m':>7} {'numpy ms':>9} {'C ms':>8} {'C us/agent':>10} "
              f"{'brute ms':>9} {'dropped':>7}")
        for name, make in SCENARIOS.items():
            for n in args.sizes:
                p, r = make(n), np.full((n, 2), BUFFER)
                run = dict(positions=p, half_sizes=r, max_neighbours=args.k, sensing_radius=args.sensing)
                got = nb.search(**run, overlap=args.overlap)
                same = c_search.search(**run, overlap=args.overlap)
                assert np.array_equal(got.index, same.index) and np.array_equal(got.dropped, same.dropped)
                t_np = best_of(lambda: nb.search(**run, overlap=args.overlap))
                t_c = best_of(CCall(c_search, p, r, args.k, args.sensing, args.overlap))
                t_bf = None
                if n <= args.brute_max:
                    t_bf = best_of(lambda: nb.brute_force(**run, overlap=args.overlap), budget=0.0, repeat=1)
                h = nb.cell_size(p, r, args.k, args.sensing, overlap=args.overlap)
                rows.append(dict(crowd=name, n=n, cell_size=h, numpy_s=t_np, c_s=t_c, brute_s=t_bf,
                                 dropped=got.dropped_count))
                brute = f"{t_bf * 1e3:9.1f}" if t_bf is not None else f"{'-':>9}"
                print(f"{name:>7} {n:6d} {h:7.2f} {t_np * 1e3:9.2f} {t_c * 1e3:8.3f} {t_c / n * 1e6:10.3f} "
                      f"{brute} {got.dropped_count:7d}", flush=True)
        print("\nfitted exponent of time ~ N^slope (1 = linear); in brackets over N >= 1024 only (the"
              " smallest crowds run faster per agent):")
        slopes = {}
        for name in SCENARIOS:
            mine = [row for row in rows if row["crowd"] == name]
            large = [row for row in mine if row["n"] >= 1024]
            slopes[name] = {}
            for impl in ("numpy", "c"):
                slopes[name][impl] = slope([row["n"] for row in mine], [row[f"{impl}_s"] for row in mine])
                if len(large) >= 2:
                    slopes[name][f"{impl}_large"] = slope([row["n"] for row in large], [row[f"{impl}_s"] for row in large])
            brute = [row for row in mine if row["brute_s"] is not None]
            if len(brute) >= 2:
                slopes[name]["brute"] = slope([row["n"] for row in brute], [row["brute_s"] for row in brute])
            shown = [f"{impl} {slopes[name][impl]:.2f}" + (f" [{slopes[name][impl + '_large']:.2f}]"
                                                          if impl + "_large" in slopes[name] else "")
                     for impl in ("numpy", "c")]
            if "brute" in slopes[name]:
                shown.append(f"brute force {slopes[name]['brute']:.2f}")
            print(f"{name:>7}: " + ", ".join(shown))
    result = {"k": args.k, "sensing_radius": args.sensing, "overlap": args.overlap, "rows": rows, "slopes": slopes}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    return result


if __name__ == "__main__":
    main()
