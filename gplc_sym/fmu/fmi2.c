/*
 * fmi2.c - one hand-written, model-agnostic FMI 2.0 implementation for every model that
 * follows model.h: Model Exchange and Co-Simulation from the same source, the model's kind
 * and sizes from its config.h.
 *
 * Rules this file keeps:
 * - Every fmi2 function first asks a table whether it may run in the instance's current
 *   state and interface (enter()); if not it logs "fmi2X called in state Y" and fails.
 * - Every failure logs a message (category logStatusError) and returns fmi2Error, and the
 *   instance then stays in the error state until fmi2Reset or fmi2FreeInstance, as FMI 2.0
 *   prescribes after fmi2Error.
 * - Bad values never enter the instance: a non-finite value, a non-positive positive
 *   parameter or step is refused before anything is stored, and a non-finite result of the
 *   model is an error, never a value returned with fmi2OK.
 * - Outputs, derivatives and event indicators are evaluated lazily from the current
 *   (p, t, x, u) and the latched relations m when they are read, so a read always matches
 *   the state and inputs. m changes only in initialization and in fmi2NewDiscreteStates
 *   (model.h, "Latched relations").
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#if defined(__GNUC__)
#define PRINTF_LIKE(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define PRINTF_LIKE(fmt, args)
#endif

#define MESSAGE_LEN 512
#define LOG_CATEGORY "logStatusError"

/* A communication step ends within STEP_TOL * step of a substep boundary: the rounding of
   the importer's time arithmetic must not turn a whole number of substeps into one more
   substep of length ~1e-16. */
#define STEP_TOL 1e-9
/* The importer's currentCommunicationPoint must match the FMU time to this relative
   tolerance; a larger gap means the importer lost track of time. */
#define TIME_TOL 1e-9

/* FMI 2.0 states, one bit each, so the states a function may run in form one mask. */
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

enum { IF_ME = 1, IF_CS = 2, IF_BOTH = IF_ME | IF_CS };

typedef enum {
    F_SetDebugLogging, F_SetupExperiment, F_EnterInitializationMode, F_ExitInitializationMode,
    F_Terminate, F_Reset, F_GetReal, F_GetInteger, F_GetBoolean, F_GetString, F_SetReal,
    F_SetInteger, F_SetBoolean, F_SetString, F_EnterEventMode, F_NewDiscreteStates,
    F_EnterContinuousTimeMode, F_CompletedIntegratorStep, F_SetTime, F_SetContinuousStates,
    F_GetDerivatives, F_GetEventIndicators, F_GetContinuousStates,
    F_GetNominalsOfContinuousStates, F_DoStep, F_GetStatus, F_GetRealStatus,
    F_GetIntegerStatus, F_GetBooleanStatus, F_GetStringStatus, F_COUNT
} Function;

/* The FMI 2.0 state machine: where each function may run. Functions whose capability
   modelDescription.xml declares off are not here: they always fail (unsupported()). */
typedef struct {
    const char *name;
    int states;     /* mask of the states the function may run in */
    int interfaces; /* IF_ME, IF_CS or both */
} Rule;

static const Rule rules[F_COUNT] = {
    [F_SetDebugLogging] = {"fmi2SetDebugLogging", S_LIVE | S_ERROR, IF_BOTH},
    [F_SetupExperiment] = {"fmi2SetupExperiment", S_INSTANTIATED, IF_BOTH},
    [F_EnterInitializationMode] = {"fmi2EnterInitializationMode", S_INSTANTIATED, IF_BOTH},
    [F_ExitInitializationMode] = {"fmi2ExitInitializationMode", S_INITIALIZATION, IF_BOTH},
    [F_Terminate] = {"fmi2Terminate", S_RUNNING, IF_BOTH},
    [F_Reset] = {"fmi2Reset", S_LIVE | S_ERROR, IF_BOTH},
    [F_GetReal] = {"fmi2GetReal", S_READABLE, IF_BOTH},
    [F_GetInteger] = {"fmi2GetInteger", S_READABLE, IF_BOTH},
    [F_GetBoolean] = {"fmi2GetBoolean", S_READABLE, IF_BOTH},
    [F_GetString] = {"fmi2GetString", S_READABLE, IF_BOTH},
    [F_SetReal] = {"fmi2SetReal", S_WRITABLE, IF_BOTH},
    [F_SetInteger] = {"fmi2SetInteger", S_WRITABLE, IF_BOTH},
    [F_SetBoolean] = {"fmi2SetBoolean", S_WRITABLE, IF_BOTH},
    [F_SetString] = {"fmi2SetString", S_WRITABLE, IF_BOTH},
    [F_EnterEventMode] = {"fmi2EnterEventMode", S_EVENT | S_CONTINUOUS, IF_ME},
    [F_NewDiscreteStates] = {"fmi2NewDiscreteStates", S_EVENT, IF_ME},
    [F_EnterContinuousTimeMode] = {"fmi2EnterContinuousTimeMode", S_EVENT, IF_ME},
    [F_CompletedIntegratorStep] = {"fmi2CompletedIntegratorStep", S_CONTINUOUS, IF_ME},
    [F_SetTime] = {"fmi2SetTime", S_EVENT | S_CONTINUOUS, IF_ME},
    [F_SetContinuousStates] = {"fmi2SetContinuousStates", S_CONTINUOUS, IF_ME},
    [F_GetDerivatives] = {"fmi2GetDerivatives", S_READABLE, IF_ME},
    [F_GetEventIndicators] = {"fmi2GetEventIndicators", S_READABLE, IF_ME},
    [F_GetContinuousStates] = {"fmi2GetContinuousStates", S_READABLE, IF_ME},
    [F_GetNominalsOfContinuousStates] = {"fmi2GetNominalsOfContinuousStates",
                                         S_INSTANTIATED | S_READABLE, IF_ME},
    [F_DoStep] = {"fmi2DoStep", S_STEP_COMPLETE, IF_CS},
    [F_GetStatus] = {"fmi2GetStatus", S_STEP_COMPLETE | S_TERMINATED, IF_CS},
    [F_GetRealStatus] = {"fmi2GetRealStatus", S_STEP_COMPLETE | S_TERMINATED, IF_CS},
    [F_GetIntegerStatus] = {"fmi2GetIntegerStatus", S_STEP_COMPLETE | S_TERMINATED, IF_CS},
    [F_GetBooleanStatus] = {"fmi2GetBooleanStatus", S_STEP_COMPLETE | S_TERMINATED, IF_CS},
    [F_GetStringStatus] = {"fmi2GetStringStatus", S_STEP_COMPLETE | S_TERMINATED, IF_CS},
};

typedef struct {
    fmi2CallbackFunctions cb; /* a copy: the importer's struct need not outlive fmi2Instantiate */
    char *name;
    fmi2Type type;
    State state;
    const char *fn; /* the fmi2 function running, to prefix messages */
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
    int unsettled;  /* fmi2NewDiscreteStates calls in a row that changed m */
    const casadi_real **arg;
    casadi_real **res;
    casadi_int *iw;
    casadi_real *w;
    int mem;
} Instance;

/* ---------------------------------------------------------------- messages and states */

/* FMI 2.0 loggers treat the message as a printf format (with the logger's variadic
   arguments): a literal '%' must reach them as "%%". */
static void escape_percent(const char *text, char *out, size_t size)
{
    size_t n = 0;
    for (; *text != '\0' && n + 2 < size; ++text) {
        if (*text == '%') {
            out[n++] = '%';
        }
        out[n++] = *text;
    }
    out[n] = '\0';
}

static void vlog(const fmi2CallbackFunctions *cb, fmi2String instance, const char *fn,
                 const char *fmt, va_list ap)
{
    char message[MESSAGE_LEN], escaped[2 * MESSAGE_LEN];
    int n = 0;
    if (cb == NULL || cb->logger == NULL) {
        return;
    }
    if (fn != NULL) {
        n = snprintf(message, sizeof message, "%s: ", fn);
        if (n < 0 || (size_t)n >= sizeof message) {
            n = 0;
        }
    }
    vsnprintf(message + n, sizeof message - (size_t)n, fmt, ap);
    escape_percent(message, escaped, sizeof escaped);
    cb->logger(cb->componentEnvironment, instance, fmi2Error, LOG_CATEGORY, escaped);
}

/* Log before an instance exists (fmi2Instantiate refusing its arguments). */
static void PRINTF_LIKE(3, 4) log_early(const fmi2CallbackFunctions *cb, fmi2String instance,
                                        const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(cb, instance, "fmi2Instantiate", fmt, ap);
    va_end(ap);
}

static fmi2Status vfail(Instance *c, const char *fn, const char *fmt, va_list ap)
{
    vlog(&c->cb, c->name, fn, fmt, ap);
    c->state = S_ERROR;
    return fmi2Error;
}

/* Log "<fmi2 function>: <message>", enter the error state, return fmi2Error. */
static fmi2Status PRINTF_LIKE(2, 3) fail(Instance *c, const char *fmt, ...)
{
    fmi2Status status;
    va_list ap;
    va_start(ap, fmt);
    status = vfail(c, c->fn, fmt, ap);
    va_end(ap);
    return status;
}

/* As fail(), with the message exactly as given. */
static fmi2Status PRINTF_LIKE(2, 3) fail_bare(Instance *c, const char *fmt, ...)
{
    fmi2Status status;
    va_list ap;
    va_start(ap, fmt);
    status = vfail(c, NULL, fmt, ap);
    va_end(ap);
    return status;
}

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

/* May function f run on instance c now? If not, log why and put c in the error state. */
static int enter(Instance *c, Function f)
{
    const Rule *rule = &rules[f];
    int interface;
    if (c == NULL) {
        return 0;
    }
    c->fn = rule->name;
    interface = c->type == fmi2ModelExchange ? IF_ME : IF_CS;
    if (!(rule->interfaces & interface)) {
        fail(c, "not available to a %s instance", interface == IF_ME ? "Model Exchange" : "Co-Simulation");
        return 0;
    }
    if (!(rule->states & (int)c->state)) {
        fail_bare(c, "%s called in state %s", rule->name, state_name(c->state));
        return 0;
    }
    return 1;
}

/* A function whose capability modelDescription.xml declares off: always an error. */
static fmi2Status unsupported(fmi2Component comp, const char *fn, const char *why)
{
    Instance *c = comp;
    if (c == NULL) {
        return fmi2Error;
    }
    c->fn = fn;
    return fail(c, "not supported (%s)", why);
}

/* A caller's array must hold exactly the model's count; NULL is fine only when empty. */
static int array_ok(Instance *c, const void *array, size_t n, int expected, const char *what)
{
    if (n != (size_t)expected) {
        fail(c, "%zu %s given, the model has %d", n, what, expected);
        return 0;
    }
    if (n > 0 && array == NULL) {
        fail(c, "NULL array of %s", what);
        return 0;
    }
    return 1;
}

static int refs_ok(Instance *c, const fmi2ValueReference vr[], size_t nvr, const void *values)
{
    size_t i;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        fail(c, "NULL value reference or value array");
        return 0;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= (fmi2ValueReference)MODEL_NVR) {
            fail(c, "unknown value reference %u", vr[i]);
            return 0;
        }
    }
    return 1;
}

/* ---------------------------------------------------------------- the model */

static int must_be_positive(long vr)
{
    int i;
    if (MODEL_HAS_STEP && vr == VR_STEP) {
        return 1;
    }
    for (i = 0; i < MODEL_NPOSITIVE; ++i) {
        if (vr == VR_P + model_positive[i]) {
            return 1;
        }
    }
    return 0;
}

/* Refuse a value that would make the model meaningless, naming the variable. */
static fmi2Status check_value(Instance *c, long vr, double value)
{
    if (!isfinite(value)) {
        return fail(c, "%s (vr %ld) = %.17g is not finite", model_variable_name[vr], vr, value);
    }
    if (must_be_positive(vr) && !(value > 0.0)) {
        return fail(c, "parameter %s (vr %ld) = %.17g must be > 0", model_variable_name[vr], vr, value);
    }
    return fmi2OK;
}

/* States start from parameters (model.h). */
static void apply_state_start(Instance *c)
{
    int i;
    for (i = 0; i < MODEL_NX; ++i) {
        c->x[i] = model_state_start[i] >= 0 ? c->p[model_state_start[i]] : 0.0;
    }
}

static void set_defaults(Instance *c)
{
    int i;
    for (i = 0; i < MODEL_NP; ++i) {
        c->p[i] = model_parameter_default[i];
    }
#if MODEL_HAS_STEP
    c->v[VR_STEP] = MODEL_STEP_DEFAULT;
#endif
    apply_state_start(c);
    for (i = 0; i < MODEL_NU; ++i) {
        c->u[i] = model_input_start[i];
    }
    c->time = 0.0;
    c->dirty = 1;
    c->unsettled = 0;
}

static fmi2Status check_finite(Instance *c, double t, const double *values, int n, long first_vr,
                               const char *what)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(values[i])) {
            if (first_vr >= 0) {
                return fail(c, "non-finite result at t=%.17g: %s = %.17g", t,
                            model_variable_name[first_vr + i], values[i]);
            }
            return fail(c, "non-finite result at t=%.17g: %s %d = %.17g", t, what, i, values[i]);
        }
    }
    return fmi2OK;
}

/* dx = f(p, t, x, u, m); y, z and r land in the instance. Fails on any non-finite result. */
static fmi2Status evaluate(Instance *c, double t, const double *x, double *dx)
{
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
    if (MODEL_EVAL(c->arg, c->res, c->iw, c->w, c->mem) != 0) {
        return fail(c, "the generated model failed at t=%.17g", t);
    }
    if (check_finite(c, t, dx, MODEL_NX, VR_DX, NULL) != fmi2OK ||
        check_finite(c, t, c->y, MODEL_NY, VR_Y, NULL) != fmi2OK ||
        check_finite(c, t, c->z, MODEL_NZ, -1, "event indicator") != fmi2OK ||
        check_finite(c, t, c->r, MODEL_NM, -1, "relation") != fmi2OK) {
        return fmi2Error;
    }
    return fmi2OK;
}

/* Latch the relations from the last evaluation; returns whether m changed (dx, y, z, r are
   then stale, computed with the old m). Off the surface m = r. At an event located exactly on
   a relation's surface (z[i] == 0.0, which CVode hits on polynomial trajectories) r would
   still give the side the state came from and the relation would stick there: the state
   arrived from the side zl[i] and is crossing, so the relation takes the far side's value,
   1 - m. A state that was already on the surface at the last latch (zl[i] == 0) keeps m. */
static int latch(Instance *c, int at_event)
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
static fmi2Status settle(Instance *c)
{
    int i;
    for (i = 0; i < MODEL_NM; ++i) {
        c->m[i] = 0.0;
    }
    for (i = 0; i <= MODEL_NM; ++i) {
        if (evaluate(c, c->time, c->x, c->dx) != fmi2OK) {
            return fmi2Error;
        }
        if (!latch(c, 0)) {
            c->dirty = 0;
            return fmi2OK;
        }
    }
    return fail(c, "relations do not settle at t=%.17g: still changing after %d evaluations", c->time,
                MODEL_NM + 1);
}

/* Bring dx, y, z, r up to date with (p, t, x, u, m) before anything reads them. */
static fmi2Status refresh(Instance *c)
{
    if (!c->dirty) {
        return fmi2OK;
    }
    if (c->state == S_INITIALIZATION) {
        apply_state_start(c);
        return settle(c);
    }
    if (evaluate(c, c->time, c->x, c->dx) != fmi2OK) {
        return fmi2Error;
    }
    c->dirty = 0;
    return fmi2OK;
}

#if MODEL_HAS_STEP
static void stage(Instance *c, double a, const double *k)
{
    int i;
    for (i = 0; i < MODEL_NX; ++i) {
        c->xs[i] = c->x[i] + a * k[i];
    }
}

/* One classical RK4 step of length h from time t, inputs held. */
static fmi2Status rk4(Instance *c, double t, double h)
{
    double *k1 = c->k, *k2 = k1 + MODEL_NX, *k3 = k2 + MODEL_NX, *k4 = k3 + MODEL_NX;
    int i;
    if (evaluate(c, t, c->x, k1) != fmi2OK) {
        return fmi2Error;
    }
    stage(c, h / 2, k1);
    if (evaluate(c, t + h / 2, c->xs, k2) != fmi2OK) {
        return fmi2Error;
    }
    stage(c, h / 2, k2);
    if (evaluate(c, t + h / 2, c->xs, k3) != fmi2OK) {
        return fmi2Error;
    }
    stage(c, h, k3);
    if (evaluate(c, t + h, c->xs, k4) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < MODEL_NX; ++i) {
        c->x[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
    return fmi2OK;
}

/* Integrate from t0 to t1 with substeps of length `step`, the last one shorter. Substep k
   starts at t0 + k * step, never at a sum of steps, so no rounding accumulates. */
static fmi2Status integrate(Instance *c, double t0, double t1)
{
    const double h = c->v[VR_STEP];
    double k;
    for (k = 0;; ++k) {
        const double t = t0 + k * h;
        const double left = t1 - t;
        const double hk = left > h * (1 - STEP_TOL) ? h : left;
        if (left <= STEP_TOL * h) {
            return fmi2OK;
        }
        if (t + hk == t) {
            return fail(c, "step = %.17g is too small to advance t=%.17g", h, t);
        }
        if (rk4(c, t, hk) != fmi2OK) {
            return fmi2Error;
        }
    }
}
#endif

/* ---------------------------------------------------------------- instances */

static void *alloc(const fmi2CallbackFunctions *cb, size_t n, size_t size)
{
    /* One element for an empty block: a NULL from the importer must mean out of memory. */
    return cb->allocateMemory(n > 0 ? n : 1, size);
}

static void release(const fmi2CallbackFunctions *cb, void *p)
{
    if (p != NULL) {
        cb->freeMemory(p);
    }
}

static void free_instance(Instance *c)
{
    const fmi2CallbackFunctions cb = c->cb;
    release(&cb, c->name);
    release(&cb, c->v);
    release(&cb, (void *)c->arg);
    release(&cb, c->res);
    release(&cb, c->iw);
    release(&cb, c);
}

/* Allocate the name, the variables and the CasADi work vectors; 0 if out of memory. */
static int allocate_buffers(Instance *c, fmi2String name)
{
    casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    size_t n_real;
    MODEL_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
    n_real = (size_t)MODEL_NVR + MODEL_NZ + 5 * (size_t)MODEL_NX + 3 * (size_t)MODEL_NM + (size_t)sz_w;
    c->name = alloc(&c->cb, strlen(name) + 1, 1);
    c->v = alloc(&c->cb, n_real, sizeof(double));
    c->arg = alloc(&c->cb, (size_t)sz_arg, sizeof(const casadi_real *));
    c->res = alloc(&c->cb, (size_t)sz_res, sizeof(casadi_real *));
    c->iw = alloc(&c->cb, (size_t)sz_iw, sizeof(casadi_int));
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
    c->w = c->zl + MODEL_NM;
    return 1;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    const fmi2Type supported = MODEL_KIND == MODEL_KIND_ME ? fmi2ModelExchange : fmi2CoSimulation;
    Instance *c;
    (void)fmuResourceLocation; /* the model needs no resources */
    (void)visible;             /* there is nothing to show */
    (void)loggingOn;           /* errors are the only messages, and always logged */
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        log_early(functions, instanceName, "the allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_early(functions, "", "an instance name is required");
        return NULL;
    }
    if (fmuType != supported) {
        log_early(functions, instanceName, "%s supports only %s", MODEL_IDENTIFIER,
                  supported == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_early(functions, instanceName, "GUID %s does not match this binary's %s",
                  fmuGUID != NULL ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    c = functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) {
        log_early(functions, instanceName, "out of memory");
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->cb = *functions;
    if (!allocate_buffers(c, instanceName)) {
        free_instance(c);
        log_early(functions, instanceName, "out of memory");
        return NULL;
    }
    MODEL_INCREF();
    c->mem = MODEL_CHECKOUT();
    if (c->mem < 0) {
        MODEL_DECREF();
        free_instance(c);
        log_early(functions, instanceName, "no CasADi memory available");
        return NULL;
    }
    c->type = fmuType;
    c->state = S_INSTANTIATED;
    c->fn = "fmi2Instantiate";
    set_defaults(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = comp;
    if (c == NULL) {
        return;
    }
    MODEL_RELEASE(c->mem);
    MODEL_DECREF();
    free_instance(c);
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = comp;
    size_t i;
    (void)loggingOn; /* errors are the only messages, and always logged */
    if (!enter(c, F_SetDebugLogging)) {
        return fmi2Error;
    }
    if (nCategories > 0 && categories == NULL) {
        return fail(c, "NULL array of categories");
    }
    for (i = 0; i < nCategories; ++i) {
        if (categories[i] == NULL || strcmp(categories[i], LOG_CATEGORY) != 0) {
            return fail(c, "unknown log category %s (the only one is " LOG_CATEGORY ")",
                        categories[i] != NULL ? categories[i] : "(null)");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = comp;
    (void)toleranceDefined; /* RK4 with a fixed step has no tolerance */
    (void)tolerance;
    (void)stopTimeDefined; /* the FMU runs as long as it is asked to */
    (void)stopTime;
    if (!enter(c, F_SetupExperiment)) {
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        return fail(c, "startTime = %.17g is not finite", startTime);
    }
    c->time = startTime;
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = comp;
    if (!enter(c, F_EnterInitializationMode)) {
        return fmi2Error;
    }
    c->state = S_INITIALIZATION;
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = comp;
    long vr;
    if (!enter(c, F_ExitInitializationMode)) {
        return fmi2Error;
    }
    for (vr = VR_P; vr < VR_X; ++vr) {
        if (check_value(c, vr, c->v[vr]) != fmi2OK) {
            return fmi2Error;
        }
    }
    c->dirty = 1;
    if (refresh(c) != fmi2OK) {
        return fmi2Error;
    }
    c->state = c->type == fmi2ModelExchange ? S_EVENT : S_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = comp;
    if (!enter(c, F_Terminate)) {
        return fmi2Error;
    }
    c->state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = comp;
    if (!enter(c, F_Reset)) {
        return fmi2Error;
    }
    set_defaults(c);
    c->state = S_INSTANTIATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------- variables */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *c = comp;
    size_t i;
    if (!enter(c, F_GetReal) || !refs_ok(c, vr, nvr, value) || refresh(c) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        value[i] = c->v[vr[i]];
    }
    return fmi2OK;
}

/* May variable vr be set now? Parameters are fixed after initialization, inputs always
   settable, everything else is calculated by the FMU. */
static fmi2Status check_settable(Instance *c, long vr)
{
    if (vr < VR_X) {
        if (c->state & (S_INSTANTIATED | S_INITIALIZATION)) {
            return fmi2OK;
        }
        return fail(c, "parameter %s (vr %ld) has variability fixed: it cannot be set in state %s",
                    model_variable_name[vr], vr, state_name(c->state));
    }
    if (vr >= VR_U && vr < VR_Y) {
        return fmi2OK;
    }
    return fail(c, "%s (vr %ld) is calculated by the FMU and cannot be set", model_variable_name[vr], vr);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = comp;
    size_t i;
    if (!enter(c, F_SetReal) || !refs_ok(c, vr, nvr, value)) {
        return fmi2Error;
    }
    /* All values are checked before any is stored: a refused call changes nothing. */
    for (i = 0; i < nvr; ++i) {
        if (check_settable(c, (long)vr[i]) != fmi2OK || check_value(c, (long)vr[i], value[i]) != fmi2OK) {
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        c->v[vr[i]] = value[i];
    }
    c->dirty = 1;
    return fmi2OK;
}

/* The model has only Real variables: any other reference is unknown. */
static fmi2Status no_variables(Instance *c, Function f, const fmi2ValueReference vr[], size_t nvr)
{
    if (!enter(c, f)) {
        return fmi2Error;
    }
    if (nvr > 0) {
        return fail(c, "unknown value reference %u (the model has only Real variables)",
                    vr != NULL ? vr[0] : 0u);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)value;
    return no_variables(comp, F_GetInteger, vr, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)value;
    return no_variables(comp, F_GetBoolean, vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    return no_variables(comp, F_GetString, vr, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void)value;
    return no_variables(comp, F_SetInteger, vr, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)value;
    return no_variables(comp, F_SetBoolean, vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return no_variables(comp, F_SetString, vr, nvr);
}

/* ---------------------------------------------------------------- capabilities declared off */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return unsupported(comp, "fmi2GetFMUstate", "canGetAndSetFMUstate=false");
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return unsupported(comp, "fmi2SetFMUstate", "canGetAndSetFMUstate=false");
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return unsupported(comp, "fmi2FreeFMUstate", "canGetAndSetFMUstate=false");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return unsupported(comp, "fmi2SerializedFMUstateSize", "canSerializeFMUstate=false");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return unsupported(comp, "fmi2SerializeFMUstate", "canSerializeFMUstate=false");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return unsupported(comp, "fmi2DeSerializeFMUstate", "canSerializeFMUstate=false");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(comp, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative=false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(comp, "fmi2SetRealInputDerivatives", "canInterpolateInputs=false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(comp, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=0");
}

/* ---------------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    Instance *c = comp;
    if (!enter(c, F_EnterEventMode)) {
        return fmi2Error;
    }
    c->state = S_EVENT;
    c->unsettled = 0;
    return fmi2OK;
}

/* Re-evaluate the relations at the event and latch them; *changed tells whether m moved.
   A model without relations is not evaluated here, as before relations existed. */
static fmi2Status update_relations(Instance *c, int *changed)
{
    *changed = 0;
    if (MODEL_NM == 0) {
        return fmi2OK;
    }
    if (refresh(c) != fmi2OK) {
        return fmi2Error;
    }
    *changed = latch(c, 1);
    c->unsettled = *changed ? c->unsettled + 1 : 0;
    /* NM changes in a row settle any acyclic dependence (see settle()); the importer would
       otherwise call forever. */
    if (c->unsettled > MODEL_NM) {
        return fail(c, "relations do not settle at t=%.17g: still changing after %d event iterations",
                    c->time, c->unsettled);
    }
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *eventInfo)
{
    Instance *c = comp;
    int changed;
    if (!enter(c, F_NewDiscreteStates)) {
        return fmi2Error;
    }
    if (eventInfo == NULL) {
        return fail(c, "NULL eventInfo");
    }
    if (update_relations(c, &changed) != fmi2OK) {
        return fmi2Error;
    }
    /* The latched relations are the only discrete states, x never jumps and there are no
       time events: the iteration is over once m is stable. */
    eventInfo->newDiscreteStatesNeeded = changed ? fmi2True : fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    Instance *c = comp;
    if (!enter(c, F_EnterContinuousTimeMode)) {
        return fmi2Error;
    }
    c->state = S_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *c = comp;
    (void)noSetFMUStatePriorToCurrentPoint; /* no FMU states are kept */
    if (!enter(c, F_CompletedIntegratorStep)) {
        return fmi2Error;
    }
    if (enterEventMode == NULL || terminateSimulation == NULL) {
        return fail(c, "NULL result pointer");
    }
    /* Not even when a live relation differs from its latched value: on a switching surface
       that difference comes and goes with solver noise, and events on it would be chatter
       again. Only the importer's indicator crossings re-evaluate relations (model.h). */
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = comp;
    if (!enter(c, F_SetTime)) {
        return fmi2Error;
    }
    if (!isfinite(time)) {
        return fail(c, "time = %.17g is not finite", time);
    }
    c->time = time;
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = comp;
    int i;
    if (!enter(c, F_SetContinuousStates) || !array_ok(c, x, nx, MODEL_NX, "states")) {
        return fmi2Error;
    }
    for (i = 0; i < MODEL_NX; ++i) {
        if (check_value(c, VR_X + i, x[i]) != fmi2OK) {
            return fmi2Error;
        }
    }
    for (i = 0; i < MODEL_NX; ++i) {
        c->x[i] = x[i];
    }
    c->dirty = 1;
    return fmi2OK;
}

/* Copy n values of a freshly evaluated block to the caller. */
static fmi2Status get_block(Instance *c, Function f, const double *block, int count, fmi2Real out[],
                            size_t n, const char *what)
{
    int i;
    if (!enter(c, f) || !array_ok(c, out, n, count, what) || refresh(c) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < count; ++i) {
        out[i] = block[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = comp;
    return get_block(c, F_GetDerivatives, c != NULL ? c->dx : NULL, MODEL_NX, derivatives, nx, "derivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    Instance *c = comp;
    return get_block(c, F_GetEventIndicators, c != NULL ? c->z : NULL, MODEL_NZ, eventIndicators, ni,
                     "event indicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = comp;
    return get_block(c, F_GetContinuousStates, c != NULL ? c->x : NULL, MODEL_NX, x, nx, "states");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx)
{
    Instance *c = comp;
    int i;
    if (!enter(c, F_GetNominalsOfContinuousStates) || !array_ok(c, x_nominal, nx, MODEL_NX, "nominals")) {
        return fmi2Error;
    }
    for (i = 0; i < MODEL_NX; ++i) {
        x_nominal[i] = 1.0;
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = comp;
    const double t0 = currentCommunicationPoint, dt = communicationStepSize;
    (void)noSetFMUStatePriorToCurrentPoint; /* no FMU states are kept */
    if (!enter(c, F_DoStep)) {
        return fmi2Error;
    }
    if (!isfinite(t0) || !isfinite(dt) || !(dt > 0.0)) {
        return fail(c, "communication step %.17g at t=%.17g: need finite values and a step > 0", dt, t0);
    }
    if (fabs(t0 - c->time) > TIME_TOL * fmax(1.0, fabs(c->time))) {
        return fail(c, "currentCommunicationPoint = %.17g but the FMU is at t=%.17g", t0, c->time);
    }
#if MODEL_HAS_STEP
    if (integrate(c, t0, t0 + dt) != fmi2OK) {
        return fmi2Error;
    }
#endif
    c->time = t0 + dt;
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    return unsupported(comp, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending, so no step is pending");
}

/* Steps never run asynchronously, so only the last successful time and "not terminated"
   are meaningful; every other status kind is discarded as FMI 2.0 allows. */
fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return enter(comp, F_GetStatus) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = comp;
    if (!enter(c, F_GetRealStatus)) {
        return fmi2Error;
    }
    if (s != fmi2LastSuccessfulTime || value == NULL) {
        return fmi2Discard;
    }
    *value = c->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return enter(comp, F_GetIntegerStatus) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = comp;
    if (!enter(c, F_GetBooleanStatus)) {
        return fmi2Error;
    }
    if (s != fmi2Terminated || value == NULL) {
        return fmi2Discard;
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return enter(comp, F_GetStringStatus) ? fmi2Discard : fmi2Error;
}
