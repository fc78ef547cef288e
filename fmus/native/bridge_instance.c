/* What the FMI 2.0 and FMI 3.0 binaries share (see bridge_instance.h). */
#define _GNU_SOURCE
#include "bridge_instance.h"

#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static BridgeInstance *instances = NULL;
static PyObj *bridge_ns = NULL;   /* globals of the bridge module, one per binary */

/* ------------------------------------------------------------ registry */
BridgeInstance *bi_checked(const void *handle) {
    pthread_mutex_lock(&registry_lock);
    BridgeInstance *k = instances;
    while (k && (const void *)k != handle) k = k->next;
    pthread_mutex_unlock(&registry_lock);
    return k;
}

void bi_register(BridgeInstance *b) {
    pthread_mutex_lock(&registry_lock);
    b->next = instances;
    instances = b;
    pthread_mutex_unlock(&registry_lock);
}

BridgeInstance *bi_unregister(const void *handle) {
    pthread_mutex_lock(&registry_lock);
    BridgeInstance **pp = &instances;
    while (*pp && (const void *)*pp != handle) pp = &(*pp)->next;
    BridgeInstance *b = *pp;
    if (b) *pp = b->next;
    pthread_mutex_unlock(&registry_lock);
    return b;
}

/* ------------------------------------------------------------ logging */
void bi_log(BridgeInstance *b, int status, const char *fmt, ...) {
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    b->flavour->emit(b, status, b->flavour->category(status), buf);
}

void bi_drain(BridgeInstance *b) {
    const BridgeFlavour *f = b->flavour;
    PySsize n = py.PyList_Size(b->pending);
    if (n <= 0) {
        if (n < 0) py.PyErr_Clear();
        return;
    }
    for (PySsize i = 0; i < n; ++i) {
        PyObj *item = py.PyList_GetItem(b->pending, i);
        if (!item) break;
        PyObj *st = py.PyObject_GetAttrString(item, "status");
        PyObj *cat = py.PyObject_GetAttrString(item, "category");
        PyObj *msg = py.PyObject_GetAttrString(item, "msg");
        PyObj *dbg = f->debug_needs_logging ? py.PyObject_GetAttrString(item, "debug") : NULL;
        long status = st ? py.PyLong_AsLong(st) : BI_ERROR;
        const char *category = (cat && cat != py.none) ? py.PyUnicode_AsUTF8(cat) : NULL;
        const char *text = msg ? py.PyUnicode_AsUTF8(msg) : NULL;
        int debug = dbg ? py.PyObject_IsTrue(dbg) == 1 : 0;
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        if (status < BI_OK || status > BI_FATAL) status = BI_ERROR;
        if (text && ((status != BI_OK && !debug) || b->logging_on))
            f->emit(b, (int)status, category ? category : f->pending_category((int)status), text);
        py.Py_DecRef(st);
        py.Py_DecRef(cat);
        py.Py_DecRef(msg);
        py.Py_DecRef(dbg);
    }
    if (py.PyList_SetSlice(b->pending, 0, n, NULL) != 0) py.PyErr_Clear();
}

/* ------------------------------------------------------------ calling the bridge */
static void log_exception(BridgeInstance *b, const char *function) {
    char text[1024];
    rt_exception_text(text, sizeof text);
    bi_log(b, BI_ERROR, "%s: the FMU's bridge failed: %s", function, text);
}

int bi_status_of(BridgeInstance *b, PyObj *r, const char *function) {
    int s = BI_ERROR;
    if (r) {
        long v = py.PyLong_AsLong(r);
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        else if (v >= BI_OK && v <= BI_FATAL) s = (int)v;
        py.Py_DecRef(r);
    } else {
        log_exception(b, function);
    }
    bi_drain(b);
    return s;
}

int bi_call_status(BridgeInstance *b, const char *method, const char *function,
                   PyObj *a, PyObj *b2, PyObj *d) {
    PyObj *m = py.PyObject_GetAttrString(b->inst, method);
    PyObj *r = m ? py.PyObject_CallFunctionObjArgs(m, a, b2, d, NULL) : NULL;
    py.Py_DecRef(m);
    return bi_status_of(b, r, function);
}

/* A bridge method's value result r (a new reference, consumed, or NULL for an
 * exception, logged): r, or NULL for a failure or None.  Not drained. */
static PyObj *value_of(BridgeInstance *b, PyObj *r, const char *function) {
    if (!r) {
        log_exception(b, function);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    }
    return r;
}

PyObj *bi_call_value(BridgeInstance *b, const char *method, const char *function, PyObj *arg) {
    PyObj *m = py.PyObject_GetAttrString(b->inst, method);
    PyObj *r = value_of(b, m ? py.PyObject_CallFunctionObjArgs(m, arg, NULL) : NULL, function);
    py.Py_DecRef(m);
    bi_drain(b);
    return r;
}

int bi_set_logging(BridgeInstance *b, int on, const char *function) {
    b->logging_on = on ? 1 : 0;
    PyObj *flag = py.PyBool_FromLong(on);
    int s = bi_call_status(b, "set_debug_logging", function, flag, NULL, NULL);
    py.Py_DecRef(flag);
    return s;
}

static PyObj *new_none(void) {
    py.Py_IncRef(py.none);
    return py.none;
}

int bi_call_experiment(BridgeInstance *b, const char *method, const char *function,
                       int tolerance_defined, double tolerance, double start,
                       int stop_defined, double stop) {
    PyObj *tol = tolerance_defined ? py.PyFloat_FromDouble(tolerance) : new_none();
    PyObj *t0 = py.PyFloat_FromDouble(start);
    PyObj *t1 = stop_defined ? py.PyFloat_FromDouble(stop) : new_none();
    int s = bi_call_status(b, method, function, tol, t0, t1);
    py.Py_DecRef(tol);
    py.Py_DecRef(t0);
    py.Py_DecRef(t1);
    return s;
}

double bi_time(BridgeInstance *b, double fallback) {
    PyObj *t = py.PyObject_GetAttrString(b->inst, "time");
    double v = (t && t != py.none) ? py.PyFloat_AsDouble(t) : fallback;
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(t);
    return v;
}

/* ------------------------------------------------------------ bridge loading */
static PyObj *load_bridge(const char *bridge_file, const char *resources, char *err,
                          size_t errlen) {
    if (bridge_ns) return bridge_ns;
    char path[4200];
    snprintf(path, sizeof path, "%s/%s", resources, bridge_file);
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

/* bridge.<factory>(...): the Instance (a new reference), or NULL with err. */
static PyObj *new_instance(PyObj *ns, const char *factory, const RuntimeConfig *cfg,
                           const char *instance_name, const char *resources, int logging_on,
                           int visible, int own, char *err, size_t errlen) {
    PyObj *create = py.PyDict_GetItemString(ns, factory);  /* borrowed */
    if (!create) {
        snprintf(err, errlen, "the FMU's bridge has no %s", factory);
        return NULL;
    }
    PyObj *a_mod = py.PyUnicode_FromString(cfg->module);
    PyObj *a_name = py.PyUnicode_FromString(instance_name);
    PyObj *a_res = py.PyUnicode_FromString(resources);
    PyObj *a_log = py.PyBool_FromLong(logging_on);
    PyObj *a_vis = py.PyBool_FromLong(visible);
    PyObj *a_own = py.PyBool_FromLong(own);
    PyObj *a_sites = py.PyList_New(cfg->n_sites);
    for (int i = 0; a_sites && i < cfg->n_sites; ++i)
        py.PyList_SetItem(a_sites, i, py.PyUnicode_FromString(cfg->sites[i]));
    PyObj *result = py.PyObject_CallFunctionObjArgs(create, a_mod, a_name, a_res, a_log, a_vis,
                                                    a_sites, a_own, NULL);
    if (!result) {
        char text[1024];
        rt_exception_text(text, sizeof text);
        snprintf(err, errlen, "the FMU's bridge failed: %s", text);
    }
    py.Py_DecRef(a_mod); py.Py_DecRef(a_name); py.Py_DecRef(a_res); py.Py_DecRef(a_log);
    py.Py_DecRef(a_vis); py.Py_DecRef(a_own); py.Py_DecRef(a_sites);
    if (!result) return NULL;
    /* (instance, None) or (None, message) */
    PyObj *inst = NULL;
    PyObj *first = py.PyTuple_GetItem(result, 0);
    PyObj *second = py.PyTuple_GetItem(result, 1);
    if (first && first != py.none) {
        inst = first;
        py.Py_IncRef(inst);
    } else {
        const char *m = second ? py.PyUnicode_AsUTF8(second) : NULL;
        snprintf(err, errlen, "%s", m ? m : "the slave could not be created");
    }
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(result);
    return inst;
}

/* ------------------------------------------------------------ the value buffer */
static void free_buffer(ValueBuffer *rb) {
    for (size_t k = 0; rb->name && k < rb->nin; ++k) py.Py_DecRef(rb->name[k]);
    py.Py_DecRef(rb->inputs);
    free(rb->vr); free(rb->slot); free(rb->value); free(rb->dirty); free(rb->dirty_list);
    free(rb->name);
    memset(rb, 0, sizeof *rb);
}

/* rb from the bridge's buffer_layout() result (vrs, input names, n_out, n_in,
 * n_int): 0, or -1 (not filled). */
static int fill_buffer(ValueBuffer *rb, PyObj *layout) {
    PyObj *vrs = py.PyTuple_GetItem(layout, 0), *names = py.PyTuple_GetItem(layout, 1);
    PyObj *o_out = py.PyTuple_GetItem(layout, 2), *o_in = py.PyTuple_GetItem(layout, 3);
    PyObj *o_int = py.PyTuple_GetItem(layout, 4);
    if (!vrs || !names || !o_out || !o_in || !o_int) return -1;
    PySsize n = py.PyList_Size(vrs), nn = py.PyList_Size(names);
    long nout = py.PyLong_AsLong(o_out), nin = py.PyLong_AsLong(o_in);
    long nint = py.PyLong_AsLong(o_int);
    if (py.PyErr_Occurred() || n < 0 || nout < 0 || nin < 0 || nint < 0 || nint > nout ||
        nn != nin || nout + nin > n)
        return -1;
    rb->n = (size_t)n;
    rb->nout = (size_t)nout;
    rb->nin = (size_t)nin;
    rb->nint = (size_t)nint;
    rb->vr = calloc(rb->n + 1, sizeof *rb->vr);
    rb->value = calloc(rb->n + 1, sizeof *rb->value);
    rb->dirty = calloc(rb->nin + 1, 1);
    rb->dirty_list = calloc(rb->nin + 1, sizeof *rb->dirty_list);
    rb->name = calloc(rb->nin + 1, sizeof *rb->name);
    if (!rb->vr || !rb->value || !rb->dirty || !rb->dirty_list || !rb->name) return -1;
    uint32_t top = 0;
    for (size_t i = 0; i < rb->n; ++i) {
        long v = py.PyLong_AsLong(py.PyList_GetItem(vrs, (PySsize)i));
        if (py.PyErr_Occurred() || v < 0 || v > 0xFFFFFF) return -1;   /* dense, small */
        rb->vr[i] = (uint32_t)v;
        if (rb->vr[i] >= top) top = rb->vr[i] + 1;
    }
    rb->nslot = top;
    rb->slot = malloc((top + 1) * sizeof *rb->slot);
    if (!rb->slot) return -1;
    for (size_t v = 0; v <= top; ++v) rb->slot[v] = -1;
    for (size_t i = 0; i < rb->n; ++i) {
        if (rb->slot[rb->vr[i]] != -1) return -1;   /* a value reference twice */
        rb->slot[rb->vr[i]] = (int32_t)i;
    }
    for (size_t k = 0; k < rb->nin; ++k) {
        PyObj *name = py.PyList_GetItem(names, (PySsize)k);
        if (!name) return -1;
        py.Py_IncRef(name);
        rb->name[k] = name;
    }
    return 0;
}

/* The bridge's buffer layout (empty for a slave that buffers nothing; an unusable one
 * also leaves the buffer empty: every get and set then takes the bridge's path). */
static void open_buffer(BridgeInstance *b) {
    PyObj *f = py.PyObject_GetAttrString(b->inst, "buffer_layout");
    PyObj *layout = f ? py.PyObject_CallFunctionObjArgs(f, NULL) : NULL;
    py.Py_DecRef(f);
    if (!layout || fill_buffer(&b->buf, layout) != 0) free_buffer(&b->buf);
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(layout);
}

/* The buffer slot of value reference v, or -1. */
static inline long slot_of(const ValueBuffer *rb, uint32_t v) {
    return v < rb->nslot ? rb->slot[v] : -1;
}

/* Is slot s an Integer output? */
static inline int integer_slot(const ValueBuffer *rb, long s) {
    return s >= (long)(rb->nout - rb->nint) && s < (long)rb->nout;
}

int bi_buffer_get(BridgeInstance *b, const uint32_t vr[], size_t n, double out[]) {
    const ValueBuffer *rb = &b->buf;
    if (!rb->valid) return 0;
    for (size_t i = 0; i < n; ++i) {
        long s = slot_of(rb, vr[i]);
        if (s < 0 || integer_slot(rb, s)) return 0;
    }
    for (size_t i = 0; i < n; ++i) out[i] = rb->value[rb->slot[vr[i]]];
    return 1;
}

int bi_buffer_get_integer(BridgeInstance *b, const uint32_t vr[], size_t n, int out[]) {
    const ValueBuffer *rb = &b->buf;
    if (!rb->valid) return 0;
    for (size_t i = 0; i < n; ++i) {
        long s = slot_of(rb, vr[i]);
        /* in the int range (else the bridge's path converts as it always did) */
        if (!integer_slot(rb, s) || !(rb->value[s] >= -2147483648.0 && rb->value[s] <= 2147483647.0))
            return 0;
    }
    for (size_t i = 0; i < n; ++i) out[i] = (int)rb->value[rb->slot[vr[i]]];
    return 1;
}

int bi_buffer_set(BridgeInstance *b, const uint32_t vr[], size_t n, const double in[]) {
    ValueBuffer *rb = &b->buf;
    if (!rb->valid) return 0;
    for (size_t i = 0; i < n; ++i) {
        long s = slot_of(rb, vr[i]);
        if (s < (long)rb->nout || s >= (long)(rb->nout + rb->nin)) return 0;
    }
    for (size_t i = 0; i < n; ++i) {
        size_t s = (size_t)rb->slot[vr[i]];
        rb->value[s] = in[i];
        size_t k = s - rb->nout;
        if (!rb->dirty[k]) {
            rb->dirty[k] = 1;
            rb->dirty_list[rb->ndirty++] = k;
        }
    }
    return 1;
}

int bi_buffer_flush(BridgeInstance *b, const char *function) {
    ValueBuffer *rb = &b->buf;
    if (!rb->ndirty) return BI_OK;
    size_t n = rb->ndirty;
    uint32_t vr[n];
    PyObj *values = py.PyList_New((PySsize)n);
    for (size_t j = 0; j < n; ++j) {
        size_t k = rb->dirty_list[j];
        vr[j] = rb->vr[rb->nout + k];
        if (values) py.PyList_SetItem(values, (PySsize)j, py.PyFloat_FromDouble(rb->value[rb->nout + k]));
        rb->dirty[k] = 0;
    }
    rb->ndirty = 0;
    return bi_set_values(b, b->m_set, NULL, function, vr, n, values);
}

int bi_buffer_leave(BridgeInstance *b, const char *function) {
    int s = bi_buffer_flush(b, function);
    b->buf.valid = 0;
    return s;
}

/* The values of the bridge's tuple r copied into the buffer's first n slots: 1, or 0
 * (r is not n numbers; the buffer is then not valid). */
static int take_values(ValueBuffer *rb, PyObj *r, size_t n) {
    if (py.PyTuple_Size(r) != (PySsize)n) {
        py.PyErr_Clear();
        return 0;
    }
    for (size_t i = 0; i < n; ++i)
        rb->value[i] = py.PyFloat_AsDouble(py.PyTuple_GetItem(r, (PySsize)i));
    if (!py.PyErr_Occurred()) return 1;
    py.PyErr_Clear();
    return 0;
}

/* The Real inputs for the slave's step: while the buffer is valid every one, in the
 * dict name -> value kept for it (each step's values written into the same dict: no
 * new dict to make, track and free per step; the ones set since the last step
 * marked clean), else None (nothing was set in C).  A new reference, or NULL (out of
 * memory). */
static PyObj *step_inputs(ValueBuffer *rb) {
    for (size_t j = 0; j < rb->ndirty; ++j) rb->dirty[rb->dirty_list[j]] = 0;
    rb->ndirty = 0;
    if (!rb->valid) {
        py.Py_IncRef(py.none);
        return py.none;
    }
    if (!rb->inputs) rb->inputs = py.PyDict_New();
    for (size_t k = 0; rb->inputs && k < rb->nin; ++k) {
        PyObj *v = py.PyFloat_FromDouble(rb->value[rb->nout + k]);
        if (!v || py.PyDict_SetItem(rb->inputs, rb->name[k], v) != 0) {
            py.Py_DecRef(rb->inputs);
            rb->inputs = NULL;
        }
        py.Py_DecRef(v);
    }
    if (rb->inputs) py.Py_IncRef(rb->inputs);
    return rb->inputs;
}

/* The slave's step raised (the Python error set): the status of the bridge's
 * step_raised with the exception, which logs it. */
static int step_raised(BridgeInstance *b, const char *function) {
    PyObj *type = NULL, *value = NULL, *tb = NULL;
    py.PyErr_Fetch(&type, &value, &tb);
    PyObj *exc = value ? value : type;
    int s = exc ? bi_call_status(b, "step_raised", function, exc, NULL, NULL)
                : bi_status_of(b, NULL, function);
    py.Py_DecRef(type);
    py.Py_DecRef(value);
    py.Py_DecRef(tb);
    return s;
}

int bi_do_step(BridgeInstance *b, double t, double h, const char *function) {
    ValueBuffer *rb = &b->buf;
    int full = !rb->valid;
    PyObj *inputs = step_inputs(rb);
    PyObj *pt = py.PyFloat_FromDouble(t);
    PyObj *ph = py.PyFloat_FromDouble(h);
    PyObj *r = inputs && pt && ph
                   ? py.PyObject_CallFunctionObjArgs(b->m_step, pt, ph, inputs, NULL) : NULL;
    py.Py_DecRef(pt);
    py.Py_DecRef(ph);
    if (!inputs) {     /* the step cannot see its inputs */
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        rb->valid = 0;
        bi_log(b, BI_ERROR, "%s: out of memory handing the inputs to the FMU", function);
        return BI_ERROR;
    }
    py.Py_DecRef(inputs);
    if (!r) {
        rb->valid = 0;
        return step_raised(b, function);
    }
    if (r == py.none || py.PyTuple_Size(r) < 0) {   /* rejected or refused */
        int s = BI_DISCARD;
        if (r == py.none) {
            py.Py_DecRef(r);
            bi_drain(b);
        } else {
            py.PyErr_Clear();
            s = bi_status_of(b, r, function);
        }
        if (s != BI_DISCARD) {
            rb->valid = 0;
        } else if (full) {          /* the buffer not filled yet: fill it now */
            PyObj *all = bi_call_value(b, "buffered_values", function, NULL);
            rb->valid = all && take_values(rb, all, rb->n);
            py.Py_DecRef(all);
        }
        return s;
    }
    /* the step taken: its outputs, and every value if the buffer was not valid */
    rb->valid = take_values(rb, r, rb->nout);
    py.Py_DecRef(r);
    if (full && rb->valid) {
        PyObj *all = bi_call_value(b, "buffered_values", function, NULL);
        rb->valid = all && take_values(rb, all, rb->n);
        py.Py_DecRef(all);
    }
    bi_drain(b);
    return BI_OK;
}

int bi_reset(BridgeInstance *b, const char *function) {
    int s = bi_call_status(b, "reset", function, NULL, NULL, NULL);
    /* a new slave: its step */
    PyObj *step = py.PyObject_GetAttrString(b->inst, "_step");
    if (step) {
        py.Py_DecRef(b->m_step);
        b->m_step = step;
    } else {
        py.PyErr_Clear();
    }
    return s;
}

/* ------------------------------------------------------------ life */
/* Fill b (zeroed, flavour and logger set) from a new bridge instance: 0, or -1 with
 * err and nothing of b to release. */
static int open_instance(BridgeInstance *b, const char *resources, const RuntimeConfig *cfg,
                         const char *instance_name, int logging_on, int visible, int own,
                         char *err, size_t errlen) {
    PyObj *ns = load_bridge(b->flavour->bridge_file, resources, err, errlen);
    PyObj *inst = ns ? new_instance(ns, b->flavour->factory, cfg, instance_name, resources,
                                    logging_on, visible, own, err, errlen) : NULL;
    if (!inst) return -1;
    b->name = strdup(instance_name);
    b->logging_on = logging_on ? 1 : 0;
    b->inst = inst;
    b->pending = py.PyObject_GetAttrString(inst, "pending");
    b->m_get = py.PyObject_GetAttrString(inst, b->flavour->hot_get);
    b->m_set = py.PyObject_GetAttrString(inst, b->flavour->hot_set);
    b->m_step = py.PyObject_GetAttrString(inst, "_step");
    if (!b->name || !b->pending || !b->m_get || !b->m_set || !b->m_step) {
        char text[3072];
        rt_exception_text(text, sizeof text);
        snprintf(err, errlen, "the bridge instance is incomplete: %s", text);
        py.Py_DecRef(b->pending); py.Py_DecRef(b->m_get);
        py.Py_DecRef(b->m_set); py.Py_DecRef(b->m_step); py.Py_DecRef(inst);
        free(b->name);
        return -1;
    }
    open_buffer(b);
    bi_drain(b);
    return 0;
}

BridgeInstance *bi_instantiate(const BridgeFlavour *flavour, BridgeLogger logger, void *env,
                               const char *resources, const RuntimeConfig *cfg,
                               const char *instance_name, int logging_on, int visible,
                               int own, char *err, size_t errlen) {
    int gil = py.PyGILState_Ensure();
    BridgeInstance *b = calloc(1, sizeof *b);
    int opened = -1;
    if (b) {
        b->flavour = flavour;
        b->logger = logger;
        b->env = env;
        opened = open_instance(b, resources, cfg, instance_name, logging_on, visible, own,
                               err, errlen);
    } else {
        snprintf(err, errlen, "out of memory");
    }
    py.PyGILState_Release(gil);
    if (opened != 0) {
        free(b);
        return NULL;
    }
    bi_register(b);
    return b;
}

static void release_state(BridgeState *s) {
    py.Py_DecRef(s->saved);
    py.Py_DecRef(s->bytes);
    free(s);
}

void bi_close(BridgeInstance *b) {
    int gil = py.PyGILState_Ensure();
    while (b->states) {
        BridgeState *s = b->states;
        b->states = s->next;
        release_state(s);
    }
    py.Py_DecRef(b->strings);
    py.Py_DecRef(b->m_get);
    py.Py_DecRef(b->m_set);
    py.Py_DecRef(b->m_step);
    free_buffer(&b->buf);
    py.Py_DecRef(b->pending);
    py.Py_DecRef(b->inst);
    py.PyGILState_Release(gil);
    free(b->name);
    free(b);
}

/* ------------------------------------------------------------ variables */
PyObj *bi_vr_list(const uint32_t vr[], size_t n) {
    PyObj *list = py.PyList_New((PySsize)n);
    for (size_t i = 0; list && i < n; ++i)
        py.PyList_SetItem(list, (PySsize)i, py.PyLong_FromUnsignedLong(vr[i]));
    return list;
}

/* The values list (nvalues long) of a bridge getter: `method` if bound, else
 * inst.<bound>; NULL if it failed (logged). */
static PyObj *get_values(BridgeInstance *b, PyObj *method, const char *bound,
                         const char *function, const uint32_t vr[], size_t nvr,
                         size_t nvalues) {
    PyObj *vrs = bi_vr_list(vr, nvr);
    PyObj *m = method ? method : py.PyObject_GetAttrString(b->inst, bound);
    PyObj *r = value_of(b, (vrs && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, NULL) : NULL,
                        function);
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    if (r && py.PyList_Size(r) != (PySsize)nvalues) {
        PySsize got = py.PyList_Size(r);
        py.PyErr_Clear();
        if (b->flavour->count_detail)
            bi_log(b, BI_ERROR, "%s: the variables have %ld values, nValues is %zu", function,
                   (long)got, nvalues);
        else
            bi_log(b, BI_ERROR, "%s: the slave returned a wrong number of values", function);
        py.Py_DecRef(r);
        r = NULL;
    }
    bi_drain(b);
    return r;
}

int bi_set_values(BridgeInstance *b, PyObj *method, const char *bound, const char *function,
                  const uint32_t vr[], size_t nvr, PyObj *values) {
    PyObj *vrs = bi_vr_list(vr, nvr);
    PyObj *m = method ? method : py.PyObject_GetAttrString(b->inst, bound);
    PyObj *r = (vrs && values && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, values, NULL) : NULL;
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    py.Py_DecRef(values);
    return bi_status_of(b, r, function);
}

int bi_get_into(BridgeInstance *b, PyObj *method, const char *bound, const char *function,
                const uint32_t vr[], size_t nvr, size_t nvalues, BiKind kind, void *out,
                const char *what) {
    PyObj *r = get_values(b, method, bound, function, vr, nvr, nvalues);
    if (!r) return BI_ERROR;
    int ok = 1;
    for (size_t i = 0; ok && i < nvalues; ++i) {
        PyObj *item = py.PyList_GetItem(r, (PySsize)i);
        switch (kind) {
        case BI_FLOAT64:
            ((double *)out)[i] = py.PyFloat_AsDouble(item);
            break;
        case BI_INT32: {
            long v = py.PyLong_AsLong(item);
            if (v < INT32_MIN || v > INT32_MAX) ok = 0;
            else ((int32_t *)out)[i] = (int32_t)v;
            break;
        }
        case BI_TRUTH_INT:
            ((int *)out)[i] = py.PyObject_IsTrue(item) == 1;
            break;
        case BI_TRUTH_BOOL:
            ((bool *)out)[i] = py.PyObject_IsTrue(item) == 1;
            break;
        case BI_STRING: {
            const char *t = py.PyUnicode_AsUTF8(item);
            ((const char **)out)[i] = t ? t : "";
            break;
        }
        }
        if (py.PyErr_Occurred()) ok = kind == BI_TRUTH_INT || kind == BI_TRUTH_BOOL;
        if (!ok || py.PyErr_Occurred()) py.PyErr_Clear();
    }
    if (!ok) bi_log(b, BI_ERROR, "%s: the slave returned a value that is not %s", function, what);
    if (kind == BI_STRING) {        /* the strings stay valid until the next call */
        py.Py_DecRef(b->strings);
        b->strings = r;
    } else {
        py.Py_DecRef(r);
    }
    return ok ? BI_OK : BI_ERROR;
}

int bi_set_from(BridgeInstance *b, PyObj *method, const char *bound, const char *function,
                const uint32_t vr[], size_t nvr, size_t n, BiKind kind, const void *in,
                const char *what) {
    PyObj *values = py.PyList_New((PySsize)n);
    for (size_t i = 0; values && i < n; ++i) {
        PyObj *v = NULL;
        switch (kind) {
        case BI_FLOAT64: v = py.PyFloat_FromDouble(((const double *)in)[i]); break;
        case BI_INT32: v = py.PyLong_FromLong(((const int32_t *)in)[i]); break;
        case BI_TRUTH_INT: v = py.PyBool_FromLong(((const int *)in)[i]); break;
        case BI_TRUTH_BOOL: v = py.PyBool_FromLong(((const bool *)in)[i]); break;
        case BI_STRING: {
            const char *t = ((const char *const *)in)[i];
            v = py.PyUnicode_FromString(t ? t : "");
            break;
        }
        }
        py.PyList_SetItem(values, (PySsize)i, v);
    }
    if (py.PyErr_Occurred()) {
        py.PyErr_Clear();
        py.Py_DecRef(values);
        bi_log(b, BI_ERROR, "%s: a value is not %s", function, what);
        return BI_ERROR;
    }
    return bi_set_values(b, method, bound, function, vr, nvr, values);
}

/* ------------------------------------------------------------ FMU states */
BridgeState *bi_find_state(BridgeInstance *b, const void *handle) {
    BridgeState *k = b->states;
    while (k && (const void *)k != handle) k = k->next;
    return k;
}

void bi_not_ours(BridgeInstance *b, const char *function) {
    bi_log(b, BI_ERROR, "%s: %s is not a state of this instance (freed, or from another "
           "instance or FMU)", function, b->flavour->state_word);
}

int bi_store_state(BridgeInstance *b, void **handle, PyObj *saved, const char *function) {
    if (*handle) {
        BridgeState *k = bi_find_state(b, *handle);
        if (!k) {
            py.Py_DecRef(saved);
            bi_log(b, BI_ERROR, "%s: *%s is not NULL and not a state of this instance "
                   "(freed, or from another instance); pass NULL for a new state", function,
                   b->flavour->state_word);
            return BI_ERROR;
        }
        py.Py_DecRef(k->saved);
        py.Py_DecRef(k->bytes);
        k->saved = saved;
        k->bytes = NULL;
        return BI_OK;
    }
    BridgeState *k = calloc(1, sizeof *k);
    if (!k) {
        py.Py_DecRef(saved);
        bi_log(b, BI_ERROR, "%s: out of memory", function);
        return BI_ERROR;
    }
    k->saved = saved;
    k->next = b->states;
    b->states = k;
    *handle = k;
    return BI_OK;
}

int bi_get_state(BridgeInstance *b, void **handle, const char *function) {
    if (!handle) return BI_ERROR;
    PyObj *saved = bi_call_value(b, "get_state", function, NULL);
    if (!saved) return BI_ERROR;
    return bi_store_state(b, handle, saved, function);
}

int bi_set_state(BridgeInstance *b, const void *handle, const char *function) {
    BridgeState *k = handle ? bi_find_state(b, handle) : NULL;
    if (!k) {
        bi_not_ours(b, function);
        return BI_ERROR;
    }
    return bi_call_status(b, "set_state", function, k->saved, NULL, NULL);
}

int bi_free_state(BridgeInstance *b, void **handle, const char *function) {
    if (!handle || !*handle) return BI_OK;   /* freeing NULL is a no-op */
    BridgeState **pp = &b->states;
    while (*pp && (void *)*pp != *handle) pp = &(*pp)->next;
    if (!*pp) {
        bi_not_ours(b, function);
        return BI_ERROR;
    }
    BridgeState *k = *pp;
    *pp = k->next;
    release_state(k);
    *handle = NULL;
    return BI_OK;
}

/* The handle's serialization (made once per saved state): 0 with *buf, *len, or -1
 * (logged). */
static int state_bytes(BridgeInstance *b, const void *handle, const char *function,
                       char **buf, PySsize *len) {
    BridgeState *k = handle ? bi_find_state(b, handle) : NULL;
    if (!k) {
        bi_not_ours(b, function);
        return -1;
    }
    if (!k->bytes) k->bytes = bi_call_value(b, "serialize", function, k->saved);
    if (!k->bytes || py.PyBytes_AsStringAndSize(k->bytes, buf, len) != 0) {
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        return -1;
    }
    return 0;
}

int bi_serialized_size(BridgeInstance *b, const void *handle, size_t *size,
                       const char *function) {
    char *buf;
    PySsize len;
    if (!size || state_bytes(b, handle, function, &buf, &len) != 0) return BI_ERROR;
    *size = (size_t)len;
    return BI_OK;
}

int bi_serialize_state(BridgeInstance *b, const void *handle, void *out, size_t size,
                       const char *function, const char *size_function) {
    char *buf;
    PySsize len;
    if (state_bytes(b, handle, function, &buf, &len) != 0) return BI_ERROR;
    if (!out || size < (size_t)len) {
        bi_log(b, BI_ERROR, "%s: buffer of %zu bytes is smaller than the state (%ld bytes; "
               "see %s)", function, size, (long)len, size_function);
        return BI_ERROR;
    }
    memcpy(out, buf, (size_t)len);
    return BI_OK;
}

int bi_deserialize_state(BridgeInstance *b, const char *data, size_t size, void **handle,
                         const char *function) {
    if (!handle || (size && !data)) return BI_ERROR;
    PyObj *bytes = py.PyBytes_FromStringAndSize(data, (PySsize)size);
    PyObj *saved = bytes ? bi_call_value(b, "deserialize", function, bytes) : NULL;
    py.Py_DecRef(bytes);
    if (!saved) return BI_ERROR;
    return bi_store_state(b, handle, saved, function);
}
