/* FMI 3.0 co-simulation binary of the project's Python FMUs (pythonfmu3 slaves).
 *
 * Exports every FMI 3.0 function and forwards the co-simulation ones to the FMU's
 * Python bridge (resources/rendezvous_fmi3_bridge.py, an Instance object per FMU
 * instance), which runs the pythonfmu3 slave and keeps the life cycle.  The Python
 * runtime comes from python_runtime.c, as for the FMI 2.0 binary.  This file owns
 * what is C: instances and FMU state handles (each checked against a registry
 * before use, so a freed, foreign or garbage pointer is an fmi3Error and never a
 * crash), the instantiationToken check, the conversion of arrays, and the host's
 * logMessage callback.
 *
 * What the FMU is: co-simulation without event mode, clocks or intermediate
 * update; variables of the types pythonfmu3 has (Float64, Int32, Int64, UInt64,
 * Boolean, String).  Model exchange and scheduled execution instantiate to NULL;
 * every other function of another interface type returns fmi3Error with a log
 * message saying so.
 *
 * No state lives in static destructors: nothing runs at process exit.
 */
#define _GNU_SOURCE
#include "python_runtime.h"

#include <pthread.h>
#include <stdarg.h>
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
typedef struct State {
    struct State *next;
    PyObj *saved;   /* the bridge's state object */
    PyObj *bytes;   /* its serialization, made on demand */
} State;

typedef struct Instance {
    struct Instance *next;
    char *name;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int logging_on;
    PyObj *inst;        /* bridge Instance */
    PyObj *pending;     /* inst.pending: log messages to forward */
    PyObj *m_get_float64, *m_set_float64, *m_do_step;  /* hot bound methods */
    PyObj *strings;     /* keeps the last fmi3GetString result alive */
    State *states;
} Instance;

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance *instances = NULL;
static PyObj *bridge_ns = NULL;   /* globals of the bridge module, one per binary */

static Instance *checked(fmi3Instance c) {
    pthread_mutex_lock(&registry_lock);
    Instance *k = instances;
    while (k && k != (Instance *)c) k = k->next;
    pthread_mutex_unlock(&registry_lock);
    return k;
}

static const char *category_of(fmi3Status status) {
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

static void logf_(Instance *c, fmi3Status status, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(c->logger, c->env, c->name, status, category_of(status), buf);
}

/* Forward the bridge's pending messages to the host (GIL held).  A message with
 * status OK, or marked debug, is forwarded only when logging is on. */
static void drain(Instance *c) {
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
        PyObj *dbg = py.PyObject_GetAttrString(item, "debug");
        long status = st ? py.PyLong_AsLong(st) : fmi3Error;
        const char *category = (cat && cat != py.none) ? py.PyUnicode_AsUTF8(cat) : NULL;
        const char *text = msg ? py.PyUnicode_AsUTF8(msg) : NULL;
        int debug = dbg ? py.PyObject_IsTrue(dbg) == 1 : 0;
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        if (status < fmi3OK || status > fmi3Fatal) status = fmi3Error;
        if (text && ((status != fmi3OK && !debug) || c->logging_on))
            emit(c->logger, c->env, c->name, (fmi3Status)status,
                 category ? category : category_of((fmi3Status)status), text);
        py.Py_DecRef(st);
        py.Py_DecRef(cat);
        py.Py_DecRef(msg);
        py.Py_DecRef(dbg);
    }
    if (py.PyList_SetSlice(c->pending, 0, n, NULL) != 0) py.PyErr_Clear();
}

/* Status from a bridge method's int result (a new reference, consumed). */
static fmi3Status status_of(Instance *c, PyObj *r, const char *function) {
    fmi3Status s = fmi3Error;
    if (r) {
        long v = py.PyLong_AsLong(r);
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        else if (v >= fmi3OK && v <= fmi3Fatal) s = (fmi3Status)v;
        py.Py_DecRef(r);
    } else {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(c, fmi3Error, "%s: the FMU's bridge failed: %s", function, text);
    }
    drain(c);
    return s;
}

#define ENTER(function)                                                         \
    Instance *comp = checked(instance);                                         \
    if (!comp) return fmi3Error;                                                \
    int gil = py.PyGILState_Ensure();                                           \
    (void)function

#define LEAVE(value)                                                            \
    do {                                                                        \
        fmi3Status leave_status_ = (value); /* evaluated with the GIL held */   \
        py.PyGILState_Release(gil);                                             \
        return leave_status_;                                                   \
    } while (0)

/* Call inst.<method>(args...) and return its status. */
static fmi3Status call_status(Instance *comp, const char *method, const char *function,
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
    snprintf(path, sizeof path, "%s/rendezvous_fmi3_bridge.py", resources);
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

/* The resources folder from FMI 3.0's resourcePath (an absolute path, usually
 * with a trailing '/'); a file URI, which some importers still pass, is accepted. */
static int resources_folder(const char *path, char *out, size_t len) {
    if (!path || !*path) return -1;
    if (!strncmp(path, "file:", 5)) return rt_resources_path(path, out, len);
    if (path[0] != '/') return -1;
    size_t n = strlen(path);
    if (n + 1 > len) return -1;
    memcpy(out, path, n + 1);
    while (n > 1 && out[n - 1] == '/') out[--n] = 0;
    return 0;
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

    int gil = py.PyGILState_Ensure();
    Instance *comp = calloc(1, sizeof *comp);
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
        py.Py_DecRef(inst);
        py.PyGILState_Release(gil);
        free(comp);
        FAIL("fmi3InstantiateCoSimulation: %s", err);
    }
    comp->name = strdup(instanceName);
    comp->logger = logMessage;
    comp->env = instanceEnvironment;
    comp->logging_on = loggingOn ? 1 : 0;
    comp->inst = inst;
    comp->pending = py.PyObject_GetAttrString(inst, "pending");
    comp->m_get_float64 = py.PyObject_GetAttrString(inst, "get_float64");
    comp->m_set_float64 = py.PyObject_GetAttrString(inst, "set_float64");
    comp->m_do_step = py.PyObject_GetAttrString(inst, "do_step");
    if (!comp->name || !comp->pending || !comp->m_get_float64 || !comp->m_set_float64 ||
        !comp->m_do_step) {
        rt_exception_text(err, sizeof err);
        py.Py_DecRef(comp->pending); py.Py_DecRef(comp->m_get_float64);
        py.Py_DecRef(comp->m_set_float64); py.Py_DecRef(comp->m_do_step); py.Py_DecRef(inst);
        py.PyGILState_Release(gil);
        free(comp->name);
        free(comp);
        FAIL("fmi3InstantiateCoSimulation: the bridge instance is incomplete: %s", err);
    }
    drain(comp);
    py.PyGILState_Release(gil);
    pthread_mutex_lock(&registry_lock);
    comp->next = instances;
    instances = comp;
    pthread_mutex_unlock(&registry_lock);
    return comp;
#undef FAIL
}

static void free_state(State *s) {
    py.Py_DecRef(s->saved);
    py.Py_DecRef(s->bytes);
    free(s);
}

EXPORT void fmi3FreeInstance(fmi3Instance instance) {
    pthread_mutex_lock(&registry_lock);
    Instance **pp = &instances;
    while (*pp && *pp != (Instance *)instance) pp = &(*pp)->next;
    Instance *comp = *pp;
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
    py.Py_DecRef(comp->m_get_float64);
    py.Py_DecRef(comp->m_set_float64);
    py.Py_DecRef(comp->m_do_step);
    py.Py_DecRef(comp->pending);
    py.Py_DecRef(comp->inst);
    py.PyGILState_Release(gil);
    free(comp->name);
    free(comp);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                      size_t nCategories, const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    ENTER("fmi3SetDebugLogging");
    comp->logging_on = loggingOn ? 1 : 0;
    PyObj *on = py.PyBool_FromLong(loggingOn);
    fmi3Status s = call_status(comp, "set_debug_logging", "fmi3SetDebugLogging", on, NULL, NULL);
    py.Py_DecRef(on);
    LEAVE(s);
}

static PyObj *new_none(void) {
    py.Py_IncRef(py.none);
    return py.none;
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER("fmi3EnterInitializationMode");
    PyObj *tol = toleranceDefined ? py.PyFloat_FromDouble(tolerance) : new_none();
    PyObj *start = py.PyFloat_FromDouble(startTime);
    PyObj *stop = stopTimeDefined ? py.PyFloat_FromDouble(stopTime) : new_none();
    fmi3Status s = call_status(comp, "enter_initialization_mode", "fmi3EnterInitializationMode",
                               tol, start, stop);
    py.Py_DecRef(tol);
    py.Py_DecRef(start);
    py.Py_DecRef(stop);
    LEAVE(s);
}

#define SIMPLE_CALL(fmi_name, method)                                           \
    EXPORT fmi3Status fmi_name(fmi3Instance instance) {                         \
        ENTER(#fmi_name);                                                       \
        fmi3Status s = call_status(comp, method, #fmi_name, NULL, NULL, NULL);  \
        LEAVE(s);                                                               \
    }

SIMPLE_CALL(fmi3ExitInitializationMode, "exit_initialization_mode")
SIMPLE_CALL(fmi3Terminate, "terminate")
SIMPLE_CALL(fmi3Reset, "reset")

/* ------------------------------------------------------------ variables */
/* A Python list of value references. */
static PyObj *vr_list(const fmi3ValueReference vr[], size_t n) {
    PyObj *list = py.PyList_New((PySsize)n);
    for (size_t i = 0; list && i < n; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyLong_FromUnsignedLong(vr[i]));
    return list;
}

/* The values list (nValues long) returned by a bridge getter, or NULL (logged). */
static PyObj *get_values(Instance *comp, PyObj *method, const char *bound, const char *function,
                         const fmi3ValueReference vr[], size_t nvr, size_t nvalues) {
    PyObj *vrs = vr_list(vr, nvr);
    PyObj *m = method ? method : py.PyObject_GetAttrString(comp->inst, bound);
    PyObj *r = (vrs && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, NULL) : NULL;
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    if (!r) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(comp, fmi3Error, "%s: the FMU's bridge failed: %s", function, text);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    } else if (py.PyList_Size(r) != (PySsize)nvalues) {
        PySsize got = py.PyList_Size(r);
        py.PyErr_Clear();
        logf_(comp, fmi3Error, "%s: the variables have %ld values, nValues is %zu", function,
              (long)got, nvalues);
        py.Py_DecRef(r);
        r = NULL;
    }
    drain(comp);
    return r;
}

/* Call a bridge setter with (vrs, values) and return its status. */
static fmi3Status set_values(Instance *comp, PyObj *method, const char *bound,
                             const char *function, const fmi3ValueReference vr[], size_t n,
                             PyObj *values) {
    PyObj *vrs = vr_list(vr, n);
    PyObj *m = method ? method : py.PyObject_GetAttrString(comp->inst, bound);
    PyObj *r = (vrs && values && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, values, NULL) : NULL;
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    py.Py_DecRef(values);
    return status_of(comp, r, function);
}

#define ARGS_OK() (!(nValueReferences && !valueReferences) && !(nValues && !values))

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    ENTER("fmi3GetFloat64");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *r = get_values(comp, comp->m_get_float64, NULL, "fmi3GetFloat64", valueReferences,
                          nValueReferences, nValues);
    if (!r) LEAVE(fmi3Error);
    fmi3Status s = fmi3OK;
    for (size_t i = 0; i < nValues; ++i)
        values[i] = py.PyFloat_AsDouble(py.PyList_GetItem(r, (PySsize)i));
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi3Error, "fmi3GetFloat64: the slave returned a value that is not a number");
        s = fmi3Error;
    }
    py.Py_DecRef(r);
    LEAVE(s);
}

EXPORT fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    ENTER("fmi3GetInt32");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *r = get_values(comp, NULL, "get_int32", "fmi3GetInt32", valueReferences,
                          nValueReferences, nValues);
    if (!r) LEAVE(fmi3Error);
    fmi3Status s = fmi3OK;
    for (size_t i = 0; i < nValues && s == fmi3OK; ++i) {
        long v = py.PyLong_AsLong(py.PyList_GetItem(r, (PySsize)i));
        if (py.PyErr_Occurred() || v < INT32_MIN || v > INT32_MAX) s = fmi3Error;
        else values[i] = (fmi3Int32)v;
    }
    if (s != fmi3OK) {
        py.PyErr_Clear();
        logf_(comp, fmi3Error, "fmi3GetInt32: the slave returned a value that is not an Int32");
    }
    py.Py_DecRef(r);
    LEAVE(s);
}

EXPORT fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Int64 values[], size_t nValues) {
    ENTER("fmi3GetInt64");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *r = get_values(comp, NULL, "get_int64", "fmi3GetInt64", valueReferences,
                          nValueReferences, nValues);
    if (!r) LEAVE(fmi3Error);
    fmi3Status s = fmi3OK;
    for (size_t i = 0; i < nValues; ++i)
        values[i] = (fmi3Int64)py.PyLong_AsLongLong(py.PyList_GetItem(r, (PySsize)i));
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi3Error, "fmi3GetInt64: the slave returned a value that is not an Int64");
        s = fmi3Error;
    }
    py.Py_DecRef(r);
    LEAVE(s);
}

EXPORT fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 values[], size_t nValues) {
    ENTER("fmi3GetUInt64");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *r = get_values(comp, NULL, "get_uint64", "fmi3GetUInt64", valueReferences,
                          nValueReferences, nValues);
    if (!r) LEAVE(fmi3Error);
    fmi3Status s = fmi3OK;
    for (size_t i = 0; i < nValues; ++i)
        values[i] = (fmi3UInt64)py.PyLong_AsUnsignedLongLong(py.PyList_GetItem(r, (PySsize)i));
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi3Error, "fmi3GetUInt64: the slave returned a value that is not a UInt64");
        s = fmi3Error;
    }
    py.Py_DecRef(r);
    LEAVE(s);
}

EXPORT fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    ENTER("fmi3GetBoolean");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *r = get_values(comp, NULL, "get_boolean", "fmi3GetBoolean", valueReferences,
                          nValueReferences, nValues);
    if (!r) LEAVE(fmi3Error);
    for (size_t i = 0; i < nValues; ++i)
        values[i] = py.PyObject_IsTrue(py.PyList_GetItem(r, (PySsize)i)) == 1;
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(r);
    LEAVE(fmi3OK);
}

EXPORT fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3String values[], size_t nValues) {
    ENTER("fmi3GetString");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *r = get_values(comp, NULL, "get_string", "fmi3GetString", valueReferences,
                          nValueReferences, nValues);
    if (!r) LEAVE(fmi3Error);
    fmi3Status s = fmi3OK;
    for (size_t i = 0; i < nValues; ++i) {
        const char *t = py.PyUnicode_AsUTF8(py.PyList_GetItem(r, (PySsize)i));
        values[i] = t ? t : "";
    }
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        logf_(comp, fmi3Error, "fmi3GetString: the slave returned a value that is not a string");
        s = fmi3Error;
    }
    py.Py_DecRef(comp->strings);   /* the strings stay valid until the next call */
    comp->strings = r;
    LEAVE(s);
}

EXPORT fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, const fmi3Float64 values[],
                                 size_t nValues) {
    ENTER("fmi3SetFloat64");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *list = py.PyList_New((PySsize)nValues);
    for (size_t i = 0; list && i < nValues; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyFloat_FromDouble(values[i]));
    LEAVE(set_values(comp, comp->m_set_float64, NULL, "fmi3SetFloat64", valueReferences,
                     nValueReferences, list));
}

EXPORT fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    ENTER("fmi3SetInt32");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *list = py.PyList_New((PySsize)nValues);
    for (size_t i = 0; list && i < nValues; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyLong_FromLong(values[i]));
    LEAVE(set_values(comp, NULL, "set_int32", "fmi3SetInt32", valueReferences, nValueReferences,
                     list));
}

EXPORT fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Int64 values[], size_t nValues) {
    ENTER("fmi3SetInt64");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *list = py.PyList_New((PySsize)nValues);
    for (size_t i = 0; list && i < nValues; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyLong_FromLongLong(values[i]));
    LEAVE(set_values(comp, NULL, "set_int64", "fmi3SetInt64", valueReferences, nValueReferences,
                     list));
}

EXPORT fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 values[],
                                size_t nValues) {
    ENTER("fmi3SetUInt64");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *list = py.PyList_New((PySsize)nValues);
    for (size_t i = 0; list && i < nValues; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyLong_FromUnsignedLongLong(values[i]));
    LEAVE(set_values(comp, NULL, "set_uint64", "fmi3SetUInt64", valueReferences,
                     nValueReferences, list));
}

EXPORT fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, const fmi3Boolean values[],
                                 size_t nValues) {
    ENTER("fmi3SetBoolean");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *list = py.PyList_New((PySsize)nValues);
    for (size_t i = 0; list && i < nValues; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyBool_FromLong(values[i]));
    LEAVE(set_values(comp, NULL, "set_boolean", "fmi3SetBoolean", valueReferences,
                     nValueReferences, list));
}

EXPORT fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3String values[],
                                size_t nValues) {
    ENTER("fmi3SetString");
    if (!ARGS_OK()) LEAVE(fmi3Error);
    PyObj *list = py.PyList_New((PySsize)nValues);
    for (size_t i = 0; list && i < nValues; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyUnicode_FromString(values[i] ? values[i] : ""));
    if (py.PyErr_Occurred()) {   /* a string that is not UTF-8 */
        py.PyErr_Clear();
        py.Py_DecRef(list);
        logf_(comp, fmi3Error, "fmi3SetString: a value is not UTF-8 text");
        LEAVE(fmi3Error);
    }
    LEAVE(set_values(comp, NULL, "set_string", "fmi3SetString", valueReferences,
                     nValueReferences, list));
}

/* Types this FMU has no variables of: asking for none is fine, anything else is an
 * error naming the first value reference. */
#define NO_SUCH_TYPE(fmi_name, type_name, T, CONST)                                         \
    EXPORT fmi3Status fmi_name(fmi3Instance instance,                                       \
                               const fmi3ValueReference valueReferences[],                  \
                               size_t nValueReferences, CONST T values[], size_t nValues) { \
        (void)values; (void)nValues;                                                        \
        Instance *comp = checked(instance);                                                 \
        if (!comp) return fmi3Error;                                                        \
        if (nValueReferences == 0) return fmi3OK;                                           \
        logf_(comp, fmi3Error, "%s: this FMU has no " type_name " variables "               \
              "(valueReference %u)", #fmi_name,                                             \
              valueReferences ? (unsigned)valueReferences[0] : 0u);                         \
        return fmi3Error;                                                                   \
    }
#define NOTHING
NO_SUCH_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, NOTHING)
NO_SUCH_TYPE(fmi3GetInt8, "Int8", fmi3Int8, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, NOTHING)
NO_SUCH_TYPE(fmi3GetInt16, "Int16", fmi3Int16, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, NOTHING)
NO_SUCH_TYPE(fmi3SetFloat32, "Float32", fmi3Float32, const)
NO_SUCH_TYPE(fmi3SetInt8, "Int8", fmi3Int8, const)
NO_SUCH_TYPE(fmi3SetUInt8, "UInt8", fmi3UInt8, const)
NO_SUCH_TYPE(fmi3SetInt16, "Int16", fmi3Int16, const)
NO_SUCH_TYPE(fmi3SetUInt16, "UInt16", fmi3UInt16, const)
NO_SUCH_TYPE(fmi3SetUInt32, "UInt32", fmi3UInt32, const)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, size_t valueSizes[],
                                fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    Instance *comp = checked(instance);
    if (!comp) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    logf_(comp, fmi3Error, "fmi3GetBinary: this FMU has no Binary variables (valueReference %u)",
          valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const size_t valueSizes[],
                                const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    Instance *comp = checked(instance);
    if (!comp) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    logf_(comp, fmi3Error, "fmi3SetBinary: this FMU has no Binary variables (valueReference %u)",
          valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Clock values[]) {
    (void)values;
    Instance *comp = checked(instance);
    if (!comp) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    logf_(comp, fmi3Error, "fmi3GetClock: this FMU has no clocks (valueReference %u)",
          valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Clock values[]) {
    (void)values;
    Instance *comp = checked(instance);
    if (!comp) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    logf_(comp, fmi3Error, "fmi3SetClock: this FMU has no clocks (valueReference %u)",
          valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

/* ------------------------------------------------------------ stepping */
#define TERMINATE_FLAG 8   /* fmi3_bridge.TERMINATE_FLAG */

EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize,
                             fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER("fmi3DoStep");
    PyObj *t = py.PyFloat_FromDouble(currentCommunicationPoint);
    PyObj *h = py.PyFloat_FromDouble(communicationStepSize);
    PyObj *r = py.PyObject_CallFunctionObjArgs(comp->m_do_step, t, h, NULL);
    py.Py_DecRef(t);
    py.Py_DecRef(h);
    /* the bridge's status, plus TERMINATE_FLAG if the slave ends the simulation */
    int terminate = 0;
    if (r) {
        long v = py.PyLong_AsLong(r);
        if (!py.PyErr_Occurred() && v >= TERMINATE_FLAG && v <= TERMINATE_FLAG + fmi3Fatal) {
            terminate = 1;
            py.Py_DecRef(r);
            r = py.PyLong_FromLong(v - TERMINATE_FLAG);
        }
        if (py.PyErr_Occurred()) py.PyErr_Clear();
    }
    fmi3Status s = status_of(comp, r, "fmi3DoStep");
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (earlyReturn) *earlyReturn = false;
    if (terminateSimulation) *terminateSimulation = terminate;
    if (lastSuccessfulTime) {
        /* the end of the step if it succeeded (the bridge's time is t + h too),
         * else where the instance still is */
        if (s <= fmi3Warning) {
            *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
        } else {
            PyObj *time = py.PyObject_GetAttrString(comp->inst, "time");
            double v = (time && time != py.none) ? py.PyFloat_AsDouble(time)
                                                 : currentCommunicationPoint;
            py.Py_DecRef(time);
            if (py.PyErr_Occurred()) py.PyErr_Clear();
            *lastSuccessfulTime = v;
        }
    }
    LEAVE(s);
}

/* ------------------------------------------------------------ FMU state */
static State *find_state(Instance *comp, fmi3FMUState s) {
    State *k = comp->states;
    while (k && k != (State *)s) k = k->next;
    return k;
}

/* Store `saved` (a new reference) into *state: a new handle, or the existing one. */
static fmi3Status store_state(Instance *comp, fmi3FMUState *state, PyObj *saved,
                              const char *function) {
    if (*state) {
        State *k = find_state(comp, *state);
        if (!k) {
            py.Py_DecRef(saved);
            logf_(comp, fmi3Error, "%s: *FMUState is not NULL and not a state of this instance "
                  "(freed, or from another instance); pass NULL for a new state", function);
            return fmi3Error;
        }
        py.Py_DecRef(k->saved);
        py.Py_DecRef(k->bytes);
        k->saved = saved;
        k->bytes = NULL;
        return fmi3OK;
    }
    State *k = calloc(1, sizeof *k);
    if (!k) {
        py.Py_DecRef(saved);
        logf_(comp, fmi3Error, "%s: out of memory", function);
        return fmi3Error;
    }
    k->saved = saved;
    k->next = comp->states;
    comp->states = k;
    *state = k;
    return fmi3OK;
}

/* inst.<method>(arg): a new reference, or NULL (logged) for a failure or None. */
static PyObj *call_value(Instance *comp, const char *method, const char *function, PyObj *arg) {
    PyObj *m = py.PyObject_GetAttrString(comp->inst, method);
    PyObj *r = m ? py.PyObject_CallFunctionObjArgs(m, arg, NULL) : NULL;
    py.Py_DecRef(m);
    if (!r) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        logf_(comp, fmi3Error, "%s: the FMU's bridge failed: %s", function, text);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    }
    drain(comp);
    return r;
}

#define NOT_OURS(function)                                                          \
    logf_(comp, fmi3Error, "%s: FMUState is not a state of this instance (freed, or " \
          "from another instance or FMU)", function)

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3GetFMUState");
    if (!FMUState) LEAVE(fmi3Error);
    PyObj *saved = call_value(comp, "get_state", "fmi3GetFMUState", NULL);
    if (!saved) LEAVE(fmi3Error);
    LEAVE(store_state(comp, FMUState, saved, "fmi3GetFMUState"));
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    ENTER("fmi3SetFMUState");
    State *k = FMUState ? find_state(comp, FMUState) : NULL;
    if (!k) {
        NOT_OURS("fmi3SetFMUState");
        LEAVE(fmi3Error);
    }
    LEAVE(call_status(comp, "set_state", "fmi3SetFMUState", k->saved, NULL, NULL));
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3FreeFMUState");
    if (!FMUState || !*FMUState) LEAVE(fmi3OK);   /* freeing NULL is a no-op */
    State **pp = &comp->states;
    while (*pp && *pp != (State *)*FMUState) pp = &(*pp)->next;
    if (!*pp) {
        NOT_OURS("fmi3FreeFMUState");
        LEAVE(fmi3Error);
    }
    State *k = *pp;
    *pp = k->next;
    free_state(k);
    *FMUState = NULL;
    LEAVE(fmi3OK);
}

/* The state's serialization, made once per saved state. */
static State *serialized(Instance *comp, fmi3FMUState state, const char *function) {
    State *k = state ? find_state(comp, state) : NULL;
    if (!k) {
        NOT_OURS(function);
        return NULL;
    }
    if (!k->bytes) k->bytes = call_value(comp, "serialize", function, k->saved);
    return k->bytes ? k : NULL;
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                             size_t *size) {
    ENTER("fmi3SerializedFMUStateSize");
    if (!size) LEAVE(fmi3Error);
    State *k = serialized(comp, FMUState, "fmi3SerializedFMUStateSize");
    char *buf;
    PySsize len;
    if (!k || py.PyBytes_AsStringAndSize(k->bytes, &buf, &len) != 0) {
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        LEAVE(fmi3Error);
    }
    *size = (size_t)len;
    LEAVE(fmi3OK);
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                        fmi3Byte serializedState[], size_t size) {
    ENTER("fmi3SerializeFMUState");
    State *k = serialized(comp, FMUState, "fmi3SerializeFMUState");
    char *buf;
    PySsize len;
    if (!k || py.PyBytes_AsStringAndSize(k->bytes, &buf, &len) != 0) {
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        LEAVE(fmi3Error);
    }
    if (!serializedState || size < (size_t)len) {
        logf_(comp, fmi3Error, "fmi3SerializeFMUState: buffer of %zu bytes is smaller than the "
              "state (%ld bytes; see fmi3SerializedFMUStateSize)", size, (long)len);
        LEAVE(fmi3Error);
    }
    memcpy(serializedState, buf, (size_t)len);
    LEAVE(fmi3OK);
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                          size_t size, fmi3FMUState *FMUState) {
    ENTER("fmi3DeserializeFMUState");
    if (!FMUState || (size && !serializedState)) LEAVE(fmi3Error);
    PyObj *data = py.PyBytes_FromStringAndSize((const char *)serializedState, (PySsize)size);
    PyObj *saved = data ? call_value(comp, "deserialize", "fmi3DeserializeFMUState", data) : NULL;
    py.Py_DecRef(data);
    if (!saved) LEAVE(fmi3Error);
    LEAVE(store_state(comp, FMUState, saved, "fmi3DeserializeFMUState"));
}

/* ------------------------------------------------------------ not supported */
/* No Python is needed to refuse: the instance is checked and the reason logged. */
#define REFUSE(function, ...)                                                   \
    do {                                                                        \
        Instance *comp = checked(instance);                                     \
        if (!comp) return fmi3Error;                                            \
        logf_(comp, fmi3Error, function " is not supported by this FMU: " __VA_ARGS__); \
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
