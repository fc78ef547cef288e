/* A minimal native FMI 3.0 co-simulation host for the tests: no Python, no
 * environment of its own.  It loads an FMU binary the way FMI Library does
 * (dlopen RTLD_NOW | RTLD_LOCAL), instantiates it, runs initialization with
 * start time 0, sets fixed Float64 inputs, steps it and reads outputs:
 *
 *   fmi3_host <binary .so> <instantiationToken> <resource path> <step size> <steps>
 *             <Float64 output vrs, comma separated> <Int32 output vrs, comma separated>
 *             [<vr>=<value> ...]
 *
 * The inputs are set once, in initialization mode, and before every step.  It
 * prints "row\t<t>\t<outputs...>\t<int outputs...>" after every step (%.17g),
 * "log\t<status>\t<message>" for the FMU's messages and "failed\t<function>\t<status>"
 * when a call fails.  Exit status: 0 ran to the end, 2 an FMU call failed, 1 usage.
 */
#include "host_loader.h"
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *Inst;
typedef void (*Logger)(void *, int, const char *, const char *);

static void logger(void *env, int status, const char *category, const char *message) {
    (void)env; (void)category;
    printf("log\t%d\t", status);
    for (const char *p = message; *p; ++p) putchar(*p == '\n' || *p == '\t' ? ' ' : *p);
    putchar('\n');
}

static int parse_list(const char *s, uint32_t *out, int max) {
    int n = 0;
    while (s && *s && n < max) {
        out[n++] = (uint32_t)strtoul(s, (char **)&s, 10);
        if (*s == ',') ++s;
    }
    return n;
}

#define NEED(var, name)                                                       \
    *(void **)(&var) = dlsym(lib, name);                                      \
    if (!var) { printf("missing\t%s\n", name); return 1; }
#define CHECK(call, name)                                                     \
    do {                                                                      \
        int st_ = (call);                                                     \
        if (st_ > 1) { printf("failed\t%s\t%d\n", name, st_); return 2; }     \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s so token resources h steps f64vrs i32vrs [vr=value ...]\n",
                argv[0]);
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen\t%s\n", dlerror()); return 1; }
    Inst (*instantiate)(const char *, const char *, const char *, bool, bool, bool, bool,
                        const uint32_t *, size_t, void *, Logger, void *);
    int (*enter)(Inst, bool, double, double, bool, double);
    int (*exit_init)(Inst);
    int (*set_f64)(Inst, const uint32_t *, size_t, const double *, size_t);
    int (*get_f64)(Inst, const uint32_t *, size_t, double *, size_t);
    int (*get_i32)(Inst, const uint32_t *, size_t, int32_t *, size_t);
    int (*do_step)(Inst, double, double, bool, bool *, bool *, bool *, double *);
    int (*terminate)(Inst);
    void (*free_instance)(Inst);
    NEED(instantiate, "fmi3InstantiateCoSimulation");
    NEED(enter, "fmi3EnterInitializationMode");
    NEED(exit_init, "fmi3ExitInitializationMode");
    NEED(set_f64, "fmi3SetFloat64");
    NEED(get_f64, "fmi3GetFloat64");
    NEED(get_i32, "fmi3GetInt32");
    NEED(do_step, "fmi3DoStep");
    NEED(terminate, "fmi3Terminate");
    NEED(free_instance, "fmi3FreeInstance");

    double h = atof(argv[4]);
    long steps = atol(argv[5]);
    uint32_t out_vr[64], int_vr[16], in_vr[64];
    double in_val[64], out[64];
    int32_t iout[16];
    int n_out = parse_list(argv[6], out_vr, 64);
    int n_int = parse_list(argv[7], int_vr, 16);
    int n_in = 0;
    for (int i = 8; i < argc && n_in < 64; ++i) {
        char *eq = strchr(argv[i], '=');
        if (!eq) return 1;
        in_vr[n_in] = (uint32_t)strtoul(argv[i], NULL, 10);
        in_val[n_in++] = strtod(eq + 1, NULL);
    }

    Inst c = instantiate("host", argv[2], argv[3], false, false, false, false, NULL, 0, NULL,
                         logger, NULL);
    if (!c) { printf("failed\tfmi3InstantiateCoSimulation\t-1\n"); fflush(stdout); return 2; }
    CHECK(enter(c, false, 0.0, 0.0, false, 0.0), "fmi3EnterInitializationMode");
    CHECK(set_f64(c, in_vr, n_in, in_val, n_in), "fmi3SetFloat64");
    CHECK(exit_init(c), "fmi3ExitInitializationMode");
    for (long k = 0; k < steps; ++k) {
        bool event = false, term = false, early = false;
        double last = 0.0;
        CHECK(set_f64(c, in_vr, n_in, in_val, n_in), "fmi3SetFloat64");
        CHECK(do_step(c, k * h, h, true, &event, &term, &early, &last), "fmi3DoStep");
        CHECK(get_f64(c, out_vr, n_out, out, n_out), "fmi3GetFloat64");
        CHECK(get_i32(c, int_vr, n_int, iout, n_int), "fmi3GetInt32");
        printf("row\t%.17g", last);
        for (int i = 0; i < n_out; ++i) printf("\t%.17g", out[i]);
        for (int i = 0; i < n_int; ++i) printf("\t%d", (int)iout[i]);
        putchar('\n');
    }
    CHECK(terminate(c), "fmi3Terminate");
    free_instance(c);
    free_instance(c);   /* a second free of the same handle is ignored */
    printf("done\n");
    return 0;
}
