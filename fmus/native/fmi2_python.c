/* FMI 2.0 co-simulation binary of the project's Python FMUs.
 *
 * Exports the FMI 2.0 functions and forwards each to the FMU's Python bridge
 * (resources/rendezvous_fmi_bridge.py, an Instance object per FMU instance),
 * which runs the pythonfmu slave and keeps the life cycle.  This file owns what
 * is C and FMI 2.0: its types and functions, the GUID check, the conversion of
 * arrays, and the host's variadic logger.  Instances, FMU state handles (each
 * checked against a registry before use, so a freed, foreign or garbage pointer is
 * an fmi2Error and never a crash) and the calls into the bridge are
 * bridge_instance.c's, shared with the FMI 3.0 binary.
 *
 * No state lives in static destructors: nothing runs at process exit.
 */
#define _GNU_SOURCE
#include "bridge_instance.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------ FMI 2.0 types */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ------------------------------------------------------------ instances */
static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name,
                 fmi2Status status, const char *category, const char *msg) {
    if (!logger) return;
    /* The message is a printf format for the host: pass text with '%' as an argument. */
    if (strchr(msg, '%')) logger(env, name, status, category, "%s", msg);
    else logger(env, name, status, category, msg);
}

static void host_log(BridgeInstance *b, int status, const char *category, const char *msg) {
    emit((fmi2CallbackLogger)b->logger, b->env, b->name, (fmi2Status)status, category, msg);
}

static const char *own_category(int status) {
    return status >= fmi2Error ? "logStatusError" : (status ? "logStatusWarning" : "logAll");
}

static const char *pending_category(int status) {
    (void)status;
    return "logAll";
}

static const BridgeFlavour FMI2 = {
    .bridge_file = "rendezvous_fmi_bridge.py",
    .factory = "new_fmi2_instance",
    .hot_get = "get_real",
    .hot_set = "set_real",
    .state_word = "FMUstate",
    .debug_needs_logging = 0,
    .count_detail = 0,
    .category = own_category,
    .pending_category = pending_category,
    .emit = host_log,
};

/* ENTER, LEAVE, ENTER_READ, ENTER_CHANGE (bridge_instance.h) on this binary's handle */
#define BI_HANDLE c
#define BI_REAL_SETTER "fmi2SetReal"

/* ------------------------------------------------------------ FMI functions */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                     fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    char err[4096];     /* details from the helpers */
    char msg[5120];     /* what is logged */
    char resources[4096];
    RuntimeConfig cfg;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
#define FAIL(...)                                                                   \
    do {                                                                            \
        snprintf(msg, sizeof msg, __VA_ARGS__);                                     \
        emit(logger, env, name, fmi2Error, "logStatusError", msg);                  \
        return NULL;                                                                \
    } while (0)
    if (!instanceName || !*instanceName) FAIL("fmi2Instantiate: instanceName is empty");
    if (fmuType != fmi2CoSimulation)
        FAIL("fmi2Instantiate: this FMU supports co-simulation only (fmuType = %d)", (int)fmuType);
    if (rt_resources_path(fmuResourceLocation, resources, sizeof resources) != 0)
        FAIL("fmi2Instantiate: fmuResourceLocation %s is not a local file URI",
             fmuResourceLocation ? fmuResourceLocation : "(null)");
    if (rt_read_config(resources, &cfg, err, sizeof err) != 0) FAIL("fmi2Instantiate: %s", err);
    if (!fmuGUID || strcmp(fmuGUID, cfg.guid) != 0)
        FAIL("fmi2Instantiate: GUID %s does not match this FMU's %s (the model description "
             "and the binary come from different builds)", fmuGUID ? fmuGUID : "(null)", cfg.guid);
    int own = 0;
    if (rt_start_python(&cfg, &own, err, sizeof err) != 0) FAIL("fmi2Instantiate: %s", err);
    rt_pin_library((const void *)&fmi2Instantiate);

    BridgeInstance *comp = bi_instantiate(&FMI2, (BridgeLogger)logger, env, resources, &cfg,
                                          instanceName, loggingOn, visible, own, err, sizeof err);
    if (!comp) FAIL("fmi2Instantiate: %s", err);
    return comp;
#undef FAIL
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    BridgeInstance *comp = bi_unregister(c);
    if (comp) bi_close(comp);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    ENTER_READ("fmi2SetDebugLogging");
    LEAVE(bi_set_logging(comp, loggingOn, "fmi2SetDebugLogging"));
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER_CHANGE("fmi2SetupExperiment");
    LEAVE(bi_call_experiment(comp, "setup_experiment", "fmi2SetupExperiment", toleranceDefined,
                             tolerance, startTime, stopTimeDefined, stopTime));
}

#define SIMPLE_CALL(fmi_name, method)                                           \
    EXPORT fmi2Status fmi_name(fmi2Component c) {                               \
        ENTER_CHANGE(#fmi_name);                                                \
        LEAVE(bi_call_status(comp, method, #fmi_name, NULL, NULL, NULL));       \
    }

SIMPLE_CALL(fmi2EnterInitializationMode, "enter_initialization_mode")
SIMPLE_CALL(fmi2ExitInitializationMode, "exit_initialization_mode")
SIMPLE_CALL(fmi2Terminate, "terminate")
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    ENTER_CHANGE("fmi2Reset");
    LEAVE(bi_reset(comp, "fmi2Reset"));
}

/* ------------------------------------------------------------ variables */
/* fmi2Get<Type> and fmi2Set<Type> (BI_VALUES_BODY, bridge_instance.h): a value that
 * does not convert is fmi2Error naming WHAT it is not. */
#define VALUES(GET, fmi_name, T, FAST, hot, method, KIND, what)                         \
    EXPORT fmi2Status fmi_name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                               T value[]) {                                             \
        BI_VALUES_BODY(GET, fmi_name, !nvr || (vr && value), FAST, hot, method, vr, nvr, \
                       nvr, KIND, value, what);                                         \
    }
#define GETTER(fmi_name, T, ...) VALUES(1, fmi_name, T, __VA_ARGS__)
#define SETTER(fmi_name, T, ...) VALUES(0, fmi_name, const T, __VA_ARGS__)

#define REAL_FROM_BUFFER(b) bi_buffer_get(b, vr, nvr, value)
#define INTEGER_FROM_BUFFER(b) bi_buffer_get_integer(b, vr, nvr, value)
#define REAL_INTO_BUFFER(b) bi_buffer_set(b, vr, nvr, value)
#define NOT_BUFFERED(b) 0
GETTER(fmi2GetReal, fmi2Real, REAL_FROM_BUFFER, comp->m_get, NULL, BI_FLOAT64, "a number")
GETTER(fmi2GetInteger, fmi2Integer, INTEGER_FROM_BUFFER, NULL, "get_integer", BI_INT32,
       "an integer")
GETTER(fmi2GetBoolean, fmi2Boolean, NOT_BUFFERED, NULL, "get_boolean", BI_TRUTH_INT, "a boolean")
GETTER(fmi2GetString, fmi2String, NOT_BUFFERED, NULL, "get_string", BI_STRING, "a string")
SETTER(fmi2SetReal, fmi2Real, REAL_INTO_BUFFER, comp->m_set, NULL, BI_FLOAT64, "a number")
SETTER(fmi2SetInteger, fmi2Integer, NOT_BUFFERED, NULL, "set_integer", BI_INT32, "an integer")
SETTER(fmi2SetBoolean, fmi2Boolean, NOT_BUFFERED, NULL, "set_boolean", BI_TRUTH_INT, "a boolean")
SETTER(fmi2SetString, fmi2String, NOT_BUFFERED, NULL, "set_string", BI_STRING, "UTF-8 text")

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi2DoStep");
    LEAVE(bi_do_step(comp, currentCommunicationPoint, communicationStepSize, "fmi2DoStep"));
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep");
    bi_log(comp, fmi2Error, "fmi2CancelStep: this FMU steps synchronously; nothing to cancel");
    LEAVE(fmi2Error);
}

/* ------------------------------------------------------------ FMU state */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER_READ("fmi2GetFMUstate");
    LEAVE(bi_get_state(comp, state, "fmi2GetFMUstate"));
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ENTER_CHANGE("fmi2SetFMUstate");
    LEAVE(bi_set_state(comp, state, "fmi2SetFMUstate"));
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER_READ("fmi2FreeFMUstate");
    LEAVE(bi_free_state(comp, state, "fmi2FreeFMUstate"));
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    ENTER_READ("fmi2SerializedFMUstateSize");
    LEAVE(bi_serialized_size(comp, state, size, "fmi2SerializedFMUstateSize"));
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state,
                                        fmi2Byte serializedState[], size_t size) {
    ENTER_READ("fmi2SerializeFMUstate");
    LEAVE(bi_serialize_state(comp, state, serializedState, size, "fmi2SerializeFMUstate",
                             "fmi2SerializedFMUstateSize"));
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                          size_t size, fmi2FMUstate *state) {
    ENTER_READ("fmi2DeSerializeFMUstate");
    LEAVE(bi_deserialize_state(comp, serializedState, size, state, "fmi2DeSerializeFMUstate"));
}

/* ------------------------------------------------------------ not supported */
#define UNSUPPORTED(function, capability)                                               \
    bi_log(comp, fmi2Error, "%s is not supported by this FMU (%s is false in its model " \
          "description)", function, capability)

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    ENTER("fmi2GetDirectionalDerivative");
    UNSUPPORTED("fmi2GetDirectionalDerivative", "providesDirectionalDerivative");
    LEAVE(fmi2Error);
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t nvr, const fmi2Integer order[],
                                              const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    ENTER("fmi2SetRealInputDerivatives");
    UNSUPPORTED("fmi2SetRealInputDerivatives", "canInterpolateInputs");
    LEAVE(fmi2Error);
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t nvr, const fmi2Integer order[],
                                               fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    ENTER("fmi2GetRealOutputDerivatives");
    UNSUPPORTED("fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder > 0");
    LEAVE(fmi2Error);
}

/* A status query this FMU has no answer to: fmi2Discard, saying why. */
#define NO_STATUS(fmi_name, T, why)                                                     \
    EXPORT fmi2Status fmi_name(fmi2Component c, const fmi2StatusKind s, T *value) {     \
        (void)s; (void)value;                                                           \
        ENTER(#fmi_name);                                                               \
        bi_log(comp, fmi2Discard, #fmi_name ": " why);                                  \
        LEAVE(fmi2Discard);                                                             \
    }

NO_STATUS(fmi2GetStatus, fmi2Status, "this FMU steps synchronously; no status to query")
NO_STATUS(fmi2GetIntegerStatus, fmi2Integer, "no integer status is available")
NO_STATUS(fmi2GetStringStatus, fmi2String, "no string status is available")

/* A status query answered for the status kind KIND only (with VALUE): fmi2Discard
 * for any other, saying so. */
#define ONE_STATUS(fmi_name, T, KIND, VALUE)                                            \
    EXPORT fmi2Status fmi_name(fmi2Component c, const fmi2StatusKind s, T *value) {     \
        ENTER(#fmi_name);                                                               \
        if (s != KIND || !value) {                                                      \
            bi_log(comp, fmi2Discard, #fmi_name ": only " #KIND " is available");       \
            LEAVE(fmi2Discard);                                                         \
        }                                                                               \
        *value = (VALUE);                                                               \
        LEAVE(fmi2OK);                                                                  \
    }

ONE_STATUS(fmi2GetRealStatus, fmi2Real, fmi2LastSuccessfulTime, bi_time(comp, 0.0))
/* the FMU never asks to end the simulation */
ONE_STATUS(fmi2GetBooleanStatus, fmi2Boolean, fmi2Terminated, 0)
