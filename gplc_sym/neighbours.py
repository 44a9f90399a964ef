"""The neighbour search of the decentralized formulations (SPEC 7), O(N) for bounded density.

Phase one of DESIGN's "two phases per evaluation, as in RVO2": for every agent a, its
candidates are the other agents b with d2(a, b) <= s * s (s the sensing radius; every b when
it is unlimited), d2 = dx * dx + dy * dy with (dx, dy) = p_a - p_b in double, as the symbolic
law computes it (`DecentralizedController._choice`). They are ordered by (d2, b); the first K
are a's neighbours, and the overlapping candidates not taken are a's dropped ones (SPEC 7's
`dropped_count` is their sum). Overlap (`overlap=`): "norm", circles of radius r_x,
d2 < (r_a^x + r_b^x)^2; "component", rectangles, |dx| < r_a^x + r_b^x and |dy| < r_a^y + r_b^y.

Three implementations with identical results, index for index:
- `search`: numpy, vectorized over agents (a uniform grid, agents sorted by cell, rings of
  cells scanned for every unfinished agent at once);
- `CSearch`: ctypes over gplc_sym/fmu/neighbours.c, the same algorithm in C99 for the FMU
  runtime (`build_library` compiles it);
- `brute_force`: the reference, every pair sorted by (d2, b).

The algorithm and why it is exact are described in gplc_sym/fmu/neighbours.c. In short:
agent a scans square rings of cells around its own until a lower bound L on the computed d2
of every unseen agent (from a's position in its cell, with a margin covering every rounding)
proves that none can enter its list (L > its K-th d2, or L > s * s) or overlap it; the list
keeps the K smallest (d2, b) by exact comparisons, so the cell size changes the time, never
the result.
"""

from __future__ import annotations

import ctypes
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

Overlap = Literal["norm", "component"]
OVERLAPS = ("norm", "component")

C_SOURCE = Path(__file__).resolve().parent / "fmu" / "neighbours.c"
C_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off",
           "-Wall", "-Wextra", "-Wpedantic", "-Werror")
"""The FMU's flags (gplc_sym/fmu/package.py) minus -fvisibility=hidden, so ctypes sees the API."""

# The constants of neighbours.c / neighbours.h.
SAFE = 1.0 + 2.0 ** -16
MARGIN = 2.0 ** -9
SHRINK = 1.0 - 2.0 ** -40
AXIS_CELLS = 2.0 ** -40
MIN_SIZE = 1e-250
MAX_SIZE = 1e300
OCCUPANCY = 2
SLOTS_PER_AGENT = 8
DOUBLINGS = 8
CHUNK = 1 << 21
"""Candidate pairs per vectorized batch: bounds the memory of a dense crowd."""


@dataclass(frozen=True)
class Neighbours:
    """Per agent a: `index[a, :count[a]]` its neighbours in order, then -1; `dropped[a]` its
    overlapping candidates not taken."""

    index: np.ndarray    # (N, K) int64
    count: np.ndarray    # (N,) int64
    dropped: np.ndarray  # (N,) int64

    @property
    def dropped_count(self) -> int:
        """SPEC 7's dropped_count: the sum over agents."""
        return int(self.dropped.sum())


def _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap):
    """Checked (p (N, 2), r (N, 2), K, s2, s or inf, overlap)."""
    p = np.array(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"positions must have shape (N, 2), got {p.shape}")
    r = np.array(half_sizes, dtype=np.float64)
    if r.ndim == 1:
        r = np.stack([r, r], axis=1)
    if r.shape != p.shape:
        raise ValueError(f"half_sizes must have shape (N,) or {p.shape}, got {r.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions must be finite")
    if not (np.all(np.isfinite(r)) and np.all(r >= 0)):
        raise ValueError("half_sizes must be finite and >= 0")
    with np.errstate(over="ignore"):
        spread = np.ptp(p, axis=0) if len(p) else np.zeros(2)
    if not np.all(np.isfinite(spread)):
        raise ValueError("positions too far apart: their differences overflow")
    k = int(max_neighbours)
    if k != max_neighbours or k < 0:
        raise ValueError(f"max_neighbours must be an integer >= 0, got {max_neighbours!r}")
    s = np.inf if sensing_radius is None else float(sensing_radius)
    if not s >= 0:
        raise ValueError(f"sensing_radius must be >= 0 or None (unlimited), got {sensing_radius!r}")
    if overlap not in OVERLAPS:
        raise ValueError(f"overlap must be one of {OVERLAPS}, got {overlap!r}")
    s2 = s * s if np.isfinite(s) else np.inf
    return np.ascontiguousarray(p), np.ascontiguousarray(r), k, s2, s, overlap


def _overlaps(overlap, dx, dy, d2, rax, ray, rbx, rby):
    if overlap == "norm":
        t = rax + rbx
        return d2 < t * t
    return (np.abs(dx) < rax + rbx) & (np.abs(dy) < ray + rby)


def brute_force(positions, half_sizes, max_neighbours: int, sensing_radius: float | None = None, *,
                overlap: Overlap = "norm") -> Neighbours:
    """The reference: for every agent, every other one sorted by (d2, index). O(N^2 log N)."""
    p, r, k, s2, _, overlap = _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap)
    n = len(p)
    index = np.full((n, k), -1, np.int64)
    count = np.zeros(n, np.int64)
    dropped = np.zeros(n, np.int64)
    others = np.arange(n)
    for a in range(n):
        dx = p[a, 0] - p[:, 0]
        dy = p[a, 1] - p[:, 1]
        d2 = dx * dx + dy * dy
        candidate = (others != a) & (d2 <= s2)
        b = others[candidate]
        ranked = b[np.lexsort((b, d2[b]))]
        taken = ranked[:k]
        index[a, :len(taken)] = taken
        count[a] = len(taken)
        overlapping = _overlaps(overlap, dx, dy, d2, r[a, 0], r[a, 1], r[:, 0], r[:, 1])
        dropped[a] = int(overlapping[b].sum()) - int(overlapping[taken].sum())
    return Neighbours(index, count, dropped)


def _set_size(h: float, span: float) -> float:
    """neighbours.c's gplc_nb_set_size: h within [span 2^-40, MAX_SIZE] and >= MIN_SIZE."""
    return min(max(h, span * AXIS_CELLS, MIN_SIZE), MAX_SIZE)


def _cells(p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(tx, ty, cx, cy): positions in cells from the lower-left corner, and their cells."""
    inv = 1.0 / h
    tx = (p[:, 0] - p[:, 0].min()) * inv
    ty = (p[:, 1] - p[:, 1].min()) * inv
    return tx, ty, tx.astype(np.int64), ty.astype(np.int64)


def _auto_size(p: np.ndarray, r: np.ndarray, overlap: str, k: int, s: float) -> float:
    """gplc_nb_auto_size: the overlap scale 2 max r, doubled while the occupied cells hold fewer
    than max(OCCUPANCY, k / SLOTS_PER_AGENT) agents on average (at most DOUBLINGS times), capped
    by the sensing radius."""
    n = len(p)
    if n == 0:
        return 1.0
    span = float(max(np.ptp(p[:, 0]), np.ptp(p[:, 1])))
    rmax = float(r[:, 0].max() if overlap == "norm" else r.max())
    if rmax > 0:
        base = 2.0 * rmax
    elif span > 0:
        q = 1.0
        while q * q < n:
            q *= 2.0
        base = span / q
    else:
        base = 1.0
    cap = s * SAFE if 0 < s < np.inf else np.inf
    target = max(OCCUPANCY * SLOTS_PER_AGENT, k)
    h = min(base * SAFE, cap)
    for _ in range(DOUBLINGS):
        g = _set_size(h, span)
        if not g < cap:
            break
        _, _, cx, cy = _cells(p, g)
        cells = len(np.unique(_Ranks(cx, cy).key(cx, cy)))
        if cells <= 1 or n * SLOTS_PER_AGENT >= target * cells:
            break
        h = min(2.0 * g, cap)
    return _set_size(h, span)


def cell_size(positions, half_sizes, max_neighbours: int, sensing_radius: float | None = None, *,
              overlap: Overlap = "norm") -> float:
    """The cell size `search` (and gplc_nb_search) chooses when not given one."""
    p, r, k, _, s, overlap = _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap)
    return _auto_size(p, r, overlap, k, s)


def _gap(t: np.ndarray, c: np.ndarray, R: int, cells: int, h: float) -> np.ndarray:
    """gplc_nb_gap: a lower bound of |d| along one axis for every agent outside the square of
    half-width R (in that axis) around cell c; +inf where the grid has no cell there."""
    left = np.where(c - R > 0, t - (c - R).astype(np.float64), np.inf)
    right = np.where(c + R + 1 <= cells - 1, (c + R + 1).astype(np.float64) - t, np.inf)
    gap = np.minimum(left, right)
    with np.errstate(invalid="ignore"):
        bound = np.where(gap - MARGIN > 0, (gap - MARGIN) * h * SHRINK, 0.0)
    return np.where(gap == np.inf, np.inf, bound)


class _Ranks:
    """Cells (cx, cy), up to 2^40 per axis, keyed by the ranks of their column and row among the
    occupied ones: a key below n^2 that sorts as (cx, cy) does, where cx * gy + cy would
    overflow int64."""

    def __init__(self, cx: np.ndarray, cy: np.ndarray):
        self.ux, self.uy = np.unique(cx), np.unique(cy)

    def key(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The key of cells whose column and row are occupied (see `occupied`)."""
        return np.searchsorted(self.ux, x) * len(self.uy) + np.searchsorted(self.uy, y)

    def occupied(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cells whose column and row hold some agent (only they can hold one)."""
        rx = np.minimum(np.searchsorted(self.ux, x), len(self.ux) - 1)
        ry = np.minimum(np.searchsorted(self.uy, y), len(self.uy) - 1)
        return (self.ux[rx] == x) & (self.uy[ry] == y)


def _ring(R: int) -> tuple[np.ndarray, np.ndarray]:
    """The cell offsets at Chebyshev distance R."""
    if R == 0:
        return np.zeros(1, np.int64), np.zeros(1, np.int64)
    side = np.arange(-R, R + 1, dtype=np.int64)
    inner = np.arange(-R + 1, R, dtype=np.int64)
    ox = np.concatenate([side, side, np.full(len(inner), -R), np.full(len(inner), R)])
    oy = np.concatenate([np.full(len(side), -R), np.full(len(side), R), inner, inner])
    return ox, oy


class _Search:
    """The state of one numpy search: the grid, the agents' lists, their overlap counts."""

    def __init__(self, p, r, k, s2, overlap, h):
        self.p, self.r, self.k, self.s2, self.overlap = p, r, k, s2, overlap
        n = self.n = len(p)
        self.h = h
        self.tx, self.ty, self.cx, self.cy = _cells(p, h)
        self.gx, self.gy = int(self.cx.max()) + 1, int(self.cy.max()) + 1
        self.ranks = _Ranks(self.cx, self.cy)
        key = self.ranks.key(self.cx, self.cy)
        self.order = np.argsort(key, kind="stable")
        self.sorted_key = key[self.order]
        self.index = np.full((n, k), -1, np.int64)
        self.d2 = np.full((n, k), np.inf)
        self.count = np.zeros(n, np.int64)
        self.seen = np.zeros(n, np.int64)
        rmax_x, rmax_y = r[:, 0].max(), r[:, 1].max()
        self.reach_x = r[:, 0] + rmax_x
        self.reach_y = r[:, 1] + rmax_y
        self.reach_n = self.reach_x * self.reach_x

    def offer(self, a: np.ndarray, b: np.ndarray) -> None:
        """Offer candidate pairs (a, b), contiguous by a, to the lists."""
        p = self.p
        keep = a != b
        a, b = a[keep], b[keep]
        dx = p[a, 0] - p[b, 0]
        dy = p[a, 1] - p[b, 1]
        d2 = dx * dx + dy * dy
        within = d2 <= self.s2
        a, b, dx, dy, d2 = a[within], b[within], dx[within], dy[within], d2[within]
        if not len(a):
            return
        r = self.r
        overlapping = _overlaps(self.overlap, dx, dy, d2, r[a, 0], r[a, 1], r[b, 0], r[b, 1])
        self.seen += np.bincount(a[overlapping], minlength=self.n)
        k = self.k
        if k == 0:
            return
        # Only what beats a full list's last entry can enter it.
        last_d2, last_b = self.d2[a, k - 1], self.index[a, k - 1]
        enters = (self.count[a] < k) | (d2 < last_d2) | ((d2 == last_d2) & (b < last_b))
        a, b, d2 = a[enters], b[enters], d2[enters]
        if len(a):
            self._merge(a, b, d2)

    def _merge(self, a: np.ndarray, b: np.ndarray, d2: np.ndarray) -> None:
        """Merge the pairs (contiguous by a) into the lists: per agent, its list and its new
        pairs in one row, rows of similar length padded to a common width (d2 = inf, b = n:
        after every real entry) and sorted by (d2, b) along the row; the first K stay."""
        k, n = self.k, self.n
        first = np.flatnonzero(np.r_[True, a[1:] != a[:-1]])
        fresh = np.diff(np.r_[first, len(a)])
        rows = a[first]
        assert np.all(rows[1:] > rows[:-1]), "pairs must come grouped by agent"
        group = np.repeat(np.arange(len(rows)), fresh)
        column = np.arange(len(a)) - first[group] + self.count[rows][group]
        length = self.count[rows] + fresh
        bucket = np.ceil(np.log2(length)).astype(np.int64)
        for level in np.unique(bucket):
            chosen = np.flatnonzero(bucket == level)
            width = int(length[chosen].max())
            local = np.full(len(rows), -1)
            local[chosen] = np.arange(len(chosen))
            D = np.full((len(chosen), max(width, k)), np.inf)
            B = np.full((len(chosen), max(width, k)), n, np.int64)
            listed = self.index[rows[chosen]]
            D[:, :k] = self.d2[rows[chosen]]
            B[:, :k] = np.where(listed >= 0, listed, n)
            mine = local[group] >= 0
            D[local[group[mine]], column[mine]] = d2[mine]
            B[local[group[mine]], column[mine]] = b[mine]
            o = np.lexsort((B, D), axis=-1)[:, :k]
            top_b = np.take_along_axis(B, o, axis=-1)
            self.index[rows[chosen]] = np.where(top_b < n, top_b, -1)
            self.d2[rows[chosen]] = np.take_along_axis(D, o, axis=-1)
            self.count[rows[chosen]] = np.minimum(length[chosen], k)

    def ring(self, agents: np.ndarray, R: int) -> None:
        """Offer every agent in ring R around each of `agents` to its list."""
        ox, oy = _ring(R)
        m = len(ox)
        for chunk in self._chunks(agents, m):
            a = np.repeat(chunk, m)
            x = self.cx[a] + np.tile(ox, len(chunk))
            y = self.cy[a] + np.tile(oy, len(chunk))
            occupied = self.ranks.occupied(x, y)
            a, key = a[occupied], self.ranks.key(x[occupied], y[occupied])
            lo = np.searchsorted(self.sorted_key, key, "left")
            hi = np.searchsorted(self.sorted_key, key, "right")
            lengths = hi - lo
            total = int(lengths.sum())
            if total > CHUNK and len(chunk) > 1:
                half = len(chunk) // 2
                self.ring(chunk[:half], R)
                self.ring(chunk[half:], R)
                continue
            at = np.repeat(lo - np.r_[0, np.cumsum(lengths)[:-1]], lengths) + np.arange(total)
            self.offer(np.repeat(a, lengths), self.order[at])

    def _chunks(self, agents: np.ndarray, cells: int):
        step = max(1, CHUNK // (4 * cells))
        for i in range(0, len(agents), step):
            yield agents[i:i + step]

    def outside(self, agents: np.ndarray, R: int) -> None:
        """Offer every agent outside the square of half-width R around each of `agents`."""
        n = self.n
        step = max(1, CHUNK // n)
        every = np.arange(n)
        for i in range(0, len(agents), step):
            chunk = agents[i:i + step]
            far = ((np.abs(self.cx[None, :] - self.cx[chunk, None]) > R)
                   | (np.abs(self.cy[None, :] - self.cy[chunk, None]) > R))
            rows, cols = np.nonzero(far)
            self.offer(chunk[rows], every[cols])

    def finished(self, agents: np.ndarray, R: int) -> np.ndarray:
        """Which of `agents` no unseen agent can enter or overlap after ring R (neighbours.c)."""
        h = self.h
        bx = _gap(self.tx[agents], self.cx[agents], R, self.gx, h)
        by = _gap(self.ty[agents], self.cy[agents], R, self.gy, h)
        covered = (bx == np.inf) & (by == np.inf)
        b = np.minimum(bx, by)
        L = b * b
        beyond = L > self.s2
        if self.k == 0:
            listed = np.ones(len(agents), bool)
        else:
            listed = (self.count[agents] == self.k) & (L > self.d2[agents, self.k - 1])
        listed |= beyond
        if self.overlap == "norm":
            clear = L >= self.reach_n[agents]
        else:
            clear = (bx >= self.reach_x[agents]) & (by >= self.reach_y[agents])
        return covered | (listed & (clear | beyond))

    def run(self) -> Neighbours:
        active = np.arange(self.n)
        R = 0
        while len(active):
            if R > 0 and (2 * R + 1) ** 2 > self.n + 8:
                self.outside(active, R - 1)
                break
            self.ring(active, R)
            active = active[~self.finished(active, R)]
            R += 1
        taken = self.index >= 0
        a = np.broadcast_to(np.arange(self.n)[:, None], taken.shape)[taken]
        b = self.index[taken]
        p, r = self.p, self.r
        dx = p[a, 0] - p[b, 0]
        dy = p[a, 1] - p[b, 1]
        overlapping = _overlaps(self.overlap, dx, dy, dx * dx + dy * dy, r[a, 0], r[a, 1], r[b, 0], r[b, 1])
        dropped = self.seen - np.bincount(a[overlapping], minlength=self.n)
        return Neighbours(self.index, self.count, dropped)


def search(positions, half_sizes, max_neighbours: int, sensing_radius: float | None = None, *,
           overlap: Overlap = "norm", cell_size: float | None = None) -> Neighbours:
    """Every agent's first `max_neighbours` candidates by (d2, index), as (N, K) indices padded
    with -1, their counts and the dropped overlapping candidates (module docstring).

    positions (N, 2); half_sizes (N, 2) or (N,) (a circle's radius); sensing_radius None for
    unlimited; cell_size None for `cell_size()`'s choice (the result never depends on it)."""
    p, r, k, s2, s, overlap = _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap)
    n = len(p)
    if n == 0:
        empty = np.zeros(0, np.int64)
        return Neighbours(np.zeros((0, k), np.int64), empty, empty.copy())
    if cell_size is None:
        h = _auto_size(p, r, overlap, k, s)
    else:
        if not cell_size > 0:
            raise ValueError(f"cell_size must be > 0, got {cell_size!r}")
        h = _set_size(float(cell_size), float(max(np.ptp(p[:, 0]), np.ptp(p[:, 1]))))
    return _Search(p, r, k, s2, overlap, h).run()


def build_library(out_dir, *, cc: str = "cc") -> Path:
    """Compile neighbours.c into `out_dir`/libgplc_nb.so (the FMU's warnings as errors)."""
    out = Path(out_dir) / "libgplc_nb.so"
    result = subprocess.run([cc, *C_FLAGS, str(C_SOURCE), "-o", str(out)], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"building {out.name} with {cc!r} failed:\n{result.stderr}")
    return out


class CSearch:
    """gplc_nb_search through ctypes, with the signature of `search`. The workspace grows to
    the largest (N, K) seen, then is reused."""

    def __init__(self, library) -> None:
        lib = self.lib = ctypes.CDLL(str(library))
        double_p, int_p = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        lib.gplc_nb_workspace_size.argtypes = [ctypes.c_int, ctypes.c_int]
        lib.gplc_nb_workspace_size.restype = ctypes.c_size_t
        lib.gplc_nb_search.argtypes = [ctypes.c_int, double_p, double_p, ctypes.c_int, ctypes.c_int,
                                       ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_size_t,
                                       int_p, int_p, int_p, ctypes.POINTER(ctypes.c_longlong)]
        lib.gplc_nb_search.restype = ctypes.c_int
        lib.gplc_nb_cell_size.argtypes = [ctypes.c_int, double_p, double_p, ctypes.c_int, ctypes.c_int, ctypes.c_double,
                                          ctypes.c_void_p, ctypes.c_size_t, double_p]
        lib.gplc_nb_cell_size.restype = ctypes.c_int
        lib.gplc_nb_select.argtypes = [ctypes.c_int, double_p, double_p, ctypes.c_int, ctypes.c_int, ctypes.c_double,
                                       ctypes.c_int, int_p, ctypes.c_int, double_p, int_p, int_p, int_p]
        lib.gplc_nb_select.restype = ctypes.c_int
        lib.gplc_nb_status_text.argtypes = [ctypes.c_int]
        lib.gplc_nb_status_text.restype = ctypes.c_char_p
        self._work = ctypes.create_string_buffer(0)

    def _workspace(self, n: int, k: int):
        size = self.lib.gplc_nb_workspace_size(n, k)
        if ctypes.sizeof(self._work) < size:
            self._work = ctypes.create_string_buffer(size)
        return self._work

    def _check(self, status: int) -> None:
        if status != 0:
            raise ValueError(f"gplc_nb: {self.lib.gplc_nb_status_text(status).decode()}")

    @staticmethod
    def _arrays(p, r):
        return (p.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), r.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))

    def search(self, positions, half_sizes, max_neighbours: int, sensing_radius: float | None = None, *,
               overlap: Overlap = "norm", cell_size: float | None = None) -> Neighbours:
        p, r, k, _, s, overlap = _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap)
        n = len(p)
        index = np.zeros((n, k), np.intc)
        count = np.zeros(n, np.intc)
        dropped = np.zeros(n, np.intc)
        total = ctypes.c_longlong()
        work = self._workspace(n, k)
        int_p = ctypes.POINTER(ctypes.c_int)
        self._check(self.lib.gplc_nb_search(
            n, *self._arrays(p, r), OVERLAPS.index(overlap), k, s, 0.0 if cell_size is None else float(cell_size),
            work, ctypes.sizeof(work), index.ctypes.data_as(int_p), count.ctypes.data_as(int_p),
            dropped.ctypes.data_as(int_p), ctypes.byref(total)))
        assert total.value == int(dropped.sum())
        return Neighbours(index.astype(np.int64), count.astype(np.int64), dropped.astype(np.int64))

    def select(self, positions, half_sizes, max_neighbours: int, sensing_radius: float | None, agent: int,
               candidates, *, overlap: Overlap = "norm") -> tuple[np.ndarray, int, int]:
        """gplc_nb_select: agent's (row, count, dropped) from `candidates`, which must hold every
        agent within the sensing radius (the crowd driver's near lists)."""
        p, r, k, _, s, overlap = _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap)
        candidates = np.ascontiguousarray(candidates, dtype=np.intc)
        row, best = np.zeros(max(k, 1), np.intc), np.zeros(max(k, 1))
        count, dropped = ctypes.c_int(), ctypes.c_int()
        int_p = ctypes.POINTER(ctypes.c_int)
        self._check(self.lib.gplc_nb_select(
            len(p), *self._arrays(p, r), OVERLAPS.index(overlap), k, s, agent, candidates.ctypes.data_as(int_p),
            len(candidates), best.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), row.ctypes.data_as(int_p),
            ctypes.byref(count), ctypes.byref(dropped)))
        return row[:k].astype(np.int64), count.value, dropped.value

    def cell_size(self, positions, half_sizes, max_neighbours: int, sensing_radius: float | None = None, *,
                  overlap: Overlap = "norm") -> float:
        p, r, k, _, s, overlap = _inputs(positions, half_sizes, max_neighbours, sensing_radius, overlap)
        out = ctypes.c_double()
        work = self._workspace(len(p), 0)
        self._check(self.lib.gplc_nb_cell_size(len(p), *self._arrays(p, r), OVERLAPS.index(overlap), k, s,
                                               work, ctypes.sizeof(work), ctypes.byref(out)))
        return out.value
