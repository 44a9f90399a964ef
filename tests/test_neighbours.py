"""The neighbour search (gplc_sym/neighbours.py, gplc_sym/fmu/neighbours.c): numpy == C == brute
force, exactly (same indices in the same order, same counts, same dropped counts), on crowds of
several densities, lattices full of ties, duplicated positions, one point, lone agents, cell
boundaries; and the same choice as the symbolic law of SPEC 7."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gplc_sym import neighbours as nb


@pytest.fixture(scope="module")
def c_search(tmp_path_factory):
    return nb.CSearch(nb.build_library(tmp_path_factory.mktemp("neighbours")))


def assert_same(got: nb.Neighbours, ref: nb.Neighbours, what: str = "") -> None:
    assert got.index.shape == ref.index.shape, what
    np.testing.assert_array_equal(got.index, ref.index, err_msg=what)
    np.testing.assert_array_equal(got.count, ref.count, err_msg=what)
    np.testing.assert_array_equal(got.dropped, ref.dropped, err_msg=what)


def check(c_search, p, r, k, s=None, overlap="norm", cell_sizes=(None,)) -> nb.Neighbours:
    """numpy and C, with each cell size (None: the automatic one), against the brute force."""
    ref = nb.brute_force(p, r, k, s, overlap=overlap)
    assert np.all(ref.count == (ref.index >= 0).sum(axis=1))
    for h in cell_sizes:
        what = f"k={k} s={s} overlap={overlap} cell_size={h}"
        assert_same(nb.search(p, r, k, s, overlap=overlap, cell_size=h), ref, "numpy " + what)
        assert_same(c_search.search(p, r, k, s, overlap=overlap, cell_size=h), ref, "C " + what)
    return ref


def test_brute_force_by_hand():
    """The reference itself, on a case small enough to rank by hand."""
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0], [3.0, 0.0], [0.5, 0.5]])
    got = nb.brute_force(p, np.full(5, 0.3), 2, 2.5)
    # agent 0: d2 = 1 (1), 1 (2), 9 (3, beyond 2.5), 0.5 (4) -> 4, 1 (ties by index), 2 left out
    np.testing.assert_array_equal(got.index[0], [4, 1])
    # agent 3: only agent 1 (d2 = 4) within 2.5
    np.testing.assert_array_equal(got.index[3], [1, -1])
    assert got.count[3] == 1
    # overlaps (|dp| < 0.6): 0-4 (0.71)? no; nothing overlaps
    assert got.dropped_count == 0
    touching = nb.brute_force(p, np.full(5, 0.5), 1, None)  # |dp| < 1: 0-4, 1-4 (0.71)
    # agent 4 takes 0 (d2 0.5, ties with 1 by index), drops 1; agents 0 and 1 take 4
    np.testing.assert_array_equal(touching.index[:, 0], [4, 4, 0, 1, 0])
    np.testing.assert_array_equal(touching.dropped, [0, 0, 0, 0, 1])


@pytest.mark.parametrize("density", [0.02, 0.4, 1.5, 30.0])
def test_random_crowds(c_search, density):
    """Uniform crowds from sparse (agents far apart) to piled up (most buffers overlap)."""
    rng = np.random.default_rng(int(density * 100))
    for n in (40, 700):
        side = np.sqrt(n / density)
        p = rng.uniform(-side / 2, side / 2, (n, 2)) + [1e3, -250.0]
        r = rng.uniform(0.2, 0.6, (n, 2))
        for overlap in ("norm", "component"):
            for k in (1, 8, n - 1):
                for s in (None, 2.0 / np.sqrt(density)):
                    check(c_search, p, r, k, s, overlap)


@pytest.mark.parametrize("density", [0.4, 30.0])
def test_select_from_candidate_lists(c_search, density):
    """gplc_nb_select (the crowd driver's Verlet lists): any superset of the agents within the
    sensing radius, shuffled, with the agent itself and duplicates of nothing, gives the search's
    row, count and dropped count (lattice ties included)."""
    rng = np.random.default_rng(11)
    n = 300
    side = np.sqrt(n / density)
    lattice = np.round(rng.uniform(-side / 2, side / 2, (n, 2)) * 4) / 4  # many equal distances
    r = rng.uniform(0.2, 0.6, (n, 2))
    for overlap in ("norm", "component"):
        for k, s in ((8, 1.8 / np.sqrt(density) + 0.5), (3, 0.9), (n - 1, 2.0)):
            ref = nb.brute_force(lattice, r, k, s, overlap=overlap)
            for a in rng.choice(n, 40, replace=False):
                d = np.hypot(*(lattice - lattice[a]).T)
                within = np.flatnonzero(d <= s * (1 + 1e-9))
                extra = np.flatnonzero((d > s) & (rng.uniform(size=n) < 0.3))
                candidates = rng.permutation(np.concatenate([within, extra]))
                row, count, dropped = c_search.select(lattice, r, k, s, int(a), candidates, overlap=overlap)
                np.testing.assert_array_equal(row, ref.index[a], err_msg=f"agent {a} k={k} {overlap}")
                assert (count, dropped) == (ref.count[a], ref.dropped[a])
    with pytest.raises(ValueError, match="bad input"):
        c_search.select(lattice, r, 8, 2.0, 0, [n])  # a candidate that is no agent


def test_thousands(c_search):
    """A few thousand agents: a sparse ring (an antipodal circle), a dense crowd inside it."""
    rng = np.random.default_rng(7)
    n = 3000
    angle = 2 * np.pi * np.arange(n) / n
    p = np.c_[np.cos(angle), np.sin(angle)] * n * 1.5 / (2 * np.pi)
    inside = rng.choice(n, n // 3, replace=False)
    p[inside] = rng.uniform(-15, 15, (len(inside), 2))
    r = np.full((n, 2), 0.5)
    check(c_search, p, r, 8, None, "norm")
    check(c_search, p, r, 8, 4.0, "component")


@pytest.mark.parametrize("spacing", [1.0, 0.1, 0.75])
def test_lattice_ties(c_search, spacing):
    """A square lattice: each agent has 4 neighbours at one distance, 4 at the next...; the agents
    are numbered in a shuffled order so ties break on the index, not on the layout. Cell sizes
    equal to the spacing put every agent on a cell boundary; sensing radii equal to lattice
    distances put candidates exactly on the sensing circle (d2 <= s * s, as computed)."""
    rng = np.random.default_rng(3)
    i, j = np.meshgrid(np.arange(18), np.arange(15))
    p = np.c_[i.ravel(), j.ravel()].astype(float) * spacing
    p = p[rng.permutation(len(p))]
    n = len(p)
    r = np.full((n, 2), 0.5 * spacing)  # touching buffers: |dp| = r_a + r_b is no overlap
    bigger = np.full((n, 2), 0.8 * spacing)
    sizes = (None, spacing, 0.5 * spacing, 0.37 * spacing, 3.0 * spacing)
    for overlap in ("norm", "component"):
        for k in (1, 4, 8, 13, n - 1):
            for s in (None, spacing, np.sqrt(2) * spacing, 2.0 * spacing):
                check(c_search, p, bigger, k, s, overlap, sizes)
        ref = check(c_search, p, r, 8, None, overlap, sizes)
        assert ref.dropped_count == 0


def test_duplicated_positions(c_search):
    """Agents stacked ten deep on a few points: d2 = 0 ties, broken by index."""
    rng = np.random.default_rng(5)
    points = rng.integers(0, 6, (25, 2)) * 0.9
    p = np.repeat(points, 10, axis=0)[rng.permutation(250)]
    n = len(p)
    r = rng.uniform(0.0, 1.0, n)
    for overlap in ("norm", "component"):
        for k in (1, 8, 9, 10, n - 1):
            for s in (None, 0.0, 0.9):
                check(c_search, p, r, k, s, overlap, (None, 0.9, 0.2))


@pytest.mark.parametrize("radius", [0.0, 0.5])
def test_all_at_one_point(c_search, radius):
    n = 300
    p = np.tile([3.7, -1.2], (n, 1))
    r = np.full((n, 2), radius)
    for k in (1, 8, n - 1, n + 5):
        for s in (None, 0.0, 1.0):
            ref = check(c_search, p, r, k, s, "component" if k % 2 else "norm")
            taken = min(k, n - 1)
            np.testing.assert_array_equal(ref.index[0, :taken], np.arange(1, taken + 1))
            assert ref.dropped_count == (n * (n - 1 - taken) if radius > 0 else 0)


def test_small_and_lonely(c_search):
    """No agent, one agent, two, an agent far from a crowd (its rings would never end: it scans
    every agent instead), k = 0 (every overlapping candidate dropped)."""
    empty = nb.search(np.zeros((0, 2)), np.zeros((0, 2)), 8)
    assert empty.index.shape == (0, 8) and empty.dropped_count == 0
    assert_same(c_search.search(np.zeros((0, 2)), np.zeros((0, 2)), 8), empty)
    one = check(c_search, [[2.0, 3.0]], [[0.5, 0.5]], 8)
    np.testing.assert_array_equal(one.index, [[-1] * 8])
    check(c_search, [[0.0, 0.0], [0.5, 0.0]], [0.5, 0.5], 1, overlap="component")
    rng = np.random.default_rng(11)
    p = np.r_[rng.uniform(0, 20, (400, 2)), [[1e5, -3e4]], rng.uniform(0, 20, (100, 2))]
    r = np.full(len(p), 0.5)
    for k in (1, 8, 30):
        ref = check(c_search, p, r, k, None, "norm", (None, 0.5))
        assert ref.count[400] == k
    check(c_search, p, r, 8, 100.0, "norm")
    ref = check(c_search, p, r, 0, None, "component", (None, 3.0))
    assert ref.index.shape == (len(p), 0)
    np.testing.assert_array_equal(ref.dropped, _overlapping(p, r, "component").sum(axis=1))
    assert ref.dropped_count > 0


def _overlapping(p, r, overlap):
    p, r = np.asarray(p, float), np.broadcast_to(np.asarray(r, float).reshape(len(p), -1), (len(p), 2))
    dx = p[:, None, 0] - p[None, :, 0]
    dy = p[:, None, 1] - p[None, :, 1]
    out = nb._overlaps(overlap, dx, dy, dx * dx + dy * dy, r[:, None, 0], r[:, None, 1], r[None, :, 0], r[None, :, 1])
    np.fill_diagonal(out, False)
    return out


def test_cell_boundaries(c_search):
    """Coordinates on and one ulp either side of cell boundaries, far from the origin (so that
    every difference rounds), candidates at distances a hair inside and outside the sensing
    radius and the overlap distance."""
    rng = np.random.default_rng(13)
    h = 0.7
    base = rng.integers(0, 12, (600, 2)) * h + 5e4
    ulps = rng.integers(-2, 3, (600, 2))
    p = base.copy()
    for shift in (1, 2):
        p = np.where(ulps >= shift, np.nextafter(p, np.inf), p)
        p = np.where(ulps <= -shift, np.nextafter(p, -np.inf), p)
    r = np.full((600, 2), h / 2)
    for overlap in ("norm", "component"):
        for s in (None, h, 2 * h, np.nextafter(h, 0)):
            check(c_search, p, r, 8, s, overlap, (None, h, 2 * h, h / 3))


def _rounded_up_cell(h: float, seed: int, bits: int):
    """x_a, x_b, B0: agent b lies a rounding below a cell boundary X + 1 but is binned in cell
    X + 1 (its t rounds up; x0 = 0 and X ~ 2^bits make the rounding that large: 2.5e-10 cells
    at 2^24, 1.5e-5 at 2^38), agent a sits mid-cell X, and B0 = the bound of ring 0 without the
    margin, above |x_b - x_a|."""
    inv = 1.0 / h
    rng = np.random.default_rng(seed)
    while True:
        X = int(rng.integers(2 ** (bits - 1), 2 ** (bits + 1)))
        xb = float(Fraction(X + 1) * Fraction(h))
        while Fraction(xb) / Fraction(h) >= X + 1:
            xb = float(np.nextafter(xb, -np.inf))
        if int(xb * inv) != X + 1:
            continue
        xa = float(Fraction(2 * X + 1, 2) * Fraction(h))
        for _ in range(50):
            t = xa * inv
            B0 = ((X + 1) - t) * h * nb.SHRINK
            if int(t) == X and (xb - xa) ** 2 < B0 * B0:
                return xa, xb, B0
            xa = float(np.nextafter(xa, np.inf))


@pytest.mark.parametrize("h, bits", [(0.7, 24), (0.3, 24), (0.7, 38)])
def test_margin_for_rounded_cells(c_search, h, bits):
    """Where cell assignment rounds: b is binned one cell further than it is, so a's ring-0
    bound without neighbours.c's margin would claim that no unseen agent is closer than B0
    while b is. With c between b and B0 (K = 1), a must still take b; with buffers touching
    between b and B0 (K = 0), a must still count b as dropped. Both fail with MARGIN = 0; at
    2^38 cells (near the grid's 2^40) the rounding is 1.5e-5 cells, within the 2^-9 margin."""
    for seed in range(3):
        xa, xb, B0 = _rounded_up_cell(h, seed, bits)
        d2b = (xb - xa) ** 2
        yc = (np.sqrt(d2b) + B0) / 2
        assert d2b < yc * yc < B0 * B0
        p = np.array([[0.0, 0.0], [xa, 0.0], [xb, 0.0], [xa, yc]])
        ref = check(c_search, p, np.zeros(4), 1, None, "norm", (h,))
        assert ref.index[1, 0] == 2
        r = (np.sqrt(d2b) + B0) / 4  # r_a + r_b = 2 r between |x_b - x_a| and B0
        assert d2b < (r + r) ** 2 <= B0 * B0
        for overlap in ("norm", "component"):
            ref = check(c_search, p[:3], np.full(3, r), 0, None, overlap, (h,))
            assert ref.dropped[1] == 1


def test_a_robot_flung_far_keeps_the_crowds_cells(c_search):
    """A crowd of 400 in a 40 m square and one robot 1e11 m away (a diverged run flings one):
    the cells stay the crowd's (a span of 2^40 cells; at 2^26 they were 1 500 m, one cell for
    the whole crowd), and the result is the brute force's."""
    rng = np.random.default_rng(3)
    p = np.vstack([rng.uniform(0, 40, (400, 2)), [[1e11, -4e10]]])
    r = np.full(401, 0.45)
    for overlap in ("norm", "component"):
        assert nb.cell_size(p, r, 8, overlap=overlap) == c_search.cell_size(p, r, 8, overlap=overlap) < 5.0
        check(c_search, p, r, 8, None, overlap)
        check(c_search, p, r, 3, 6.0, overlap)


def test_cell_size_is_the_same_in_c(c_search):
    rng = np.random.default_rng(17)
    cases = [(rng.uniform(0, 50, (500, 2)), np.full(500, 0.5)),
             (np.c_[np.cos(np.arange(800) / 127.3), np.sin(np.arange(800) / 127.3)] * 190, np.full(800, 0.5)),
             (rng.normal(0, 1, (300, 2)), rng.uniform(0, 0.2, (300, 2))),
             (rng.uniform(0, 1e-3, (50, 2)), np.zeros(50)), (np.zeros((7, 2)), np.zeros(7))]
    for p, r in cases:
        for overlap in ("norm", "component"):
            for k in (0, 1, 8, 64):
                for s in (None, 0.0, 2.5, 1e9):
                    h = nb.cell_size(p, r, k, s, overlap=overlap)
                    assert h == c_search.cell_size(p, r, k, s, overlap=overlap)
                    assert h > 0


@pytest.mark.parametrize("formulation", ["norm-decentralized", "component-decentralized"])
def test_same_choice_as_the_symbolic_law(formulation):
    """The search takes the neighbours, and counts the dropped ones, as the symbolic choice of
    DecentralizedController (SPEC 7) does: on a lattice of ties with mixed buffers."""
    from gplc_sym.formulations import KERNEL_INPUTS, DecentralizedController, Structure

    n, k = 7, 3
    rng = np.random.default_rng(19)
    overlap = formulation.split("-")[0]
    for sensing in (False, True):
        controller = DecentralizedController(Structure(formulation, n, max_neighbours=k, sensing=sensing))
        gather = controller._gather_function()[0]
        for trial in range(6):
            q = rng.integers(0, 3, 2 * n) * 0.7
            buffer = rng.choice([0.3, 0.5, 0.8], 2 * n)
            values = {"buffer": buffer, **({"sensing_radius": 1.4} if sensing else {})}
            out = gather(q, np.zeros(2 * n), 0.0, controller.system.parameter_vector(values))
            valid = np.array(out[KERNEL_INPUTS.index("valid")]).T  # (agent, slot)
            got = nb.search(q.reshape(n, 2), buffer.reshape(n, 2), k, 1.4 if sensing else None, overlap=overlap)
            for a in range(n):
                others = [b for b in range(n) if b != a]
                assert {b for b, v in zip(others, valid[a]) if v} == set(got.index[a, :got.count[a]])
            assert float(out[-1]) == got.dropped_count


def test_bad_input(c_search):
    p, r = np.zeros((3, 2)), np.full((3, 2), 0.5)
    bad = [((np.zeros(3), r, 1), {}), ((p, np.zeros((3, 3)), 1), {}), ((p, r, -1), {}), ((p, r, 1.5), {}),
           ((p, r, 1, -1.0), {}), ((p, r, 1, np.nan), {}), ((p, r, 1), {"overlap": "box"}),
           ((np.array([[0, 0], [np.nan, 0], [1, 1]]), r, 1), {}), ((p, -r, 1), {}),
           ((p, np.full((3, 2), np.inf), 1), {}), ((np.array([[-1e308, 0], [1e308, 0], [0, 0]]), r, 1), {})]
    for args, kw in bad:
        for run in (nb.search, nb.brute_force, c_search.search):
            with pytest.raises(ValueError):
                run(*args, **kw)
    with pytest.raises(ValueError):
        nb.search(p, r, 1, cell_size=0.0)


def _raw(c_search, p, r, k, work_bytes, s=np.inf, overlap=0, cell_size=0.0):
    """gplc_nb_search on raw buffers with guard bytes after every output and the workspace."""
    lib, n, guard = c_search.lib, len(p), 64
    work = ctypes.create_string_buffer(b"\xa5" * (work_bytes + guard), work_bytes + guard)
    index = np.full(n * k + guard, 12345, np.intc)
    count = np.full(n + guard, 12345, np.intc)
    dropped = np.full(n + guard, 12345, np.intc)
    total = ctypes.c_longlong(-7)
    int_p, double_p = ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double)
    status = lib.gplc_nb_search(n, p.ctypes.data_as(double_p), r.ctypes.data_as(double_p), overlap, k, s, cell_size,
                                work, work_bytes, index.ctypes.data_as(int_p), count.ctypes.data_as(int_p),
                                dropped.ctypes.data_as(int_p), ctypes.byref(total))
    assert work.raw[work_bytes:] == b"\xa5" * guard
    for a in (index[n * k:], count[n:], dropped[n:]):
        assert np.all(a == 12345)
    return status, index[:n * k].reshape(n, k), count[:n], dropped[:n], total.value


def test_c_workspace_and_outputs(c_search):
    """The C writes nothing past its outputs and its workspace (sized for this n and k, or for
    more), refuses a workspace one byte short and leaves the outputs alone when it refuses."""
    rng = np.random.default_rng(23)
    p = np.ascontiguousarray(rng.uniform(0, 10, (200, 2)))
    r = np.full((200, 2), 0.6)
    ref = nb.brute_force(p, r, 8)
    size = c_search.lib.gplc_nb_workspace_size(200, 8)
    for bytes_ in (size, c_search.lib.gplc_nb_workspace_size(5000, 64)):
        status, index, count, dropped, total = _raw(c_search, p, r, 8, bytes_)
        assert status == 0
        np.testing.assert_array_equal(index, ref.index)
        np.testing.assert_array_equal(dropped, ref.dropped)
        assert total == ref.dropped_count
    status, index, count, dropped, total = _raw(c_search, p, r, 8, size - 1)
    assert status == 2 and total == -7 and np.all(index == 12345) and np.all(count == 12345)
    status, *_ = _raw(c_search, p, r, 8, size, s=np.nan)
    assert status == 1
    status, *_ = _raw(c_search, p, r, 8, size, overlap=2)
    assert status == 1
    assert c_search.lib.gplc_nb_workspace_size(-1, 8) == 0
    assert b"workspace" in c_search.lib.gplc_nb_status_text(2)


def test_c_symbols_and_fmu_flags(c_search, tmp_path):
    """Every exported symbol is gplc_nb_*; the file compiles under the FMU's own flags."""
    from gplc_sym.fmu.package import compile_flags

    nm = shutil.which("nm")
    if nm is not None:
        out = subprocess.run([nm, "-D", "--defined-only", c_search.lib._name], capture_output=True, text=True).stdout
        names = {line.split()[-1] for line in out.splitlines() if line.split()[1:2] and line.split()[1] in "TDBR"}
        assert names and all(name.startswith("gplc_nb_") for name in names - {"_init", "_fini"}), names
    result = subprocess.run(["cc", *compile_flags(), "-c", str(nb.C_SOURCE), "-o", str(tmp_path / "n.o")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "neighbours.h"
int main(void) {
    int n, k, overlap, a, j;
    double s, h;
    if (scanf("%d %d %d %la %la", &n, &k, &overlap, &s, &h) != 5) return 2;
    double *p = malloc(sizeof(double) * 2 * (n ? n : 1)), *r = malloc(sizeof(double) * 2 * (n ? n : 1));
    for (a = 0; a < 2 * n; a++) if (scanf("%la %la", &p[a], &r[a]) != 2) return 2;
    size_t bytes = gplc_nb_workspace_size(n, k);
    void *work = malloc(bytes);
    int *index = malloc(sizeof(int) * ((size_t)n * k + 1)), *count = malloc(sizeof(int) * (n + 1));
    int *dropped = malloc(sizeof(int) * (n + 1));
    long long total;
    int status = gplc_nb_search(n, p, r, overlap, k, s, h, work, bytes, index, count, dropped, &total);
    printf("%d %lld\n", status, total);
    for (a = 0; a < n; a++) {
        printf("%d %d", count[a], dropped[a]);
        for (j = 0; j < k; j++) printf(" %d", index[a * k + j]);
        printf("\n");
    }
    free(p); free(r); free(work); free(index); free(count); free(dropped);
    return 0;
}
"""


def test_c_under_sanitizers(tmp_path):
    """The C, built with AddressSanitizer and UBSan and a workspace of exactly the size asked
    for, on a few hard cases: no invalid access, no undefined behaviour, the brute force's result."""
    (tmp_path / "driver.c").write_text(DRIVER)
    exe = tmp_path / "driver"
    build = subprocess.run(["cc", "-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                            "-ffp-contract=off", "-I", str(nb.C_SOURCE.parent), str(tmp_path / "driver.c"),
                            str(nb.C_SOURCE), "-o", str(exe)], capture_output=True, text=True)
    if build.returncode != 0:
        pytest.skip(f"no sanitizers here: {build.stderr[-300:]}")
    rng = np.random.default_rng(29)
    lattice = np.c_[np.meshgrid(np.arange(12), np.arange(12))[0].ravel(), np.meshgrid(np.arange(12), np.arange(12))[1].ravel()] * 0.5
    cases = [(rng.uniform(0, 30, (300, 2)), 8, 0, np.inf, 0.0), (np.zeros((50, 2)), 60, 1, np.inf, 0.0),
             (lattice, 5, 1, 1.0, 0.5), (np.r_[rng.uniform(0, 5, (80, 2)), [[1e6, 1e6]]], 3, 0, np.inf, 0.1),
             (np.zeros((1, 2)), 4, 0, 2.0, 0.0), (rng.uniform(0, 3, (40, 2)), 0, 1, np.inf, 0.0)]
    for p, k, overlap, s, h in cases:
        n = len(p)
        r = rng.uniform(0, 0.6, (n, 2))
        text = f"{n} {k} {overlap} {float(s).hex()} {float(h).hex()}\n" + "\n".join(
            f"{x.hex()} {y.hex()}" for x, y in zip(p.ravel(), r.ravel()))
        run = subprocess.run([str(exe)], input=text, capture_output=True, text=True, timeout=60)
        assert run.returncode == 0, run.stderr[-2000:]
        lines = run.stdout.split("\n")
        status, total = map(int, lines[0].split())
        rows = np.array([list(map(int, line.split())) for line in lines[1:1 + n]]).reshape(n, k + 2)
        ref = nb.brute_force(p, r, k, None if s == np.inf else s, overlap=nb.OVERLAPS[overlap])
        assert status == 0 and total == ref.dropped_count
        np.testing.assert_array_equal(rows[:, 0], ref.count)
        np.testing.assert_array_equal(rows[:, 1], ref.dropped)
        np.testing.assert_array_equal(rows[:, 2:], ref.index)


NASTY = st.sampled_from([0.0, 0.1, 0.2, 0.3, 0.7, 1.0, 1.5, 2.0, 3.0, -0.1, -1.0, 1e-9, 2.0 ** -30, 0.30000000000000004,
                         np.nextafter(1.0, 0), np.nextafter(1.0, 2), 1e4 + 0.1, 1e4 + 0.2])


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz(c_search, data):
    """Small crowds on a handful of awkward coordinates (ties, near-ties, far outliers)."""
    n = data.draw(st.integers(1, 30))
    p = np.array(data.draw(st.lists(st.tuples(NASTY, NASTY), min_size=n, max_size=n)), float)
    r = np.array(data.draw(st.lists(st.tuples(NASTY, NASTY), min_size=n, max_size=n)), float)
    r = np.abs(r) % 2.0
    k = data.draw(st.sampled_from([0, 1, 2, 8, n - 1, n + 2]))
    s = data.draw(st.sampled_from([None, 0.0, 0.1, 1.0, 1.5, np.sqrt(2.0), 1e4]))
    overlap = data.draw(st.sampled_from(nb.OVERLAPS))
    h = data.draw(st.sampled_from([None, 0.1, 0.3, 1.0, 1e-3, 1e5]))
    check(c_search, p, r, k, s, overlap, (h,))
