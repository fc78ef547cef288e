/* FMI 2.0 co-simulation binary of the project's Python FMUs.
 *
 * Exports the FMI 2.0 functions and forwards each to the FMU's Python bridge
 * (resources/rendezvous_fmi2_bridge.py, an Instance object per FMU instance),
 * which runs the pythonfmu slave and keeps the life cycle.  This file owns what
 * is C: instances and FMU state handles (each checked against a registry before
 * use, so a freed, foreign or garbage pointer is an fmi2Error and never a crash),
 * the GUID check, the conversion of arrays, and the host's logger.
 *
 * No state lives in static destructors: nothing runs at process exit.
 */
#define _GNU_SOURCE
#include "python_runtime.h"

#include <pthread.h>
#include <stdarg.h>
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
typedef struct State {
    struct State *next;
    PyObj *saved;   /* the bridge's state object */
    PyObj *bytes;   /* its serialization, made on demand */
} State;

typedef struct Component {
    struct Component *next;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    PyObj *inst;        /* bridge Instance */
    PyObj *pending;     /* inst.pending: log messages to forward */
    PyObj *m_get_real, *m_set_real, *m_do_step;  /* hot bound methods */
    PyObj *strings;     /* keeps the last fmi2GetString result alive */
    State *states;
} Component;

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Component *components = NULL;
static PyObj *bridge_ns = NULL;   /* globals of the bridge module, one per binary */

static Component *checked(fmi2Component c) {
    pthread_mutex_lock(&registry_lock);
    Component *k = components;
    while (k && k != (Component *)c) k = k->next;
    pthread_mutex_unlock(&registry_lock);
    return k;
}

static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name,
                 fmi2Status status, const char *category, const char *msg) {
    if (!logger) return;
    /* The message is a printf format for the host: pass text with '%' as an argument. */
    if (strchr(msg, '%')) logger(env, name, status, category, "%s", msg);
    else logger(env, name, status, category, msg);
}

static void logf_(Component *c, fmi2Status status, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(c->logger, c->env, c->name, status,
         status >= fmi2Error ? "logStatusError" : (status ? "logStatusWarning" : "logAll"), buf);
}

/* Forward the bridge's pending messages to the host (GIL held). */
static void drain(Component *c) {
    PySsize n = py.PyList_Size(c->pending);
    if (n <= 0) {
        if (n < 0) py.PyErr_Clear();
        return;
    }
    for (PySsize i = 0; i < n; ++i) {
        PyObj *item = py.PyList_GetItem(c->pending, i);
        if (!item) break;
        PyObj *st = py.PyObject_GetAttrString(item, "status");
        PyObj *cat = py.PyObject_GetAttrString(item, "category");
        PyObj *msg = py.PyObject_GetAttrString(item, "msg");
        long status = st ? py.PyLong_AsLong(st) : fmi2Error;
        const char *category = (cat && cat != py.none) ? py.PyUnicode_AsUTF8(cat) : NULL;
        const char *text = msg ? py.PyUnicode_AsUTF8(msg) : NULL;
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        if (status < fmi2OK || status > fmi2Fatal) status = fmi2Error;
        if (text && (status != fmi2OK || c->logging_on))
            emit(c->logger, c->env, c->name, (fmi2Status)status,
                 category ? category : "logAll", text);
        py.Py_DecRef(st);
        py.Py_DecRef(cat);
        py.Py_DecRef(msg);
    }
    if (py.PyList_SetSlice(c->pending, 0, n, NULL) != 0) py.PyErr_Clear();
}

/* Status from a bridge method's int result (a new reference, consumed). */
static fmi2Status status_of(Component *c, PyObj *r, const char *function) {
    fmi2Status s = fmi2Error;
    if (r) {
        long v = py.PyLong_AsLong(r);
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        else if (v >= fmi2OK && v <= fmi2Fatal) s = (fmi2Status)v;
        py.Py_DecRef(r);
    } else {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(c, fmi2Error, "%s: the FMU's bridge failed: %s", function, text);
    }
    drain(c);
    return s;
}

#define ENTER(function)                                                         \
    Component *comp = checked(c);                                               \
    if (!comp) return fmi2Error;                                                \
    int gil = py.PyGILState_Ensure();                                           \
    (void)function

#define LEAVE(value)                                                            \
    do {                                                                        \
        fmi2Status leave_status_ = (value); /* evaluated with the GIL held */   \
        py.PyGILState_Release(gil);                                             \
        return leave_status_;                                                   \
    } while (0)

/* Call inst.<method>(args...) and return its status. */
static fmi2Status call_status(Component *comp, const char *method, const char *function,
                              PyObj *a, PyObj *b, PyObj *d) {
    PyObj *m = py.PyObject_GetAttrString(comp->inst, method);
    PyObj *r = m ? py.PyObject_CallFunctionObjArgs(m, a, b, d, NULL) : NULL;
    py.Py_DecRef(m);
    return status_of(comp, r, function);
}

/* ------------------------------------------------------------ bridge loading */
static PyObj *load_bridge(const char *resources, char *err, size_t errlen) {
    if (bridge_ns) return bridge_ns;
    char path[4200];
    snprintf(path, sizeof path, "%s/rendezvous_fmi2_bridge.py", resources);
    PyObj *runpy = py.PyImport_ImportModule("runpy");
    PyObj *run_path = runpy ? py.PyObject_GetAttrString(runpy, "run_path") : NULL;
    PyObj *p = py.PyUnicode_FromString(path);
    PyObj *ns = run_path && p ? py.PyObject_CallFunctionObjArgs(run_path, p, NULL) : NULL;
    if (!ns) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        snprintf(err, errlen, "cannot load the FMU's bridge %s: %s", path, text);
    }
    py.Py_DecRef(p);
    py.Py_DecRef(run_path);
    py.Py_DecRef(runpy);
    bridge_ns = ns;   /* kept for the life of this binary */
    return ns;
}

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

    int gil = py.PyGILState_Ensure();
    Component *comp = calloc(1, sizeof *comp);
    PyObj *ns = load_bridge(resources, err, sizeof err);
    PyObj *result = NULL;
    if (ns) {
        PyObj *create = py.PyDict_GetItemString(ns, "new_instance");  /* borrowed */
        PyObj *a_mod = py.PyUnicode_FromString(cfg.module);
        PyObj *a_name = py.PyUnicode_FromString(instanceName);
        PyObj *a_res = py.PyUnicode_FromString(resources);
        PyObj *a_log = py.PyBool_FromLong(loggingOn);
        PyObj *a_vis = py.PyBool_FromLong(visible);
        PyObj *a_own = py.PyBool_FromLong(own);
        PyObj *a_sites = py.PyList_New(cfg.n_sites);
        for (int i = 0; a_sites && i < cfg.n_sites; ++i)
            py.PyList_SetItem(a_sites, i, py.PyUnicode_FromString(cfg.sites[i]));
        if (create)
            result = py.PyObject_CallFunctionObjArgs(create, a_mod, a_name, a_res, a_log, a_vis,
                                                     a_sites, a_own, NULL);
        else
            snprintf(err, sizeof err, "the FMU's bridge has no new_instance");
        if (!result && create) {
            char text[1024];
            rt_exception_text(text, sizeof text);
            snprintf(err, sizeof err, "the FMU's bridge failed: %s", text);
        }
        py.Py_DecRef(a_mod); py.Py_DecRef(a_name); py.Py_DecRef(a_res); py.Py_DecRef(a_log);
        py.Py_DecRef(a_vis); py.Py_DecRef(a_own); py.Py_DecRef(a_sites);
    }
    PyObj *inst = NULL;
    if (result) {
        /* (instance, None) or (None, message) */
        PyObj *first = py.PyTuple_GetItem(result, 0);
        PyObj *second = py.PyTuple_GetItem(result, 1);
        if (first && first != py.none) {
            inst = first;
            py.Py_IncRef(inst);
        } else {
            const char *m = second ? py.PyUnicode_AsUTF8(second) : NULL;
            snprintf(err, sizeof err, "%s", m ? m : "the slave could not be created");
        }
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        py.Py_DecRef(result);
    }
    if (!inst || !comp) {
        py.PyGILState_Release(gil);
        free(comp);
        FAIL("fmi2Instantiate: %s", err);
    }
    comp->name = strdup(instanceName);
    comp->logger = logger;
    comp->env = env;
    comp->logging_on = loggingOn ? 1 : 0;
    comp->inst = inst;
    comp->pending = py.PyObject_GetAttrString(inst, "pending");
    comp->m_get_real = py.PyObject_GetAttrString(inst, "get_real");
    comp->m_set_real = py.PyObject_GetAttrString(inst, "set_real");
    comp->m_do_step = py.PyObject_GetAttrString(inst, "do_step");
    if (!comp->pending || !comp->m_get_real || !comp->m_set_real || !comp->m_do_step) {
        rt_exception_text(err, sizeof err);
        py.Py_DecRef(comp->pending); py.Py_DecRef(comp->m_get_real);
        py.Py_DecRef(comp->m_set_real); py.Py_DecRef(comp->m_do_step); py.Py_DecRef(inst);
        py.PyGILState_Release(gil);
        free(comp->name);
        free(comp);
        FAIL("fmi2Instantiate: the bridge instance is incomplete: %s", err);
    }
    drain(comp);
    py.PyGILState_Release(gil);
    pthread_mutex_lock(&registry_lock);
    comp->next = components;
    components = comp;
    pthread_mutex_unlock(&registry_lock);
    return comp;
#undef FAIL
}

static void free_state(State *s) {
    py.Py_DecRef(s->saved);
    py.Py_DecRef(s->bytes);
    free(s);
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    pthread_mutex_lock(&registry_lock);
    Component **pp = &components;
    while (*pp && *pp != (Component *)c) pp = &(*pp)->next;
    Component *comp = *pp;
    if (comp) *pp = comp->next;
    pthread_mutex_unlock(&registry_lock);
    if (!comp) return;
    int gil = py.PyGILState_Ensure();
    while (comp->states) {
        State *s = comp->states;
        comp->states = s->next;
        free_state(s);
    }
    py.Py_DecRef(comp->strings);
    py.Py_DecRef(comp->m_get_real);
    py.Py_DecRef(comp->m_set_real);
    py.Py_DecRef(comp->m_do_step);
    py.Py_DecRef(comp->pending);
    py.Py_DecRef(comp->inst);
    py.PyGILState_Release(gil);
    free(comp->name);
    free(comp);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    ENTER("fmi2SetDebugLogging");
    comp->logging_on = loggingOn ? 1 : 0;
    PyObj *on = py.PyBool_FromLong(loggingOn);
    fmi2Status s = call_status(comp, "set_debug_logging", "fmi2SetDebugLogging", on, NULL, NULL);
    py.Py_DecRef(on);
    LEAVE(s);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment");
    PyObj *tol = toleranceDefined ? py.PyFloat_FromDouble(tolerance) : (py.Py_IncRef(py.none), py.none);
    PyObj *start = py.PyFloat_FromDouble(startTime);
    PyObj *stop = stopTimeDefined ? py.PyFloat_FromDouble(stopTime) : (py.Py_IncRef(py.none), py.none);
    fmi2Status s = call_status(comp, "setup_experiment", "fmi2SetupExperiment", tol, start, stop);
    py.Py_DecRef(tol);
    py.Py_DecRef(start);
    py.Py_DecRef(stop);
    LEAVE(s);
}

#define SIMPLE_CALL(fmi_name, method)                                           \
    EXPORT fmi2Status fmi_name(fmi2Component c) {                               \
        ENTER(#fmi_name);                                                       \
        fmi2Status s = call_status(comp, method, #fmi_name, NULL, NULL, NULL);  \
        LEAVE(s);                                                               \
    }

SIMPLE_CALL(fmi2EnterInitializationMode, "enter_initialization_mode")
SIMPLE_CALL(fmi2ExitInitializationMode, "exit_initialization_mode")
SIMPLE_CALL(fmi2Terminate, "terminate")
SIMPLE_CALL(fmi2Reset, "reset")

/* A Python list of value references. */
static PyObj *vr_list(const fmi2ValueReference vr[], size_t n) {
    PyObj *list = py.PyList_New((PySsize)n);
    for (size_t i = 0; list && i < n; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyLong_FromUnsignedLong(vr[i]));
    return list;
}

/* The values list returned by a bridge getter, or NULL (status already logged). */
static PyObj *get_values(Component *comp, PyObj *method, const char *bound, const char *function,
                         const fmi2ValueReference vr[], size_t n) {
    PyObj *vrs = vr_list(vr, n);
    PyObj *m = method ? method : py.PyObject_GetAttrString(comp->inst, bound);
    PyObj *r = (vrs && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, NULL) : NULL;
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    if (!r) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(comp, fmi2Error, "%s: the FMU's bridge failed: %s", function, text);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    } else if (py.PyList_Size(r) != (PySsize)n) {
        py.PyErr_Clear();
        logf_(comp, fmi2Error, "%s: the slave returned a wrong number of values", function);
        py.Py_DecRef(r);
        r = NULL;
    }
    drain(comp);
    return r;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                              fmi2Real value[]) {
    ENTER("fmi2GetReal");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *r = get_values(comp, comp->m_get_real, NULL, "fmi2GetReal", vr, nvr);
    if (!r) LEAVE(fmi2Error);
    fmi2Status s = fmi2OK;
    for (size_t i = 0; i < nvr; ++i) {
        value[i] = py.PyFloat_AsDouble(py.PyList_GetItem(r, (PySsize)i));
    }
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi2Error, "fmi2GetReal: the slave returned a value that is not a number");
        s = fmi2Error;
    }
    py.Py_DecRef(r);
    LEAVE(s);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 fmi2Integer value[]) {
    ENTER("fmi2GetInteger");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *r = get_values(comp, NULL, "get_integer", "fmi2GetInteger", vr, nvr);
    if (!r) LEAVE(fmi2Error);
    fmi2Status s = fmi2OK;
    for (size_t i = 0; i < nvr; ++i)
        value[i] = (fmi2Integer)py.PyLong_AsLong(py.PyList_GetItem(r, (PySsize)i));
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi2Error, "fmi2GetInteger: the slave returned a value that is not an integer");
        s = fmi2Error;
    }
    py.Py_DecRef(r);
    LEAVE(s);
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 fmi2Boolean value[]) {
    ENTER("fmi2GetBoolean");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *r = get_values(comp, NULL, "get_boolean", "fmi2GetBoolean", vr, nvr);
    if (!r) LEAVE(fmi2Error);
    for (size_t i = 0; i < nvr; ++i)
        value[i] = py.PyObject_IsTrue(py.PyList_GetItem(r, (PySsize)i)) == 1;
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(r);
    LEAVE(fmi2OK);
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                fmi2String value[]) {
    ENTER("fmi2GetString");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *r = get_values(comp, NULL, "get_string", "fmi2GetString", vr, nvr);
    if (!r) LEAVE(fmi2Error);
    fmi2Status s = fmi2OK;
    for (size_t i = 0; i < nvr; ++i) {
        const char *t = py.PyUnicode_AsUTF8(py.PyList_GetItem(r, (PySsize)i));
        value[i] = t ? t : "";
    }
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi2Error, "fmi2GetString: the slave returned a value that is not a string");
        s = fmi2Error;
    }
    py.Py_DecRef(comp->strings);   /* the strings stay valid until the next call */
    comp->strings = r;
    LEAVE(s);
}

/* Call a bridge setter with (vrs, values) and return its status. */
static fmi2Status set_values(Component *comp, PyObj *method, const char *bound,
                             const char *function, const fmi2ValueReference vr[], size_t n,
                             PyObj *values) {
    PyObj *vrs = vr_list(vr, n);
    PyObj *m = method ? method : py.PyObject_GetAttrString(comp->inst, bound);
    PyObj *r = (vrs && values && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, values, NULL) : NULL;
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    py.Py_DecRef(values);
    return status_of(comp, r, function);
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                              const fmi2Real value[]) {
    ENTER("fmi2SetReal");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *values = py.PyList_New((PySsize)nvr);
    for (size_t i = 0; values && i < nvr; ++i)
        py.PyList_SetItem(values, (PySsize)i, py.PyFloat_FromDouble(value[i]));
    LEAVE(set_values(comp, comp->m_set_real, NULL, "fmi2SetReal", vr, nvr, values));
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[]) {
    ENTER("fmi2SetInteger");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *values = py.PyList_New((PySsize)nvr);
    for (size_t i = 0; values && i < nvr; ++i)
        py.PyList_SetItem(values, (PySsize)i, py.PyLong_FromLong(value[i]));
    LEAVE(set_values(comp, NULL, "set_integer", "fmi2SetInteger", vr, nvr, values));
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Boolean value[]) {
    ENTER("fmi2SetBoolean");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *values = py.PyList_New((PySsize)nvr);
    for (size_t i = 0; values && i < nvr; ++i)
        py.PyList_SetItem(values, (PySsize)i, py.PyBool_FromLong(value[i]));
    LEAVE(set_values(comp, NULL, "set_boolean", "fmi2SetBoolean", vr, nvr, values));
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                const fmi2String value[]) {
    ENTER("fmi2SetString");
    if (nvr && (!vr || !value)) LEAVE(fmi2Error);
    PyObj *values = py.PyList_New((PySsize)nvr);
    for (size_t i = 0; values && i < nvr; ++i)
        py.PyList_SetItem(values, (PySsize)i, py.PyUnicode_FromString(value[i] ? value[i] : ""));
    if (py.PyErr_Occurred()) {   /* a string that is not UTF-8 */
        py.PyErr_Clear();
        py.Py_DecRef(values);
        logf_(comp, fmi2Error, "fmi2SetString: a value is not UTF-8 text");
        LEAVE(fmi2Error);
    }
    LEAVE(set_values(comp, NULL, "set_string", "fmi2SetString", vr, nvr, values));
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi2DoStep");
    PyObj *t = py.PyFloat_FromDouble(currentCommunicationPoint);
    PyObj *h = py.PyFloat_FromDouble(communicationStepSize);
    PyObj *r = py.PyObject_CallFunctionObjArgs(comp->m_do_step, t, h, NULL);
    py.Py_DecRef(t);
    py.Py_DecRef(h);
    LEAVE(status_of(comp, r, "fmi2DoStep"));
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep");
    logf_(comp, fmi2Error, "fmi2CancelStep: this FMU steps synchronously; nothing to cancel");
    LEAVE(fmi2Error);
}

/* ------------------------------------------------------------ FMU state */
static State *find_state(Component *comp, fmi2FMUstate s) {
    State *k = comp->states;
    while (k && k != (State *)s) k = k->next;
    return k;
}

/* Store `saved` (a new reference) into *state: a new handle, or the existing one. */
static fmi2Status store_state(Component *comp, fmi2FMUstate *state, PyObj *saved,
                              const char *function) {
    if (*state) {
        State *k = find_state(comp, *state);
        if (!k) {
            py.Py_DecRef(saved);
            logf_(comp, fmi2Error, "%s: *FMUstate is not NULL and not a state of this instance "
                  "(freed, or from another instance); pass NULL for a new state", function);
            return fmi2Error;
        }
        py.Py_DecRef(k->saved);
        py.Py_DecRef(k->bytes);
        k->saved = saved;
        k->bytes = NULL;
        return fmi2OK;
    }
    State *k = calloc(1, sizeof *k);
    if (!k) {
        py.Py_DecRef(saved);
        logf_(comp, fmi2Error, "%s: out of memory", function);
        return fmi2Error;
    }
    k->saved = saved;
    k->next = comp->states;
    comp->states = k;
    *state = k;
    return fmi2OK;
}

static PyObj *call_value(Component *comp, const char *method, const char *function, PyObj *arg) {
    PyObj *m = py.PyObject_GetAttrString(comp->inst, method);
    PyObj *r = m ? py.PyObject_CallFunctionObjArgs(m, arg, NULL) : NULL;
    py.Py_DecRef(m);
    if (!r) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(comp, fmi2Error, "%s: the FMU's bridge failed: %s", function, text);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    }
    drain(comp);
    return r;
}

#define NOT_OURS(function)                                                          \
    logf_(comp, fmi2Error, "%s: FMUstate is not a state of this instance (freed, or " \
          "from another instance or FMU)", function)

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2GetFMUstate");
    if (!state) LEAVE(fmi2Error);
    PyObj *m = py.PyObject_GetAttrString(comp->inst, "get_state");
    PyObj *saved = m ? py.PyObject_CallFunctionObjArgs(m, NULL) : NULL;
    py.Py_DecRef(m);
    if (saved == py.none) {
        py.Py_DecRef(saved);
        saved = NULL;
    } else if (!saved) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(comp, fmi2Error, "fmi2GetFMUstate: the FMU's bridge failed: %s", text);
    }
    drain(comp);
    if (!saved) LEAVE(fmi2Error);
    LEAVE(store_state(comp, state, saved, "fmi2GetFMUstate"));
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ENTER("fmi2SetFMUstate");
    State *k = state ? find_state(comp, state) : NULL;
    if (!k) {
        NOT_OURS("fmi2SetFMUstate");
        LEAVE(fmi2Error);
    }
    LEAVE(call_status(comp, "set_state", "fmi2SetFMUstate", k->saved, NULL, NULL));
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2FreeFMUstate");
    if (!state || !*state) LEAVE(fmi2OK);   /* freeing NULL is a no-op */
    State **pp = &comp->states;
    while (*pp && *pp != (State *)*state) pp = &(*pp)->next;
    if (!*pp) {
        NOT_OURS("fmi2FreeFMUstate");
        LEAVE(fmi2Error);
    }
    State *k = *pp;
    *pp = k->next;
    free_state(k);
    *state = NULL;
    LEAVE(fmi2OK);
}

/* The state's serialization, made once per saved state. */
static State *serialized(Component *comp, fmi2FMUstate state, const char *function) {
    State *k = state ? find_state(comp, state) : NULL;
    if (!k) {
        NOT_OURS(function);
        return NULL;
    }
    if (!k->bytes) k->bytes = call_value(comp, "serialize", function, k->saved);
    return k->bytes ? k : NULL;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize");
    if (!size) LEAVE(fmi2Error);
    State *k = serialized(comp, state, "fmi2SerializedFMUstateSize");
    char *buf;
    PySsize len;
    if (!k || py.PyBytes_AsStringAndSize(k->bytes, &buf, &len) != 0) {
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        LEAVE(fmi2Error);
    }
    *size = (size_t)len;
    LEAVE(fmi2OK);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state,
                                        fmi2Byte serializedState[], size_t size) {
    ENTER("fmi2SerializeFMUstate");
    State *k = serialized(comp, state, "fmi2SerializeFMUstate");
    char *buf;
    PySsize len;
    if (!k || py.PyBytes_AsStringAndSize(k->bytes, &buf, &len) != 0) {
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        LEAVE(fmi2Error);
    }
    if (!serializedState || size < (size_t)len) {
        logf_(comp, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes is smaller than the "
              "state (%ld bytes; see fmi2SerializedFMUstateSize)", size, (long)len);
        LEAVE(fmi2Error);
    }
    memcpy(serializedState, buf, (size_t)len);
    LEAVE(fmi2OK);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                          size_t size, fmi2FMUstate *state) {
    ENTER("fmi2DeSerializeFMUstate");
    if (!state || (size && !serializedState)) LEAVE(fmi2Error);
    PyObj *data = py.PyBytes_FromStringAndSize(serializedState, (PySsize)size);
    PyObj *saved = data ? call_value(comp, "deserialize", "fmi2DeSerializeFMUstate", data) : NULL;
    py.Py_DecRef(data);
    if (!saved) LEAVE(fmi2Error);
    LEAVE(store_state(comp, state, saved, "fmi2DeSerializeFMUstate"));
}

/* ------------------------------------------------------------ not supported */
#define UNSUPPORTED(function, capability)                                               \
    logf_(comp, fmi2Error, "%s is not supported by this FMU (%s is false in its model " \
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

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    ENTER("fmi2GetStatus");
    logf_(comp, fmi2Discard, "fmi2GetStatus: this FMU steps synchronously; no status to query");
    LEAVE(fmi2Discard);
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER("fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime || !value) {
        logf_(comp, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
        LEAVE(fmi2Discard);
    }
    PyObj *t = py.PyObject_GetAttrString(comp->inst, "time");
    double v = (t && t != py.none) ? py.PyFloat_AsDouble(t) : 0.0;
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(t);
    *value = v;
    LEAVE(fmi2OK);
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    ENTER("fmi2GetIntegerStatus");
    logf_(comp, fmi2Discard, "fmi2GetIntegerStatus: no integer status is available");
    LEAVE(fmi2Discard);
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER("fmi2GetBooleanStatus");
    if (s != fmi2Terminated || !value) {
        logf_(comp, fmi2Discard, "fmi2GetBooleanStatus: only fmi2Terminated is available");
        LEAVE(fmi2Discard);
    }
    *value = 0;   /* the FMU never asks to end the simulation */
    LEAVE(fmi2OK);
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    ENTER("fmi2GetStringStatus");
    logf_(comp, fmi2Discard, "fmi2GetStringStatus: no string status is available");
    LEAVE(fmi2Discard);
}
