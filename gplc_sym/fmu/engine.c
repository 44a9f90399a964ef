/*
 * engine.c - the FMI-version-neutral core (engine.h) for every model that follows model.h:
 * Model Exchange and Co-Simulation from the same source, the model's kind and sizes from its
 * config.h.
 *
 * Rules this file keeps:
 * - Every call first asks a table whether it may run in the instance's current state and
 *   interface (engine_enter()); if not it logs "<fn> called in state Y" and fails.
 * - Every failure logs a message and returns ENGINE_ERROR, and the instance then stays in the
 *   error state until a reset or its end, as FMI prescribes after an error.
 * - Bad values never enter the instance: a non-finite value, a non-positive positive
 *   parameter or step is refused before anything is stored, and a non-finite result of the
 *   model is an error, never a value returned as OK.
 * - Outputs, derivatives and event indicators are evaluated lazily from the current
 *   (p, t, x, u) and the latched relations m when they are read, so a read always matches
 *   the state and inputs. m changes only in initialization and in a discrete-state update
 *   at an event (model.h, "Latched relations").
 * - A model with noise gets the draws of the current integration step as its input w
 *   (model.h, "Noise"). Everything about noise is compiled only when MODEL_NW > 0: a model
 *   without it computes exactly what it computed before noise existed.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "engine.h"
#include "model.h"

/* A communication step ends within STEP_TOL * step of a substep boundary: the rounding of
   the importer's time arithmetic must not turn a whole number of substeps into one more
   substep of length ~1e-16. */
#define STEP_TOL 1e-9
/* The importer's current communication point must match the FMU time to this relative
   tolerance; a larger gap means the importer lost track of time. */
#define TIME_TOL 1e-9
/* Noise steps are numbered from 0 up to this bound (2^62), excluded: k * NW + i must not
   overflow where a double still counts steps exactly, and a larger count is a mistake. */
#define NOISE_STEPS 4611686018427387904.0
/* Seeds are doubles: every integer in [0, 2^53) is one exactly (model.h, "Noise"). */
#define SEED_LIMIT 9007199254740992.0

/* The FMI states, one bit each, so the states a call may run in form one mask. */
typedef enum {
    S_INSTANTIATED = 1 << 0,
    S_INITIALIZATION = 1 << 1,
    S_EVENT = 1 << 2,
    S_CONTINUOUS = 1 << 3,
    S_STEP_COMPLETE = 1 << 4,
    S_TERMINATED = 1 << 5,
    S_ERROR = 1 << 6
} State;

#define S_LIVE (S_INSTANTIATED | S_INITIALIZATION | S_EVENT | S_CONTINUOUS | S_STEP_COMPLETE | S_TERMINATED)
#define S_RUNNING (S_EVENT | S_CONTINUOUS | S_STEP_COMPLETE)
#define S_READABLE (S_INITIALIZATION | S_RUNNING | S_TERMINATED)
#define S_WRITABLE (S_INSTANTIATED | S_INITIALIZATION | S_RUNNING)

#define IF_BOTH (ENGINE_ME | ENGINE_CS)

/* The state machine: where each call may run. Calls whose capability the model description
   declares off are not here: they always fail (engine_unsupported()). */
typedef struct {
    int states;     /* mask of the states the call may run in */
    int interfaces; /* ENGINE_ME, ENGINE_CS or both */
} Rule;

static const Rule rules[ENGINE_CALLS] = {
    [ENGINE_SET_DEBUG_LOGGING] = {S_LIVE | S_ERROR, IF_BOTH},
    [ENGINE_SETUP_EXPERIMENT] = {S_INSTANTIATED, IF_BOTH},
    [ENGINE_ENTER_INITIALIZATION] = {S_INSTANTIATED, IF_BOTH},
    [ENGINE_EXIT_INITIALIZATION] = {S_INITIALIZATION, IF_BOTH},
    [ENGINE_TERMINATE] = {S_RUNNING, IF_BOTH},
    [ENGINE_RESET] = {S_LIVE | S_ERROR, IF_BOTH},
    [ENGINE_GET] = {S_READABLE, IF_BOTH},
    [ENGINE_SET] = {S_WRITABLE, IF_BOTH},
    [ENGINE_ENTER_EVENT_MODE] = {S_EVENT | S_CONTINUOUS, ENGINE_ME},
    [ENGINE_UPDATE_DISCRETE_STATES] = {S_EVENT, ENGINE_ME},
    [ENGINE_ENTER_CONTINUOUS_TIME_MODE] = {S_EVENT, ENGINE_ME},
    [ENGINE_COMPLETED_INTEGRATOR_STEP] = {S_CONTINUOUS, ENGINE_ME},
    [ENGINE_SET_TIME] = {S_EVENT | S_CONTINUOUS, ENGINE_ME},
    [ENGINE_SET_STATES] = {S_CONTINUOUS, ENGINE_ME},
    [ENGINE_GET_MODEL_ARRAY] = {S_READABLE, ENGINE_ME},
    [ENGINE_GET_NOMINALS] = {S_INSTANTIATED | S_READABLE, ENGINE_ME},
    [ENGINE_DO_STEP] = {S_STEP_COMPLETE, ENGINE_CS},
    [ENGINE_GET_STATUS] = {S_STEP_COMPLETE | S_TERMINATED, ENGINE_CS},
};

struct Engine {
    EngineHost host; /* a copy: the caller's struct need not outlive engine_new */
    char *name;
    EngineInterface interface;
    State state;
    const char *fn; /* the front end's function running, to prefix messages */
    double time;
    int dirty;      /* dx, y, z, r not yet evaluated at the current (p, t, x, u, m) */
    double *v;      /* every variable, indexed by value reference (model.h) */
    double *p, *x, *dx, *u, *y;
    double *z;
    double *k;      /* RK4 stage derivatives k1..k4, NX each */
    double *xs;     /* RK4 stage state */
    double *m;      /* latched relation values, the model's input m (model.h) */
    double *r;      /* live relation values of the last evaluation, the model's output r */
    double *zl;     /* z[0..NM) when m was last latched: the side each relation was decided on */
    int unsettled;  /* discrete-state updates in a row that changed m */
#if MODEL_NW > 0
    double start;       /* the experiment's start time: noise step k starts at start + k h */
    int64_t noise_k;    /* the integration step whose draws the model sees (model.h, "Noise") */
    int64_t drawn_k;    /* the step whose draws `noise` holds, -1 for none */
    uint64_t drawn_seed;
    double *noise;      /* the model's input w: the NW draws of step drawn_k */
#endif
    const casadi_real **arg;
    casadi_real **res;
    casadi_int *iw;
    casadi_real *w;
    int mem;
    char vname[ENGINE_MESSAGE_LEN]; /* the name variable_name spelled last */
};

/* ---------------------------------------------------------------- messages and states */

static void vlog(const EngineHost *host, const char *instance, const char *fn, const char *fmt, va_list ap)
{
    char message[ENGINE_MESSAGE_LEN];
    int n = 0;
    if (host == NULL || host->log == NULL) {
        return;
    }
    if (fn != NULL) {
        n = snprintf(message, sizeof message, "%s: ", fn);
        if (n < 0 || (size_t)n >= sizeof message) {
            n = 0;
        }
    }
    vsnprintf(message + n, sizeof message - (size_t)n, fmt, ap);
    host->log(host->env, instance, message);
}

void engine_log(const EngineHost *host, const char *instance, const char *fn, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(host, instance, fn, fmt, ap);
    va_end(ap);
}

static EngineStatus vfail(Engine *c, const char *fn, const char *fmt, va_list ap)
{
    vlog(&c->host, c->name, fn, fmt, ap);
    c->state = S_ERROR;
    return ENGINE_ERROR;
}

EngineStatus engine_fail(Engine *c, const char *fmt, ...)
{
    EngineStatus status;
    va_list ap;
    va_start(ap, fmt);
    status = vfail(c, c->fn, fmt, ap);
    va_end(ap);
    return status;
}

/* engine_fail() under its short name, for this file. */
#define fail engine_fail

static const char *state_name(State state)
{
    switch (state) {
    case S_INSTANTIATED: return "instantiated";
    case S_INITIALIZATION: return "initializationMode";
    case S_EVENT: return "eventMode";
    case S_CONTINUOUS: return "continuousTimeMode";
    case S_STEP_COMPLETE: return "stepComplete";
    case S_TERMINATED: return "terminated";
    case S_ERROR: return "error";
    }
    return "unknown";
}

EngineStatus engine_enter(Engine *c, EngineCall call, const char *fn)
{
    const Rule *rule = &rules[call];
    if (c == NULL) {
        return ENGINE_ERROR;
    }
    c->fn = fn;
    if (!(rule->interfaces & (int)c->interface)) {
        return fail(c, "not available to a %s instance", c->interface == ENGINE_ME ? "Model Exchange" : "Co-Simulation");
    }
    if (!(rule->states & (int)c->state)) {
        c->fn = NULL; /* the message names the function itself: no "fn: " prefix */
        return fail(c, "%s called in state %s", fn, state_name(c->state));
    }
    return ENGINE_OK;
}

EngineStatus engine_unsupported(Engine *c, const char *fn, const char *why)
{
    if (c == NULL) {
        return ENGINE_ERROR;
    }
    c->fn = fn;
    return fail(c, "not supported (%s)", why);
}

/* A caller's array must hold exactly the model's count; NULL is fine only when empty. */
static EngineStatus array_ok(Engine *c, const void *array, size_t n, int expected, const char *what)
{
    if (n != (size_t)expected) {
        return fail(c, "%zu %s given, the model has %d", n, what, expected);
    }
    if (n > 0 && array == NULL) {
        return fail(c, "NULL array of %s", what);
    }
    return ENGINE_OK;
}

static EngineStatus refs_ok(Engine *c, const EngineRef vr[], size_t nvr, const void *values)
{
    size_t i;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        return fail(c, "NULL value reference or value array");
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= (EngineRef)MODEL_NVR) {
            return fail(c, "unknown value reference %u", vr[i]);
        }
    }
    return ENGINE_OK;
}

/* ---------------------------------------------------------------- values */

#define RUNS(table) (sizeof(table) / sizeof((table)[0]))

/* Is i a term of the integer run (model.h)? */
static int in_run(const ModelIntRun *run, long i)
{
    const long offset = i - run->first;
    if (run->step == 0) {
        return run->count > 0 && offset == 0;
    }
    return offset % run->step == 0 && offset / run->step >= 0 && offset / run->step < run->count;
}

static int must_be_positive(long vr)
{
    size_t r;
    if (MODEL_HAS_STEP && vr == VR_STEP) {
        return 1;
    }
#if MODEL_NW > 0 && !MODEL_HAS_STEP
    if (vr == VR_P + MODEL_NOISE_STEP) {
        return 1;
    }
#endif
    for (r = 0; r < RUNS(model_positive); ++r) {
        if (in_run(&model_positive[r], vr - VR_P)) {
            return 1;
        }
    }
    return 0;
}

/* The name of value reference vr, spelled from its run of model_variable_name (model.h) into
   c->vname, which holds it until the next call. */
static const char *variable_name(Engine *c, long vr)
{
    const size_t size = sizeof c->vname;
    size_t r, n = 0;
    for (r = 0; r < RUNS(model_variable_name); ++r) {
        const ModelNameRun *run = &model_variable_name[r];
        const long offset = vr - run->first_vr;
        if (offset >= 0 && offset % run->vr_step == 0 && offset / run->vr_step < run->count) {
            const long j = offset / run->vr_step;
            const char *s;
            int k = 0;
            for (s = run->pattern; *s != '\0' && n + 1 < size; ++s) {
                if (*s == '\001' && k < run->fields) {
                    const int w = snprintf(c->vname + n, size - n, "%ld", run->first[k] + j * run->step[k]);
                    k++;
                    n = w < 0 ? n : (size_t)w < size - n ? n + (size_t)w : size - 1;
                } else {
                    c->vname[n++] = *s;
                }
            }
            c->vname[n] = '\0';
            return c->vname;
        }
    }
    snprintf(c->vname, size, "variable %ld", vr);
    return c->vname;
}

/* Refuse a value that would make the model meaningless, naming the variable. */
static EngineStatus check_value(Engine *c, long vr, double value)
{
    if (!isfinite(value)) {
        return fail(c, "%s (vr %ld) = %.17g is not finite", variable_name(c, vr), vr, value);
    }
    if (must_be_positive(vr) && !(value > 0.0)) {
        return fail(c, "parameter %s (vr %ld) = %.17g must be > 0", variable_name(c, vr), vr, value);
    }
#if MODEL_NW > 0
    if (vr == VR_P + MODEL_NOISE_SEED && !(value >= 0.0 && value == floor(value) && value < SEED_LIMIT)) {
        return fail(c, "parameter %s (vr %ld) = %.17g is the noise seed: it must be an integer in [0, 2^53)",
                    variable_name(c, vr), vr, value);
    }
#endif
    return ENGINE_OK;
}

/* May variable vr be set now? Parameters are fixed after initialization, inputs always
   settable, everything else is calculated by the FMU. */
static EngineStatus check_settable(Engine *c, long vr)
{
    if (vr < VR_X) {
        if (c->state & (S_INSTANTIATED | S_INITIALIZATION)) {
            return ENGINE_OK;
        }
        return fail(c, "parameter %s (vr %ld) has variability fixed: it cannot be set in state %s",
                    variable_name(c, vr), vr, state_name(c->state));
    }
    if (vr >= VR_U && vr < VR_Y) {
        return ENGINE_OK;
    }
    return fail(c, "%s (vr %ld) is calculated by the FMU and cannot be set", variable_name(c, vr), vr);
}

/* States start from parameters (model.h). */
static void apply_state_start(Engine *c)
{
    size_t r;
    long i = 0, j;
    for (r = 0; r < RUNS(model_state_start); ++r) {
        const ModelIntRun *run = &model_state_start[r];
        for (j = 0; j < run->count; ++j, ++i) {
            const long k = run->first + j * run->step;
            c->x[i] = k >= 0 ? c->p[k] : 0.0;
        }
    }
}

static void fill_runs(double *out, const ModelRealRun *runs, size_t n_runs)
{
    size_t r;
    long j;
    for (r = 0; r < n_runs; ++r) {
        for (j = 0; j < runs[r].count; ++j) {
            *out++ = runs[r].value;
        }
    }
}

static void set_defaults(Engine *c)
{
    fill_runs(c->p, model_parameter_default, RUNS(model_parameter_default));
#if MODEL_HAS_STEP
    c->v[VR_STEP] = MODEL_STEP_DEFAULT;
#endif
    apply_state_start(c);
    fill_runs(c->u, model_input_start, RUNS(model_input_start));
    c->time = 0.0;
    c->dirty = 1;
    c->unsettled = 0;
#if MODEL_NW > 0
    c->start = 0.0;
    c->noise_k = 0;
    c->drawn_k = -1;
#endif
}

/* ---------------------------------------------------------------- noise (model.h, "Noise") */

#if MODEL_NW > 0
/* SPEC section 9's generator, exactly: unsigned 64-bit arithmetic wraps. */
static uint64_t splitmix64(uint64_t x)
{
    uint64_t z;
    x += UINT64_C(0x9E3779B97F4A7C15);
    z = x;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* In (0, 1]: the top 53 bits, centred in their interval. */
static double noise_uniform(uint64_t seed, uint64_t counter)
{
    return ((double)(splitmix64(splitmix64(seed) + counter) >> 11) + 0.5) * 0x1p-53;
}

/* Box-Muller on the uniforms 2c and 2c + 1: one standard normal per counter. */
static double noise_normal(uint64_t seed, uint64_t counter)
{
    const double pi = 3.141592653589793238462643383279502884;
    return sqrt(-2.0 * log(noise_uniform(seed, 2 * counter))) * cos(2.0 * pi * noise_uniform(seed, 2 * counter + 1));
}

/* The step h the noise is held over: the RK4 substep of Co-Simulation, else a parameter. */
static double noise_step(const Engine *c)
{
#if MODEL_HAS_STEP
    return c->v[VR_STEP];
#else
    return c->p[MODEL_NOISE_STEP];
#endif
}

/* The noise step of time t (model.h): floor((t - start) / h + tol), where a time within
   STEP_TOL steps, or within the TIME_TOL an importer's time may be off by, of the start of a
   step is in it; never more than half a step, where h is finer than that. */
static double step_of(const Engine *c, double t)
{
    const double h = noise_step(c);
    return floor((t - c->start) / h + fmin(0.5, STEP_TOL + TIME_TOL * fmax(1.0, fabs(t)) / h));
}

/* step_of(t) in *k; 0 when it is not in [0, 2^62). */

static int time_step(const Engine *c, double t, int64_t *k)
{
    const double q = step_of(c, t);
    if (!(q >= 0.0 && q < NOISE_STEPS)) {
        return 0;
    }
    *k = (int64_t)q;
    return 1;
}

static EngineStatus step_of_time(Engine *c, double t, int64_t *k)
{
    if (!time_step(c, t, k)) {
        return fail(c, "t=%.17g is noise step %.17g from the start time %.17g with h = %.17g, outside [0, 2^62)",
                    t, step_of(c, t), c->start, noise_step(c));
    }
    return ENGINE_OK;
}

/* Fill the model's w with the draws of step noise_k, unless it holds them already. */
static void draw(Engine *c)
{
    const uint64_t seed = (uint64_t)c->p[MODEL_NOISE_SEED]; /* an integer in [0, 2^53): check_value */
    uint64_t base;
    int i;
    if (c->drawn_k == c->noise_k && c->drawn_seed == seed) {
        return;
    }
    base = (uint64_t)c->noise_k * (uint64_t)MODEL_NW;
    for (i = 0; i < MODEL_NW; ++i) {
        c->noise[i] = noise_normal(seed, base + (uint64_t)i);
    }
    c->drawn_k = c->noise_k;
    c->drawn_seed = seed;
}
#endif

/* Co-Simulation and controllers: the draws follow the time of the values read. */
static EngineStatus noise_at_time(Engine *c)
{
#if MODEL_NW > 0
    return step_of_time(c, c->time, &c->noise_k);
#else
    (void)c;
    return ENGINE_OK;
#endif
}

/* ---------------------------------------------------------------- the model */

static EngineStatus check_finite(Engine *c, double t, const double *values, int n, long first_vr,
                                 const char *what)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(values[i])) {
            if (first_vr >= 0) {
                return fail(c, "non-finite result at t=%.17g: %s = %.17g", t,
                            variable_name(c, first_vr + i), values[i]);
            }
            return fail(c, "non-finite result at t=%.17g: %s %d = %.17g", t, what, i, values[i]);
        }
    }
    return ENGINE_OK;
}

/* dx = f(p, t, x, u, m); y, z and r land in the instance. Fails on any non-finite result. */
static EngineStatus evaluate(Engine *c, double t, const double *x, double *dx)
{
    int status;
    c->arg[0] = c->p;
    c->arg[1] = &t;
    c->arg[2] = x;
    c->arg[3] = c->u;
    c->res[0] = dx;
    c->res[1] = c->y;
    c->res[2] = c->z;
    /* Only a model with relations has the fifth input and fourth output (model.h). */
    if (MODEL_NM > 0) {
        c->arg[4] = c->m;
        c->res[3] = c->r;
    }
#if MODEL_NW > 0
    /* The draws of step noise_k, the last input. */
    draw(c);
    c->arg[MODEL_NM > 0 ? 5 : 4] = c->noise;
#endif
    /* A state that overflowed is the cause of whatever follows: name it (and its agent) first. */
    if (check_finite(c, t, x, MODEL_NX, VR_X, NULL) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    status = MODEL_EVAL(c->arg, c->res, c->iw, c->w, c->mem);
    if (status != 0) {
#ifdef MODEL_FAILURE
        return fail(c, "the generated model failed at t=%.17g: %s", t, MODEL_FAILURE(status));
#else
        return fail(c, "the generated model failed at t=%.17g", t);
#endif
    }
    if (check_finite(c, t, dx, MODEL_NX, VR_DX, NULL) != ENGINE_OK ||
        check_finite(c, t, c->y, MODEL_NY, VR_Y, NULL) != ENGINE_OK ||
        check_finite(c, t, c->z, MODEL_NZ, -1, "event indicator") != ENGINE_OK ||
        check_finite(c, t, c->r, MODEL_NM, -1, "relation") != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    return ENGINE_OK;
}

/* Latch the relations from the last evaluation; returns whether m changed (dx, y, z, r are
   then stale, computed with the old m). Off the surface m = r. At an event located exactly on
   a relation's surface (z[i] == 0.0, which CVode hits on polynomial trajectories) r would
   still give the side the state came from and the relation would stick there: the state
   arrived from the side zl[i] and is crossing, so the relation takes the far side's value,
   1 - m. A state that was already on the surface at the last latch (zl[i] == 0) keeps m. */
static int latch(Engine *c, int at_event)
{
    int i, changed = 0;
    for (i = 0; i < MODEL_NM; ++i) {
        double next = c->r[i];
        if (at_event && c->z[i] == 0.0) {
            next = c->zl[i] != 0.0 ? 1.0 - c->m[i] : c->m[i];
        }
        changed |= c->m[i] != next;
        c->m[i] = next;
        c->zl[i] = c->z[i];
    }
    if (changed) {
        c->dirty = 1;
    }
    return changed;
}

/* Initialization: evaluate and latch until the relations agree with themselves. Each
   evaluation fixes at least one more level of relations that depend on latched relations,
   so NM + 1 evaluations settle any acyclic dependence; more means a relation contradicts
   itself. Starting from m = 0 every time makes the result a function of (p, t, x, u)
   alone, not of what the importer happened to read during initialization. */
static EngineStatus settle(Engine *c)
{
    int i;
    for (i = 0; i < MODEL_NM; ++i) {
        c->m[i] = 0.0;
    }
    for (i = 0; i <= MODEL_NM; ++i) {
        if (evaluate(c, c->time, c->x, c->dx) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
        if (!latch(c, 0)) {
            c->dirty = 0;
            return ENGINE_OK;
        }
    }
    return fail(c, "relations do not settle at t=%.17g: still changing after %d evaluations", c->time,
                MODEL_NM + 1);
}

/* Bring dx, y, z, r up to date with (p, t, x, u, m) before anything reads them. */
static EngineStatus refresh(Engine *c)
{
    if (!c->dirty) {
        return ENGINE_OK;
    }
    if (c->state == S_INITIALIZATION) {
        apply_state_start(c);
        /* Model Exchange latches the step here, at the start time, and at events. */
        if (noise_at_time(c) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
        return settle(c);
    }
    if (MODEL_KIND != MODEL_KIND_ME && noise_at_time(c) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (evaluate(c, c->time, c->x, c->dx) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    c->dirty = 0;
    return ENGINE_OK;
}

/* ---------------------------------------------------------------- RK4 */

#if MODEL_HAS_STEP
static void stage(Engine *c, double a, const double *k)
{
    int i;
    for (i = 0; i < MODEL_NX; ++i) {
        c->xs[i] = c->x[i] + a * k[i];
    }
}

/* One classical RK4 step of length h from time t, inputs held. */
static EngineStatus rk4(Engine *c, double t, double h)
{
    double *k1 = c->k, *k2 = k1 + MODEL_NX, *k3 = k2 + MODEL_NX, *k4 = k3 + MODEL_NX;
    int i;
    if (evaluate(c, t, c->x, k1) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    stage(c, h / 2, k1);
    if (evaluate(c, t + h / 2, c->xs, k2) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    stage(c, h / 2, k2);
    if (evaluate(c, t + h / 2, c->xs, k3) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    stage(c, h, k3);
    if (evaluate(c, t + h, c->xs, k4) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    for (i = 0; i < MODEL_NX; ++i) {
        c->x[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
    return ENGINE_OK;
}

/* Refuse, before any substep runs, a communication step that needs more than
   MODEL_MAX_SUBSTEPS substeps of length h (model.h), or a count that is not even finite (an
   overflowing t1 - t0, a tiny h): the call must return rather than run for hours or forever.
   The count is integrate()'s: substeps start while more than STEP_TOL * h is left. */
static EngineStatus check_substeps(Engine *c, double t0, double t1, double h)
{
    const double n = ceil((t1 - t0) / h - STEP_TOL);
    if (!isfinite(n)) {
        return fail(c, "communication step %.17g at t=%.17g needs a non-finite number of RK4 substeps of "
                    "step = %.17g (at most %d per call)", t1 - t0, t0, h, MODEL_MAX_SUBSTEPS);
    }
    if (n > MODEL_MAX_SUBSTEPS) {
        return fail(c, "communication step %.17g at t=%.17g needs %.17g RK4 substeps of step = %.17g, "
                    "more than the %d one call may take", t1 - t0, t0, n, h, MODEL_MAX_SUBSTEPS);
    }
    return ENGINE_OK;
}

/* Integrate from t0 to t1 with substeps of length `step`, the last one shorter. Substep k
   starts at t0 + k * step, never at a sum of steps, so no rounding accumulates. With noise,
   substep k is noise step k0 + k, k0 that of t0, for all four of its stages (model.h). */
static EngineStatus integrate(Engine *c, double t0, double t1)
{
    const double h = c->v[VR_STEP];
    double k;
#if MODEL_NW > 0
    int64_t k0 = 0;
#endif
    if (check_substeps(c, t0, t1, h) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
#if MODEL_NW > 0
    /* The FMU's time, not the importer's t0 (within TIME_TOL of it): the step whose draws the
       outputs at this communication point showed. */
    if (step_of_time(c, c->time, &k0) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
#endif
    for (k = 0;; ++k) {
        const double t = t0 + k * h;
        const double left = t1 - t;
        const double hk = left > h * (1 - STEP_TOL) ? h : left;
        if (left <= STEP_TOL * h) {
            return ENGINE_OK;
        }
        if (t + hk == t) {
            return fail(c, "step = %.17g is too small to advance t=%.17g", h, t);
        }
#if MODEL_NW > 0
        c->noise_k = k0 + (int64_t)k;
#endif
        if (rk4(c, t, hk) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
    }
}
#endif

/* ---------------------------------------------------------------- instances */

static void *alloc(Engine *c, size_t n, size_t size)
{
    /* One element for an empty block: a NULL from the host must mean out of memory. */
    return c->host.allocate(c->host.env, n > 0 ? n : 1, size);
}

static void release(Engine *c, void *block)
{
    if (block != NULL) {
        c->host.release(c->host.env, block);
    }
}

static void free_buffers(Engine *c)
{
    release(c, c->name);
    release(c, c->v);
    release(c, (void *)c->arg);
    release(c, c->res);
    release(c, c->iw);
}

/* Allocate the name, the variables and the CasADi work vectors; 0 if out of memory. */
static int allocate_buffers(Engine *c, const char *name)
{
    casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    size_t n_real;
    MODEL_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
    n_real = (size_t)MODEL_NVR + MODEL_NZ + 5 * (size_t)MODEL_NX + 3 * (size_t)MODEL_NM + (size_t)MODEL_NW +
             (size_t)sz_w;
    c->name = alloc(c, strlen(name) + 1, 1);
    c->v = alloc(c, n_real, sizeof(double));
    c->arg = alloc(c, (size_t)sz_arg, sizeof(const casadi_real *));
    c->res = alloc(c, (size_t)sz_res, sizeof(casadi_real *));
    c->iw = alloc(c, (size_t)sz_iw, sizeof(casadi_int));
    if (!c->name || !c->v || !c->arg || !c->res || !c->iw) {
        return 0;
    }
    strcpy(c->name, name);
    c->p = c->v + VR_P;
    c->x = c->v + VR_X;
    c->dx = c->v + VR_DX;
    c->u = c->v + VR_U;
    c->y = c->v + VR_Y;
    c->z = c->v + MODEL_NVR;
    c->k = c->z + MODEL_NZ;
    c->xs = c->k + 4 * MODEL_NX;
    c->m = c->xs + MODEL_NX;
    c->r = c->m + MODEL_NM;
    c->zl = c->r + MODEL_NM;
#if MODEL_NW > 0
    c->noise = c->zl + MODEL_NM;
#endif
    c->w = c->zl + MODEL_NM + MODEL_NW;
    return 1;
}

Engine *engine_new(const EngineHost *host, const char *fn, const char *name, EngineInterface interface,
                   const char *token)
{
    const EngineInterface supported = MODEL_KIND == MODEL_KIND_ME ? ENGINE_ME : ENGINE_CS;
    Engine *c;
    if (host == NULL || host->allocate == NULL || host->release == NULL) {
        engine_log(host, name, fn, "the host's allocate and release functions are required");
        return NULL;
    }
    if (name == NULL || name[0] == '\0') {
        engine_log(host, "", fn, "an instance name is required");
        return NULL;
    }
    if (interface != supported) {
        engine_log(host, name, fn, "%s supports only %s", MODEL_IDENTIFIER,
                   supported == ENGINE_ME ? "Model Exchange" : "Co-Simulation");
        return NULL;
    }
    if (token == NULL || strcmp(token, MODEL_GUID) != 0) {
        engine_log(host, name, fn, "GUID %s does not match this binary's %s", token != NULL ? token : "(null)",
                   MODEL_GUID);
        return NULL;
    }
    c = host->allocate(host->env, 1, sizeof(Engine));
    if (c == NULL) {
        engine_log(host, name, fn, "out of memory");
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->host = *host;
    if (!allocate_buffers(c, name)) {
        free_buffers(c);
        release(c, c);
        engine_log(host, name, fn, "out of memory");
        return NULL;
    }
    MODEL_INCREF();
    c->mem = MODEL_CHECKOUT();
    if (c->mem < 0) {
        MODEL_DECREF();
        free_buffers(c);
        release(c, c);
        engine_log(host, name, fn, "no CasADi memory available");
        return NULL;
    }
    c->interface = interface;
    c->state = S_INSTANTIATED;
    c->fn = fn;
    set_defaults(c);
    return c;
}

void engine_free(Engine *c)
{
    if (c == NULL) {
        return;
    }
    MODEL_RELEASE(c->mem);
    MODEL_DECREF();
    free_buffers(c);
    release(c, c);
}

double engine_time(const Engine *c)
{
    return c->time;
}

/* ---------------------------------------------------------------- life cycle */

EngineStatus engine_setup(Engine *c, const char *fn, double start_time)
{
    if (engine_enter(c, ENGINE_SETUP_EXPERIMENT, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (!isfinite(start_time)) {
        return fail(c, "startTime = %.17g is not finite", start_time);
    }
    c->time = start_time;
#if MODEL_NW > 0
    c->start = start_time;
#endif
    c->dirty = 1;
    return ENGINE_OK;
}

EngineStatus engine_enter_initialization(Engine *c, const char *fn)
{
    if (engine_enter(c, ENGINE_ENTER_INITIALIZATION, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    c->state = S_INITIALIZATION;
    c->dirty = 1;
    return ENGINE_OK;
}

EngineStatus engine_exit_initialization(Engine *c, const char *fn)
{
    long vr;
    if (engine_enter(c, ENGINE_EXIT_INITIALIZATION, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    for (vr = VR_P; vr < VR_X; ++vr) {
        if (check_value(c, vr, c->v[vr]) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
    }
    c->dirty = 1;
    if (refresh(c) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    c->state = c->interface == ENGINE_ME ? S_EVENT : S_STEP_COMPLETE;
    return ENGINE_OK;
}

EngineStatus engine_terminate(Engine *c, const char *fn)
{
    if (engine_enter(c, ENGINE_TERMINATE, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    c->state = S_TERMINATED;
    return ENGINE_OK;
}

EngineStatus engine_reset(Engine *c, const char *fn)
{
    if (engine_enter(c, ENGINE_RESET, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    set_defaults(c);
    c->state = S_INSTANTIATED;
    return ENGINE_OK;
}

/* ---------------------------------------------------------------- variables */

EngineStatus engine_get_real(Engine *c, const char *fn, const EngineRef vr[], size_t n, double value[])
{
    size_t i;
    if (engine_enter(c, ENGINE_GET, fn) != ENGINE_OK || refs_ok(c, vr, n, value) != ENGINE_OK ||
        refresh(c) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    for (i = 0; i < n; ++i) {
        value[i] = c->v[vr[i]];
    }
    return ENGINE_OK;
}

EngineStatus engine_set_real(Engine *c, const char *fn, const EngineRef vr[], size_t n, const double value[])
{
    size_t i;
    if (engine_enter(c, ENGINE_SET, fn) != ENGINE_OK || refs_ok(c, vr, n, value) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    /* All values are checked before any is stored: a refused call changes nothing. */
    for (i = 0; i < n; ++i) {
        if (check_settable(c, (long)vr[i]) != ENGINE_OK || check_value(c, (long)vr[i], value[i]) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
    }
    for (i = 0; i < n; ++i) {
        c->v[vr[i]] = value[i];
    }
    c->dirty = 1;
    return ENGINE_OK;
}

EngineStatus engine_no_variables(Engine *c, EngineCall call, const char *fn, const EngineRef vr[], size_t n)
{
    if (engine_enter(c, call, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (n > 0) {
        return fail(c, "unknown value reference %u (the model has only Real variables)", vr != NULL ? vr[0] : 0u);
    }
    return ENGINE_OK;
}

/* ---------------------------------------------------------------- Model Exchange */

EngineStatus engine_enter_event_mode(Engine *c, const char *fn)
{
    if (engine_enter(c, ENGINE_ENTER_EVENT_MODE, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    c->state = S_EVENT;
    c->unsettled = 0;
    return ENGINE_OK;
}

/* Re-evaluate the relations at the event and latch them; *changed tells whether m moved.
   A model without relations is not evaluated here, as before relations existed. */
static EngineStatus update_relations(Engine *c, int *changed)
{
    *changed = 0;
    if (MODEL_NM == 0) {
        return ENGINE_OK;
    }
    if (refresh(c) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    *changed = latch(c, 1);
    c->unsettled = *changed ? c->unsettled + 1 : 0;
    /* NM changes in a row settle any acyclic dependence (see settle()); the importer would
       otherwise call forever. */
    if (c->unsettled > MODEL_NM) {
        return fail(c, "relations do not settle at t=%.17g: still changing after %d event iterations",
                    c->time, c->unsettled);
    }
    return ENGINE_OK;
}

/* Latch the noise step of the event's time; *changed tells whether it moved, and *next is the
   time event that ends it (model.h, "Noise"). Without noise: no change, no time event. */
static EngineStatus update_noise_step(Engine *c, int *changed, int *defined, double *next)
{
    *changed = 0;
    *defined = 0;
    *next = 0.0;
#if MODEL_NW > 0
    {
        int64_t k = 0;
        if (step_of_time(c, c->time, &k) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
        if (k != c->noise_k) {
            c->noise_k = k;
            c->dirty = 1;
            *changed = 1;
        }
        *defined = 1;
        *next = c->start + (double)(k + 1) * noise_step(c);
    }
#else
    (void)c;
#endif
    return ENGINE_OK;
}

EngineStatus engine_update_discrete_states(Engine *c, const char *fn, EngineEvent *event)
{
    int changed, stepped, timed;
    double next;
    if (engine_enter(c, ENGINE_UPDATE_DISCRETE_STATES, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (event == NULL) {
        return fail(c, "NULL eventInfo");
    }
    /* The step first: the relations are then latched on the new draws. */
    if (update_noise_step(c, &stepped, &timed, &next) != ENGINE_OK || update_relations(c, &changed) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    /* The latched relations and the noise step are the only discrete states, and the only time
       events are the noise's: the iteration is over once m is stable (the step is stable after
       one update). x never jumps, but a changed m or noise step switches the right-hand side,
       and importers restart their solver only when told that the states changed (the Modelica
       Association's fmusim with CVODE does so on no other flag): without the restart a
       multistep solver carries its history across the switch. */
    event->discrete_states_need_update = changed;
    event->terminate_simulation = 0;
    event->nominals_of_states_changed = 0;
    event->values_of_states_changed = changed || stepped;
    event->next_event_time_defined = timed;
    event->next_event_time = next;
    return ENGINE_OK;
}

EngineStatus engine_enter_continuous_time_mode(Engine *c, const char *fn)
{
    if (engine_enter(c, ENGINE_ENTER_CONTINUOUS_TIME_MODE, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    c->state = S_CONTINUOUS;
    return ENGINE_OK;
}

EngineStatus engine_completed_integrator_step(Engine *c, const char *fn, int *enter_event_mode,
                                              int *terminate_simulation)
{
    if (engine_enter(c, ENGINE_COMPLETED_INTEGRATOR_STEP, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (enter_event_mode == NULL || terminate_simulation == NULL) {
        return fail(c, "NULL result pointer");
    }
    /* Not even when a live relation differs from its latched value: on a switching surface
       that difference comes and goes with solver noise, and events on it would be chatter
       again. Only the importer's indicator crossings re-evaluate relations (model.h). */
    *enter_event_mode = 0;
    *terminate_simulation = 0;
#if MODEL_NW > 0
    /* A step that went past the noise's time event (an importer that ignored nextEventTime):
       latch the new noise step now rather than never. */
    {
        int64_t k = 0;
        *enter_event_mode = !time_step(c, c->time, &k) || k != c->noise_k;
    }
#endif
    return ENGINE_OK;
}

EngineStatus engine_set_time(Engine *c, const char *fn, double time)
{
    if (engine_enter(c, ENGINE_SET_TIME, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (!isfinite(time)) {
        return fail(c, "time = %.17g is not finite", time);
    }
    c->time = time;
    c->dirty = 1;
    return ENGINE_OK;
}

EngineStatus engine_set_states(Engine *c, const char *fn, const double x[], size_t n)
{
    int i;
    if (engine_enter(c, ENGINE_SET_STATES, fn) != ENGINE_OK || array_ok(c, x, n, MODEL_NX, "states") != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    for (i = 0; i < MODEL_NX; ++i) {
        if (check_value(c, VR_X + i, x[i]) != ENGINE_OK) {
            return ENGINE_ERROR;
        }
    }
    for (i = 0; i < MODEL_NX; ++i) {
        c->x[i] = x[i];
    }
    c->dirty = 1;
    return ENGINE_OK;
}

/* Copy `count` values of a freshly evaluated block to the caller. The block is named by its
   offset in the instance, not by pointer: the pointers are only valid once enter() has
   accepted a non-NULL instance. */
typedef enum { BLOCK_X, BLOCK_DX, BLOCK_Z } Block;

static EngineStatus get_block(Engine *c, const char *fn, Block block, double out[], size_t n)
{
    static const char *const what[] = {"states", "derivatives", "event indicators"};
    const int count = block == BLOCK_Z ? MODEL_NZ : MODEL_NX;
    const double *values;
    int i;
    if (engine_enter(c, ENGINE_GET_MODEL_ARRAY, fn) != ENGINE_OK ||
        array_ok(c, out, n, count, what[block]) != ENGINE_OK || refresh(c) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    values = block == BLOCK_X ? c->x : block == BLOCK_DX ? c->dx : c->z;
    for (i = 0; i < count; ++i) {
        out[i] = values[i];
    }
    return ENGINE_OK;
}

EngineStatus engine_get_states(Engine *c, const char *fn, double x[], size_t n)
{
    return get_block(c, fn, BLOCK_X, x, n);
}

EngineStatus engine_get_derivatives(Engine *c, const char *fn, double dx[], size_t n)
{
    return get_block(c, fn, BLOCK_DX, dx, n);
}

EngineStatus engine_get_event_indicators(Engine *c, const char *fn, double z[], size_t n)
{
    return get_block(c, fn, BLOCK_Z, z, n);
}

EngineStatus engine_get_nominals(Engine *c, const char *fn, double nominal[], size_t n)
{
    int i;
    if (engine_enter(c, ENGINE_GET_NOMINALS, fn) != ENGINE_OK ||
        array_ok(c, nominal, n, MODEL_NX, "nominals") != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    for (i = 0; i < MODEL_NX; ++i) {
        nominal[i] = 1.0;
    }
    return ENGINE_OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

EngineStatus engine_do_step(Engine *c, const char *fn, double t0, double dt)
{
    if (engine_enter(c, ENGINE_DO_STEP, fn) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
    if (!isfinite(t0) || !isfinite(dt) || !(dt > 0.0)) {
        return fail(c, "communication step %.17g at t=%.17g: need finite values and a step > 0", dt, t0);
    }
    if (fabs(t0 - c->time) > TIME_TOL * fmax(1.0, fabs(c->time))) {
        return fail(c, "currentCommunicationPoint = %.17g but the FMU is at t=%.17g", t0, c->time);
    }
    if (!isfinite(t0 + dt)) {
        return fail(c, "communication step %.17g at t=%.17g ends at a non-finite time", dt, t0);
    }
#if MODEL_HAS_STEP
    if (integrate(c, t0, t0 + dt) != ENGINE_OK) {
        return ENGINE_ERROR;
    }
#endif
    c->time = t0 + dt;
    c->dirty = 1;
    return ENGINE_OK;
}
