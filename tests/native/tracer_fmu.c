/* Tracer: a small FMI 2.0 co-simulation FMU in plain C for the master's tests
 * (tests/test_master_loop.py builds it); compiled with -DTRACER_FMI3 it is also an
 * FMI 3.0 one (tests/test_fmi3_master.py), the same model behind both APIs.  It writes every FMI call it gets, with its
 * arguments and values (%.17g), as one line to the file named by the environment
 * variable TRACER_FMU_TRACE (if set), so that a test can compare the calls two
 * masters make, and it fails or warns on request.
 *
 * Variables (value references):
 *   0 u, 1 v        Real inputs
 *   2 x, 3 y        Real outputs: x' = u - a x (explicit Euler), y = 2 x + v
 *   4 count         Integer output: steps done
 *   5 positive      Boolean output: x > 0
 *   6 x0, 7 a       Real parameters
 *   8 fail_call     Integer parameter: 1 fmi2SetReal, 2 fmi2DoStep, 3 fmi2GetReal,
 *                   4 fmi2GetInteger, 5 fmi2GetBoolean (0: none) ...
 *   9 fail_step     ... fails once count == fail_step ...
 *  10 fail_status   ... with this status (2 discard, 3 error, 4 fatal), logged
 *  11 warn_step     fmi2DoStep returns fmi2Warning (logged) when count == warn_step
 *  12 terminate_step (FMI 3.0) fmi3DoStep sets terminateSimulation when count ==
 *                   terminate_step
 * FMI 3.0 keeps the numbers: fail_call 1 fmi3SetFloat64, 2 fmi3DoStep, 3
 * fmi3GetFloat64, 4 fmi3GetInt32, 5 fmi3GetBoolean; u, v, x, y, x0, a are Float64,
 * count and the parameters 8-12 Int32, positive a Boolean.
 */
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_callbacks.h"

#define EXPORT __attribute__((visibility("default")))

typedef unsigned int VR;

enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3, FATAL = 4 };
enum { N_VARS = 13 };

typedef struct {
    char name[128];
    Callbacks cb;
    double r[N_VARS];          /* Real variables by value reference */
    int i[N_VARS];             /* Integer variables by value reference */
    double t;
    FILE *trace;
    /* FMI 3.0: its logMessage callback and instance environment (NULL: FMI 2.0) */
    void (*log3)(void *, int, const char *, const char *);
    void *env3;
} Tracer;

/* Log a message through the callback of the API the instance was made by. */
static void say(Tracer *s, int status, const char *category, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void say(Tracer *s, int status, const char *category, const char *fmt, ...) {
    char text[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (s->log3) s->log3(s->env3, status, category, text);
    else s->cb.logger(s->cb.env, s->name, status, category, "%s", text);
}

static void trace(Tracer *s, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void trace(Tracer *s, const char *fmt, ...) {
    if (!s->trace) return;
    va_list ap;
    va_start(ap, fmt);
    fprintf(s->trace, "%s ", s->name);
    vfprintf(s->trace, fmt, ap);
    fputc('\n', s->trace);
    fflush(s->trace);
    va_end(ap);
}

static void trace_values(Tracer *s, const char *call, const VR *vr, size_t n,
                         const double *rv, const int *iv) {
    if (!s->trace) return;
    fprintf(s->trace, "%s %s", s->name, call);
    for (size_t k = 0; k < n; ++k) {
        if (rv) fprintf(s->trace, " %u=%.17g", vr[k], rv[k]);
        else fprintf(s->trace, " %u=%d", vr[k], iv[k]);
    }
    fputc('\n', s->trace);
    fflush(s->trace);
}

/* The status the call `which` returns now: fail_status if asked to fail there. */
static int outcome(Tracer *s, int which, const char *call) {
    if (s->i[8] == which && s->i[4] == s->i[9]) {
        say(s, s->i[10], "logStatusError", "%s fails as asked (count %d)", call, s->i[4]);
        return s->i[10];
    }
    return OK;
}

static int valid(VR vr) { return vr < N_VARS; }

/* --- the model, behind both APIs ------------------------------------------------- */
static void defaults(Tracer *s) {
    memset(s->r, 0, sizeof s->r);
    memset(s->i, 0, sizeof s->i);
    s->r[7] = 0.5;
    s->i[10] = ERROR;
    s->i[9] = s->i[11] = s->i[12] = -1;
}

static Tracer *make(const char *name) {
    Tracer *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    snprintf(s->name, sizeof s->name, "%s", name);
    defaults(s);
    const char *path = getenv("TRACER_FMU_TRACE");
    if (path && *path) s->trace = fopen(path, "a");
    return s;
}

static void release(Tracer *s, const char *call) {
    if (!s) return;
    trace(s, "%s", call);
    if (s->trace) fclose(s->trace);
    free(s);
}

static void outputs(Tracer *s) {
    s->r[3] = 2.0 * s->r[2] + s->r[1];
    s->i[5] = s->r[2] > 0.0;
}

static void initialized(Tracer *s, const char *call) {
    s->r[2] = s->r[6];
    s->i[4] = 0;
    outputs(s);
    trace(s, "%s", call);
}

static int get_reals(Tracer *s, const VR vr[], size_t n, double value[], const char *call) {
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        value[k] = s->r[vr[k]];
    }
    trace_values(s, call, vr, n, value, NULL);
    return outcome(s, 3, call);
}

/* Integer (which 4) or Boolean (which 5) values, as ints */
static int get_ints(Tracer *s, const VR vr[], size_t n, int value[], const char *call,
                    int which) {
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        value[k] = s->i[vr[k]];
    }
    trace_values(s, call, vr, n, NULL, value);
    return outcome(s, which, call);
}

static int set_reals(Tracer *s, const VR vr[], size_t n, const double value[],
                     const char *call) {
    trace_values(s, call, vr, n, value, NULL);
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        s->r[vr[k]] = value[k];
    }
    return outcome(s, 1, call);
}

static int set_ints(Tracer *s, const VR vr[], size_t n, const int value[], const char *call) {
    trace_values(s, call, vr, n, NULL, value);
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        s->i[vr[k]] = value[k];
    }
    return OK;
}

static int step(Tracer *s, double t, double h, int no_set_prior, const char *call) {
    trace(s, "%s %.17g %.17g %d", call, t, h, no_set_prior);
    int status = outcome(s, 2, call);
    if (status != OK) return status;
    s->r[2] += h * (s->r[0] - s->r[7] * s->r[2]);
    outputs(s);
    s->t = t + h;
    if (s->i[4]++ == s->i[11]) {
        say(s, WARNING, "logStatusWarning", "a warning at count %d", s->i[4] - 1);
        return WARNING;
    }
    return OK;
}

static void start_at(Tracer *s, double start, const char *call) {
    s->t = start;
    trace(s, "%s %.17g", call, start);
}

/* The entry points FMI 2.0 and FMI 3.0 name and call alike, for the version's prefix. */
#define ALIKE_IN_BOTH(fmi)                                                             \
    EXPORT void fmi##FreeInstance(Comp c) { release(c, #fmi "FreeInstance"); }        \
    EXPORT int fmi##ExitInitializationMode(Comp c) {                                   \
        initialized(c, #fmi "ExitInitializationMode");                                 \
        return OK;                                                                     \
    }                                                                                  \
    EXPORT int fmi##Terminate(Comp c) {                                                \
        trace(c, #fmi "Terminate");                                                    \
        return OK;                                                                     \
    }                                                                                  \
    EXPORT int fmi##Reset(Comp c) {                                                    \
        trace(c, #fmi "Reset");                                                        \
        defaults(c);                                                                   \
        return OK;                                                                     \
    }

/* --- FMI 2.0 ----------------------------------------------------------------------- */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT Comp fmi2Instantiate(const char *name, int kind, const char *guid, const char *res,
                            const Callbacks *cb, int visible, int logging) {
    if (kind != 1 || strcmp(guid, "{7ad2c8a4-0a51-4d8f-9d3e-tracer000001}") != 0) return NULL;
    Tracer *s = make(name);
    if (!s) return NULL;
    s->cb = *cb;
    trace(s, "fmi2Instantiate");
    return s;
}

ALIKE_IN_BOTH(fmi2)

EXPORT int fmi2SetDebugLogging(Comp c, int on, size_t n, const char *const cats[]) { return OK; }

EXPORT int fmi2SetupExperiment(Comp c, int tol_defined, double tol, double start,
                               int stop_defined, double stop) {
    start_at(c, start, "fmi2SetupExperiment");
    return OK;
}

EXPORT int fmi2EnterInitializationMode(Comp c) {
    trace(c, "fmi2EnterInitializationMode");
    return OK;
}

EXPORT int fmi2GetReal(Comp c, const VR vr[], size_t n, double value[]) {
    return get_reals(c, vr, n, value, "fmi2GetReal");
}

EXPORT int fmi2GetInteger(Comp c, const VR vr[], size_t n, int value[]) {
    return get_ints(c, vr, n, value, "fmi2GetInteger", 4);
}

EXPORT int fmi2GetBoolean(Comp c, const VR vr[], size_t n, int value[]) {
    return get_ints(c, vr, n, value, "fmi2GetBoolean", 5);
}

EXPORT int fmi2GetString(Comp c, const VR vr[], size_t n, const char *value[]) { return ERROR; }

EXPORT int fmi2SetReal(Comp c, const VR vr[], size_t n, const double value[]) {
    return set_reals(c, vr, n, value, "fmi2SetReal");
}

EXPORT int fmi2SetInteger(Comp c, const VR vr[], size_t n, const int value[]) {
    return set_ints(c, vr, n, value, "fmi2SetInteger");
}

EXPORT int fmi2SetBoolean(Comp c, const VR vr[], size_t n, const int value[]) { return ERROR; }
EXPORT int fmi2SetString(Comp c, const VR vr[], size_t n, const char *const value[]) {
    return ERROR;
}

EXPORT int fmi2DoStep(Comp c, double t, double h, int no_set_prior) {
    return step(c, t, h, no_set_prior, "fmi2DoStep");
}

/* Not used by the master: present because fmpy binds every FMI 2.0 function. */
EXPORT int fmi2GetFMUstate(Comp c, void **st) { return ERROR; }
EXPORT int fmi2SetFMUstate(Comp c, void *st) { return ERROR; }
EXPORT int fmi2FreeFMUstate(Comp c, void **st) { return ERROR; }
EXPORT int fmi2SerializedFMUstateSize(Comp c, void *st, size_t *n) { return ERROR; }
EXPORT int fmi2SerializeFMUstate(Comp c, void *st, char b[], size_t n) { return ERROR; }
EXPORT int fmi2DeSerializeFMUstate(Comp c, const char b[], size_t n, void **st) {
    return ERROR;
}
EXPORT int fmi2GetDirectionalDerivative(Comp c, const VR u[], size_t nu, const VR z[],
                                        size_t nz, const double dv[], double dz[]) {
    return ERROR;
}
EXPORT int fmi2SetRealInputDerivatives(Comp c, const VR vr[], size_t n, const int o[],
                                       const double v[]) {
    return ERROR;
}
EXPORT int fmi2GetRealOutputDerivatives(Comp c, const VR vr[], size_t n, const int o[],
                                        double v[]) {
    return ERROR;
}
EXPORT int fmi2CancelStep(Comp c) { return ERROR; }
EXPORT int fmi2GetStatus(Comp c, int kind, int *v) { return ERROR; }
EXPORT int fmi2GetRealStatus(Comp c, int kind, double *v) { return ERROR; }
EXPORT int fmi2GetIntegerStatus(Comp c, int kind, int *v) { return ERROR; }
EXPORT int fmi2GetBooleanStatus(Comp c, int kind, int *v) { return ERROR; }
EXPORT int fmi2GetStringStatus(Comp c, int kind, const char **v) { return ERROR; }

#ifdef TRACER_FMI3
/* --- FMI 3.0 (fmi3FunctionTypes.h): the same model --------------------------------- */
typedef void (*LogMessage)(void *env, int status, const char *category, const char *message);

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT Comp fmi3InstantiateCoSimulation(const char *name, const char *token,
                                        const char *resources, bool visible, bool logging,
                                        bool event_mode, bool early_return,
                                        const VR required[], size_t n_required, void *env,
                                        LogMessage log, void *intermediate_update) {
    if (strcmp(token, "{7ad2c8a4-0a51-4d8f-9d3e-tracer000001}") != 0 || !log) return NULL;
    Tracer *s = make(name);
    if (!s) return NULL;
    s->log3 = log;
    s->env3 = env;
    trace(s, "fmi3InstantiateCoSimulation");
    return s;
}

ALIKE_IN_BOTH(fmi3)

EXPORT int fmi3SetDebugLogging(Comp c, bool on, size_t n, const char *const cats[]) {
    return OK;
}

EXPORT int fmi3EnterInitializationMode(Comp c, bool tol_defined, double tol, double start,
                                       bool stop_defined, double stop) {
    start_at(c, start, "fmi3EnterInitializationMode");
    return OK;
}

/* Arrays are scalar here: nValues must equal nValueReferences. */
EXPORT int fmi3GetFloat64(Comp c, const VR vr[], size_t n, double value[], size_t n_values) {
    return n_values == n ? get_reals(c, vr, n, value, "fmi3GetFloat64") : ERROR;
}

EXPORT int fmi3GetInt32(Comp c, const VR vr[], size_t n, int value[], size_t n_values) {
    return n_values == n ? get_ints(c, vr, n, value, "fmi3GetInt32", 4) : ERROR;
}

EXPORT int fmi3GetBoolean(Comp c, const VR vr[], size_t n, bool value[], size_t n_values) {
    int ints[N_VARS];
    if (n_values != n || n > N_VARS) return ERROR;
    int status = get_ints(c, vr, n, ints, "fmi3GetBoolean", 5);
    for (size_t k = 0; k < n; ++k) value[k] = ints[k] != 0;
    return status;
}

EXPORT int fmi3SetFloat64(Comp c, const VR vr[], size_t n, const double value[],
                          size_t n_values) {
    return n_values == n ? set_reals(c, vr, n, value, "fmi3SetFloat64") : ERROR;
}

EXPORT int fmi3SetInt32(Comp c, const VR vr[], size_t n, const int value[], size_t n_values) {
    return n_values == n ? set_ints(c, vr, n, value, "fmi3SetInt32") : ERROR;
}

EXPORT int fmi3DoStep(Comp c, double t, double h, bool no_set_prior, bool *event,
                      bool *terminate, bool *early_return, double *last_time) {
    Tracer *s = c;
    int count = s->i[4];
    int status = step(s, t, h, no_set_prior, "fmi3DoStep");
    *event = false;
    *early_return = false;
    *terminate = status <= WARNING && count == s->i[12];
    *last_time = status <= WARNING ? t + h : t;
    return status;
}

/* Not used by the master: present because fmpy binds every FMI 3.0 function. */
#define UNUSED(name) EXPORT int name(void) { return ERROR; }
UNUSED(fmi3ActivateModelPartition) UNUSED(fmi3CompletedIntegratorStep)
UNUSED(fmi3DeserializeFMUState) UNUSED(fmi3EnterConfigurationMode)
UNUSED(fmi3EnterContinuousTimeMode) UNUSED(fmi3EnterEventMode) UNUSED(fmi3EnterStepMode)
UNUSED(fmi3EvaluateDiscreteStates) UNUSED(fmi3ExitConfigurationMode)
UNUSED(fmi3FreeFMUState) UNUSED(fmi3GetAdjointDerivative) UNUSED(fmi3GetBinary)
UNUSED(fmi3GetClock) UNUSED(fmi3GetContinuousStateDerivatives)
UNUSED(fmi3GetContinuousStates) UNUSED(fmi3GetDirectionalDerivative)
UNUSED(fmi3GetEventIndicators) UNUSED(fmi3GetFMUState) UNUSED(fmi3GetFloat32)
UNUSED(fmi3GetInt16) UNUSED(fmi3GetInt64) UNUSED(fmi3GetInt8)
UNUSED(fmi3GetIntervalDecimal) UNUSED(fmi3GetIntervalFraction)
UNUSED(fmi3GetNominalsOfContinuousStates) UNUSED(fmi3GetNumberOfContinuousStates)
UNUSED(fmi3GetNumberOfEventIndicators) UNUSED(fmi3GetNumberOfVariableDependencies)
UNUSED(fmi3GetOutputDerivatives) UNUSED(fmi3GetShiftDecimal) UNUSED(fmi3GetShiftFraction)
UNUSED(fmi3GetString) UNUSED(fmi3GetUInt16) UNUSED(fmi3GetUInt32) UNUSED(fmi3GetUInt64)
UNUSED(fmi3GetUInt8) UNUSED(fmi3GetVariableDependencies)
UNUSED(fmi3InstantiateModelExchange) UNUSED(fmi3InstantiateScheduledExecution)
UNUSED(fmi3SerializeFMUState) UNUSED(fmi3SerializedFMUStateSize) UNUSED(fmi3SetBinary)
UNUSED(fmi3SetBoolean) UNUSED(fmi3SetClock) UNUSED(fmi3SetContinuousStates)
UNUSED(fmi3SetFMUState) UNUSED(fmi3SetFloat32) UNUSED(fmi3SetInt16) UNUSED(fmi3SetInt64)
UNUSED(fmi3SetInt8) UNUSED(fmi3SetIntervalDecimal) UNUSED(fmi3SetIntervalFraction)
UNUSED(fmi3SetShiftDecimal) UNUSED(fmi3SetShiftFraction) UNUSED(fmi3SetString)
UNUSED(fmi3SetTime) UNUSED(fmi3SetUInt16) UNUSED(fmi3SetUInt32) UNUSED(fmi3SetUInt64)
UNUSED(fmi3SetUInt8) UNUSED(fmi3UpdateDiscreteStates)
#endif
