/* What the FMI 2.0 and FMI 3.0 binaries share: an instance of the FMU's Python
 * bridge and everything done with it that does not depend on the FMI version.
 *
 * Compiled into each binary (fmi2_python.c, fmi3_python.c): each has its own
 * registry of instances and its own copy of the bridge module.  A binary describes
 * itself in a BridgeFlavour (the bridge's file, the names of its hot methods, how a
 * message reaches its host's logger); a BridgeInstance keeps the host's logger as a
 * generic function pointer that the binary's emit casts back to its FMI type.
 *
 * Statuses are ints: FMI 2.0 and 3.0 number OK, Warning, Discard, Error, Fatal the
 * same (0-4).  Unless said otherwise a function is called with the GIL held.
 */
#ifndef RENDEZVOUS_BRIDGE_INSTANCE_H
#define RENDEZVOUS_BRIDGE_INSTANCE_H

#include "python_runtime.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

enum { BI_OK, BI_WARNING, BI_DISCARD, BI_ERROR, BI_FATAL };

typedef struct BridgeInstance BridgeInstance;
typedef void (*BridgeLogger)(void);   /* the host's logger, of the binary's FMI type */

/* What makes a binary's instances FMI 2.0 or FMI 3.0 ones. */
typedef struct {
    const char *bridge_file;        /* the bridge module in resources/ */
    const char *factory;            /* its function that creates an instance */
    const char *hot_get, *hot_set;  /* its hot getter and setter (kept bound) */
    const char *state_word;         /* "FMUstate" or "FMUState", in messages */
    int debug_needs_logging;        /* a bridge message marked debug only with logging on */
    int count_detail;               /* a wrong number of values names both counts */
    const char *(*category)(int status);          /* of the binary's own messages */
    const char *(*pending_category)(int status);  /* of a bridge message without one */
    /* Tell the host's logger (no GIL needed). */
    void (*emit)(BridgeInstance *b, int status, const char *category, const char *msg);
} BridgeFlavour;

/* An FMU state handle: the bridge's state object and its serialization. */
typedef struct BridgeState {
    struct BridgeState *next;
    PyObj *saved;   /* the bridge's state object */
    PyObj *bytes;   /* its serialization, made on demand */
} BridgeState;

/* The values of an instance kept in C (docs/fmu-binary.md, "The values in C"): the
 * slave's Real variables and its Integer outputs (the bridge's buffer_layout, empty
 * for a slave that buffers nothing).  Slots: the outputs (the Integer ones last), then
 * the Real inputs, then the Real parameters.  While `valid` the values mirror the
 * slave's: fmi2GetReal of a Real variable, fmi2GetInteger of an Integer output and
 * fmi2SetReal of Real inputs are served here without Python; an input set is marked
 * dirty and handed to the bridge with the next doStep (or through the bridge's
 * setter before any other call), and each doStep returns the outputs.  `valid` is
 * set by a doStep that returned the values and cleared by every call that may change
 * them. */
typedef struct {
    size_t n, nout, nin, nint;  /* slots, outputs, inputs, Integer outputs */
    uint32_t *vr;            /* slot -> value reference */
    int32_t *slot;           /* value reference -> slot or -1, for value refs < nslot */
    size_t nslot;
    double *value;           /* slot -> value (an Integer one exactly) */
    unsigned char *dirty;    /* input slot set since the last doStep */
    size_t *dirty_list, ndirty;
    PyObj **name;            /* input k (slot nout + k) -> its name */
    PyObj *inputs;           /* the dict of the Real inputs handed to each step, reused */
    int valid;
} ValueBuffer;

struct BridgeInstance {
    struct BridgeInstance *next;
    const BridgeFlavour *flavour;
    BridgeLogger logger;   /* the host's, cast back to its type by flavour->emit */
    void *env;             /* the host's environment for it */
    char *name;
    int logging_on;
    PyObj *inst;        /* bridge Instance */
    PyObj *pending;     /* inst.pending: log messages to forward */
    PyObj *m_get, *m_set, *m_step;    /* hot bound methods */
    ValueBuffer buf;
    PyObj *strings;     /* keeps the last GetString result alive */
    BridgeState *states;
};

/* ------------------------------------------------------------ an FMI function */
/* The start (ENTER) and the end (LEAVE) of a binary's FMI function: the instance
 * BI_HANDLE (the function's argument, a name each binary defines) checked, an error
 * without it, and the GIL taken and given back.  With the value buffer, ENTER_READ
 * hands it the inputs set in C first (a call that changes no value), ENTER_CHANGE
 * also stops serving from the buffer until the next doStep (a call that may change
 * values or the life-cycle state); BI_REAL_SETTER names the Real setter in messages. */
#define ENTER(function)                                                         \
    BridgeInstance *comp = bi_checked(BI_HANDLE);                               \
    if (!comp) return (int)BI_ERROR;                                            \
    int gil = py.PyGILState_Ensure();                                           \
    (void)function

#define LEAVE(value)                                                            \
    do {                                                                        \
        int leave_status_ = (value); /* evaluated with the GIL held */          \
        py.PyGILState_Release(gil);                                             \
        return leave_status_;                                                   \
    } while (0)

#define ENTER_READ(function)                                                    \
    ENTER(function);                                                            \
    if (bi_buffer_flush(comp, BI_REAL_SETTER) > BI_WARNING) LEAVE(BI_ERROR)

#define ENTER_CHANGE(function)                                                  \
    ENTER(function);                                                            \
    if (bi_buffer_leave(comp, BI_REAL_SETTER) > BI_WARNING) LEAVE(BI_ERROR)

/* The body of a binary's getter (GET) or setter (SET) of values: FAST(instance)
 * if it served the call (the value buffer), else the arguments checked (ARGS: the
 * value references and values there if any are asked for) and the bridge's getter or
 * setter `hot` (bound) or `method` with the nvalues VALUES of KIND (bi_get_into,
 * bi_set_from). */
#define BI_VALUES_BODY(GET, fmi_name, ARGS, FAST, hot, method, vr, nvr, nvalues, KIND,   \
                       values, what)                                                     \
    BridgeInstance *fast_ = (ARGS) && (nvalues) == (nvr) ? bi_checked(BI_HANDLE) : NULL; \
    if (fast_ && FAST(fast_)) return (int)BI_OK;                                         \
    if (GET) {                                                                           \
        ENTER_READ(#fmi_name);                                                           \
        if (!(ARGS)) LEAVE(BI_ERROR);                                                    \
        LEAVE(bi_get_into(comp, hot, method, #fmi_name, vr, nvr, nvalues, KIND,          \
                          (void *)(values), what));                                      \
    } else {                                                                             \
        ENTER_CHANGE(#fmi_name);                                                         \
        if (!(ARGS)) LEAVE(BI_ERROR);                                                    \
        LEAVE(bi_set_from(comp, hot, method, #fmi_name, vr, nvr, nvalues, KIND, values,  \
                          what));                                                        \
    }

/* ------------------------------------------------------------ registry (no GIL) */
/* The live instance `handle` points to, or NULL. */
BridgeInstance *bi_checked(const void *handle);
void bi_register(BridgeInstance *b);
/* Take `handle` out of the registry: the instance, or NULL if it was none. */
BridgeInstance *bi_unregister(const void *handle);

/* ------------------------------------------------------------ life */
/* A new registered instance: load the bridge (once per binary), create its
 * instance and take the hot methods (takes the GIL itself).  NULL with what went
 * wrong in err. */
BridgeInstance *bi_instantiate(const BridgeFlavour *flavour, BridgeLogger logger, void *env,
                               const char *resources, const RuntimeConfig *cfg,
                               const char *instance_name, int logging_on, int visible,
                               int own, char *err, size_t errlen);
/* Release what b holds and free it (takes the GIL itself). */
void bi_close(BridgeInstance *b);

/* ------------------------------------------------------------ logging */
/* A message of the binary's own (printf format) to the host (no GIL needed). */
void bi_log(BridgeInstance *b, int status, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* Forward the bridge's pending messages to the host. */
void bi_drain(BridgeInstance *b);

/* ------------------------------------------------------------ calling the bridge */
/* Status from a bridge method's int result (a new reference, consumed, or NULL for
 * an exception, logged); drains. */
int bi_status_of(BridgeInstance *b, PyObj *r, const char *function);
/* inst.<method>(a, b, d) (NULLs end the arguments): its status. */
int bi_call_status(BridgeInstance *b, const char *method, const char *function,
                   PyObj *a, PyObj *b2, PyObj *d);
/* inst.<method>(arg) (no argument if NULL): a new reference, or NULL (logged) for a
 * failure or None. */
PyObj *bi_call_value(BridgeInstance *b, const char *method, const char *function, PyObj *arg);
/* set_debug_logging(on), remembering it for the pending messages. */
int bi_set_logging(BridgeInstance *b, int on, const char *function);
/* inst.<method>(tolerance or None, start, stop or None): its status. */
int bi_call_experiment(BridgeInstance *b, const char *method, const char *function,
                       int tolerance_defined, double tolerance, double start,
                       int stop_defined, double stop);
/* inst.time as a number, or `fallback` if it is None or unreadable. */
double bi_time(BridgeInstance *b, double fallback);

/* ------------------------------------------------------------ variables */
/* A Python list of value references. */
PyObj *bi_vr_list(const uint32_t vr[], size_t n);
/* What the values of a getter or setter are in C: double, int32_t, int (FMI 2.0's
 * Boolean), bool (FMI 3.0's Boolean), const char * (UTF-8). */
typedef enum { BI_FLOAT64, BI_INT32, BI_TRUTH_INT, BI_TRUTH_BOOL, BI_STRING } BiKind;
/* A bridge getter (`method` if bound, else inst.<bound>) called with the value
 * references, its nvalues values converted into out[] as `kind` says: its status.
 * A value that does not convert is BI_ERROR with "FUNCTION: the slave returned a value
 * that is not WHAT" (a Boolean always converts); strings stay valid until the next
 * call. */
int bi_get_into(BridgeInstance *b, PyObj *method, const char *bound, const char *function,
                const uint32_t vr[], size_t nvr, size_t nvalues, BiKind kind, void *out,
                const char *what);
/* A bridge setter called with the value references and the n values in[] of `kind`
 * as a list: its status.  A value that does not convert (a string that is not
 * UTF-8) is BI_ERROR with "FUNCTION: a value is not WHAT". */
int bi_set_from(BridgeInstance *b, PyObj *method, const char *bound, const char *function,
                const uint32_t vr[], size_t nvr, size_t n, BiKind kind, const void *in,
                const char *what);
/* A bridge setter called with (vrs, values) (values consumed): its status. */
int bi_set_values(BridgeInstance *b, PyObj *method, const char *bound, const char *function,
                  const uint32_t vr[], size_t nvr, PyObj *values);

/* ------------------------------------------------------------ the value buffer */
/* fmi2GetReal from the buffer (no GIL needed): 1 if every value reference is a
 * buffered Real variable and the buffer is valid (values copied), else 0 (nothing
 * done; take the bridge's path). */
int bi_buffer_get(BridgeInstance *b, const uint32_t vr[], size_t n, double out[]);
/* fmi2GetInteger from the buffer, likewise for the Integer outputs. */
int bi_buffer_get_integer(BridgeInstance *b, const uint32_t vr[], size_t n, int out[]);
/* fmi2SetReal into the buffer (no GIL needed): 1 if every value reference is a
 * buffered input and the buffer is valid (values stored, marked dirty), else 0
 * (nothing done). */
int bi_buffer_set(BridgeInstance *b, const uint32_t vr[], size_t n, const double in[]);
/* Hand the dirty inputs to the bridge's setter (as an fmi2SetReal would have):
 * its status (BI_OK if there were none). */
int bi_buffer_flush(BridgeInstance *b, const char *function);
/* Flush, and stop serving from the buffer until the next doStep: before any call
 * that may change the values or the life-cycle state.  Its status. */
int bi_buffer_leave(BridgeInstance *b, const char *function);
/* fmi2DoStep / fmi3DoStep, the one route: the slave's step(t, h, the Real inputs)
 * (the bridge's _step, taken at instantiation and reset), which checks and takes the
 * step; the outputs it returns go into the buffer (and every buffered value, from
 * the bridge's buffered_values, if the buffer was not valid).  An exception escaping
 * it goes to the bridge's step_raised.  Its status; drains. */
int bi_do_step(BridgeInstance *b, double t, double h, const char *function);

/* fmi2Reset / fmi3Reset: the bridge's reset (a new slave), then the new slave's step
 * taken for bi_do_step. */
int bi_reset(BridgeInstance *b, const char *function);

/* ------------------------------------------------------------ FMU states */
/* The handle's state if it is one of b's, else NULL. */
BridgeState *bi_find_state(BridgeInstance *b, const void *handle);
/* Log that `function` got a handle that is not one of b's states. */
void bi_not_ours(BridgeInstance *b, const char *function);
/* Store `saved` (a new reference, consumed) into *handle: a new handle if it is
 * NULL, else the state it is.  A status. */
int bi_store_state(BridgeInstance *b, void **handle, PyObj *saved, const char *function);
/* inst.get_state() into *handle.  A status. */
int bi_get_state(BridgeInstance *b, void **handle, const char *function);
/* inst.set_state(the handle's state).  A status. */
int bi_set_state(BridgeInstance *b, const void *handle, const char *function);
/* Free the state *handle (NULL: nothing to do) and set it NULL.  A status. */
int bi_free_state(BridgeInstance *b, void **handle, const char *function);
/* The size of the handle's serialization (made once per saved state) into *size.
 * A status. */
int bi_serialized_size(BridgeInstance *b, const void *handle, size_t *size,
                       const char *function);
/* The handle's serialization copied into out (size bytes; `size_function` is the
 * FMI function that tells the size needed, for the message).  A status. */
int bi_serialize_state(BridgeInstance *b, const void *handle, void *out, size_t size,
                       const char *function, const char *size_function);
/* inst.deserialize(bytes) into *handle.  A status. */
int bi_deserialize_state(BridgeInstance *b, const char *data, size_t size, void **handle,
                         const char *function);

#endif
