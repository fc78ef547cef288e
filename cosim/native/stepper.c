/* One communication step of the fmpy master (cosim/master.py) in one call.
 *
 * The master's Python loop makes, per instance and step, one fmi2SetReal (its
 * connected inputs), one fmi2DoStep and one fmi2GetReal (plus fmi2GetInteger and
 * fmi2GetBoolean for instances with such outputs), or their FMI 3.0 counterparts
 * (fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64, fmi3GetInt32, fmi3GetBoolean), each a
 * ctypes call.  This file does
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
 * A status > 1 (worse than Warning) stops the step at that call: no further FMI call
 * is made, rfmi_stepper_step returns the status and the instance (its position in the
 * stepping order) and the call are kept for the master's error message.  Warnings
 * pass.
 *
 * Each instance is FMI 2.0 or FMI 3.0 (a system may mix them); the version decides the
 * signatures its functions are called with.  FMI 2.0 (fmi2TypesPlatform.h):
 * fmi2Component void *, fmi2ValueReference unsigned int, fmi2Real double, fmi2Integer
 * and fmi2Boolean int, fmi2Status an int-sized enum; the getters and setters take
 * (instance, vr[], nvr, values[]), fmi2DoStep (instance, t, h, noSetFMUStatePrior).
 * FMI 3.0 (fmi3PlatformTypes.h): fmi3Instance void *, fmi3ValueReference uint32_t,
 * fmi3Float64 double, fmi3Int32 int32_t, fmi3Boolean bool; the getters and setters take
 * (instance, vr[], nvr, values[], nValues), fmi3DoStep (instance, t, h,
 * noSetFMUStatePrior, &eventHandlingNeeded, &terminateSimulation, &earlyReturn,
 * &lastSuccessfulTime).  An fmi3DoStep that sets terminateSimulation fails the step
 * with fmi3Discard (the run cannot go on), as the master's Python loop does.
 */
#include <stdbool.h>
#include <stdint.h>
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
typedef int (*SetFloat64Fn)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*GetFloat64Fn)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*GetInt32Fn)(void *, const uint32_t *, size_t, int32_t *, size_t);
typedef int (*GetBoolFn)(void *, const uint32_t *, size_t, bool *, size_t);
typedef int (*DoStep3Fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

enum { FMI2 = 2, FMI3 = 3 };
enum { FMI_DISCARD = 2 };

/* Which call failed (rfmi_stepper_failed_call). */
enum { CALL_NONE = 0, CALL_SET_REAL, CALL_DO_STEP, CALL_GET_REAL, CALL_GET_INTEGER,
       CALL_GET_BOOLEAN };

typedef struct {
    int fmi;                        /* FMI2 or FMI3: the functions' signatures */
    void *component;
    void *set_real, *do_step, *get_real, *get_integer, *get_boolean;
    size_t offset;                  /* first flat index of this instance's outputs */
    size_t n_write, n_real, n_int, n_bool;
    unsigned int *vr_write, *vr_real, *vr_int, *vr_bool;
    size_t *source;                 /* flat index feeding each written input */
    double *inputs;                 /* n_write values, set from the flat vector */
    int *ints;                      /* max(n_int, n_bool) values read */
    bool *bools;                    /* n_bool FMI 3.0 Boolean values read */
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
            free(in->source); free(in->inputs); free(in->ints); free(in->bools);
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

/* Instance k (in stepping order): its FMI version (2 or 3), its handle, its FMI
 * functions (fns: fmi2SetReal, fmi2DoStep, fmi2GetReal, fmi2GetInteger,
 * fmi2GetBoolean, or fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64, fmi3GetInt32,
 * fmi3GetBoolean), where its outputs start
 * in the flat vector, its written inputs with the flat index feeding each, and the
 * value references of its Real, Integer and Boolean outputs.  0 on success, -1 on a
 * bad argument or no memory. */
RFMI_EXPORT int rfmi_stepper_instance(Stepper *s, size_t k, int fmi, void *component,
                                      void *const *fns, size_t offset,
                                      size_t n_write, const unsigned int *vr_write,
                                      const size_t *source,
                                      size_t n_real, const unsigned int *vr_real,
                                      size_t n_int, const unsigned int *vr_int,
                                      size_t n_bool, const unsigned int *vr_bool) {
    if (!s || k >= s->n_instances || (fmi != FMI2 && fmi != FMI3)) return -1;
    if (offset + n_real + n_int + n_bool > s->n_flat) return -1;
    for (size_t i = 0; i < n_write; ++i)
        if (source[i] >= s->n_flat) return -1;
    for (int f = 0; f < 5; ++f)
        if (!fns[f]) return -1;
    Instance *in = &s->instances[k];
    in->fmi = fmi;
    in->component = component;
    in->set_real = fns[0];
    in->do_step = fns[1];
    in->get_real = fns[2];
    in->get_integer = fns[3];
    in->get_boolean = fns[4];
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
    in->bools = calloc(n_bool + 1, sizeof *in->bools);
    if (!in->vr_write || !in->source || !in->inputs || !in->vr_real || !in->vr_int ||
        !in->vr_bool || !in->ints || !in->bools)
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
    int status = in->fmi == FMI2
        ? ((SetRealFn)in->set_real)(in->component, in->vr_write, in->n_write, in->inputs)
        : ((SetFloat64Fn)in->set_real)(in->component, in->vr_write, in->n_write, in->inputs,
                                       in->n_write);
    if (status > 1) FAIL(CALL_SET_REAL);
    return 0;
}

static int do_step(Stepper *s, Instance *in, double t, double h) {
    int status;
    if (in->fmi == FMI2) {
        status = ((DoStepFn)in->do_step)(in->component, t, h, 1);
    } else {
        bool event = false, terminate = false, early = false;
        double last = t;
        status = ((DoStep3Fn)in->do_step)(in->component, t, h, true, &event, &terminate,
                                          &early, &last);
        if (terminate && status < FMI_DISCARD) status = FMI_DISCARD;
    }
    if (status > 1) FAIL(CALL_DO_STEP);
    return 0;
}

static int read_outputs(Stepper *s, Instance *in) {
    double *out = s->flat + in->offset;
    int status;
    const int fmi2 = in->fmi == FMI2;
    if (in->n_real) {
        status = fmi2
            ? ((GetRealFn)in->get_real)(in->component, in->vr_real, in->n_real, out)
            : ((GetFloat64Fn)in->get_real)(in->component, in->vr_real, in->n_real, out,
                                           in->n_real);
        if (status > 1) FAIL(CALL_GET_REAL);
        out += in->n_real;
    }
    if (in->n_int) {
        status = fmi2
            ? ((GetIntFn)in->get_integer)(in->component, in->vr_int, in->n_int, in->ints)
            : ((GetInt32Fn)in->get_integer)(in->component, in->vr_int, in->n_int,
                                            (int32_t *)in->ints, in->n_int);
        if (status > 1) FAIL(CALL_GET_INTEGER);
        for (size_t i = 0; i < in->n_int; ++i) out[i] = (double)in->ints[i];
        out += in->n_int;
    }
    if (in->n_bool) {
        if (fmi2) {
            status = ((GetIntFn)in->get_boolean)(in->component, in->vr_bool, in->n_bool,
                                                 in->ints);
            if (status > 1) FAIL(CALL_GET_BOOLEAN);
            for (size_t i = 0; i < in->n_bool; ++i) out[i] = in->ints[i] ? 1.0 : 0.0;
        } else {
            status = ((GetBoolFn)in->get_boolean)(in->component, in->vr_bool, in->n_bool,
                                                  in->bools, in->n_bool);
            if (status > 1) FAIL(CALL_GET_BOOLEAN);
            for (size_t i = 0; i < in->n_bool; ++i) out[i] = in->bools[i] ? 1.0 : 0.0;
        }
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
