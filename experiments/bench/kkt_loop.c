/*
 * kkt_loop.c - time a CasADi-generated KKT step called from C, with no Python in the loop.
 *
 *   kkt_loop STATES CALLS REPEATS
 *
 * Compiled together with the generated bundle, naming the step function and its header:
 *
 *   cc -O2 -DKKT_STEP=<step> -DKKT_HEADER='"<bundle>.h"' kkt_loop.c <bundle>.c -lm
 *
 * STATES: raw native doubles, the parameter vector p first, then K states [q, qd], each of
 * the step's input sizes (read from its sparsity, so one driver serves every formulation).
 * The step is called CALLS times per repeat, cycling through the K states (t = 0: the laws
 * are time invariant). Prints one line:
 *
 *   ns_per_call_median=... ns_per_call_min=... calls=... states=K checksum=...
 *
 * checksum is sum over one pass through the K states of (i + 1) * (qdd[i] + f_c[i]): the
 * caller compares it with CasADi's own evaluation, so the timed code is known to compute the
 * right thing (the weights keep the equal and opposite forces of a pair from cancelling), and
 * the compiler cannot drop the calls. Exit status 0, 1 on failure, 2 on a bad
 * command line.
 */
#define _POSIX_C_SOURCE 200809L

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include KKT_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define STEP_WORK CAT(KKT_STEP, _work)
#define STEP_SPARSITY_IN CAT(KKT_STEP, _sparsity_in)
#define STEP_SPARSITY_OUT CAT(KKT_STEP, _sparsity_out)
#define STEP_N_OUT CAT(KKT_STEP, _n_out)
#define STEP_CHECKOUT CAT(KKT_STEP, _checkout)
#define STEP_RELEASE CAT(KKT_STEP, _release)
#define STEP_INCREF CAT(KKT_STEP, _incref)
#define STEP_DECREF CAT(KKT_STEP, _decref)

enum { IN_Q, IN_QD, IN_T, IN_P, N_IN };
enum { OUT_QDD = 0, OUT_FC = 2 };
#define MAX_OUT 16
#define MAX_REPEATS 64

/* Stored entries of a CasADi sparsity: {nrow, ncol, 1} is dense, else compressed columns. */
static long nnz(const casadi_int *sp)
{
    const casadi_int nrow = sp[0], ncol = sp[1];
    if (ncol > 0 && sp[2] == 1) {
        return (long)(nrow * ncol);
    }
    return (long)sp[2 + ncol];
}

/* The whole file as doubles; their count in *n. NULL on failure. */
static double *read_doubles(const char *path, long *n)
{
    FILE *f = fopen(path, "rb");
    double *data = NULL;
    long bytes;
    if (f == NULL || fseek(f, 0, SEEK_END) != 0 || (bytes = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        if (f != NULL) {
            fclose(f);
        }
        return NULL;
    }
    *n = bytes / (long)sizeof(double);
    data = malloc((size_t)(*n > 0 ? *n : 1) * sizeof(double));
    if (data != NULL && fread(data, sizeof(double), (size_t)*n, f) != (size_t)*n) {
        free(data);
        data = NULL;
    }
    fclose(f);
    return data;
}

static double seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int compare(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef struct {
    const casadi_real **arg;
    casadi_real **res;
    casadi_int *iw;
    casadi_real *w;
    casadi_real *out[MAX_OUT];
    long n_out[MAX_OUT];
    int mem;
} Work;

/* Work vectors sized by <step>_work and output buffers by the output sparsities; 0 on failure. */
static int allocate(Work *k)
{
    casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
    const casadi_int n_out = STEP_N_OUT();
    memset(k, 0, sizeof *k);
    k->mem = -1;
    if (STEP_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w) != 0 || n_out > MAX_OUT) {
        return 0;
    }
    k->arg = malloc((size_t)sz_arg * sizeof *k->arg);
    k->res = malloc((size_t)sz_res * sizeof *k->res);
    k->iw = malloc((size_t)(sz_iw > 0 ? sz_iw : 1) * sizeof *k->iw);
    k->w = malloc((size_t)(sz_w > 0 ? sz_w : 1) * sizeof *k->w);
    if (!k->arg || !k->res || !k->iw || !k->w) {
        return 0;
    }
    for (i = 0; i < n_out; ++i) {
        k->n_out[i] = nnz(STEP_SPARSITY_OUT(i));
        k->out[i] = malloc((size_t)(k->n_out[i] > 0 ? k->n_out[i] : 1) * sizeof(casadi_real));
        if (k->out[i] == NULL) {
            return 0;
        }
        k->res[i] = k->out[i];
    }
    STEP_INCREF();
    k->mem = STEP_CHECKOUT();
    if (k->mem < 0) {
        STEP_DECREF();
        return 0;
    }
    return 1;
}

static void release(Work *k)
{
    int i;
    if (k->mem >= 0) {
        STEP_RELEASE(k->mem);
        STEP_DECREF();
    }
    for (i = 0; i < MAX_OUT; ++i) {
        free(k->out[i]);
    }
    free((void *)k->arg);
    free(k->res);
    free(k->iw);
    free(k->w);
}

/* Call the step on state s; 0 if CasADi reports a failure. */
static int call(Work *k, const double *states, long width, long n, long s, const double *t)
{
    const double *row = states + s * width;
    k->arg[IN_Q] = row;
    k->arg[IN_QD] = row + n;
    k->arg[IN_T] = t;
    return KKT_STEP(k->arg, k->res, k->iw, k->w, k->mem) == 0;
}

int main(int argc, char **argv)
{
    const double t = 0.0;
    double *data, times[MAX_REPEATS], checksum = 0.0;
    long n_data, n, n_p, width, n_states, calls, repeats, r, c, s, i;
    Work k;
    int ok = 1;
    if (argc != 4 || (calls = strtol(argv[2], NULL, 10)) < 1 || (repeats = strtol(argv[3], NULL, 10)) < 1 ||
        repeats > MAX_REPEATS) {
        fprintf(stderr, "usage: kkt_loop STATES CALLS REPEATS (1 <= REPEATS <= %d)\n", MAX_REPEATS);
        return 2;
    }
    n = nnz(STEP_SPARSITY_IN(IN_Q));
    n_p = nnz(STEP_SPARSITY_IN(IN_P));
    width = 2 * n;
    data = read_doubles(argv[1], &n_data);
    if (data == NULL || n_data < n_p + width || (n_data - n_p) % width != 0) {
        fprintf(stderr, "kkt_loop: %s must hold p (%ld) then whole states of %ld doubles\n", argv[1], n_p, width);
        free(data);
        return 2;
    }
    n_states = (n_data - n_p) / width;
    if (!allocate(&k)) {
        fprintf(stderr, "kkt_loop: out of memory or no CasADi memory\n");
        release(&k);
        free(data);
        return 1;
    }
    k.arg[IN_P] = data;
    for (s = 0; ok && s < n_states; ++s) {
        ok = call(&k, data + n_p, width, n, s, &t);
        for (i = 0; i < k.n_out[OUT_QDD]; ++i) {
            checksum += (double)(i + 1) * k.out[OUT_QDD][i];
        }
        for (i = 0; i < k.n_out[OUT_FC]; ++i) {
            checksum += (double)(i + 1) * k.out[OUT_FC][i];
        }
    }
    for (r = 0; ok && r < repeats; ++r) {
        const double start = seconds();
        for (c = 0, s = 0; ok && c < calls; ++c, s = s + 1 == n_states ? 0 : s + 1) {
            ok = call(&k, data + n_p, width, n, s, &t);
        }
        times[r] = (seconds() - start) / (double)calls * 1e9;
    }
    if (ok) {
        qsort(times, (size_t)repeats, sizeof times[0], compare);
        printf("ns_per_call_median=%.3f ns_per_call_min=%.3f calls=%ld states=%ld checksum=%.17g\n",
               times[repeats / 2], times[0], calls, n_states, checksum);
    } else {
        fprintf(stderr, "kkt_loop: the generated step failed\n");
    }
    release(&k);
    free(data);
    return ok ? 0 : 1;
}
