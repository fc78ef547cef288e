/* FMI 3.0 co-simulation binary of the project's Python FMUs (FMU base slaves).
 *
 * Exports every FMI 3.0 function and forwards the co-simulation ones to the FMU's
 * Python bridge (resources/rendezvous_fmi_bridge.py, an Instance object per FMU
 * instance), which runs the slave and keeps the life cycle.  The Python
 * runtime comes from python_runtime.c, and the instances, FMU state handles (each
 * checked against a registry before use, so a freed, foreign or garbage pointer is
 * an fmi3Error and never a crash) and the calls into the bridge from
 * bridge_instance.c, as for the FMI 2.0 binary.  This file owns what is C and FMI
 * 3.0: its types and functions, the instantiationToken check, the conversion of
 * arrays, and the host's logMessage callback.
 *
 * What the FMU is: co-simulation without event mode, clocks or intermediate
 * update; variables of the types the FMU base has (Float64, Int32, Boolean,
 * String).  Model exchange and scheduled execution instantiate to NULL;
 * every other function of another interface type returns fmi3Error with a log
 * message saying so.
 *
 * No state lives in static destructors: nothing runs at process exit.
 */
#define _GNU_SOURCE
#include "bridge_instance.h"

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------ FMI 3.0 types */
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete,
               fmi3Dependent } fmi3DependencyKind;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged,
               fmi3IntervalChanged } fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean *, fmi3Float64 *);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);

/* ------------------------------------------------------------ instances */
static const char *category_of(int status) {
    switch (status) {
    case fmi3OK: return "logAll";
    case fmi3Warning: return "logStatusWarning";
    case fmi3Discard: return "logStatusDiscard";
    case fmi3Error: return "logStatusError";
    default: return "logStatusFatal";
    }
}

/* FMI 3.0's logMessage takes the message as it is (no format string), and has no
 * instance name: the message is prefixed with it. */
static void emit(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *name,
                 fmi3Status status, const char *category, const char *msg) {
    if (!logger) return;
    char buf[4096];
    if (name && *name && strncmp(msg, "[", 1) != 0) {
        snprintf(buf, sizeof buf, "[%s] %s", name, msg);
        msg = buf;
    }
    logger(env, status, category, msg);
}

static void host_log(BridgeInstance *b, int status, const char *category, const char *msg) {
    emit((fmi3LogMessageCallback)b->logger, b->env, b->name, (fmi3Status)status, category, msg);
}

/* A bridge message with status OK, or marked debug, is forwarded only when logging
 * is on. */
static const BridgeFlavour FMI3 = {
    .bridge_file = "rendezvous_fmi_bridge.py",
    .factory = "new_fmi3_instance",
    .hot_get = "get_float64",
    .hot_set = "set_float64",
    .state_word = "FMUState",
    .debug_needs_logging = 1,
    .count_detail = 1,
    .category = category_of,
    .pending_category = category_of,
    .emit = host_log,
};

/* ENTER, LEAVE, ENTER_READ, ENTER_CHANGE (bridge_instance.h) on this binary's handle */
#define BI_HANDLE instance
#define BI_REAL_SETTER "fmi3SetFloat64"

/* The resources folder from FMI 3.0's resourcePath (an absolute path, usually
 * with a trailing '/'); a file URI, which some importers still pass, is accepted. */
static int resources_folder(const char *path, char *out, size_t len) {
    if (!path || !*path) return -1;
    if (!strncmp(path, "file:", 5)) return rt_resources_path(path, out, len);
    return rt_native_folder(path, out, len);
}

/* ------------------------------------------------------------ FMI functions */
EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

#define NOT_THIS_INTERFACE(what)                                                          \
    do {                                                                                  \
        if (logMessage)                                                                   \
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",                  \
                       "this FMU supports co-simulation only; " what " is not available"); \
        return NULL;                                                                      \
    } while (0)

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                                 fmi3String instantiationToken,
                                                 fmi3String resourcePath, fmi3Boolean visible,
                                                 fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment instanceEnvironment,
                                                 fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    NOT_THIS_INTERFACE("fmi3InstantiateModelExchange (model exchange)");
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    NOT_THIS_INTERFACE("fmi3InstantiateScheduledExecution (scheduled execution)");
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    /* earlyReturnAllowed: the FMU never returns early; intermediate variables and
     * the intermediate update callback: it has none to report. */
    (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    char err[4096];     /* details from the helpers */
    char msg[5120];     /* what is logged */
    char resources[4096];
    RuntimeConfig cfg;
    const char *name = instanceName ? instanceName : "";
#define FAIL(...)                                                                   \
    do {                                                                            \
        snprintf(msg, sizeof msg, __VA_ARGS__);                                     \
        emit(logMessage, instanceEnvironment, name, fmi3Error, "logStatusError", msg); \
        return NULL;                                                                \
    } while (0)
    if (!instanceName || !*instanceName) FAIL("fmi3InstantiateCoSimulation: instanceName is empty");
    if (eventModeUsed)
        FAIL("fmi3InstantiateCoSimulation: eventModeUsed is true, but this FMU has no event "
             "mode (hasEventMode is false in its model description)");
    if (resources_folder(resourcePath, resources, sizeof resources) != 0)
        FAIL("fmi3InstantiateCoSimulation: resourcePath %s is not the absolute path of the "
             "FMU's resources folder", resourcePath ? resourcePath : "(null)");
    if (rt_read_config(resources, &cfg, err, sizeof err) != 0)
        FAIL("fmi3InstantiateCoSimulation: %s", err);
    if (!instantiationToken || strcmp(instantiationToken, cfg.guid) != 0)
        FAIL("fmi3InstantiateCoSimulation: instantiationToken %s does not match this FMU's %s "
             "(the model description and the binary come from different builds)",
             instantiationToken ? instantiationToken : "(null)", cfg.guid);
    int own = 0;
    if (rt_start_python(&cfg, &own, err, sizeof err) != 0)
        FAIL("fmi3InstantiateCoSimulation: %s", err);
    /* a host that unloads and reloads the library must not lose the registry */
    rt_pin_library((const void *)&fmi3InstantiateCoSimulation);

    BridgeInstance *comp = bi_instantiate(&FMI3, (BridgeLogger)logMessage, instanceEnvironment,
                                          resources, &cfg, instanceName, loggingOn, visible, own,
                                          err, sizeof err);
    if (!comp) FAIL("fmi3InstantiateCoSimulation: %s", err);
    return comp;
#undef FAIL
}

EXPORT void fmi3FreeInstance(fmi3Instance instance) {
    BridgeInstance *comp = bi_unregister(instance);
    if (comp) bi_close(comp);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                      size_t nCategories, const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    ENTER_READ("fmi3SetDebugLogging");
    LEAVE(bi_set_logging(comp, loggingOn, "fmi3SetDebugLogging"));
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER_CHANGE("fmi3EnterInitializationMode");
    LEAVE(bi_call_experiment(comp, "enter_initialization_mode", "fmi3EnterInitializationMode",
                             toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

#define SIMPLE_CALL(fmi_name, method)                                           \
    EXPORT fmi3Status fmi_name(fmi3Instance instance) {                         \
        ENTER_CHANGE(#fmi_name);                                                \
        LEAVE(bi_call_status(comp, method, #fmi_name, NULL, NULL, NULL));       \
    }

SIMPLE_CALL(fmi3ExitInitializationMode, "exit_initialization_mode")
SIMPLE_CALL(fmi3Terminate, "terminate")
EXPORT fmi3Status fmi3Reset(fmi3Instance instance) {
    ENTER_CHANGE("fmi3Reset");
    LEAVE(bi_reset(comp, "fmi3Reset"));
}

/* ------------------------------------------------------------ variables */
#define ARGS_OK() (!(nValueReferences && !valueReferences) && !(nValues && !values))

/* fmi3Get<Type> and fmi3Set<Type> (BI_VALUES_BODY, bridge_instance.h): a value that
 * does not convert is fmi3Error naming WHAT it is not. */
#define VALUES(GET, fmi_name, T, FAST, hot, method, KIND, what)                           \
    EXPORT fmi3Status fmi_name(fmi3Instance instance,                                     \
                               const fmi3ValueReference valueReferences[],                \
                               size_t nValueReferences, T values[], size_t nValues) {     \
        BI_VALUES_BODY(GET, fmi_name, ARGS_OK(), FAST, hot, method, valueReferences,       \
                       nValueReferences, nValues, KIND, values, what);                    \
    }
#define GETTER(fmi_name, T, ...) VALUES(1, fmi_name, T, __VA_ARGS__)
#define SETTER(fmi_name, T, ...) VALUES(0, fmi_name, const T, __VA_ARGS__)

#define FLOAT64_FROM_BUFFER(b) bi_buffer_get(b, valueReferences, nValueReferences, values)
#define INT32_FROM_BUFFER(b) \
    bi_buffer_get_integer(b, valueReferences, nValueReferences, (int *)values)
#define FLOAT64_INTO_BUFFER(b) bi_buffer_set(b, valueReferences, nValueReferences, values)
#define NOT_BUFFERED(b) 0
GETTER(fmi3GetFloat64, fmi3Float64, FLOAT64_FROM_BUFFER, comp->m_get, NULL, BI_FLOAT64, "a number")
GETTER(fmi3GetInt32, fmi3Int32, INT32_FROM_BUFFER, NULL, "get_int32", BI_INT32, "an Int32")
GETTER(fmi3GetBoolean, fmi3Boolean, NOT_BUFFERED, NULL, "get_boolean", BI_TRUTH_BOOL, "a Boolean")
GETTER(fmi3GetString, fmi3String, NOT_BUFFERED, NULL, "get_string", BI_STRING, "a string")
SETTER(fmi3SetFloat64, fmi3Float64, FLOAT64_INTO_BUFFER, comp->m_set, NULL, BI_FLOAT64, "a number")
SETTER(fmi3SetInt32, fmi3Int32, NOT_BUFFERED, NULL, "set_int32", BI_INT32, "an Int32")
SETTER(fmi3SetBoolean, fmi3Boolean, NOT_BUFFERED, NULL, "set_boolean", BI_TRUTH_BOOL, "a Boolean")
SETTER(fmi3SetString, fmi3String, NOT_BUFFERED, NULL, "set_string", BI_STRING, "UTF-8 text")

/* Variables of a type this FMU has none of: asking for none is fine, anything else is
 * an error naming the first value reference. */
static fmi3Status no_variables(fmi3Instance instance, const char *function, const char *what,
                               const fmi3ValueReference valueReferences[],
                               size_t nValueReferences) {
    BridgeInstance *comp = bi_checked(instance);
    if (!comp) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    bi_log(comp, fmi3Error, "%s: this FMU has no %s (valueReference %u)", function, what,
           valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

#define NO_SUCH_TYPE(fmi_name, type_name, T, CONST)                                         \
    EXPORT fmi3Status fmi_name(fmi3Instance instance,                                       \
                               const fmi3ValueReference valueReferences[],                  \
                               size_t nValueReferences, CONST T values[], size_t nValues) { \
        (void)values; (void)nValues;                                                        \
        return no_variables(instance, #fmi_name, type_name " variables", valueReferences,   \
                            nValueReferences);                                              \
    }
#define NOTHING
NO_SUCH_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, NOTHING)
NO_SUCH_TYPE(fmi3GetInt8, "Int8", fmi3Int8, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, NOTHING)
NO_SUCH_TYPE(fmi3GetInt16, "Int16", fmi3Int16, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, NOTHING)
NO_SUCH_TYPE(fmi3GetInt64, "Int64", fmi3Int64, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt64, "UInt64", fmi3UInt64, NOTHING)
NO_SUCH_TYPE(fmi3SetFloat32, "Float32", fmi3Float32, const)
NO_SUCH_TYPE(fmi3SetInt8, "Int8", fmi3Int8, const)
NO_SUCH_TYPE(fmi3SetUInt8, "UInt8", fmi3UInt8, const)
NO_SUCH_TYPE(fmi3SetInt16, "Int16", fmi3Int16, const)
NO_SUCH_TYPE(fmi3SetUInt16, "UInt16", fmi3UInt16, const)
NO_SUCH_TYPE(fmi3SetUInt32, "UInt32", fmi3UInt32, const)
NO_SUCH_TYPE(fmi3SetInt64, "Int64", fmi3Int64, const)
NO_SUCH_TYPE(fmi3SetUInt64, "UInt64", fmi3UInt64, const)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, size_t valueSizes[],
                                fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, "fmi3GetBinary", "Binary variables", valueReferences,
                        nValueReferences);
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const size_t valueSizes[],
                                const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(instance, "fmi3SetBinary", "Binary variables", valueReferences,
                        nValueReferences);
}

EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Clock values[]) {
    (void)values;
    return no_variables(instance, "fmi3GetClock", "clocks", valueReferences, nValueReferences);
}

EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Clock values[]) {
    (void)values;
    return no_variables(instance, "fmi3SetClock", "clocks", valueReferences, nValueReferences);
}

/* ------------------------------------------------------------ stepping */
EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize,
                             fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi3DoStep");
    fmi3Status s = bi_do_step(comp, currentCommunicationPoint, communicationStepSize,
                              "fmi3DoStep");
    /* the FMU never ends the simulation itself, never asks for events or returns early */
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (earlyReturn) *earlyReturn = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (lastSuccessfulTime) {
        /* the end of the step if it succeeded (the bridge's time is t + h too),
         * else where the instance still is */
        *lastSuccessfulTime = s <= fmi3Warning
                                  ? currentCommunicationPoint + communicationStepSize
                                  : bi_time(comp, currentCommunicationPoint);
    }
    LEAVE(s);
}

/* ------------------------------------------------------------ FMU state */
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER_READ("fmi3GetFMUState");
    LEAVE(bi_get_state(comp, FMUState, "fmi3GetFMUState"));
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    ENTER_CHANGE("fmi3SetFMUState");
    LEAVE(bi_set_state(comp, FMUState, "fmi3SetFMUState"));
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER_READ("fmi3FreeFMUState");
    LEAVE(bi_free_state(comp, FMUState, "fmi3FreeFMUState"));
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                             size_t *size) {
    ENTER_READ("fmi3SerializedFMUStateSize");
    LEAVE(bi_serialized_size(comp, FMUState, size, "fmi3SerializedFMUStateSize"));
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                        fmi3Byte serializedState[], size_t size) {
    ENTER_READ("fmi3SerializeFMUState");
    LEAVE(bi_serialize_state(comp, FMUState, serializedState, size, "fmi3SerializeFMUState",
                             "fmi3SerializedFMUStateSize"));
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                          size_t size, fmi3FMUState *FMUState) {
    ENTER_READ("fmi3DeserializeFMUState");
    LEAVE(bi_deserialize_state(comp, (const char *)serializedState, size, FMUState,
                               "fmi3DeserializeFMUState"));
}

/* ------------------------------------------------------------ not supported */
/* No Python is needed to refuse: the instance is checked and the reason logged. */
#define REFUSE(function, ...)                                                   \
    do {                                                                        \
        BridgeInstance *comp = bi_checked(instance);                                     \
        if (!comp) return fmi3Error;                                            \
        bi_log(comp, fmi3Error, function " is not supported by this FMU: " __VA_ARGS__); \
        return fmi3Error;                                                       \
    } while (0)

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    REFUSE("fmi3EnterEventMode", "it has no event mode (hasEventMode is false)");
}

EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    REFUSE("fmi3EnterStepMode", "it has no event mode, so it is in step mode after "
           "fmi3ExitInitializationMode");
}

EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                                      fmi3ValueReference valueReference,
                                                      size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    REFUSE("fmi3GetNumberOfVariableDependencies", "the dependencies are those of the model "
           "description's ModelStructure");
}

EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                              size_t elementIndicesOfDependent[],
                                              fmi3ValueReference independents[],
                                              size_t elementIndicesOfIndependents[],
                                              fmi3DependencyKind dependencyKinds[],
                                              size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    REFUSE("fmi3GetVariableDependencies", "the dependencies are those of the model "
           "description's ModelStructure");
}

EXPORT fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                               const fmi3ValueReference unknowns[],
                                               size_t nUnknowns,
                                               const fmi3ValueReference knowns[], size_t nKnowns,
                                               const fmi3Float64 seed[], size_t nSeed,
                                               fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    REFUSE("fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

EXPORT fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance,
                                           const fmi3ValueReference unknowns[], size_t nUnknowns,
                                           const fmi3ValueReference knowns[], size_t nKnowns,
                                           const fmi3Float64 seed[], size_t nSeed,
                                           fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    REFUSE("fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    REFUSE("fmi3EnterConfigurationMode", "it has no structural parameters");
}

EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    REFUSE("fmi3ExitConfigurationMode", "it has no structural parameters");
}

#define NO_CLOCKS(function) REFUSE(function, "it has no clocks")

EXPORT fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
                                         const fmi3ValueReference valueReferences[],
                                         size_t nValueReferences, fmi3Float64 intervals[],
                                         fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalDecimal");
}

EXPORT fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                          const fmi3ValueReference valueReferences[],
                                          size_t nValueReferences, fmi3UInt64 counters[],
                                          fmi3UInt64 resolutions[],
                                          fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalFraction");
}

EXPORT fmi3Status fmi3GetShiftDecimal(fmi3Instance instance,
                                      const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    NO_CLOCKS("fmi3GetShiftDecimal");
}

EXPORT fmi3Status fmi3GetShiftFraction(fmi3Instance instance,
                                       const fmi3ValueReference valueReferences[],
                                       size_t nValueReferences, fmi3UInt64 counters[],
                                       fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NO_CLOCKS("fmi3GetShiftFraction");
}

EXPORT fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
                                         const fmi3ValueReference valueReferences[],
                                         size_t nValueReferences,
                                         const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    NO_CLOCKS("fmi3SetIntervalDecimal");
}

EXPORT fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                          const fmi3ValueReference valueReferences[],
                                          size_t nValueReferences, const fmi3UInt64 counters[],
                                          const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NO_CLOCKS("fmi3SetIntervalFraction");
}

EXPORT fmi3Status fmi3SetShiftDecimal(fmi3Instance instance,
                                      const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    NO_CLOCKS("fmi3SetShiftDecimal");
}

EXPORT fmi3Status fmi3SetShiftFraction(fmi3Instance instance,
                                       const fmi3ValueReference valueReferences[],
                                       size_t nValueReferences, const fmi3UInt64 counters[],
                                       const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NO_CLOCKS("fmi3SetShiftFraction");
}

EXPORT fmi3Status fmi3ActivateModelPartition(fmi3Instance instance,
                                             fmi3ValueReference clockReference,
                                             fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    REFUSE("fmi3ActivateModelPartition", "scheduled execution is not available");
}

EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    REFUSE("fmi3EvaluateDiscreteStates", "it has no event mode");
}

EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                           fmi3Boolean *discreteStatesNeedUpdate,
                                           fmi3Boolean *terminateSimulation,
                                           fmi3Boolean *nominalsOfContinuousStatesChanged,
                                           fmi3Boolean *valuesOfContinuousStatesChanged,
                                           fmi3Boolean *nextEventTimeDefined,
                                           fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    REFUSE("fmi3UpdateDiscreteStates", "it has no event mode");
}

#define NO_MODEL_EXCHANGE(function) REFUSE(function, "it is a co-simulation FMU (no model exchange)")

EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    NO_MODEL_EXCHANGE("fmi3EnterContinuousTimeMode");
}

EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                              fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                              fmi3Boolean *enterEventMode,
                                              fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NO_MODEL_EXCHANGE("fmi3CompletedIntegratorStep");
}

EXPORT fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    NO_MODEL_EXCHANGE("fmi3SetTime");
}

EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
                                          const fmi3Float64 continuousStates[],
                                          size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    NO_MODEL_EXCHANGE("fmi3SetContinuousStates");
}

EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance,
                                                    fmi3Float64 derivatives[],
                                                    size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    NO_MODEL_EXCHANGE("fmi3GetContinuousStateDerivatives");
}

EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                         size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    NO_MODEL_EXCHANGE("fmi3GetEventIndicators");
}

EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                          size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    NO_MODEL_EXCHANGE("fmi3GetContinuousStates");
}

EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                                    size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    NO_MODEL_EXCHANGE("fmi3GetNominalsOfContinuousStates");
}

EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    NO_MODEL_EXCHANGE("fmi3GetNumberOfEventIndicators");
}

EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance,
                                                  size_t *nContinuousStates) {
    (void)nContinuousStates;
    NO_MODEL_EXCHANGE("fmi3GetNumberOfContinuousStates");
}

EXPORT fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                           const fmi3ValueReference valueReferences[],
                                           size_t nValueReferences, const fmi3Int32 orders[],
                                           fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    REFUSE("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}
