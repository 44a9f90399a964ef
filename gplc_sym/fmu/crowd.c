/*
 * crowd.c - the crowd engine's model for the FMU core: gplc_sym/crowd.py's driver in C99.
 *
 * One evaluation, O(N) for bounded density (crowd.py's module docstring has the argument):
 *   1. navigation: `preferred` per agent; with the right-hand rule the weights of the agents
 *      within reach (near lists from a uniform grid, candidates summed in index order), with
 *      "right-hand-clear" then `turned` and the pushes of the agents within the clearance zone
 *      (from the same lists, in index order), then `navigation`;
 *   2. decentralized: the K nearest candidates of every agent (neighbours.c, from near lists),
 *      the overlapping ones in index order as the m slots of kernel_m, the per-agent KKT step;
 *      centralized: the overlapping pairs i < j (the grid), their active rows (`pair_rows`),
 *      the agents' obstacle rows (`obstacle_rows`), the groups they join (groups.c) and one
 *      KKT step per group (groups.c);
 *   3. closed loop: dx = [qd, qdd, f_c . qd]; every kind: y = [f_c, f, active_count,
 *      regularized, dropped_count].
 * Every generated function comes from crowd_config.h (written per law by gplc_sym/fmu/models.py),
 * with the sizes and the parameter offsets; nothing here depends on N but that header.
 *
 * Memory: everything lives in the work vector the core allocates once (gplc_crowd_model_work),
 * so an evaluation never allocates. Capacities that a law cannot bound (centralized: overlapping
 * pairs, rows of one group) are fixed there from N; an evaluation that needs more fails (the
 * core reports the failure with its time) rather than writing past them.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "crowd.h"
#include "groups.h"
#include "neighbours.h"

typedef int (*crowd_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem);
typedef int (*crowd_work_fn)(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w);

#include "crowd_config.h"

/* Offsets of the parameters a law may not have (never read then). */
#ifndef CROWD_P_OBSTACLE_CENTER
#define CROWD_P_OBSTACLE_CENTER 0
#define CROWD_P_OBSTACLE_HALF_SIZE 0
#endif

#define PI 3.14159265358979323846
#define NC (2 * CROWD_N) /* coordinates */
#define KIN (2 + CROWD_K)
/* rows of a decentralized agent with every slot and obstacle, and of a centralized law's lists */
#define AGENT_ROWS (CROWD_RPP * (CROWD_K + CROWD_M))
#define PAIR_CAPACITY (16 * CROWD_N + 64)
#define ROW_CAPACITY (CROWD_RPP * (PAIR_CAPACITY + CROWD_M * CROWD_N))
#define GROUP_ROWS (ROW_CAPACITY < 2048 ? ROW_CAPACITY : 2048)
#define AROUND 25 /* the grid's cells around a cell (grid_around) */
/* The near lists (near_hold): entries, and how far an agent may move before they are listed anew */
#define RULE_CAPACITY (256 * (size_t)CROWD_N + 64) /* the right-hand rule's, of radius its reach */
#define RULE_SKIN(reach) ((reach) / 16)             /* 0.73 m for 11.7 m: 9 steps of 0.05 s at 1.5 m/s */
#define SEARCH_CAPACITY (64 * (size_t)CROWD_N + 64) /* the neighbour search's, of radius its sensing radius */
#define SEARCH_SKIN(radius) ((radius) / 8)          /* 0.225 m for 0.9 m buffers: 3 steps */

/* gplc_crowd_model's non-zero statuses; gplc_crowd_failure says what each means. */
enum {
    CROWD_CALL_FAILED = 1, /* a generated function returned non-zero */
    CROWD_TOO_MANY_ROWS,
    CROWD_GROUP_TOO_LARGE,
    CROWD_SEARCH_FAILED,
    CROWD_NOT_FINITE
};

/* Near lists (Verlet lists) of one query radius, kept in the work vector across evaluations
   (near_hold). */
typedef struct {
    double *q, *radius; /* the positions and the radius they were listed at */
    int *valid, *start, *item;
    size_t capacity;
} Near;

/* Every array of one evaluation, carved from the work vector. */
typedef struct {
    double *f, *v_pref, *speed, *remaining, *weight, *push, *extent, *qdd, *f_c;
    double *kin, *kout;          /* a generated function's inputs and outputs */
    int *cand, *clear, *grid_slot, *grid_start, *grid_item, *grid_cell, *grid_out;
    double *grid_scratch;
    int *grid_around, *grid_around_count;
    uint64_t *grid_key;
    Near rule, search;
    int *nb_index, *nb_count, *nb_dropped;
    double *nb_best;
    void *nb_work;
    size_t nb_bytes;
    int *pairs, *row_i, *row_j, *label, *uf, *agent_start, *agents, *row_start, *rows, *local, *cols;
    double *row_A, *row_b, *mass2, *f2, *qdd2, *fc2, *lam2, *vals, *b2;
    void *group_work;
    size_t group_bytes;
} Work;

typedef struct {
    unsigned char *base;
    size_t used;
} Bump;

static void *take(Bump *b, size_t count, size_t size)
{
    void *p = b->base ? b->base + b->used : NULL;
    b->used += (count * size + 7) & ~(size_t)7;
    return p;
}

/* log2 of the grid's hash slots: a power of two >= 2 N, so the table stays at most half full. */
static int hash_bits(void)
{
    int bits = 1;
    while ((1L << bits) < 2L * CROWD_N) {
        bits++;
    }
    return bits;
}

#if CROWD_DECENTRALIZED || (CROWD_L > 0 && CROWD_RIGHT_HAND)
static void carve_near(Bump *b, Near *nl, size_t capacity)
{
    nl->q = take(b, NC, sizeof(double));
    nl->radius = take(b, 1, sizeof(double));
    nl->valid = take(b, 1, sizeof(int));
    nl->start = take(b, CROWD_N + 1, sizeof(int));
    nl->item = take(b, capacity, sizeof(int));
    nl->capacity = capacity;
}
#endif

/* Lay out (base NULL: only measure) the work of one evaluation; returns its bytes. */
static size_t carve(Work *wk, unsigned char *base)
{
    Bump b = {base, 0};
    size_t out_size = 2 + AGENT_ROWS + 2 + AGENT_ROWS + 1 + AGENT_ROWS + 2 + 1 + 16;
    wk->f = take(&b, NC, sizeof(double));
    wk->v_pref = take(&b, NC, sizeof(double));
    wk->speed = take(&b, CROWD_N, sizeof(double));
    wk->remaining = take(&b, CROWD_N, sizeof(double));
    wk->weight = take(&b, CROWD_N, sizeof(double));
    wk->push = take(&b, NC, sizeof(double));
    wk->extent = take(&b, CROWD_N, sizeof(double));
    wk->qdd = take(&b, NC, sizeof(double));
    wk->f_c = take(&b, NC, sizeof(double));
    wk->kin = take(&b, 16 + 10 * (size_t)CROWD_K + 4 * CROWD_M + 3 * (size_t)CROWD_L, sizeof(double));
    wk->kout = take(&b, out_size, sizeof(double));
    wk->cand = take(&b, CROWD_N, sizeof(int));
    wk->clear = take(&b, CROWD_N, sizeof(int));
    wk->grid_slot = take(&b, (size_t)1 << hash_bits(), sizeof(int));
    wk->grid_start = take(&b, CROWD_N + 1, sizeof(int));
    wk->grid_item = take(&b, CROWD_N, sizeof(int));
    wk->grid_cell = take(&b, CROWD_N, sizeof(int));
    wk->grid_out = take(&b, CROWD_N, sizeof(int));
    wk->grid_scratch = take(&b, CROWD_N, sizeof(double));
    wk->grid_key = take(&b, 2 * (size_t)CROWD_N, sizeof(uint64_t));
    wk->grid_around = take(&b, (size_t)AROUND * CROWD_N, sizeof(int));
    wk->grid_around_count = take(&b, CROWD_N, sizeof(int));
#if CROWD_L > 0 && CROWD_RIGHT_HAND
    carve_near(&b, &wk->rule, RULE_CAPACITY);
#endif
#if CROWD_DECENTRALIZED
    carve_near(&b, &wk->search, SEARCH_CAPACITY);
    wk->nb_index = take(&b, (size_t)CROWD_N * (CROWD_K > 0 ? CROWD_K : 1), sizeof(int));
    wk->nb_count = take(&b, CROWD_N, sizeof(int));
    wk->nb_dropped = take(&b, CROWD_N, sizeof(int));
    wk->nb_best = take(&b, CROWD_K > 0 ? CROWD_K : 1, sizeof(double));
    wk->nb_bytes = gplc_nb_workspace_size(CROWD_N, CROWD_K);
    wk->nb_work = take(&b, wk->nb_bytes, 1);
#else
    wk->pairs = take(&b, 2 * (size_t)ROW_CAPACITY, sizeof(int));
    wk->row_i = take(&b, ROW_CAPACITY, sizeof(int));
    wk->row_j = take(&b, ROW_CAPACITY, sizeof(int));
    wk->row_A = take(&b, 4 * (size_t)ROW_CAPACITY, sizeof(double));
    wk->row_b = take(&b, ROW_CAPACITY, sizeof(double));
    wk->label = take(&b, CROWD_N, sizeof(int));
    wk->uf = take(&b, CROWD_N, sizeof(int));
    wk->agent_start = take(&b, CROWD_N + 1, sizeof(int));
    wk->agents = take(&b, CROWD_N, sizeof(int));
    wk->row_start = take(&b, CROWD_N + 1, sizeof(int));
    wk->rows = take(&b, ROW_CAPACITY, sizeof(int));
    wk->local = take(&b, CROWD_N, sizeof(int));
    wk->cols = take(&b, 4 * (size_t)GROUP_ROWS, sizeof(int));
    wk->vals = take(&b, 4 * (size_t)GROUP_ROWS, sizeof(double));
    wk->b2 = take(&b, GROUP_ROWS, sizeof(double));
    wk->lam2 = take(&b, GROUP_ROWS, sizeof(double));
    wk->mass2 = take(&b, NC, sizeof(double));
    wk->f2 = take(&b, NC, sizeof(double));
    wk->qdd2 = take(&b, NC, sizeof(double));
    wk->fc2 = take(&b, NC, sizeof(double));
    wk->group_bytes = gplc_group_workspace(NC, GROUP_ROWS);
    wk->group_work = take(&b, wk->group_bytes, 1);
#endif
    return b.used;
}

/* The scratch of the generated functions' calls: what is left of the core's vectors. */
typedef struct {
    const casadi_real **arg;
    casadi_real **res;
    casadi_int *iw;
    casadi_real *w;
} Sub;

static const crowd_work_fn sub_works[] = CROWD_WORKS;

static void sub_sizes(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w)
{
    size_t k;
    *sz_arg = *sz_res = *sz_iw = *sz_w = 0;
    for (k = 0; k < sizeof(sub_works) / sizeof(sub_works[0]); k++) {
        casadi_int a = 0, r = 0, i = 0, w = 0;
        sub_works[k](&a, &r, &i, &w);
        *sz_arg = a > *sz_arg ? a : *sz_arg;
        *sz_res = r > *sz_res ? r : *sz_res;
        *sz_iw = i > *sz_iw ? i : *sz_iw;
        *sz_w = w > *sz_w ? w : *sz_w;
    }
}

static void sort_ints(int *v, int n)
{
    int i, j;
    for (i = 1; i < n; i++) {
        int x = v[i];
        for (j = i; j > 0 && v[j - 1] > x; j--) {
            v[j] = v[j - 1];
        }
        v[j] = x;
    }
}

/* fmax and fmin written out as codegen.py writes them in generated C (NaN only when both are):
   libm's are calls that no compiler inlines without -ffinite-math-only, and the driver takes a
   few per agent and evaluation. */
static double larger(double x, double y)
{
    return x >= y || y != y ? x : y;
}

static double smaller(double x, double y)
{
    return x <= y || y != y ? x : y;
}

/* A uniform grid of cells of side h, a little over half the query radius r (a query scans 5 x 5
 * cells, 25/4 r^2 instead of 3 x 3 cells' 9 r^2, for the disc's pi r^2), hashed, so that only
 * occupied cells cost time and memory: an agent that strays far from the crowd (a robot sent to
 * a distant goal) adds no empty cells. Cells cover a box of 2^40 of them per axis, from the
 * smallest coordinates, or, when the positions span more, around the median agent (a run whose
 * law diverged flings robots 10^13 m and more away at 10^5 m/s and faster); agents outside the
 * box are outliers, which every query checks one by one and which check every agent (O(N) each,
 * instead of cells that coarsen until they hold the crowd). Inside the box the cell coordinates
 * (cx, cy, the key) stay below 2^40 + 1; a coordinate, (x - x0) / h rounded twice, is then off
 * by at most 2^-12 cells, so two agents within r lie at most 2 + 2^-11 cells apart before
 * truncation: h = r / 2 (1 + 2^-9) makes that below 2 cells, and the R = 2 cells around an
 * agent's hold every agent of the box within r. The occupied cells around a cell are looked up
 * once per evaluation, when its first agent asks (AROUND at most). */
typedef struct {
    double x0, y0, h;
    int bits;
    uint64_t R;   /* cells per axis within r of a cell */
    int outliers; /* agents outside the box: wk->grid_out[0 .. outliers) */
} Grid;

#define GRID_CELLS 1099511627776.0 /* 2^40 per axis */

/* The k-th smallest of v[0 .. n) (v reordered): Hoare's selection. */
static double kth_smallest(double *v, int n, int k)
{
    int lo = 0, hi = n - 1;
    while (lo < hi) {
        double pivot = v[lo + (hi - lo) / 2], t;
        int i = lo, j = hi;
        while (i <= j) {
            while (v[i] < pivot) {
                i++;
            }
            while (v[j] > pivot) {
                j--;
            }
            if (i <= j) {
                t = v[i];
                v[i++] = v[j];
                v[j--] = t;
            }
        }
        if (k <= j) {
            hi = j;
        } else if (k >= i) {
            lo = i;
        } else {
            break;
        }
    }
    return v[k];
}

/* The box's lower edge on one axis (coordinate `axis` of q): the smallest coordinate, or, when
 * the coordinates span more than GRID_CELLS cells of side h, half that below the median. */
static double box_edge(const double *q, int axis, double h, double *scratch)
{
    double lo = q[axis], hi = q[axis];
    int a;
    for (a = 1; a < CROWD_N; a++) {
        lo = smaller(lo, q[2 * a + axis]);
        hi = larger(hi, q[2 * a + axis]);
    }
    if (hi - lo <= GRID_CELLS * h) {
        return lo;
    }
    for (a = 0; a < CROWD_N; a++) {
        scratch[a] = q[2 * a + axis];
    }
    return larger(lo, kth_smallest(scratch, CROWD_N, CROWD_N / 2) - GRID_CELLS / 2 * h);
}

/* The cell (cx, cy) of `key`, or -1 - the free slot it would take (open addressing, at most
 * half full). */
static int grid_find(const Grid *g, const Work *wk, uint64_t cx, uint64_t cy)
{
    int mask = (1 << g->bits) - 1;
    int s = (int)((cx * 0x9E3779B97F4A7C15ull + cy * 0xC2B2AE3D27D4EB4Full) >> (64 - g->bits));
    while (wk->grid_slot[s] >= 0 &&
           (wk->grid_key[2 * wk->grid_slot[s]] != cx || wk->grid_key[2 * wk->grid_slot[s] + 1] != cy)) {
        s = (s + 1) & mask;
    }
    return wk->grid_slot[s] >= 0 ? wk->grid_slot[s] : -1 - s;
}

/* Bin the agents for queries of radius r: grid_start/grid_item list each occupied cell's agents
 * in index order. Non-zero (nothing binned) when a position is not finite. */
static int grid_build(Grid *g, Work *wk, const double *q, double r)
{
    int a, c, cells = 0;
    for (a = 0; a < NC; a++) {
        if (!isfinite(q[a])) {
            return CROWD_NOT_FINITE;
        }
    }
    g->h = r > 0 ? r / 2 * (1.0 + 1.0 / 512.0) : 1.0;
    g->x0 = box_edge(q, 0, g->h, wk->grid_scratch);
    g->y0 = box_edge(q, 1, g->h, wk->grid_scratch);
    g->outliers = 0;
    g->R = 1;
    while ((double)g->R * g->h < r * (1.0 + 1.0 / 1024.0)) { /* 2 at most: h >= r / 2 (1 + 2^-9) */
        g->R++;
    }
    g->bits = hash_bits();
    for (c = 0; c < (1 << g->bits); c++) {
        wk->grid_slot[c] = -1;
    }
    for (a = 0; a < CROWD_N; a++) {
        double tx = (q[2 * a] - g->x0) / g->h, ty = (q[2 * a + 1] - g->y0) / g->h;
        uint64_t cx = (uint64_t)tx, cy = (uint64_t)ty;
        int found;
        if (!(tx >= 0 && tx <= GRID_CELLS && ty >= 0 && ty <= GRID_CELLS)) {
            wk->grid_cell[a] = -1;
            wk->grid_out[g->outliers++] = a;
            continue;
        }
        found = grid_find(g, wk, cx, cy);
        if (found < 0) {
            wk->grid_slot[-1 - found] = cells;
            found = cells;
            wk->grid_key[2 * cells] = cx;
            wk->grid_key[2 * cells + 1] = cy;
            wk->grid_around_count[cells] = -1;
            wk->grid_start[++cells] = 0;
        }
        wk->grid_cell[a] = found;
        wk->grid_start[found + 1]++;
    }
    wk->grid_start[0] = 0;
    for (c = 0; c < cells; c++) {
        wk->grid_start[c + 1] += wk->grid_start[c];
        wk->cand[c] = wk->grid_start[c];
    }
    for (a = 0; a < CROWD_N; a++) { /* counting sort, stable: each cell in index order */
        if (wk->grid_cell[a] >= 0) {
            wk->grid_item[wk->cand[wk->grid_cell[a]]++] = a;
        }
    }
    return 0;
}

/* The occupied cells within R cells of cell c, looked up on first use. */
static const int *grid_around(const Grid *g, Work *wk, int c, int *count)
{
    int *around = wk->grid_around + (size_t)AROUND * c;
    if (wk->grid_around_count[c] < 0) {
        uint64_t cx = wk->grid_key[2 * c], cy = wk->grid_key[2 * c + 1], x, y;
        int n = 0;
        for (y = cy > g->R ? cy - g->R : 0; y <= cy + g->R; y++) {
            for (x = cx > g->R ? cx - g->R : 0; x <= cx + g->R; x++) {
                int found = grid_find(g, wk, x, y);
                if (found >= 0) {
                    around[n++] = found;
                }
            }
        }
        wk->grid_around_count[c] = n;
    }
    *count = wk->grid_around_count[c];
    return around;
}

/* The agents b (b > a when `above`, else b != a) within radius r of agent a, in no set order. */
static int grid_near(const Grid *g, Work *wk, const double *q, int a, double r, int above, int *out)
{
    double r2 = r * r;
    int n = 0, cells, k, j, b;
    const int *around;
    if (wk->grid_cell[a] < 0) { /* an outlier: every agent */
        for (b = above ? a + 1 : 0; b < CROWD_N; b++) {
            double dx = q[2 * a] - q[2 * b], dy = q[2 * a + 1] - q[2 * b + 1];
            if (b != a && dx * dx + dy * dy <= r2) {
                out[n++] = b;
            }
        }
        return n;
    }
    around = grid_around(g, wk, wk->grid_cell[a], &cells);
    for (j = 0; j < cells; j++) {
        for (k = wk->grid_start[around[j]]; k < wk->grid_start[around[j] + 1]; k++) {
            double dx, dy;
            b = wk->grid_item[k];
            dx = q[2 * a] - q[2 * b];
            dy = q[2 * a + 1] - q[2 * b + 1];
            if ((above ? b > a : b != a) && dx * dx + dy * dy <= r2) {
                out[n++] = b;
            }
        }
    }
    for (j = 0; j < g->outliers; j++) { /* and every outlier */
        double dx, dy;
        b = wk->grid_out[j];
        dx = q[2 * a] - q[2 * b];
        dy = q[2 * a + 1] - q[2 * b + 1];
        if ((!above || b > a) && dx * dx + dy * dy <= r2) {
            out[n++] = b;
        }
    }
    return n;
}

#if CROWD_DECENTRALIZED || (CROWD_L > 0 && CROWD_RIGHT_HAND)
/* Near lists (Verlet lists): per agent, the agents within radius + 2 skin, in index order,
 * listed from the grid at some evaluation and kept, in the work vector, while no agent has moved
 * a skin from where it was then (and the radius is the same). An agent within the radius now was
 * within radius + 2 skin then (triangle inequality; the 1e-9 margins cover every rounding), so a
 * list holds every agent within the radius of its agent, in index order: what the grid would
 * give, filtered by the radius. Lists are listed anew every few steps, where each evaluation used
 * to bin the agents and scan the cells around each. The work vector starts zeroed (FMI's
 * allocateMemory), so the first evaluation lists; lists that exceed the capacity are not kept. */
static int near_hold(const Near *nl, const double *q, double radius, double skin)
{
    double limit = skin * (1 - 1e-9);
    int a;
    if (!*nl->valid || *nl->radius != radius) {
        return 0;
    }
    for (a = 0; a < CROWD_N; a++) {
        double dx = q[2 * a] - nl->q[2 * a], dy = q[2 * a + 1] - nl->q[2 * a + 1];
        if (!(dx * dx + dy * dy <= limit * limit)) { /* NaN too: the grid reports it */
            return 0;
        }
    }
    return 1;
}

/* radius + 2 skin, and its margin: the lists' own radius. */
static double near_listed(double radius, double skin)
{
    return (radius + 2 * skin) * (1 + 1e-9);
}

/* List every agent anew at q from the grid g (built here, for near_listed's radius, so that a
 * caller whose lists do not fit can query it itself). *held: whether they fit the capacity (and
 * are kept). Non-zero: a position is not finite. */
static int near_list(Near *nl, Grid *g, Work *wk, const double *q, double radius, double skin, int *held)
{
    double listed = near_listed(radius, skin);
    size_t used = 0;
    int a, status = grid_build(g, wk, q, listed);
    *held = 0;
    *nl->valid = 0;
    if (status) {
        return status;
    }
    for (a = 0; a < CROWD_N; a++) {
        int n = grid_near(g, wk, q, a, listed, 0, wk->cand);
        if (used + (size_t)n > nl->capacity) {
            return 0;
        }
        sort_ints(wk->cand, n);
        nl->start[a] = (int)used;
        memcpy(nl->item + used, wk->cand, (size_t)n * sizeof(int));
        used += (size_t)n;
    }
    nl->start[CROWD_N] = (int)used;
    *nl->valid = *held = 1;
    *nl->radius = radius;
    memcpy(nl->q, q, NC * sizeof(double));
    return 0;
}

/* The lists of `radius` at q: kept or listed anew; *held as near_list's. */
static int near_update(Near *nl, Grid *g, Work *wk, const double *q, double radius, double skin, int *held)
{
    *held = near_hold(nl, q, radius, skin);
    return *held ? 0 : near_list(nl, g, wk, q, radius, skin, held);
}
#endif

/* crowd.py's _overlap: the rows' own arithmetic. */
static int overlapping(const double *q, const double *r, int a, int b)
{
    double dx = q[2 * a] - q[2 * b], dy = q[2 * a + 1] - q[2 * b + 1];
#if CROWD_NORM
    double d = r[2 * a] + r[2 * b];
    return d * d - (dx * dx + dy * dy) > 0;
#else
    return fabs(dx) < r[2 * a] + r[2 * b] && fabs(dy) < r[2 * a + 1] + r[2 * b + 1];
#endif
}

/* crowd.py's _overlap_distance. */
static double overlap_distance(const double *r)
{
    double top_x = 0, top_y = 0;
    int a;
    for (a = 0; a < CROWD_N; a++) {
        top_x = a ? larger(top_x, r[2 * a]) : r[0];
        top_y = a ? larger(top_y, r[2 * a + 1]) : r[1];
    }
#if CROWD_NORM
    (void)top_y;
    return 2 * top_x * (1 + 1e-12);
#else
    return hypot(2 * top_x, 2 * top_y) * (1 + 1e-12);
#endif
}

static int call(crowd_fn fn, Sub *s)
{
    return fn(s->arg, s->res, s->iw, s->w, 0);
}

#if CROWD_L > 0 && CROWD_RIGHT_HAND
#if CROWD_CLEAR
/* "right-hand-clear": agent a's v_pref turned by its weight (in place), and the sum of the
 * pushes of the agents in clear[0..m) (crowd.py's _clearance) into push[2a..]. The candidates
 * are those within the largest clearance distance; beyond its own, a pair's push is an exact 0,
 * and those skipped here lie beyond it by a margin far above any rounding. */
static int keep_clear(const double *p, const double *q, const double *qd, double angle, Work *wk, Sub *s, int a,
                      int m)
{
    double turned[2], push[2], sum[2] = {0, 0};
    double margin = p[CROWD_P_CLEARANCE_MARGIN + a];
    int k;
    s->arg[0] = wk->v_pref + 2 * a;
    s->arg[1] = &angle;
    s->arg[2] = wk->weight + a;
    s->res[0] = turned;
    if (call(CROWD_FN_TURNED, s)) {
        return 1;
    }
    wk->v_pref[2 * a] = turned[0];
    wk->v_pref[2 * a + 1] = turned[1];
    for (k = 0; k < m; k++) {
        int b = wk->clear[k];
        double dx = q[2 * b] - q[2 * a], dy = q[2 * b + 1] - q[2 * a + 1];
        double inner = wk->extent[a] + wk->extent[b], limit = (inner + margin) * (1 + 1e-12);
        if (dx * dx + dy * dy > limit * limit) {
            continue;
        }
        s->arg[0] = wk->v_pref + 2 * a;
        s->arg[1] = q + 2 * a;
        s->arg[2] = q + 2 * b;
        s->arg[3] = qd + 2 * b;
        s->arg[4] = &inner;
        s->arg[5] = &margin;
        s->arg[6] = p + CROWD_P_CLEARANCE_GAIN;
        s->res[0] = push;
        if (call(CROWD_FN_CLEARANCE, s)) {
            return 1;
        }
        sum[0] += push[0];
        sum[1] += push[1];
    }
    wk->push[2 * a] = sum[0];
    wk->push[2 * a + 1] = sum[1];
    return 0;
}
#endif

/* sum_j w_j of every agent over the agents within reach, in index order (crowd.py's _right_hand);
 * with "right-hand-clear" also its pushes (keep_clear), from the same lists: their radius is then
 * the larger of the reach and the clearance distance. */
static int right_hand_weights(const double *p, const double *q, const double *qd, double angle, Work *wk, Sub *s)
{
    Grid g;
    double reach = p[CROWD_P_RIGHT_HAND_RANGE], top_speed = 0, r2, radius, c2 = 0;
    int a, k, status, held;
    for (a = 0; a < CROWD_N; a++) { /* the largest reach and speed, every agent's larger buffer extent */
        reach = larger(reach, p[CROWD_P_RIGHT_HAND_RANGE + a]);
        top_speed = larger(top_speed, fabs(qd[2 * a]) + fabs(qd[2 * a + 1]));
        wk->extent[a] = larger(p[CROWD_P_BUFFER + 2 * a], p[CROWD_P_BUFFER + 2 * a + 1]);
    }
    r2 = reach * reach;
    radius = reach;
#if CROWD_CLEAR
    {
        double top = 0, margin = 0;
        for (a = 0; a < CROWD_N; a++) {
            top = larger(top, wk->extent[a]);
            margin = larger(margin, p[CROWD_P_CLEARANCE_MARGIN + a]);
        }
        c2 = (2 * top + margin) * (1 + 1e-12);
        radius = larger(reach, c2);
        c2 *= c2;
    }
#endif
    status = near_update(&wk->rule, &g, wk, q, radius, RULE_SKIN(radius), &held);
    if (status) {
        return status;
    }
    for (a = 0; a < CROWD_N; a++) {
        const double *v = wk->v_pref + 2 * a;
        double clearance = 2 * wk->extent[a], w = 0, sum = 0;
        /* The candidates whose weight is certainly an exact 0 are skipped, which leaves the sum
           bit for bit as it is (most within reach: beside, behind, or around an agent at its
           goal): b not closing in on a (away = -d . (v_pref - v_b) > margin, w_j's clip) or
           beyond a's target (|d| > (|p_T - p| + l)(1 + 1e-12), b_j's clip). The margin, 1.5e-12
           reach (|v_pref|_1 + the largest |v_b|_1), exceeds 1e-12 |d|_1 |v_pref - v_b|_1 for
           every b within reach, far above any rounding of the generated function's dot product.
           The tests are written so that a velocity that is not a number is never skipped. */
        double margin = 1.5e-12 * reach * (fabs(v[0]) + fabs(v[1]) + top_speed);
        double beyond = (wk->remaining[a] + clearance) * (1 + 1e-12), beyond2 = beyond * beyond;
        const int *near;
        int n, m = 0, close = 0;
        if (held) {
            near = wk->rule.item + wk->rule.start[a];
            n = wk->rule.start[a + 1] - wk->rule.start[a];
        } else { /* lists too long to keep: the grid's candidates (near_list built it) */
            n = grid_near(&g, wk, q, a, near_listed(radius, RULE_SKIN(radius)), 0, wk->cand);
            sort_ints(wk->cand, n);
            near = wk->cand;
        }
        for (k = 0; k < n; k++) { /* stored always, counted when kept: no branch to mispredict */
            int b = near[k];
            double dx = q[2 * a] - q[2 * b], dy = q[2 * a + 1] - q[2 * b + 1], d2 = dx * dx + dy * dy;
            double away = dx * (v[0] - qd[2 * b]) + dy * (v[1] - qd[2 * b + 1]);
            wk->clear[close] = b;
            close += d2 <= c2;
            wk->cand[m] = b;
            m += (d2 <= r2) & !(away > margin) & !(d2 > beyond2);
        }
        for (k = 0; k < m; k++) {
            int b = wk->cand[k];
            s->arg[0] = wk->v_pref + 2 * a;
            s->arg[1] = wk->speed + a;
            s->arg[2] = q + 2 * a;
            s->arg[3] = wk->remaining + a;
            s->arg[4] = &clearance;
            s->arg[5] = p + CROWD_P_RIGHT_HAND_RANGE + a;
            s->arg[6] = q + 2 * b;
            s->arg[7] = qd + 2 * b;
            s->res[0] = &w;
            if (call(CROWD_FN_RIGHT_HAND, s)) {
                return 1;
            }
            sum += w;
        }
        wk->weight[a] = sum;
#if CROWD_CLEAR
        if (keep_clear(p, q, qd, angle, wk, s, a, close)) {
            return 1;
        }
#else
        (void)close;
        (void)angle;
#endif
    }
    return 0;
}
#endif

/* f_nav of every agent (crowd.py's applied_force). */
static int navigation(const double *p, double t, const double *q, const double *qd, Work *wk, Sub *s)
{
#if CROWD_L > 0
    double angle = 0;
    int a;
    for (a = 0; a < CROWD_N; a++) {
        s->arg[0] = q + 2 * a;
        s->arg[1] = &t;
        s->arg[2] = p + CROWD_P_PATH + 3 * CROWD_L * a;
        s->arg[3] = p + CROWD_P_MAX_SPEED + a;
        s->arg[4] = p + CROWD_P_RELAX_TIME + a;
        s->res[0] = wk->v_pref + 2 * a;
#if CROWD_RIGHT_HAND
        s->res[1] = wk->speed + a;
        s->res[2] = wk->remaining + a;
#endif
        if (call(CROWD_FN_PREFERRED, s)) {
            return 1;
        }
    }
#if CROWD_RIGHT_HAND
    angle = p[CROWD_P_RIGHT_HAND_ANGLE] * PI / 180;
    {
        int status = right_hand_weights(p, q, qd, angle, wk, s);
        if (status) {
            return status;
        }
    }
#endif
    for (a = 0; a < CROWD_N; a++) {
        s->arg[0] = p + CROWD_P_MASS + a;
        s->arg[1] = qd + 2 * a;
        s->arg[2] = wk->v_pref + 2 * a;
        s->arg[3] = p + CROWD_P_RELAX_TIME + a;
        s->arg[4] = p + CROWD_P_HAS_TARGET + a;
#if CROWD_CLEAR /* v_pref is turned already (keep_clear) */
        s->arg[5] = wk->push + 2 * a;
        s->arg[6] = p + CROWD_P_MAX_SPEED + a;
#else
        s->arg[5] = &angle; /* read by the right-hand rule's navigation only */
        s->arg[6] = wk->weight + a;
#endif
        s->res[0] = wk->f + 2 * a;
        if (call(CROWD_FN_NAVIGATION, s)) {
            return 1;
        }
    }
#else
    (void)t;
    (void)q;
    (void)qd;
    (void)s;
    memset(wk->f, 0, NC * sizeof(double));
    (void)p;
#endif
    return 0;
}

#if CROWD_DECENTRALIZED
static const crowd_fn kernels[CROWD_K + 1] = CROWD_KERNELS;

/* The K nearest agents within `radius` of every agent (neighbours.c): from the near lists
 * (gplc_nb_select, the rows gplc_nb_search gives, bit for bit), or by gplc_nb_search itself when
 * the lists do not fit or the radius is not a finite distance. */
static int neighbours(const double *q, const double *r, double radius, Work *wk, long long *dropped)
{
    int overlap = CROWD_NORM ? GPLC_NB_NORM : GPLC_NB_COMPONENT, a, held = 0, status;
    Grid g;
    if (radius >= 0 && radius < HUGE_VAL) {
        status = near_update(&wk->search, &g, wk, q, radius, SEARCH_SKIN(radius), &held);
        if (status) {
            return status;
        }
    }
    if (!held) {
        status = gplc_nb_search(CROWD_N, q, r, overlap, CROWD_K, radius, 0.0, wk->nb_work, wk->nb_bytes,
                                wk->nb_index, wk->nb_count, wk->nb_dropped, dropped);
        return status == GPLC_NB_OK ? 0 : CROWD_SEARCH_FAILED;
    }
    for (a = 0; a < CROWD_N; a++) {
        const int *near = wk->search.item + wk->search.start[a];
        status = gplc_nb_select(CROWD_N, q, r, overlap, CROWD_K, radius, a, near,
                                wk->search.start[a + 1] - wk->search.start[a], wk->nb_best,
                                wk->nb_index + (size_t)a * CROWD_K, wk->nb_count + a, wk->nb_dropped + a);
        if (status != GPLC_NB_OK) {
            return CROWD_SEARCH_FAILED;
        }
        *dropped += wk->nb_dropped[a];
    }
    return 0;
}

/* Every agent's own KKT step on its overlapping neighbours (crowd.py's _decentralized). */
static int decentralized(const double *p, const double *q, const double *qd, Work *wk, Sub *s, double *counts)
{
    const double *r = p + CROWD_P_BUFFER, *mass = p + CROWD_P_MASS;
    double radius = overlap_distance(r);
    long long dropped = 0;
    int a, k, status, active = 0, regularized = 0;
#if CROWD_SENSING
    radius = smaller(p[CROWD_P_SENSING_RADIUS], radius);
#endif
    status = neighbours(q, r, radius, wk, &dropped);
    if (status) {
        return status;
    }
    for (a = 0; a < CROWD_N; a++) {
        int *slot = wk->cand, m = 0, o;
        double *in = wk->kin, *dp, *dv, *ri, *rj, *side, *valid, *dob, *ho;
        for (k = 0; k < wk->nb_count[a]; k++) {
            int b = wk->nb_index[a * CROWD_K + k];
            if (overlapping(q, r, a, b)) {
                slot[m++] = b;
            }
        }
        sort_ints(slot, m);
        if (m == 0 && CROWD_M == 0) {
            wk->qdd[2 * a] = wk->f[2 * a] / mass[a];
            wk->qdd[2 * a + 1] = wk->f[2 * a + 1] / mass[a];
            wk->f_c[2 * a] = wk->f_c[2 * a + 1] = 0;
            continue;
        }
        dp = in;
        dv = dp + 2 * m;
        ri = dv + 2 * m;
        rj = ri + 2 * m;
        side = rj + 2 * m;
        valid = side + m;
        dob = valid + m;
        ho = dob + 2 * CROWD_M;
        for (k = 0; k < m; k++) {
            int b = slot[k], i = a < b ? a : b, j = a < b ? b : a;
            dp[2 * k] = q[2 * i] - q[2 * j];
            dp[2 * k + 1] = q[2 * i + 1] - q[2 * j + 1];
            dv[2 * k] = qd[2 * i] - qd[2 * j];
            dv[2 * k + 1] = qd[2 * i + 1] - qd[2 * j + 1];
            ri[2 * k] = r[2 * i];
            ri[2 * k + 1] = r[2 * i + 1];
            rj[2 * k] = r[2 * j];
            rj[2 * k + 1] = r[2 * j + 1];
            side[k] = a != i;
            valid[k] = 1.0;
        }
        for (o = 0; o < CROWD_M; o++) {
            dob[2 * o] = q[2 * a] - p[CROWD_P_OBSTACLE_CENTER + 2 * o];
            dob[2 * o + 1] = q[2 * a + 1] - p[CROWD_P_OBSTACLE_CENTER + 2 * o + 1];
            ho[2 * o] = p[CROWD_P_OBSTACLE_HALF_SIZE + 2 * o];
            ho[2 * o + 1] = p[CROWD_P_OBSTACLE_HALF_SIZE + 2 * o + 1];
        }
        s->arg[0] = mass + a;
        s->arg[1] = p + CROWD_P_OMEGA;
        s->arg[2] = p + CROWD_P_ZETA;
        s->arg[3] = dp;
        s->arg[4] = dv;
        s->arg[5] = ri;
        s->arg[6] = rj;
        s->arg[7] = side;
        s->arg[8] = valid;
        s->arg[9] = wk->f + 2 * a;
        s->arg[10] = dob;
        s->arg[11] = qd + 2 * a;
        s->arg[12] = r + 2 * a;
        s->arg[13] = ho;
        {
            int rows = CROWD_RPP * (m + CROWD_M);
            double *out = wk->kout;
            s->res[0] = wk->qdd + 2 * a;   /* qdd */
            s->res[1] = out;               /* lam */
            s->res[2] = wk->f_c + 2 * a;   /* f_c */
            s->res[3] = out + rows;        /* active */
            s->res[4] = out + 2 * rows;    /* regularized */
            s->res[5] = out + 2 * rows + 1;        /* g */
            s->res[6] = out + 3 * rows + 1;        /* f */
            s->res[7] = out + 3 * rows + 3;        /* dropped */
            if (call(kernels[m], s)) {
                return 1;
            }
            for (k = 0; k < rows; k++) {
                active += out[rows + k] > 0.5;
            }
            regularized |= out[2 * rows] > 0.5;
        }
    }
    counts[0] = active;
    counts[1] = regularized;
    counts[2] = (double)dropped;
    return 0;
}
#else
/* The joint KKT step, one group at a time (crowd.py's _centralized). */
static int centralized(const double *p, const double *q, const double *qd, Work *wk, Sub *s, double *counts)
{
    const double *r = p + CROWD_P_BUFFER, *mass = p + CROWD_P_MASS;
    double A[4 * CROWD_RPP], bh[CROWD_RPP], act[CROWD_RPP], dp[2], dv[2];
    double reach = overlap_distance(r);
    int a, k, e, n_rows = 0, n_links = 0, regularized = 0, groups, g_, status;
    Grid grid;
    for (a = 0; a < CROWD_N; a++) {
        wk->qdd[2 * a] = wk->f[2 * a] / mass[a];
        wk->qdd[2 * a + 1] = wk->f[2 * a + 1] / mass[a];
        wk->f_c[2 * a] = wk->f_c[2 * a + 1] = 0;
    }
    s->arg[4] = p + CROWD_P_OMEGA;
    s->arg[5] = p + CROWD_P_ZETA;
    s->res[0] = A;
    s->res[1] = bh;
    s->res[2] = act;
    status = grid_build(&grid, wk, q, reach);
    if (status) {
        return status;
    }
    for (a = 0; a < CROWD_N; a++) {
        int n = grid_near(&grid, wk, q, a, reach, 1, wk->cand);
        sort_ints(wk->cand, n); /* pairs, and so rows, in the all-pairs law's order */
        for (k = 0; k < n; k++) {
            int b = wk->cand[k], row;
            if (!overlapping(q, r, a, b)) {
                continue;
            }
            dp[0] = q[2 * a] - q[2 * b];
            dp[1] = q[2 * a + 1] - q[2 * b + 1];
            dv[0] = qd[2 * a] - qd[2 * b];
            dv[1] = qd[2 * a + 1] - qd[2 * b + 1];
            s->arg[0] = dp;
            s->arg[1] = dv;
            s->arg[2] = r + 2 * a;
            s->arg[3] = r + 2 * b;
            if (call(CROWD_FN_PAIR_ROWS, s)) {
                return 1;
            }
            for (row = 0; row < CROWD_RPP; row++) {
                if (act[row] > 0.5) {
                    if (n_rows >= ROW_CAPACITY || n_links >= ROW_CAPACITY) {
                        return CROWD_TOO_MANY_ROWS;
                    }
                    wk->row_i[n_rows] = a;
                    wk->row_j[n_rows] = b;
                    memcpy(wk->row_A + 4 * n_rows, A + 4 * row, 4 * sizeof(double));
                    wk->row_b[n_rows++] = bh[row];
                    wk->pairs[2 * n_links] = a;
                    wk->pairs[2 * n_links++ + 1] = b;
                }
            }
        }
    }
#if CROWD_M > 0
    for (a = 0; a < CROWD_N; a++) {
        int o, row;
        for (o = 0; o < CROWD_M; o++) {
            dp[0] = q[2 * a] - p[CROWD_P_OBSTACLE_CENTER + 2 * o];
            dp[1] = q[2 * a + 1] - p[CROWD_P_OBSTACLE_CENTER + 2 * o + 1];
            s->arg[0] = dp;
            s->arg[1] = qd + 2 * a;
            s->arg[2] = r + 2 * a;
            s->arg[3] = p + CROWD_P_OBSTACLE_HALF_SIZE + 2 * o;
            if (call(CROWD_FN_OBSTACLE_ROWS, s)) {
                return 1;
            }
            for (row = 0; row < CROWD_RPP; row++) {
                if (act[row] > 0.5) {
                    if (n_rows >= ROW_CAPACITY) {
                        return CROWD_TOO_MANY_ROWS;
                    }
                    wk->row_i[n_rows] = a;
                    wk->row_j[n_rows] = -1;
                    wk->row_A[4 * n_rows] = A[2 * row];
                    wk->row_A[4 * n_rows + 1] = A[2 * row + 1];
                    wk->row_A[4 * n_rows + 2] = wk->row_A[4 * n_rows + 3] = 0;
                    wk->row_b[n_rows++] = bh[row];
                }
            }
        }
    }
#endif
    counts[0] = n_rows;
    counts[1] = 0;
    counts[2] = 0;
    if (n_rows == 0) {
        return 0;
    }
    groups = gplc_groups(CROWD_N, n_links, wk->pairs, wk->label, wk->uf);
    if (groups < 0) {
        return 1;
    }
    /* agents and rows by group: counting sorts, agents ascending, rows in law order */
    memset(wk->agent_start, 0, (size_t)(groups + 1) * sizeof(int));
    memset(wk->row_start, 0, (size_t)(groups + 1) * sizeof(int));
    for (a = 0; a < CROWD_N; a++) {
        wk->agent_start[wk->label[a] + 1]++;
    }
    for (e = 0; e < n_rows; e++) {
        wk->row_start[wk->label[wk->row_i[e]] + 1]++;
    }
    for (g_ = 0; g_ < groups; g_++) {
        wk->agent_start[g_ + 1] += wk->agent_start[g_];
        wk->row_start[g_ + 1] += wk->row_start[g_];
    }
    /* cand[g]: the next free place of group g */
    for (g_ = 0; g_ < groups; g_++) {
        wk->cand[g_] = wk->agent_start[g_];
    }
    for (a = 0; a < CROWD_N; a++) {
        int g = wk->label[a];
        wk->local[a] = wk->cand[g] - wk->agent_start[g];
        wk->agents[wk->cand[g]++] = a;
    }
    for (g_ = 0; g_ < groups; g_++) {
        wk->cand[g_] = wk->row_start[g_];
    }
    for (e = 0; e < n_rows; e++) {
        int g = wk->label[wk->row_i[e]];
        wk->rows[wk->cand[g]++] = e;
    }
    for (g_ = 0; g_ < groups; g_++) {
        int n_agents = wk->agent_start[g_ + 1] - wk->agent_start[g_], m = wk->row_start[g_ + 1] - wk->row_start[g_];
        int reg = 0, n = 2 * n_agents;
        const int *members = wk->agents + wk->agent_start[g_];
        if (m == 0) {
            continue;
        }
        if (m > GROUP_ROWS) {
            return CROWD_GROUP_TOO_LARGE;
        }
        for (k = 0; k < n_agents; k++) {
            int b = members[k];
            wk->mass2[2 * k] = wk->mass2[2 * k + 1] = mass[b];
            wk->f2[2 * k] = wk->f[2 * b];
            wk->f2[2 * k + 1] = wk->f[2 * b + 1];
        }
        for (k = 0; k < m; k++) {
            int row = wk->rows[wk->row_start[g_] + k], i = wk->row_i[row], j = wk->row_j[row];
            int *c = wk->cols + 4 * k;
            double *v = wk->vals + 4 * k;
            c[0] = 2 * wk->local[i];
            c[1] = 2 * wk->local[i] + 1;
            c[2] = j >= 0 ? 2 * wk->local[j] : -1;
            c[3] = j >= 0 ? 2 * wk->local[j] + 1 : -1;
            memcpy(v, wk->row_A + 4 * row, 4 * sizeof(double));
            wk->b2[k] = wk->row_b[row];
        }
        if (gplc_group_solve(n, m, wk->mass2, wk->f2, wk->cols, wk->vals, wk->b2, wk->qdd2, wk->lam2, wk->fc2, &reg,
                             wk->group_work, wk->group_bytes) != GPLC_GROUP_OK) {
            return 1;
        }
        regularized |= reg;
        for (k = 0; k < n_agents; k++) {
            int b = members[k];
            wk->qdd[2 * b] = wk->qdd2[2 * k];
            wk->qdd[2 * b + 1] = wk->qdd2[2 * k + 1];
            wk->f_c[2 * b] = wk->fc2[2 * k];
            wk->f_c[2 * b + 1] = wk->fc2[2 * k + 1];
        }
    }
    counts[1] = regularized;
    return 0;
}
#endif

static size_t work_doubles(void)
{
    Work wk;
    return (carve(&wk, NULL) + sizeof(double) - 1) / sizeof(double);
}

int gplc_crowd_model_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w)
{
    sub_sizes(sz_arg, sz_res, sz_iw, sz_w);
    *sz_arg += 16; /* the model's own inputs come first (model.h), the calls' after */
    *sz_res += 16;
    *sz_w += (casadi_int)work_doubles();
    return 0;
}

int gplc_crowd_model(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem)
{
    const double *p = arg[0], t = arg[1] ? *arg[1] : 0.0;
#if CROWD_CONTROLLER
    const double *q = arg[3], *qd = arg[3] + NC;
#else
    const double *q = arg[2], *qd = arg[2] + NC;
#endif
    double counts[3];
    Work wk;
    Sub s;
    int k, status;
    (void)mem;
    carve(&wk, (unsigned char *)(w + 0));
    s.arg = arg + 16;
    s.res = res + 16;
    s.iw = iw;
    s.w = w + work_doubles();
    status = navigation(p, t, q, qd, &wk, &s);
#if CROWD_DECENTRALIZED
    status = status ? status : decentralized(p, q, qd, &wk, &s, counts);
#else
    status = status ? status : centralized(p, q, qd, &wk, &s, counts);
#endif
    if (status) {
        return status;
    }
#if !CROWD_CONTROLLER
    if (res[0]) {
        double power = 0;
        for (k = 0; k < NC; k++) {
            res[0][k] = qd[k];
            res[0][NC + k] = wk.qdd[k];
            power += wk.f_c[k] * qd[k];
        }
        res[0][2 * NC] = power;
    }
#endif
    if (res[1]) {
        for (k = 0; k < NC; k++) {
            res[1][k] = wk.f_c[k];
            res[1][NC + k] = wk.f[k];
        }
        res[1][2 * NC] = counts[0];
        res[1][2 * NC + 1] = counts[1];
        res[1][2 * NC + 2] = counts[2];
    }
    return 0;
}

const char *gplc_crowd_failure(int status)
{
    switch (status) {
    case CROWD_TOO_MANY_ROWS:
        return "more active rows than the crowd engine's C driver holds (16 N + 64 overlapping pairs); "
               "the python backend has no such limit";
    case CROWD_GROUP_TOO_LARGE:
        return "a group of agents joined by more than 2048 active rows, the crowd engine's C limit for one "
               "joint KKT step (a denser jam than it was sized for); the python backend has no such limit";
    case CROWD_SEARCH_FAILED:
        return "the neighbour search refused its input";
    case CROWD_NOT_FINITE:
        return "a position is not finite";
    default:
        return "a generated function failed";
    }
}

int gplc_crowd_model_checkout(void)
{
    return 0;
}

void gplc_crowd_model_release(int mem)
{
    (void)mem;
}

void gplc_crowd_model_incref(void)
{
}

void gplc_crowd_model_decref(void)
{
}
