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

PyObj *bi_call_value(BridgeInstance *b, const char *method, const char *function, PyObj *arg) {
    PyObj *m = py.PyObject_GetAttrString(b->inst, method);
    PyObj *r = m ? py.PyObject_CallFunctionObjArgs(m, arg, NULL) : NULL;
    py.Py_DecRef(m);
    if (!r) {
        log_exception(b, function);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    }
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

PyObj *bi_do_step(BridgeInstance *b, double t, double h) {
    PyObj *pt = py.PyFloat_FromDouble(t);
    PyObj *ph = py.PyFloat_FromDouble(h);
    PyObj *r = py.PyObject_CallFunctionObjArgs(b->m_do_step, pt, ph, NULL);
    py.Py_DecRef(pt);
    py.Py_DecRef(ph);
    return r;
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
    free(rb->vr); free(rb->slot); free(rb->value); free(rb->dirty); free(rb->dirty_list);
    free(rb->name); free(rb->lo); free(rb->hi); free(rb->bound);
    memset(rb, 0, sizeof *rb);
}

enum { BOUND_LO = 1, BOUND_LO_OPEN = 2, BOUND_HI = 4, BOUND_HI_OPEN = 8 };

/* A Python number or None (-> 0) as a double into *x: 1, or -1 for anything else. */
static int optional_number(PyObj *o, double *x) {
    if (o == py.none) return 0;
    *x = py.PyFloat_AsDouble(o);
    return py.PyErr_Occurred() ? -1 : 1;
}

/* rb's checks from the layout's item 5, the slave's buffered_step() (a list of
 * (min, min_open, max, max_open) per input, None for no bound; the largest step size
 * or None; the time tolerance), if it is there and not None: 0, or -1 (no checks). */
static int fill_checks(ValueBuffer *rb, PyObj *layout) {
    PyObj *spec = py.PyTuple_Size(layout) > 5 ? py.PyTuple_GetItem(layout, 5) : NULL;
    if (!spec || spec == py.none) return -1;
    PyObj *bounds = py.PyTuple_GetItem(spec, 0), *o_max = py.PyTuple_GetItem(spec, 1);
    PyObj *o_tol = py.PyTuple_GetItem(spec, 2);
    if (!bounds || !o_max || !o_tol || py.PyList_Size(bounds) != (PySsize)rb->nin) return -1;
    rb->lo = calloc(rb->nin + 1, sizeof *rb->lo);
    rb->hi = calloc(rb->nin + 1, sizeof *rb->hi);
    rb->bound = calloc(rb->nin + 1, 1);
    if (!rb->lo || !rb->hi || !rb->bound) return -1;
    for (size_t k = 0; k < rb->nin; ++k) {
        PyObj *item = py.PyList_GetItem(bounds, (PySsize)k);
        PyObj *part[4];
        for (int j = 0; j < 4; ++j) part[j] = item ? py.PyTuple_GetItem(item, j) : NULL;
        if (!part[0] || !part[1] || !part[2] || !part[3]) return -1;
        int lo = optional_number(part[0], &rb->lo[k]);
        int hi = optional_number(part[2], &rb->hi[k]);
        int lo_open = py.PyObject_IsTrue(part[1]), hi_open = py.PyObject_IsTrue(part[3]);
        if (lo < 0 || hi < 0 || lo_open < 0 || hi_open < 0) return -1;
        rb->bound[k] = (unsigned char)((lo ? BOUND_LO : 0) | (lo && lo_open ? BOUND_LO_OPEN : 0) |
                                       (hi ? BOUND_HI : 0) | (hi && hi_open ? BOUND_HI_OPEN : 0));
    }
    rb->max_step = __builtin_inf();
    if (optional_number(o_max, &rb->max_step) < 0) return -1;
    rb->tolerance = py.PyFloat_AsDouble(o_tol);
    if (py.PyErr_Occurred()) return -1;
    rb->checks = 1;
    return 0;
}

/* rb from the bridge's buffer_layout() result (vrs, input names, n_out, n_in,
 * n_int, checks): 0, or -1 (rb left empty: no buffer). */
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
    if (fill_checks(rb, layout) != 0) {     /* no checks here: every doStep as before */
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        rb->checks = 0;
    }
    return 0;
}

/* Take the bridge's buffer layout if its slave offers one (no buffer otherwise:
 * every call takes the bridge's path, as for the FMI 3.0 binary). */
static void open_buffer(BridgeInstance *b) {
    if (!b->flavour->hot_step_buffered) return;
    PyObj *m = py.PyObject_GetAttrString(b->inst, b->flavour->hot_step_buffered);
    PyObj *f = m ? py.PyObject_GetAttrString(b->inst, "buffer_layout") : NULL;
    PyObj *layout = f ? py.PyObject_CallFunctionObjArgs(f, NULL) : NULL;
    py.Py_DecRef(f);
    if (layout && layout != py.none && fill_buffer(&b->buf, layout) == 0) {
        b->m_step_buffered = m;
        m = NULL;
        if (b->buf.checks) b->m_step_checked = py.PyObject_GetAttrString(b->inst, "step_checked");
        if (!b->m_step_checked) b->buf.checks = 0;
    } else {
        free_buffer(&b->buf);
    }
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    py.Py_DecRef(layout);
    py.Py_DecRef(m);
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

/* Do the time, the step size and the inputs pass doStep's checks (the slave's
 * _do_step, written as it writes them, on the same doubles)? */
static int checks_pass(const ValueBuffer *rb, double t, double h) {
    if (!(t - t == 0.0 && h - h == 0.0 && h > 0.0)) return 0;
    if (t != rb->clock) {
        double scale = __builtin_fabs(rb->clock);
        double tol = rb->tolerance * (scale > 1.0 ? scale : 1.0);
        double half = 0.5 * h;
        if (half < tol) tol = half;
        if (!(__builtin_fabs(t - rb->clock) <= tol)) return 0;
    }
    if (h > rb->max_step) return 0;
    const double *v = rb->value + rb->nout;
    for (size_t k = 0; k < rb->nin; ++k) {
        double x = v[k];
        unsigned char f = rb->bound[k];
        if (!(x - x == 0.0)) return 0;
        if (f & BOUND_LO && !((f & BOUND_LO_OPEN) ? x > rb->lo[k] : x >= rb->lo[k])) return 0;
        if (f & BOUND_HI && !((f & BOUND_HI_OPEN) ? x < rb->hi[k] : x <= rb->hi[k])) return 0;
    }
    return 1;
}

/* The inputs' dict for the bridge could not be made (out of memory): the step cannot
 * see its inputs; BI_ERROR, the buffer given up. */
static int inputs_lost(BridgeInstance *b, const char *function) {
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    b->buf.valid = 0;
    bi_log(b, BI_ERROR, "%s: out of memory handing the inputs to the FMU", function);
    return BI_ERROR;
}

/* doStep after checks_pass: every input to the bridge's step_checked, which returns
 * the outputs (OK) or a status (discard: the values stay as they were). */
static int step_checked(BridgeInstance *b, double t, double h, const char *function) {
    ValueBuffer *rb = &b->buf;
    PyObj *inputs = py.PyDict_New();
    for (size_t k = 0; inputs && k < rb->nin; ++k) {
        PyObj *v = py.PyFloat_FromDouble(rb->value[rb->nout + k]);
        if (!v || py.PyDict_SetItem(inputs, rb->name[k], v) != 0) {
            py.Py_DecRef(inputs);
            inputs = NULL;
        }
        py.Py_DecRef(v);
    }
    for (size_t j = 0; j < rb->ndirty; ++j) rb->dirty[rb->dirty_list[j]] = 0;
    rb->ndirty = 0;
    rb->fast = 0;
    if (!inputs) return inputs_lost(b, function);
    PyObj *pt = py.PyFloat_FromDouble(t);
    PyObj *ph = py.PyFloat_FromDouble(h);
    PyObj *r = py.PyObject_CallFunctionObjArgs(b->m_step_checked, pt, ph, inputs, NULL);
    py.Py_DecRef(pt);
    py.Py_DecRef(ph);
    py.Py_DecRef(inputs);
    if (!r) {
        rb->valid = 0;
        return bi_status_of(b, NULL, function);   /* logs the exception, drains */
    }
    PySsize n = py.PyTuple_Size(r);
    if (n < 0) {                /* a status: discard keeps the values, else they are lost */
        py.PyErr_Clear();
        int s = bi_status_of(b, r, function);
        if (s != BI_DISCARD) rb->valid = 0;
        return s;
    }
    if (n == (PySsize)rb->nout) {
        for (PySsize i = 0; i < n; ++i)
            rb->value[i] = py.PyFloat_AsDouble(py.PyTuple_GetItem(r, i));
    }
    if (n != (PySsize)rb->nout || py.PyErr_Occurred()) {
        py.PyErr_Clear();
        rb->valid = 0;          /* the step is done; the next call reads the slave */
    } else {
        rb->fast = 1;
        rb->clock = t + h;      /* the slave's time after it, as the slave computes it */
    }
    py.Py_DecRef(r);
    bi_drain(b);
    return BI_OK;
}

int bi_do_step_buffered(BridgeInstance *b, double t, double h, const char *function) {
    ValueBuffer *rb = &b->buf;
    if (rb->valid && rb->fast && rb->checks && checks_pass(rb, t, h))
        return step_checked(b, t, h, function);
    PyObj *inputs = NULL;
    if (rb->ndirty) {
        inputs = py.PyDict_New();
        for (size_t j = 0; inputs && j < rb->ndirty; ++j) {
            size_t k = rb->dirty_list[j];
            PyObj *v = py.PyFloat_FromDouble(rb->value[rb->nout + k]);
            if (!v || py.PyDict_SetItem(inputs, rb->name[k], v) != 0) {
                py.Py_DecRef(inputs);
                inputs = NULL;
            }
            py.Py_DecRef(v);
            rb->dirty[k] = 0;
        }
        rb->ndirty = 0;
        if (!inputs) return inputs_lost(b, function);
    }
    int full = !rb->valid;
    PyObj *pt = py.PyFloat_FromDouble(t);
    PyObj *ph = py.PyFloat_FromDouble(h);
    PyObj *pf = py.PyBool_FromLong(full);
    PyObj *r = py.PyObject_CallFunctionObjArgs(b->m_step_buffered, pt, ph,
                                               inputs ? inputs : py.none, pf, NULL);
    py.Py_DecRef(pt);
    py.Py_DecRef(ph);
    py.Py_DecRef(pf);
    py.Py_DecRef(inputs);
    rb->valid = 0;
    rb->fast = 0;
    if (!r) return bi_status_of(b, NULL, function);   /* logs the exception, drains */
    /* (status, values or None, clock or None): the values are the outputs, or all of
     * them; the clock, the time the next step must continue for checks_pass to stand
     * for the slave's checks */
    PyObj *st = py.PyTuple_GetItem(r, 0);
    PyObj *values = py.PyTuple_GetItem(r, 1);
    PyObj *clock = py.PyTuple_Size(r) > 2 ? py.PyTuple_GetItem(r, 2) : NULL;
    if (st) py.Py_IncRef(st);
    if (values && values != py.none) {
        PySsize n = py.PyTuple_Size(values);
        if (n == (PySsize)rb->n || (!full && n == (PySsize)rb->nout)) {
            for (PySsize i = 0; i < n; ++i)
                rb->value[i] = py.PyFloat_AsDouble(py.PyTuple_GetItem(values, i));
            rb->valid = !py.PyErr_Occurred();
        }
    }
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    if (rb->valid && clock && clock != py.none) {
        rb->clock = py.PyFloat_AsDouble(clock);
        rb->fast = !py.PyErr_Occurred();
        if (!rb->fast) py.PyErr_Clear();
    }
    py.Py_DecRef(r);
    if (!st) {
        bi_log(b, BI_ERROR, "%s: the FMU's bridge returned no status", function);
        bi_drain(b);
        return BI_ERROR;
    }
    return bi_status_of(b, st, function);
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
    b->m_do_step = py.PyObject_GetAttrString(inst, "do_step");
    if (!b->name || !b->pending || !b->m_get || !b->m_set || !b->m_do_step) {
        char text[3072];
        rt_exception_text(text, sizeof text);
        snprintf(err, errlen, "the bridge instance is incomplete: %s", text);
        py.Py_DecRef(b->pending); py.Py_DecRef(b->m_get);
        py.Py_DecRef(b->m_set); py.Py_DecRef(b->m_do_step); py.Py_DecRef(inst);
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
    py.Py_DecRef(b->m_do_step);
    py.Py_DecRef(b->m_step_buffered);
    py.Py_DecRef(b->m_step_checked);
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

PyObj *bi_get_values(BridgeInstance *b, PyObj *method, const char *bound,
                     const char *function, const uint32_t vr[], size_t nvr, size_t nvalues) {
    PyObj *vrs = bi_vr_list(vr, nvr);
    PyObj *m = method ? method : py.PyObject_GetAttrString(b->inst, bound);
    PyObj *r = (vrs && m) ? py.PyObject_CallFunctionObjArgs(m, vrs, NULL) : NULL;
    if (!method) py.Py_DecRef(m);
    py.Py_DecRef(vrs);
    if (!r) {
        log_exception(b, function);
    } else if (r == py.none) {
        py.Py_DecRef(r);
        r = NULL;
    } else if (py.PyList_Size(r) != (PySsize)nvalues) {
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
