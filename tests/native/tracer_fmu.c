/* Tracer: a small FMI 2.0 co-simulation FMU in plain C for the master's tests
 * (tests/test_master_loop.py builds it).  It writes every FMI call it gets, with its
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
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_callbacks.h"

#define EXPORT __attribute__((visibility("default")))

typedef unsigned int VR;

enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3, FATAL = 4 };
enum { N_VARS = 12 };

typedef struct {
    char name[128];
    Callbacks cb;
    double r[N_VARS];          /* Real variables by value reference */
    int i[N_VARS];             /* Integer variables by value reference */
    double t;
    FILE *trace;
} Tracer;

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
        s->cb.logger(s->cb.env, s->name, s->i[10], "logStatusError",
                     "%s fails as asked (count %d)", call, s->i[4]);
        return s->i[10];
    }
    return OK;
}

static int valid(VR vr) { return vr < N_VARS; }

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT Comp fmi2Instantiate(const char *name, int kind, const char *guid, const char *res,
                            const Callbacks *cb, int visible, int logging) {
    if (kind != 1 || strcmp(guid, "{7ad2c8a4-0a51-4d8f-9d3e-tracer000001}") != 0) return NULL;
    Tracer *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    snprintf(s->name, sizeof s->name, "%s", name);
    s->cb = *cb;
    s->r[7] = 0.5;
    s->i[10] = ERROR;
    s->i[9] = s->i[11] = -1;
    const char *path = getenv("TRACER_FMU_TRACE");
    if (path && *path) s->trace = fopen(path, "a");
    trace(s, "fmi2Instantiate");
    return s;
}

EXPORT void fmi2FreeInstance(Comp c) {
    Tracer *s = c;
    if (!s) return;
    trace(s, "fmi2FreeInstance");
    if (s->trace) fclose(s->trace);
    free(s);
}

EXPORT int fmi2SetDebugLogging(Comp c, int on, size_t n, const char *const cats[]) { return OK; }

EXPORT int fmi2SetupExperiment(Comp c, int tol_defined, double tol, double start,
                               int stop_defined, double stop) {
    Tracer *s = c;
    s->t = start;
    trace(s, "fmi2SetupExperiment %.17g", start);
    return OK;
}

EXPORT int fmi2EnterInitializationMode(Comp c) {
    trace(c, "fmi2EnterInitializationMode");
    return OK;
}

static void outputs(Tracer *s) {
    s->r[3] = 2.0 * s->r[2] + s->r[1];
    s->i[5] = s->r[2] > 0.0;
}

EXPORT int fmi2ExitInitializationMode(Comp c) {
    Tracer *s = c;
    s->r[2] = s->r[6];
    s->i[4] = 0;
    outputs(s);
    trace(s, "fmi2ExitInitializationMode");
    return OK;
}

EXPORT int fmi2Terminate(Comp c) {
    trace(c, "fmi2Terminate");
    return OK;
}

EXPORT int fmi2Reset(Comp c) {
    Tracer *s = c;
    trace(s, "fmi2Reset");
    memset(s->r, 0, sizeof s->r);
    memset(s->i, 0, sizeof s->i);
    s->r[7] = 0.5;
    s->i[10] = ERROR;
    s->i[9] = s->i[11] = -1;
    return OK;
}

EXPORT int fmi2GetReal(Comp c, const VR vr[], size_t n, double value[]) {
    Tracer *s = c;
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        value[k] = s->r[vr[k]];
    }
    trace_values(s, "fmi2GetReal", vr, n, value, NULL);
    return outcome(s, 3, "fmi2GetReal");
}

EXPORT int fmi2GetInteger(Comp c, const VR vr[], size_t n, int value[]) {
    Tracer *s = c;
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        value[k] = s->i[vr[k]];
    }
    trace_values(s, "fmi2GetInteger", vr, n, NULL, value);
    return outcome(s, 4, "fmi2GetInteger");
}

EXPORT int fmi2GetBoolean(Comp c, const VR vr[], size_t n, int value[]) {
    Tracer *s = c;
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        value[k] = s->i[vr[k]];
    }
    trace_values(s, "fmi2GetBoolean", vr, n, NULL, value);
    return outcome(s, 5, "fmi2GetBoolean");
}

EXPORT int fmi2GetString(Comp c, const VR vr[], size_t n, const char *value[]) { return ERROR; }

EXPORT int fmi2SetReal(Comp c, const VR vr[], size_t n, const double value[]) {
    Tracer *s = c;
    trace_values(s, "fmi2SetReal", vr, n, value, NULL);
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        s->r[vr[k]] = value[k];
    }
    return outcome(s, 1, "fmi2SetReal");
}

EXPORT int fmi2SetInteger(Comp c, const VR vr[], size_t n, const int value[]) {
    Tracer *s = c;
    trace_values(s, "fmi2SetInteger", vr, n, NULL, value);
    for (size_t k = 0; k < n; ++k) {
        if (!valid(vr[k])) return ERROR;
        s->i[vr[k]] = value[k];
    }
    return OK;
}

EXPORT int fmi2SetBoolean(Comp c, const VR vr[], size_t n, const int value[]) { return ERROR; }
EXPORT int fmi2SetString(Comp c, const VR vr[], size_t n, const char *const value[]) {
    return ERROR;
}

EXPORT int fmi2DoStep(Comp c, double t, double h, int no_set_prior) {
    Tracer *s = c;
    trace(s, "fmi2DoStep %.17g %.17g %d", t, h, no_set_prior);
    int status = outcome(s, 2, "fmi2DoStep");
    if (status != OK) return status;
    s->r[2] += h * (s->r[0] - s->r[7] * s->r[2]);
    outputs(s);
    s->t = t + h;
    if (s->i[4]++ == s->i[11]) {
        s->cb.logger(s->cb.env, s->name, WARNING, "logStatusWarning",
                     "a warning at count %d", s->i[4] - 1);
        return WARNING;
    }
    return OK;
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
