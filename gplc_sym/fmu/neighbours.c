/*
 * neighbours.c - the neighbour search of neighbours.h: a uniform grid (cell list) over the
 * agents, hashed so that only occupied cells cost memory, and per agent a scan of square rings
 * of cells around its own with a small insertion-sorted list of the k best (d2, b).
 *
 * Grid. x0, y0 = the smallest coordinates, h the cell size, inv = 1 / h; agent b lies in cell
 * (cx, cy) = (trunc((x_b - x0) * inv), trunc((y_b - y0) * inv)), integers in [0, 2^40] since
 * h >= span * 2^-40 (a robot flung 10^11 m from a crowd of 2 m cells keeps the crowd's cells).
 * Occupied cells go to an open-addressing hash table of 2n..4n slots, keyed by the pair; a
 * counting sort lists the agents cell by cell.
 *
 * Rings. Agent a in cell (cx, cy) scans ring R = 0, 1, 2, ... (the cells at Chebyshev
 * distance R from its own, clipped to the grid). After ring R, every agent not yet seen lies
 * outside the scanned square in x or in y. With t = (x_a - x0) * inv as computed, the gap to
 * the square's left side is t - (cx - R) and to its right side cx + R + 1 - t (in cells; a
 * side with no grid beyond it has no gap to respect). Bx = (min gap - 2^-9) * h * (1 - 2^-40)
 * bounds |dx| of every x-outside agent from below, as computed (below), By likewise, and
 * L = fl(min(Bx, By)^2) bounds the computed d2 of every unseen agent from below, since
 * rounding is monotone. Agent a is finished when
 *   - its list is full and L > d2 of its k-th neighbour, or L > s * s (every unseen agent is
 *     beyond the sensing radius): no unseen agent can enter the list, ties included (strict >);
 *   - and no unseen agent can overlap it: L >= fl(fl(r_a + r_max)^2) (norm: overlap needs
 *     d2 < fl(fl(r_a + r_b)^2), which is never above it), or Bx >= fl(r_a^x + r_max^x) and
 *     By >= fl(r_a^y + r_max^y) (component: an x-outside agent has |dx| >= Bx, so its x axis
 *     does not overlap), or L > s * s;
 *   - or the square covers the grid. Then every candidate was offered to the list, which keeps
 *     the k smallest (d2, b) by exact comparisons, and every overlapping candidate was counted:
 *     the result is the brute force's. When the next square would hold more than n + 8 cells
 *     (an agent far from all others) the agent scans every agent outside the square instead,
 *     which bounds its cost by O(n).
 * Why Bx is a bound: t carries a relative error of at most 3u (u = 2^-53: a subtraction and a
 * product, with inv rounded), i.e. at most 3u 2^40 = 3 2^-13 cells, and so does each agent's
 * cell assignment near a cell boundary; the gap is rounded once more (u 2^40 = 2^-13 cells):
 * 7 2^-13 < 2^-9 cells in all. An x-outside agent is thus at least (gap - 2^-9) cells =
 * (gap - 2^-9) h away in exact arithmetic, and its computed |dx| (one more rounding) is at
 * least that times (1 - u), above Bx.
 * This assumes IEEE double arithmetic rounded to nearest with no extended precision
 * (FLT_EVAL_METHOD 0) and no contraction of dx * dx + dy * dy into a fused multiply-add.
 *
 * Agents are processed cell by cell (each agent's result is its own; the order only helps the
 * cache). Cost: O(n) to bin and sort; per agent, the cells of the rings it needs (a few for bounded
 * density: the cell size follows the density and k, see gplc_nb_auto_size) and the agents in them.
 */
#include "neighbours.h"

#include <math.h>
#include <stdint.h>

#define GPLC_NB_SAFE (1.0 + 1.0 / 65536.0)           /* 1 + 2^-16: h slightly above a scale */
#define GPLC_NB_MARGIN (1.0 / 512.0)                 /* 2^-9 cell: rounding of t and cells */
#define GPLC_NB_SHRINK (1.0 - 1.0 / 1099511627776.0) /* 1 - 2^-40: rounding of the bound */
#define GPLC_NB_AXIS_CELLS (1.0 / 1099511627776.0)   /* 2^-40: h >= span * 2^-40 */
#define GPLC_NB_MIN_SIZE 1e-250                      /* so that 1 / h stays finite */
#define GPLC_NB_MAX_SIZE 1e300                       /* so that h stays finite */
#define GPLC_NB_GOLDEN UINT64_C(0x9E3779B97F4A7C15)

typedef struct {
    uint64_t *cell_key; /* per occupied cell: cx, cy */
    double *best_d2;    /* min(k, n): d2 of the current agent's list */
    int *agent_cell;    /* n: the cell of each agent */
    int *order;         /* n: agents listed cell by cell */
    int *cell_start;    /* n + 1: cell c's agents are order[cell_start[c] .. cell_start[c + 1]) */
    int *cell_fill;     /* n: agents per cell, then the counting sort's cursor */
    int *table;         /* hash table of cell ids, -1 when empty */
    size_t table_mask;
    unsigned table_bits;
} gplc_nb_work;

typedef struct {
    double x0, y0, x1, y1;  /* bounding box of the positions */
    double h, inv;          /* cell size and its inverse */
    long long gx, gy;       /* cells per axis */
} gplc_nb_grid;

typedef struct {
    const double *position, *half_size;
    int overlap, k;
    double s2;              /* s * s, +inf when unlimited */
    gplc_nb_work w;
    gplc_nb_grid g;
    /* the current agent */
    int a, count, seen;
    double xa, ya, rax, ray;
    int *row;
} gplc_nb_state;

static size_t gplc_nb_table_size(int n, unsigned *bits)
{
    size_t size = 2;
    unsigned b = 1;
    while (size < 2 * (size_t)n) {
        size <<= 1;
        b++;
    }
    if (bits != NULL) *bits = b;
    return size;
}

static size_t gplc_nb_slots(int n, int k) { return (size_t)(k < n ? k : n); }

size_t gplc_nb_workspace_size(int n, int k)
{
    size_t nn, ints;
    if (n < 0 || k < 0) return 0;
    nn = (size_t)n;
    ints = 4 * nn + 1 + gplc_nb_table_size(n, NULL);
    return sizeof(double) + 2 * nn * sizeof(uint64_t) + gplc_nb_slots(n, k) * sizeof(double)
           + ints * sizeof(int);
}

static int gplc_nb_carve(int n, int k, void *work, size_t work_bytes, gplc_nb_work *w)
{
    unsigned char *p = (unsigned char *)work;
    size_t misaligned;
    if (work == NULL || work_bytes < gplc_nb_workspace_size(n, k)) return GPLC_NB_SMALL_WORKSPACE;
    misaligned = (size_t)((uintptr_t)p % sizeof(double));
    if (misaligned != 0) p += sizeof(double) - misaligned;
    w->cell_key = (uint64_t *)(void *)p;
    p += 2 * (size_t)n * sizeof(uint64_t);
    w->best_d2 = (double *)(void *)p;
    p += gplc_nb_slots(n, k) * sizeof(double);
    w->agent_cell = (int *)(void *)p;
    p += (size_t)n * sizeof(int);
    w->order = (int *)(void *)p;
    p += (size_t)n * sizeof(int);
    w->cell_start = (int *)(void *)p;
    p += ((size_t)n + 1) * sizeof(int);
    w->cell_fill = (int *)(void *)p;
    p += (size_t)n * sizeof(int);
    w->table = (int *)(void *)p;
    w->table_mask = gplc_nb_table_size(n, &w->table_bits) - 1;
    return GPLC_NB_OK;
}

/* Finite positions whose differences are finite, finite non-negative half sizes. */
static int gplc_nb_check(int n, const double *position, const double *half_size, int overlap,
                         gplc_nb_grid *g)
{
    int i;
    if (n < 0 || (overlap != GPLC_NB_NORM && overlap != GPLC_NB_COMPONENT)) return GPLC_NB_BAD_INPUT;
    if (n == 0) return GPLC_NB_OK;
    if (position == NULL || half_size == NULL) return GPLC_NB_BAD_INPUT;
    g->x0 = g->x1 = position[0];
    g->y0 = g->y1 = position[1];
    for (i = 0; i < n; i++) {
        double x = position[2 * i], y = position[2 * i + 1];
        double rx = half_size[2 * i], ry = half_size[2 * i + 1];
        if (!isfinite(x) || !isfinite(y)) return GPLC_NB_BAD_INPUT;
        if (!(rx >= 0.0 && isfinite(rx)) || !(ry >= 0.0 && isfinite(ry))) return GPLC_NB_BAD_INPUT;
        if (x < g->x0) g->x0 = x;
        if (x > g->x1) g->x1 = x;
        if (y < g->y0) g->y0 = y;
        if (y > g->y1) g->y1 = y;
    }
    if (!isfinite(g->x1 - g->x0) || !isfinite(g->y1 - g->y0)) return GPLC_NB_BAD_INPUT;
    return GPLC_NB_OK;
}

static long long gplc_nb_coord(double v, double v0, double inv) { return (long long)((v - v0) * inv); }

static size_t gplc_nb_hash(const gplc_nb_work *w, uint64_t cx, uint64_t cy)
{
    return (size_t)((cx * GPLC_NB_GOLDEN + cy * UINT64_C(0xC2B2AE3D27D4EB4F)) >> (64 - w->table_bits));
}

static int gplc_nb_is(const gplc_nb_work *w, int c, uint64_t cx, uint64_t cy)
{
    return w->cell_key[2 * (size_t)c] == cx && w->cell_key[2 * (size_t)c + 1] == cy;
}

/* The grid of cell size h over the bounding box g already holds; h within [MIN, MAX]. */
static void gplc_nb_set_size(gplc_nb_grid *g, double h)
{
    double floor_h = (g->x1 - g->x0 > g->y1 - g->y0 ? g->x1 - g->x0 : g->y1 - g->y0) * GPLC_NB_AXIS_CELLS;
    if (h < floor_h) h = floor_h;
    if (h < GPLC_NB_MIN_SIZE) h = GPLC_NB_MIN_SIZE;
    if (h > GPLC_NB_MAX_SIZE) h = GPLC_NB_MAX_SIZE;
    g->h = h;
    g->inv = 1.0 / h;
    g->gx = gplc_nb_coord(g->x1, g->x0, g->inv) + 1;
    g->gy = gplc_nb_coord(g->y1, g->y0, g->inv) + 1;
}

/* Bin the agents into the hash table; returns the number of occupied cells. */
static int gplc_nb_bin(int n, const double *position, const gplc_nb_grid *g, gplc_nb_work *w)
{
    int i, cells = 0;
    size_t s;
    for (s = 0; s <= w->table_mask; s++) w->table[s] = -1;
    for (i = 0; i < n; i++) {
        uint64_t cx = (uint64_t)gplc_nb_coord(position[2 * i], g->x0, g->inv);
        uint64_t cy = (uint64_t)gplc_nb_coord(position[2 * i + 1], g->y0, g->inv);
        s = gplc_nb_hash(w, cx, cy);
        while (w->table[s] >= 0 && !gplc_nb_is(w, w->table[s], cx, cy)) s = (s + 1) & w->table_mask;
        if (w->table[s] < 0) {
            w->table[s] = cells;
            w->cell_key[2 * (size_t)cells] = cx;
            w->cell_key[2 * (size_t)cells + 1] = cy;
            w->cell_fill[cells] = 0;
            cells++;
        }
        w->agent_cell[i] = w->table[s];
        w->cell_fill[w->table[s]]++;
    }
    return cells;
}

/* Counting sort of the agents by cell (by index within a cell). */
static void gplc_nb_sort(int n, int cells, gplc_nb_work *w)
{
    int c, i;
    w->cell_start[0] = 0;
    for (c = 0; c < cells; c++) {
        w->cell_start[c + 1] = w->cell_start[c] + w->cell_fill[c];
        w->cell_fill[c] = w->cell_start[c];
    }
    for (i = 0; i < n; i++) w->order[w->cell_fill[w->agent_cell[i]]++] = i;
}

static int gplc_nb_find(const gplc_nb_work *w, long long cx, long long cy)
{
    size_t s = gplc_nb_hash(w, (uint64_t)cx, (uint64_t)cy);
    while (w->table[s] >= 0) {
        if (gplc_nb_is(w, w->table[s], (uint64_t)cx, (uint64_t)cy)) return w->table[s];
        s = (s + 1) & w->table_mask;
    }
    return -1;
}

static double gplc_nb_max_half(int n, const double *half_size, int axis)
{
    int i;
    double m = 0.0;
    for (i = 0; i < n; i++)
        if (half_size[2 * i + axis] > m) m = half_size[2 * i + axis];
    return m;
}

/* The automatic cell size (the grid's bounding box must be set). Only the time depends on it.
   The overlap scale D = 2 max r bounds the density of agents whose buffers do not overlap
   (about one per cell of side D) and makes ring 1 reach every overlap; doubling it while the
   occupied cells hold few agents adapts to sparse crowds (a circle of robots: points on a
   line), with more agents per cell for more slots; the sensing radius caps it (ring 1 then
   covers the sensing disc). The bounding box would mislead: a circle of N robots spans
   O(N) x O(N) with only O(N) of it occupied. */
static double gplc_nb_auto_size(int n, const double *position, const double *half_size, int overlap,
                                int k, double sensing_radius, gplc_nb_grid *g, gplc_nb_work *w)
{
    double span = g->x1 - g->x0 > g->y1 - g->y0 ? g->x1 - g->x0 : g->y1 - g->y0;
    double rmax = gplc_nb_max_half(n, half_size, 0), base, cap, h;
    long long target = (long long)GPLC_NB_OCCUPANCY * GPLC_NB_SLOTS_PER_AGENT; /* x SLOTS_PER_AGENT */
    int j;
    if (k > target) target = k;
    if (overlap == GPLC_NB_COMPONENT && gplc_nb_max_half(n, half_size, 1) > rmax)
        rmax = gplc_nb_max_half(n, half_size, 1);
    if (rmax > 0.0) {
        base = 2.0 * rmax;
    } else if (span > 0.0) {
        double q = 1.0;
        while (q * q < (double)n) q *= 2.0;
        base = span / q;
    } else {
        base = 1.0;
    }
    cap = (sensing_radius > 0.0 && sensing_radius < HUGE_VAL) ? sensing_radius * GPLC_NB_SAFE : HUGE_VAL;
    h = base * GPLC_NB_SAFE;
    if (h > cap) h = cap;
    for (j = 0; j < GPLC_NB_DOUBLINGS; j++) {
        int cells;
        gplc_nb_set_size(g, h);
        if (!(g->h < cap)) break;
        cells = gplc_nb_bin(n, position, g, w);
        if (cells <= 1 || (long long)n * GPLC_NB_SLOTS_PER_AGENT >= target * cells) break;
        h = 2.0 * g->h;
        if (h > cap) h = cap;
    }
    gplc_nb_set_size(g, h);
    return g->h;
}

static int gplc_nb_overlaps(const gplc_nb_state *st, int b, double dx, double dy, double d2)
{
    if (st->overlap == GPLC_NB_NORM) {
        double r = st->rax + st->half_size[2 * b];
        return d2 < r * r;
    }
    return (dx < 0.0 ? -dx : dx) < st->rax + st->half_size[2 * b]
           && (dy < 0.0 ? -dy : dy) < st->ray + st->half_size[2 * b + 1];
}

/* Offer agent b to the current agent's list. */
static void gplc_nb_consider(gplc_nb_state *st, int b)
{
    double dx, dy, d2;
    int j, k = st->k, *row = st->row;
    double *bd2 = st->w.best_d2;
    if (b == st->a) return;
    dx = st->xa - st->position[2 * b];
    dy = st->ya - st->position[2 * b + 1];
    d2 = dx * dx + dy * dy;
    if (!(d2 <= st->s2)) return;
    if (gplc_nb_overlaps(st, b, dx, dy, d2)) st->seen++;
    j = st->count;
    if (j == k) {
        if (k == 0 || !(d2 < bd2[k - 1] || (d2 == bd2[k - 1] && b < row[k - 1]))) return;
        j = k - 1;
    } else {
        st->count++;
    }
    while (j > 0 && (d2 < bd2[j - 1] || (d2 == bd2[j - 1] && b < row[j - 1]))) {
        bd2[j] = bd2[j - 1];
        row[j] = row[j - 1];
        j--;
    }
    bd2[j] = d2;
    row[j] = b;
}

/* s * s, +inf for an unlimited sensing radius. */
static double gplc_nb_s2(double sensing_radius)
{
    return (sensing_radius >= 0.0 && sensing_radius < HUGE_VAL) ? sensing_radius * sensing_radius : HUGE_VAL;
}

/* Start agent a's list, written to row (k ints). */
static void gplc_nb_begin(gplc_nb_state *st, int a, int *row)
{
    st->a = a;
    st->count = 0;
    st->seen = 0;
    st->xa = st->position[2 * a];
    st->ya = st->position[2 * a + 1];
    st->rax = st->half_size[2 * a];
    st->ray = st->half_size[2 * a + 1];
    st->row = row;
}

/* Close agent a's list once every candidate was offered: pad the row with -1, write its count
   and (when asked) its dropped count; returns the dropped count. */
static int gplc_nb_finish(gplc_nb_state *st, int *count, int *dropped)
{
    int j, taken_overlapping = 0;
    for (j = 0; j < st->count; j++) {
        int b = st->row[j];
        double dx = st->xa - st->position[2 * b], dy = st->ya - st->position[2 * b + 1];
        taken_overlapping += gplc_nb_overlaps(st, b, dx, dy, dx * dx + dy * dy);
    }
    for (j = st->count; j < st->k; j++) st->row[j] = -1;
    *count = st->count;
    if (dropped != NULL) *dropped = st->seen - taken_overlapping;
    return st->seen - taken_overlapping;
}

static void gplc_nb_cell(gplc_nb_state *st, long long cx, long long cy)
{
    int c = gplc_nb_find(&st->w, cx, cy), i;
    if (c < 0) return;
    for (i = st->w.cell_start[c]; i < st->w.cell_start[c + 1]; i++) gplc_nb_consider(st, st->w.order[i]);
}

/* The cells at Chebyshev distance R from (cx, cy), clipped to the grid. */
static void gplc_nb_ring(gplc_nb_state *st, long long cx, long long cy, long long R)
{
    long long lo, hi, i;
    if (R == 0) {
        gplc_nb_cell(st, cx, cy);
        return;
    }
    lo = cx - R > 0 ? cx - R : 0;
    hi = cx + R < st->g.gx - 1 ? cx + R : st->g.gx - 1;
    if (cy - R >= 0)
        for (i = lo; i <= hi; i++) gplc_nb_cell(st, i, cy - R);
    if (cy + R <= st->g.gy - 1)
        for (i = lo; i <= hi; i++) gplc_nb_cell(st, i, cy + R);
    lo = cy - R + 1 > 0 ? cy - R + 1 : 0;
    hi = cy + R - 1 < st->g.gy - 1 ? cy + R - 1 : st->g.gy - 1;
    if (cx - R >= 0)
        for (i = lo; i <= hi; i++) gplc_nb_cell(st, cx - R, i);
    if (cx + R <= st->g.gx - 1)
        for (i = lo; i <= hi; i++) gplc_nb_cell(st, cx + R, i);
}

/* Every agent outside the square of half-width R around (cx, cy). */
static void gplc_nb_outside(gplc_nb_state *st, int n, long long cx, long long cy, long long R)
{
    int b;
    for (b = 0; b < n; b++) {
        const uint64_t *key = st->w.cell_key + 2 * (size_t)st->w.agent_cell[b];
        long long bx = (long long)key[0], by = (long long)key[1];
        if (bx < cx - R || bx > cx + R || by < cy - R || by > cy + R) gplc_nb_consider(st, b);
    }
}

/* Lower bound of the computed |d| along one axis of every agent outside the square of
   half-width R along that axis; +inf when the grid has no cell there. */
static double gplc_nb_gap(double t, long long c, long long R, long long cells, double h)
{
    double gap = HUGE_VAL;
    if (c - R > 0) gap = t - (double)(c - R);
    if (c + R + 1 <= cells - 1 && (double)(c + R + 1) - t < gap) gap = (double)(c + R + 1) - t;
    if (gap == HUGE_VAL) return HUGE_VAL;
    gap -= GPLC_NB_MARGIN;
    return gap > 0.0 ? gap * h * GPLC_NB_SHRINK : 0.0;
}

int gplc_nb_search(int n, const double *position, const double *half_size, int overlap, int k,
                   double sensing_radius, double cell_size, void *work, size_t work_bytes,
                   int *neighbour, int *count, int *dropped, long long *dropped_total)
{
    gplc_nb_state st;
    long long total = 0;
    double rmax_x, rmax_y, reach_n;
    int status, cells, i;

    if (k < 0 || sensing_radius != sensing_radius || cell_size != cell_size) return GPLC_NB_BAD_INPUT;
    status = gplc_nb_check(n, position, half_size, overlap, &st.g);
    if (status != GPLC_NB_OK) return status;
    if (n == 0) {
        if (dropped_total != NULL) *dropped_total = 0;
        return GPLC_NB_OK;
    }
    if ((k > 0 && neighbour == NULL) || count == NULL) return GPLC_NB_BAD_INPUT;
    status = gplc_nb_carve(n, k, work, work_bytes, &st.w);
    if (status != GPLC_NB_OK) return status;

    if (cell_size > 0.0)
        gplc_nb_set_size(&st.g, cell_size);
    else
        gplc_nb_auto_size(n, position, half_size, overlap, k, sensing_radius, &st.g, &st.w);
    cells = gplc_nb_bin(n, position, &st.g, &st.w);
    gplc_nb_sort(n, cells, &st.w);

    st.position = position;
    st.half_size = half_size;
    st.overlap = overlap;
    st.k = k;
    st.s2 = gplc_nb_s2(sensing_radius);
    rmax_x = gplc_nb_max_half(n, half_size, 0);
    rmax_y = gplc_nb_max_half(n, half_size, 1);

    for (i = 0; i < n; i++) { /* cell by cell: neighbouring agents share cells in cache */
        int a = st.w.order[i];
        long long cx, cy, R;
        double tx, ty;
        gplc_nb_begin(&st, a, neighbour != NULL ? neighbour + (size_t)a * (size_t)k : NULL);
        tx = (st.xa - st.g.x0) * st.g.inv;
        ty = (st.ya - st.g.y0) * st.g.inv;
        cx = (long long)tx;
        cy = (long long)ty;
        {
            double reach = st.rax + rmax_x; /* no overlap at or beyond this distance (norm) */
            reach_n = reach * reach;
        }
        for (R = 0;; R++) {
            double bx, by, b, L;
            int beyond, listed, overlaps;
            if (R > 0 && (2 * R + 1) * (2 * R + 1) > (long long)n + 8) {
                gplc_nb_outside(&st, n, cx, cy, R - 1);
                break;
            }
            gplc_nb_ring(&st, cx, cy, R);
            bx = gplc_nb_gap(tx, cx, R, st.g.gx, st.g.h);
            by = gplc_nb_gap(ty, cy, R, st.g.gy, st.g.h);
            if (bx == HUGE_VAL && by == HUGE_VAL) break; /* the square covers the grid */
            b = bx < by ? bx : by;
            L = b * b;
            beyond = L > st.s2;
            listed = beyond || (st.count == k && (k == 0 || L > st.w.best_d2[k - 1]));
            if (overlap == GPLC_NB_NORM)
                overlaps = !(beyond || L >= reach_n);
            else
                overlaps = !(beyond || (bx >= st.rax + rmax_x && by >= st.ray + rmax_y));
            if (listed && !overlaps) break;
        }
        total += gplc_nb_finish(&st, count + a, dropped != NULL ? dropped + a : NULL);
    }
    if (dropped_total != NULL) *dropped_total = total;
    return GPLC_NB_OK;
}

int gplc_nb_select(int n, const double *position, const double *half_size, int overlap, int k,
                   double sensing_radius, int a, const int *candidate, int m, double *best_d2,
                   int *neighbour, int *count, int *dropped)
{
    gplc_nb_state st;
    int j;
    if (n < 0 || a < 0 || a >= n || k < 0 || m < 0 || sensing_radius != sensing_radius
        || (overlap != GPLC_NB_NORM && overlap != GPLC_NB_COMPONENT) || position == NULL || half_size == NULL
        || (m > 0 && candidate == NULL) || (k > 0 && (neighbour == NULL || best_d2 == NULL)) || count == NULL)
        return GPLC_NB_BAD_INPUT;
    for (j = 0; j < m; j++)
        if (candidate[j] < 0 || candidate[j] >= n) return GPLC_NB_BAD_INPUT;
    st.position = position;
    st.half_size = half_size;
    st.overlap = overlap;
    st.k = k;
    st.s2 = gplc_nb_s2(sensing_radius);
    st.w.best_d2 = best_d2;
    gplc_nb_begin(&st, a, neighbour);
    for (j = 0; j < m; j++) gplc_nb_consider(&st, candidate[j]);
    gplc_nb_finish(&st, count, dropped);
    return GPLC_NB_OK;
}

int gplc_nb_cell_size(int n, const double *position, const double *half_size, int overlap, int k,
                      double sensing_radius, void *work, size_t work_bytes, double *cell_size)
{
    gplc_nb_grid g;
    gplc_nb_work w;
    int status;
    if (cell_size == NULL || k < 0 || sensing_radius != sensing_radius) return GPLC_NB_BAD_INPUT;
    status = gplc_nb_check(n, position, half_size, overlap, &g);
    if (status != GPLC_NB_OK) return status;
    if (n == 0) {
        *cell_size = 1.0;
        return GPLC_NB_OK;
    }
    status = gplc_nb_carve(n, 0, work, work_bytes, &w);
    if (status != GPLC_NB_OK) return status;
    *cell_size = gplc_nb_auto_size(n, position, half_size, overlap, k, sensing_radius, &g, &w);
    return GPLC_NB_OK;
}

const char *gplc_nb_status_text(int status)
{
    switch (status) {
    case GPLC_NB_OK: return "ok";
    case GPLC_NB_BAD_INPUT: return "bad input (sizes, NULL arrays, non-finite positions or half sizes, NaN radius)";
    case GPLC_NB_SMALL_WORKSPACE: return "workspace smaller than gplc_nb_workspace_size(n, k)";
    default: return "unknown status";
    }
}
