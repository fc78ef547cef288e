/* The FMI 2.0 types the C test programs share (tests/native/): an instance handle
 * and the callback functions a host hands to fmi2Instantiate, in the order and with
 * the signatures of FMI 2.0's fmi2CallbackFunctions.  Stated here because the test
 * programs include no FMI header. */
#ifndef RFMI_TESTS_FMI2_CALLBACKS_H
#define RFMI_TESTS_FMI2_CALLBACKS_H

#include <stddef.h>

typedef void *Comp;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*release)(void *);
    void *step_finished;
    void *env;
} Callbacks;

#endif
