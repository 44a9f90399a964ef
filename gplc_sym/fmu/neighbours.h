/*
 * neighbours.h - the neighbour search of the decentralized formulations (SPEC 7), O(N) for
 * bounded density: phase one of DESIGN's "two phases per evaluation, as in RVO2". The Python
 * twin is gplc_sym/neighbours.py (numpy, same algorithm, same results bit for bit).
 *
 * For every agent a, its candidates are the other agents b with d2(a, b) <= s * s (s the
 * sensing radius; every b when it is unlimited), d2(a, b) = dx * dx + dy * dy with
 * (dx, dy) = p_a - p_b in double, exactly as the symbolic law computes it. They are ordered by
 * (d2, b); the first k of them are agent a's neighbours. An overlapping candidate that is not
 * taken is dropped (SPEC 7's dropped_count is the sum over agents). Overlap:
 *   GPLC_NB_NORM       circles of radius r_x:     d2 < (r_a^x + r_b^x)^2
 *   GPLC_NB_COMPONENT  rectangles of half sizes r: |dx| < r_a^x + r_b^x and |dy| < r_a^y + r_b^y
 * The result is exact: it equals a brute-force sort of (d2, b) with the same roundings (the
 * argument is in neighbours.c). Compile with -ffp-contract=off (the FMU's flags) so that no
 * fused multiply-add changes how d2 rounds.
 *
 * Memory: the caller allocates one workspace of gplc_nb_workspace_size(n, k) bytes (malloc'd
 * memory, or any block with no declared type) and reuses it for every call with at most n
 * agents and at most k slots; no call allocates, no state is kept between calls, so calls on
 * different workspaces may run concurrently.
 */
#ifndef GPLC_NB_NEIGHBOURS_H
#define GPLC_NB_NEIGHBOURS_H

#include <stddef.h>

/* Overlap tests. */
#define GPLC_NB_NORM 0
#define GPLC_NB_COMPONENT 1

/* Status codes. */
#define GPLC_NB_OK 0
#define GPLC_NB_BAD_INPUT 1 /* n < 0, k < 0, a NULL array, a non-finite position, a negative or
                               non-finite half size, positions too far apart to difference,
                               a NaN sensing radius or cell size, an unknown overlap */
#define GPLC_NB_SMALL_WORKSPACE 2 /* work_bytes < gplc_nb_workspace_size(n, k) */

/* The automatic cell size: the overlap scale D = 2 max r (the largest axis of any buffer),
   doubled (at most GPLC_NB_DOUBLINGS times) while the occupied cells hold fewer than
   max(GPLC_NB_OCCUPANCY, k / GPLC_NB_SLOTS_PER_AGENT) agents on average, capped by the
   sensing radius; see neighbours.c. */
#define GPLC_NB_OCCUPANCY 2
#define GPLC_NB_SLOTS_PER_AGENT 8
#define GPLC_NB_DOUBLINGS 8

/* Bytes of workspace for up to n agents and k slots (0 when n < 0 or k < 0). */
size_t gplc_nb_workspace_size(int n, int k);

/*
 * The search. Inputs:
 *   n              number of agents (>= 0)
 *   position       2n doubles, x0 y0 x1 y1 ... (the layout of the state q)
 *   half_size      2n doubles, r0x r0y r1x r1y ... (>= 0, finite); GPLC_NB_NORM reads r_x only
 *   overlap        GPLC_NB_NORM or GPLC_NB_COMPONENT
 *   k              slots per agent (>= 0; k >= n - 1 takes every candidate)
 *   sensing_radius s >= 0, or +INFINITY / any negative value for unlimited
 *   cell_size      > 0 to impose the grid's cell size (raised to span * 2^-40 if smaller: at
 *                  most 2^40 cells per axis), <= 0 for gplc_nb_cell_size's choice; the result
 *                  never depends on it, only the time does
 *   work, work_bytes   the workspace
 * Outputs (each written in full on GPLC_NB_OK, untouched otherwise):
 *   neighbour      n * k ints (NULL allowed when k == 0): row a holds agent a's neighbours in
 *                  order, then -1
 *   count          n ints: how many neighbours agent a has (<= k)
 *   dropped        n ints or NULL: agent a's overlapping candidates not taken
 *   dropped_total  one long long or NULL: the sum of dropped (SPEC 7's dropped_count)
 * Returns GPLC_NB_OK or an error status.
 */
int gplc_nb_search(int n, const double *position, const double *half_size, int overlap, int k,
                   double sensing_radius, double cell_size, void *work, size_t work_bytes,
                   int *neighbour, int *count, int *dropped, long long *dropped_total);

/* Agent a's row alone, from a list of candidates: every agent within the sensing radius of a
   (in any order, each at most once, a itself allowed, others beyond the radius allowed), e.g. a
   Verlet list kept across calls. Writes neighbour[0 .. k), *count and (when not NULL) *dropped
   exactly as gplc_nb_search writes agent a's row, count and dropped (the k smallest (d2, b),
   whatever the order they are offered in). best_d2: k doubles of scratch. */
int gplc_nb_select(int n, const double *position, const double *half_size, int overlap, int k,
                   double sensing_radius, int a, const int *candidate, int m, double *best_d2,
                   int *neighbour, int *count, int *dropped);

/* The cell size gplc_nb_search chooses when given cell_size <= 0, written to *cell_size; the
   arguments are gplc_nb_search's (the workspace may be sized for k = 0). */
int gplc_nb_cell_size(int n, const double *position, const double *half_size, int overlap, int k,
                      double sensing_radius, void *work, size_t work_bytes, double *cell_size);

/* A short English description of a status code. */
const char *gplc_nb_status_text(int status);

#endif
