/* One communication step of the fmpy master (cosim/master.py) in one call.
 *
 * The master's Python loop makes, per instance and step, one fmi2SetReal (its
 * connected inputs), one fmi2DoStep and one fmi2GetReal (plus fmi2GetInteger and
 * fmi2GetBoolean for instances with such outputs), each a ctypes call.  This file does
 * the same calls, with the same values, in the same order, from C: the master loads it
 * with ctypes.CDLL (no libpython), describes the run once (rfmi_stepper_new, then
 * rfmi_stepper_instance per instance in stepping order; the arrays are copied here)
 * and calls rfmi_stepper_step once per communication step.
 *
 * The state between steps is the flat output vector: every read output of every
 * instance, instances in definition order, each one's Real outputs, then its Integer
 * and Boolean ones (as doubles: (double)i, and 1.0 or 0.0).  An input is set from the
 * flat index of the output connected to it.  After a step the "picked" values (the
 * recorded, then the watched ones, as flat indices) are gathered into one buffer.
 *
 * Coupling, as Master.run's advance(): Jacobi sets every instance's inputs, then
 * steps every instance, then reads every instance; Gauss-Seidel writes, steps and
 * reads one instance after the other in the stepping order.
 *
 * A status > 1 (worse than fmi2Warning) stops the step at that call: no further FMI
 * call is made, rfmi_stepper_step returns the status and the instance (its position
 * in the stepping order) and the call are kept for the master's error message.
 * Warnings pass.  Types follow fmi2TypesPlatform.h: fmi2Component void *,
 * fmi2ValueReference unsigned int, fmi2Real double, fmi2Integer and fmi2Boolean int,
 * fmi2Status an int-sized enum.
 */
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#define RFMI_EXPORT __declspec(dllexport)
#else
#define RFMI_EXPORT __attribute__((visibility("default")))
#endif

typedef int (*SetRealFn)(void *, const unsigned int *, size_t, const double *);
typedef int (*GetRealFn)(void *, const unsigned int *, size_t, double *);
typedef int (*GetIntFn)(void *, const unsigned int *, size_t, int *);
typedef int (*DoStepFn)(void *, double, double, int);

/* Which call failed (rfmi_stepper_failed_call). */
enum { CALL_NONE = 0, CALL_SET_REAL, CALL_DO_STEP, CALL_GET_REAL, CALL_GET_INTEGER,
       CALL_GET_BOOLEAN };

typedef struct {
    void *component;
    SetRealFn set_real;
    DoStepFn do_step;
    GetRealFn get_real;
    GetIntFn get_integer, get_boolean;
    size_t offset;                  /* first flat index of this instance's outputs */
    size_t n_write, n_real, n_int, n_bool;
    unsigned int *vr_write, *vr_real, *vr_int, *vr_bool;
    size_t *source;                 /* flat index feeding each written input */
    double *inputs;                 /* n_write values, set from the flat vector */
    int *ints;                      /* max(n_int, n_bool) values read */
} Instance;

typedef struct {
    size_t n_instances, n_flat, n_pick;
    int gauss_seidel;
    Instance *instances;            /* in stepping order */
    double *flat, *picked;
    size_t *pick;
    size_t failed_instance;
    int failed_call;
} Stepper;

static void *copy_of(const void *src, size_t n, size_t size) {
    void *p = malloc(n ? n * size : 1);
    if (p && n) memcpy(p, src, n * size);
    return p;
}

RFMI_EXPORT void rfmi_stepper_free(Stepper *s) {
    if (!s) return;
    if (s->instances) {
        for (size_t k = 0; k < s->n_instances; ++k) {
            Instance *in = &s->instances[k];
            free(in->vr_write); free(in->vr_real); free(in->vr_int); free(in->vr_bool);
            free(in->source); free(in->inputs); free(in->ints);
        }
    }
    free(s->instances); free(s->flat); free(s->picked); free(s->pick);
    free(s);
}

/* A run of n_instances instances over n_flat outputs; pick[n_pick] are the flat
 * indices gathered after every step.  NULL if out of memory or an index is out of
 * range. */
RFMI_EXPORT Stepper *rfmi_stepper_new(size_t n_instances, size_t n_flat, int gauss_seidel,
                                      size_t n_pick, const size_t *pick) {
    for (size_t i = 0; i < n_pick; ++i)
        if (pick[i] >= n_flat) return NULL;
    Stepper *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->n_instances = n_instances;
    s->n_flat = n_flat;
    s->n_pick = n_pick;
    s->gauss_seidel = gauss_seidel;
    s->instances = calloc(n_instances ? n_instances : 1, sizeof *s->instances);
    s->flat = calloc(n_flat ? n_flat : 1, sizeof *s->flat);
    s->picked = calloc(n_pick ? n_pick : 1, sizeof *s->picked);
    s->pick = copy_of(pick, n_pick, sizeof *pick);
    if (!s->instances || !s->flat || !s->picked || !s->pick) {
        rfmi_stepper_free(s);
        return NULL;
    }
    return s;
}

/* Instance k (in stepping order): its handle, its FMI functions (fns: fmi2SetReal,
 * fmi2DoStep, fmi2GetReal, fmi2GetInteger, fmi2GetBoolean), where its outputs start
 * in the flat vector, its written inputs with the flat index feeding each, and the
 * value references of its Real, Integer and Boolean outputs.  0 on success, -1 on a
 * bad argument or no memory. */
RFMI_EXPORT int rfmi_stepper_instance(Stepper *s, size_t k, void *component,
                                      void *const *fns, size_t offset,
                                      size_t n_write, const unsigned int *vr_write,
                                      const size_t *source,
                                      size_t n_real, const unsigned int *vr_real,
                                      size_t n_int, const unsigned int *vr_int,
                                      size_t n_bool, const unsigned int *vr_bool) {
    if (!s || k >= s->n_instances) return -1;
    if (offset + n_real + n_int + n_bool > s->n_flat) return -1;
    for (size_t i = 0; i < n_write; ++i)
        if (source[i] >= s->n_flat) return -1;
    for (int f = 0; f < 5; ++f)
        if (!fns[f]) return -1;
    Instance *in = &s->instances[k];
    in->component = component;
    in->set_real = (SetRealFn)fns[0];
    in->do_step = (DoStepFn)fns[1];
    in->get_real = (GetRealFn)fns[2];
    in->get_integer = (GetIntFn)fns[3];
    in->get_boolean = (GetIntFn)fns[4];
    in->offset = offset;
    in->n_write = n_write;
    in->n_real = n_real;
    in->n_int = n_int;
    in->n_bool = n_bool;
    in->vr_write = copy_of(vr_write, n_write, sizeof *vr_write);
    in->source = copy_of(source, n_write, sizeof *source);
    in->inputs = calloc(n_write ? n_write : 1, sizeof *in->inputs);
    in->vr_real = copy_of(vr_real, n_real, sizeof *vr_real);
    in->vr_int = copy_of(vr_int, n_int, sizeof *vr_int);
    in->vr_bool = copy_of(vr_bool, n_bool, sizeof *vr_bool);
    in->ints = calloc((n_int > n_bool ? n_int : n_bool) + 1, sizeof *in->ints);
    if (!in->vr_write || !in->source || !in->inputs || !in->vr_real || !in->vr_int ||
        !in->vr_bool || !in->ints)
        return -1;
    return 0;
}

RFMI_EXPORT double *rfmi_stepper_flat(Stepper *s) { return s->flat; }
RFMI_EXPORT double *rfmi_stepper_picked(Stepper *s) { return s->picked; }
RFMI_EXPORT size_t rfmi_stepper_failed_instance(const Stepper *s) { return s->failed_instance; }
RFMI_EXPORT int rfmi_stepper_failed_call(const Stepper *s) { return s->failed_call; }

/* The picked values from the flat vector (done by every step; call it once for the
 * values before the first). */
RFMI_EXPORT void rfmi_stepper_gather(Stepper *s) {
    const double *flat = s->flat;
    for (size_t i = 0; i < s->n_pick; ++i) s->picked[i] = flat[s->pick[i]];
}

#define FAIL(call)                                                                  \
    do {                                                                            \
        s->failed_instance = (size_t)(in - s->instances);                           \
        s->failed_call = (call);                                                    \
        return status;                                                              \
    } while (0)

static int write_inputs(Stepper *s, Instance *in) {
    if (!in->n_write) return 0;
    const double *flat = s->flat;
    for (size_t i = 0; i < in->n_write; ++i) in->inputs[i] = flat[in->source[i]];
    int status = in->set_real(in->component, in->vr_write, in->n_write, in->inputs);
    if (status > 1) FAIL(CALL_SET_REAL);
    return 0;
}

static int do_step(Stepper *s, Instance *in, double t, double h) {
    int status = in->do_step(in->component, t, h, 1);
    if (status > 1) FAIL(CALL_DO_STEP);
    return 0;
}

static int read_outputs(Stepper *s, Instance *in) {
    double *out = s->flat + in->offset;
    int status;
    if (in->n_real) {
        status = in->get_real(in->component, in->vr_real, in->n_real, out);
        if (status > 1) FAIL(CALL_GET_REAL);
        out += in->n_real;
    }
    if (in->n_int) {
        status = in->get_integer(in->component, in->vr_int, in->n_int, in->ints);
        if (status > 1) FAIL(CALL_GET_INTEGER);
        for (size_t i = 0; i < in->n_int; ++i) out[i] = (double)in->ints[i];
        out += in->n_int;
    }
    if (in->n_bool) {
        status = in->get_boolean(in->component, in->vr_bool, in->n_bool, in->ints);
        if (status > 1) FAIL(CALL_GET_BOOLEAN);
        for (size_t i = 0; i < in->n_bool; ++i) out[i] = in->ints[i] ? 1.0 : 0.0;
    }
    return 0;
}

/* One communication step from t to t + h: 0, or the status (> 1) of the call that
 * failed (rfmi_stepper_failed_instance and rfmi_stepper_failed_call say which). */
RFMI_EXPORT int rfmi_stepper_step(Stepper *s, double t, double h) {
    Instance *first = s->instances, *end = s->instances + s->n_instances;
    int status;
    s->failed_call = CALL_NONE;
    if (s->gauss_seidel) {
        for (Instance *in = first; in < end; ++in) {
            if ((status = write_inputs(s, in))) return status;
            if ((status = do_step(s, in, t, h))) return status;
            if ((status = read_outputs(s, in))) return status;
        }
    } else {
        for (Instance *in = first; in < end; ++in)
            if ((status = write_inputs(s, in))) return status;
        for (Instance *in = first; in < end; ++in)
            if ((status = do_step(s, in, t, h))) return status;
        for (Instance *in = first; in < end; ++in)
            if ((status = read_outputs(s, in))) return status;
    }
    rfmi_stepper_gather(s);
    return 0;
}
