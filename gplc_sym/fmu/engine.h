/*
 * engine.h - the FMI-version-neutral core of the FMU: the state machine, the lazy evaluation of
 * the model (model.h), latched relations and their event iteration, parameter and value checks,
 * and the RK4 co-simulation stepping. A front end (fmi2.c for FMI 2.0) maps its API onto these
 * calls and its types onto these plain C types, so an FMI 3 front end can sit beside fmi2.c
 * over the same core.
 *
 * Conventions of every engine_* call that takes `fn`:
 * - `fn` is the front end's function name ("fmi2GetReal"); it prefixes every message, and the
 *   call first asks the state machine whether it may run now (engine_enter);
 * - it returns ENGINE_OK, or logs a message through the host and returns ENGINE_ERROR, after
 *   which the instance stays in the error state until engine_reset or engine_free;
 * - a refused call changes nothing: values are checked before any is stored.
 * The engine never knows which model it runs: sizes, tables and the CasADi entry points come
 * from model.h and the model's config.h, which only engine.c includes.
 */
#ifndef GPLC_ENGINE_H
#define GPLC_ENGINE_H

#include <stddef.h>

typedef enum { ENGINE_OK = 0, ENGINE_ERROR = 1 } EngineStatus;

/* The interface an instance was created for. */
typedef enum { ENGINE_ME = 1, ENGINE_CS = 2 } EngineInterface;

/* What the engine needs from the front end: memory and a way to report errors. `env` is passed
   back unchanged (the front end's copy of the importer's callbacks). `log` receives plain text,
   already formatted: escaping it for the importer (FMI 2.0 loggers treat it as a format) is the
   front end's business. */
typedef struct {
    void *(*allocate)(void *env, size_t n, size_t size);
    void (*release)(void *env, void *block);
    void (*log)(void *env, const char *instance, const char *message);
    void *env;
} EngineHost;

/* The calls of the state machine, each allowed in a set of states and interfaces (engine.c's
   rules table). Front ends call engine_enter with one of these for checks of their own. */
typedef enum {
    ENGINE_SET_DEBUG_LOGGING,
    ENGINE_SETUP_EXPERIMENT,
    ENGINE_ENTER_INITIALIZATION,
    ENGINE_EXIT_INITIALIZATION,
    ENGINE_TERMINATE,
    ENGINE_RESET,
    ENGINE_GET,                     /* read any variable */
    ENGINE_SET,                     /* write any variable */
    ENGINE_ENTER_EVENT_MODE,
    ENGINE_UPDATE_DISCRETE_STATES,
    ENGINE_ENTER_CONTINUOUS_TIME_MODE,
    ENGINE_COMPLETED_INTEGRATOR_STEP,
    ENGINE_SET_TIME,
    ENGINE_SET_STATES,
    ENGINE_GET_MODEL_ARRAY,         /* states, derivatives, event indicators */
    ENGINE_GET_NOMINALS,
    ENGINE_DO_STEP,
    ENGINE_GET_STATUS,
    ENGINE_CALLS
} EngineCall;

/* The outcome of one discrete-state update at an event (FMI 2.0 fmi2EventInfo, FMI 3.0 the
   outputs of fmi3UpdateDiscreteStates). */
typedef struct {
    int discrete_states_need_update;
    int terminate_simulation;
    int nominals_of_states_changed;
    int values_of_states_changed;
    int next_event_time_defined;
    double next_event_time;
} EngineEvent;

/* Value references: FMI 2.0 fmi2ValueReference and FMI 3.0 fmi3ValueReference (uint32_t) are
   both this type on every platform FMUs are built for. */
typedef unsigned int EngineRef;

typedef struct Engine Engine;

/* The longest message the engine logs, terminating NUL included. */
#define ENGINE_MESSAGE_LEN 512

#if defined(__GNUC__)
#define ENGINE_PRINTF_LIKE(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define ENGINE_PRINTF_LIKE(fmt, args)
#endif

/* Messages before an instance exists, or without one: "<fn>: <formatted text>" to host->log. */
void engine_log(const EngineHost *host, const char *instance, const char *fn, const char *fmt, ...)
    ENGINE_PRINTF_LIKE(4, 5);

/* A new instance in state "instantiated", or NULL after logging why: empty name, an interface
   the model does not support, a token (FMI 2.0 GUID) that is not this binary's, out of memory. */
Engine *engine_new(const EngineHost *host, const char *fn, const char *name, EngineInterface interface,
                   const char *token);
void engine_free(Engine *c);

/* May `call` run now? If not, log "<fn> called in state <state>" (or that the interface lacks
   it) and enter the error state. A NULL instance is an error without a message. */
EngineStatus engine_enter(Engine *c, EngineCall call, const char *fn);
/* Log "<fn of the running call>: <message>", enter the error state, return ENGINE_ERROR. */
EngineStatus engine_fail(Engine *c, const char *fmt, ...) ENGINE_PRINTF_LIKE(2, 3);
/* A call whose capability the model description declares off: always an error, saying why. */
EngineStatus engine_unsupported(Engine *c, const char *fn, const char *why);

EngineStatus engine_setup(Engine *c, const char *fn, double start_time);
EngineStatus engine_enter_initialization(Engine *c, const char *fn);
EngineStatus engine_exit_initialization(Engine *c, const char *fn);
EngineStatus engine_terminate(Engine *c, const char *fn);
EngineStatus engine_reset(Engine *c, const char *fn);

/* Real variables by value reference (model.h); the model has no variables of any other type,
   so engine_no_variables (call ENGINE_GET or ENGINE_SET) refuses every reference. */
EngineStatus engine_get_real(Engine *c, const char *fn, const EngineRef vr[], size_t n, double value[]);
EngineStatus engine_set_real(Engine *c, const char *fn, const EngineRef vr[], size_t n, const double value[]);
EngineStatus engine_no_variables(Engine *c, EngineCall call, const char *fn, const EngineRef vr[], size_t n);

/* Model Exchange. Output pointers must not be NULL (an error otherwise). */
EngineStatus engine_enter_event_mode(Engine *c, const char *fn);
EngineStatus engine_update_discrete_states(Engine *c, const char *fn, EngineEvent *event);
EngineStatus engine_enter_continuous_time_mode(Engine *c, const char *fn);
EngineStatus engine_completed_integrator_step(Engine *c, const char *fn, int *enter_event_mode,
                                              int *terminate_simulation);
EngineStatus engine_set_time(Engine *c, const char *fn, double time);
EngineStatus engine_set_states(Engine *c, const char *fn, const double x[], size_t n);
EngineStatus engine_get_states(Engine *c, const char *fn, double x[], size_t n);
EngineStatus engine_get_derivatives(Engine *c, const char *fn, double dx[], size_t n);
EngineStatus engine_get_event_indicators(Engine *c, const char *fn, double z[], size_t n);
EngineStatus engine_get_nominals(Engine *c, const char *fn, double nominal[], size_t n);

/* Co-Simulation: advance from t0 (the engine's time) by dt > 0 with RK4 substeps; at most
   MODEL_MAX_SUBSTEPS of them in one call (model.h). */
EngineStatus engine_do_step(Engine *c, const char *fn, double t0, double dt);

/* The instance's time: the last communication point reached, or the time last set. */
double engine_time(const Engine *c);

#endif
