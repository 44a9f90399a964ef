/*
 * fmi2.c - the FMI 2.0 front end: every fmi2* function of fmi2Functions.h, mapped onto the
 * version-neutral core (engine.h), which holds the state machine, the model, its latched
 * relations and the RK4 stepping. What lives here is only what FMI 2.0 itself defines: its
 * types and status codes, the importer's callbacks (memory, and a logger that takes a printf
 * format), fmi2EventInfo, the status queries of Co-Simulation, and which optional
 * capabilities the model description declares off.
 *
 * Every failure is logged (category logStatusError) and returns fmi2Error; the instance then
 * stays in the error state until fmi2Reset or fmi2FreeInstance, as FMI 2.0 prescribes.
 */
#include <string.h>

#include "engine.h"
#include "fmi2Functions.h"

#define LOG_CATEGORY "logStatusError"

/* What an fmi2Component points to. */
typedef struct {
    fmi2CallbackFunctions cb; /* a copy: the importer's struct need not outlive fmi2Instantiate */
    Engine *engine;
} Component;

/* ---------------------------------------------------------------- the engine's host */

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

/* The host functions get the component's (or, in fmi2Instantiate, the importer's) callbacks
   as env. */
static void *host_allocate(void *env, size_t n, size_t size)
{
    const fmi2CallbackFunctions *cb = env;
    return cb->allocateMemory(n, size);
}

static void host_release(void *env, void *block)
{
    const fmi2CallbackFunctions *cb = env;
    cb->freeMemory(block);
}

static void host_log(void *env, const char *instance, const char *message)
{
    const fmi2CallbackFunctions *cb = env;
    char escaped[2 * ENGINE_MESSAGE_LEN];
    if (cb == NULL || cb->logger == NULL) {
        return;
    }
    escape_percent(message, escaped, sizeof escaped);
    cb->logger(cb->componentEnvironment, instance, fmi2Error, LOG_CATEGORY, escaped);
}

static EngineHost host_of(const fmi2CallbackFunctions *cb)
{
    EngineHost host;
    host.allocate = host_allocate;
    host.release = host_release;
    host.log = host_log;
    host.env = (void *)cb; /* only ever read through the const pointer again */
    return host;
}

static Engine *engine_of(fmi2Component comp)
{
    return comp != NULL ? ((Component *)comp)->engine : NULL;
}

static fmi2Status status(EngineStatus s)
{
    return s == ENGINE_OK ? fmi2OK : fmi2Error;
}

/* ---------------------------------------------------------------- instances */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    const char *fn = "fmi2Instantiate";
    const char *name = instanceName != NULL ? instanceName : "";
    EngineInterface interface = fmuType == fmi2ModelExchange ? ENGINE_ME : ENGINE_CS;
    EngineHost host;
    Component *comp;
    (void)fmuResourceLocation; /* the model needs no resources */
    (void)visible;             /* there is nothing to show */
    (void)loggingOn;           /* errors are the only messages, and always logged */
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        host = host_of(functions);
        engine_log(&host, name, fn, "the allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        host = host_of(functions);
        engine_log(&host, name, fn, "unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    comp = functions->allocateMemory(1, sizeof(Component));
    if (comp == NULL) {
        host = host_of(functions);
        engine_log(&host, name, fn, "out of memory");
        return NULL;
    }
    comp->cb = *functions;
    host = host_of(&comp->cb);
    comp->engine = engine_new(&host, fn, instanceName, interface, fmuGUID);
    if (comp->engine == NULL) {
        functions->freeMemory(comp);
        return NULL;
    }
    return comp;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Component *c = comp;
    fmi2CallbackFreeMemory free_memory;
    if (c == NULL) {
        return;
    }
    free_memory = c->cb.freeMemory;
    engine_free(c->engine); /* releases through c->cb, so c goes last */
    free_memory(c);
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
    Engine *e = engine_of(comp);
    size_t i;
    (void)loggingOn; /* errors are the only messages, and always logged */
    if (engine_enter(e, ENGINE_SET_DEBUG_LOGGING, "fmi2SetDebugLogging") != ENGINE_OK) {
        return fmi2Error;
    }
    if (nCategories > 0 && categories == NULL) {
        return status(engine_fail(e, "NULL array of categories"));
    }
    for (i = 0; i < nCategories; ++i) {
        if (categories[i] == NULL || strcmp(categories[i], LOG_CATEGORY) != 0) {
            return status(engine_fail(e, "unknown log category %s (the only one is " LOG_CATEGORY ")",
                                      categories[i] != NULL ? categories[i] : "(null)"));
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; /* RK4 with a fixed step has no tolerance */
    (void)tolerance;
    (void)stopTimeDefined; /* the FMU runs as long as it is asked to */
    (void)stopTime;
    return status(engine_setup(engine_of(comp), "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    return status(engine_enter_initialization(engine_of(comp), "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    return status(engine_exit_initialization(engine_of(comp), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    return status(engine_terminate(engine_of(comp), "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    return status(engine_reset(engine_of(comp), "fmi2Reset"));
}

/* ---------------------------------------------------------------- variables */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return status(engine_get_real(engine_of(comp), "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return status(engine_set_real(engine_of(comp), "fmi2SetReal", vr, nvr, value));
}

/* The model has only Real variables: any other reference is unknown. */
fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)value;
    return status(engine_no_variables(engine_of(comp), ENGINE_GET, "fmi2GetInteger", vr, nvr));
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)value;
    return status(engine_no_variables(engine_of(comp), ENGINE_GET, "fmi2GetBoolean", vr, nvr));
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    return status(engine_no_variables(engine_of(comp), ENGINE_GET, "fmi2GetString", vr, nvr));
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void)value;
    return status(engine_no_variables(engine_of(comp), ENGINE_SET, "fmi2SetInteger", vr, nvr));
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)value;
    return status(engine_no_variables(engine_of(comp), ENGINE_SET, "fmi2SetBoolean", vr, nvr));
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return status(engine_no_variables(engine_of(comp), ENGINE_SET, "fmi2SetString", vr, nvr));
}

/* ---------------------------------------------------------------- capabilities declared off */

static fmi2Status unsupported(fmi2Component comp, const char *fn, const char *why)
{
    return status(engine_unsupported(engine_of(comp), fn, why));
}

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

static fmi2Boolean boolean(int value)
{
    return value ? fmi2True : fmi2False;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    return status(engine_enter_event_mode(engine_of(comp), "fmi2EnterEventMode"));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *eventInfo)
{
    EngineEvent event;
    if (engine_update_discrete_states(engine_of(comp), "fmi2NewDiscreteStates",
                                      eventInfo != NULL ? &event : NULL) != ENGINE_OK) {
        return fmi2Error;
    }
    eventInfo->newDiscreteStatesNeeded = boolean(event.discrete_states_need_update);
    eventInfo->terminateSimulation = boolean(event.terminate_simulation);
    eventInfo->nominalsOfContinuousStatesChanged = boolean(event.nominals_of_states_changed);
    eventInfo->valuesOfContinuousStatesChanged = boolean(event.values_of_states_changed);
    eventInfo->nextEventTimeDefined = boolean(event.next_event_time_defined);
    eventInfo->nextEventTime = event.next_event_time;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    return status(engine_enter_continuous_time_mode(engine_of(comp), "fmi2EnterContinuousTimeMode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    int enter_event_mode, terminate_simulation;
    (void)noSetFMUStatePriorToCurrentPoint; /* no FMU states are kept */
    if (engine_completed_integrator_step(engine_of(comp), "fmi2CompletedIntegratorStep",
                                         enterEventMode != NULL ? &enter_event_mode : NULL,
                                         terminateSimulation != NULL ? &terminate_simulation : NULL) != ENGINE_OK) {
        return fmi2Error;
    }
    *enterEventMode = boolean(enter_event_mode);
    *terminateSimulation = boolean(terminate_simulation);
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    return status(engine_set_time(engine_of(comp), "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    return status(engine_set_states(engine_of(comp), "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    return status(engine_get_derivatives(engine_of(comp), "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni)
{
    return status(engine_get_event_indicators(engine_of(comp), "fmi2GetEventIndicators", eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    return status(engine_get_states(engine_of(comp), "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx)
{
    return status(engine_get_nominals(engine_of(comp), "fmi2GetNominalsOfContinuousStates", x_nominal, nx));
}

/* ---------------------------------------------------------------- Co-Simulation */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint; /* no FMU states are kept */
    return status(engine_do_step(engine_of(comp), "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    return unsupported(comp, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending, so no step is pending");
}

/* Steps never run asynchronously, so only the last successful time and "not terminated"
   are meaningful; every other status kind is discarded as FMI 2.0 allows. */
static fmi2Status status_query(fmi2Component comp, const char *fn)
{
    return engine_enter(engine_of(comp), ENGINE_GET_STATUS, fn) == ENGINE_OK ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return status_query(comp, "fmi2GetStatus") == fmi2OK ? fmi2Discard : fmi2Error;
}

/* The answer to a status query that has a value only for one kind: fmi2OK to fill it in. */
static fmi2Status status_answer(fmi2Component comp, const char *fn, int meaningful)
{
    if (status_query(comp, fn) != fmi2OK) {
        return fmi2Error;
    }
    return meaningful ? fmi2OK : fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    fmi2Status answer = status_answer(comp, "fmi2GetRealStatus", s == fmi2LastSuccessfulTime && value != NULL);
    if (answer == fmi2OK) {
        *value = engine_time(engine_of(comp));
    }
    return answer;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return status_query(comp, "fmi2GetIntegerStatus") == fmi2OK ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmi2Status answer = status_answer(comp, "fmi2GetBooleanStatus", s == fmi2Terminated && value != NULL);
    if (answer == fmi2OK) {
        *value = fmi2False;
    }
    return answer;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return status_query(comp, "fmi2GetStringStatus") == fmi2OK ? fmi2Discard : fmi2Error;
}
