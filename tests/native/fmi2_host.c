/* A minimal native FMI 2.0 co-simulation host for the tests: no Python, no
 * environment of its own.  It loads each FMU binary the way FMI Library does
 * (dlopen RTLD_NOW | RTLD_LOCAL; LoadLibraryA in its Windows build: host_loader.h) and
 * runs a fixed-step Jacobi master described by a
 * plan file (tab-separated lines):
 *
 *   instance <name> <binary .so> <guid> <resource URI>
 *   set      <instance> <R|I|B> <vr> <value>        (in initialization mode)
 *   connect  <instance> <R|I|B> <vr> <instance> <vr> (output -> Real input)
 *   record   <instance> <R|I|B> <vr>
 *   run      <step size> <steps>
 *
 * Order of calls, as the project's fmpy master: per instance instantiate,
 * setupExperiment(0), enterInitializationMode, the set lines; then, still in
 * Initialization Mode, each connection once in the order of the connect lines (read
 * the output, set the input: the plan lists them in the order of the FMUs' declared
 * dependencies, cosim.initialization), then every exitInitializationMode; then every
 * step reads all connected outputs, sets every input, and steps every instance at
 * t = n h.  It prints one line per communication point with the
 * recorded values (%.17g), "log <instance> <status> <message>" lines for the FMUs'
 * messages, and "failed <function> <instance> <status>" when a call fails.
 * Exit status: 0 ran to the end, 2 an FMU failed, 1 bad plan.
 */
#include "host_loader.h"
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_callbacks.h"

typedef struct {
    char name[64];
    void *lib;
    Comp c;
    Comp (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    int (*setup)(Comp, int, double, double, int, double);
    int (*enter)(Comp);
    int (*exit_init)(Comp);
    int (*get_real)(Comp, const unsigned *, size_t, double *);
    int (*get_integer)(Comp, const unsigned *, size_t, int *);
    int (*get_boolean)(Comp, const unsigned *, size_t, int *);
    int (*set_real)(Comp, const unsigned *, size_t, const double *);
    int (*set_integer)(Comp, const unsigned *, size_t, const int *);
    int (*set_boolean)(Comp, const unsigned *, size_t, const int *);
    int (*do_step)(Comp, double, double, int);
    int (*terminate)(Comp);
    void (*free_instance)(Comp);
} Instance;

typedef struct { int inst; char type; unsigned vr; } Ref;

#define MAX 64
static Instance inst[MAX];
static int n_inst = 0;
static Ref rec[4 * MAX], src[4 * MAX], dst[4 * MAX];
static int n_rec = 0, n_con = 0;

static void logger(void *env, const char *name, int status, const char *category,
                   const char *message, ...) {
    char text[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    for (char *p = text; *p; ++p)
        if (*p == '\n') *p = ' ';
    printf("log\t%s\t%d\t%s\n", name ? name : "?", status, text);
    (void)env;
    (void)category;
}

static int find(const char *name) {
    for (int i = 0; i < n_inst; ++i)
        if (!strcmp(inst[i].name, name)) return i;
    fprintf(stderr, "unknown instance %s\n", name);
    exit(1);
}

static double read_value(const Ref *r) {
    Instance *k = &inst[r->inst];
    int iv = 0, st;
    double dv = 0;
    if (r->type == 'R') st = k->get_real(k->c, &r->vr, 1, &dv);
    else if (r->type == 'I') { st = k->get_integer(k->c, &r->vr, 1, &iv); dv = iv; }
    else { st = k->get_boolean(k->c, &r->vr, 1, &iv); dv = iv; }
    if (st > 1) { printf("failed\tget\t%s\t%d\n", k->name, st); exit(2); }
    return dv;
}

#define BIND(field, symbol)                                                   \
    do {                                                                      \
        *(void **)(&k->field) = dlsym(k->lib, symbol);                        \
        if (!k->field) { printf("missing\t%s\n", symbol); exit(1); }          \
    } while (0)

int main(int argc, char **argv) {
    if (argc != 2) { fprintf(stderr, "usage: fmi2_host PLAN\n"); return 1; }
    FILE *f = fopen(argv[1], "r");
    if (!f) { perror(argv[1]); return 1; }
    static Callbacks cb = { logger, calloc, free, NULL, NULL };
    char line[8192];
    double h = 0;
    long steps = 0;
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\n")] = 0;
        char *tok[8] = {0};
        int nt = 0;
        for (char *p = strtok(line, "\t"); p && nt < 8; p = strtok(NULL, "\t")) tok[nt++] = p;
        if (!nt) continue;
        if (!strcmp(tok[0], "instance") && nt == 5) {
            Instance *k = &inst[n_inst++];
            snprintf(k->name, sizeof k->name, "%s", tok[1]);
            k->lib = dlopen(tok[2], RTLD_NOW | RTLD_LOCAL);
            if (!k->lib) { printf("dlopen\t%s\t%s\n", tok[2], dlerror()); return 2; }
            BIND(instantiate, "fmi2Instantiate");
            BIND(setup, "fmi2SetupExperiment");
            BIND(enter, "fmi2EnterInitializationMode");
            BIND(exit_init, "fmi2ExitInitializationMode");
            BIND(get_real, "fmi2GetReal");
            BIND(get_integer, "fmi2GetInteger");
            BIND(get_boolean, "fmi2GetBoolean");
            BIND(set_real, "fmi2SetReal");
            BIND(set_integer, "fmi2SetInteger");
            BIND(set_boolean, "fmi2SetBoolean");
            BIND(do_step, "fmi2DoStep");
            BIND(terminate, "fmi2Terminate");
            BIND(free_instance, "fmi2FreeInstance");
            k->c = k->instantiate(k->name, 1, tok[3], tok[4], &cb, 0, 0);
            if (!k->c) { printf("failed\tfmi2Instantiate\t%s\t-1\n", k->name); return 2; }
            if (k->setup(k->c, 0, 0.0, 0.0, 0, 0.0) > 1 || k->enter(k->c) > 1) {
                printf("failed\tinitialization\t%s\t3\n", k->name);
                return 2;
            }
        } else if (!strcmp(tok[0], "set") && nt == 5) {
            Instance *k = &inst[find(tok[1])];
            unsigned vr = (unsigned)strtoul(tok[3], NULL, 10);
            int st;
            if (tok[2][0] == 'R') { double v = strtod(tok[4], NULL); st = k->set_real(k->c, &vr, 1, &v); }
            else { int v = atoi(tok[4]); st = tok[2][0] == 'I' ? k->set_integer(k->c, &vr, 1, &v)
                                                               : k->set_boolean(k->c, &vr, 1, &v); }
            if (st > 1) { printf("failed\tset\t%s\t%d\n", k->name, st); return 2; }
        } else if (!strcmp(tok[0], "connect") && nt == 6) {
            src[n_con] = (Ref){ find(tok[1]), tok[2][0], (unsigned)strtoul(tok[3], NULL, 10) };
            dst[n_con] = (Ref){ find(tok[4]), 'R', (unsigned)strtoul(tok[5], NULL, 10) };
            ++n_con;
        } else if (!strcmp(tok[0], "record") && nt == 4) {
            rec[n_rec++] = (Ref){ find(tok[1]), tok[2][0], (unsigned)strtoul(tok[3], NULL, 10) };
        } else if (!strcmp(tok[0], "run") && nt == 3) {
            h = strtod(tok[1], NULL);
            steps = atol(tok[2]);
        } else {
            fprintf(stderr, "bad plan line: %s\n", tok[0]);
            return 1;
        }
    }
    fclose(f);
    for (int j = 0; j < n_con; ++j) {       /* Initialization Mode: in the plan's order */
        double v = read_value(&src[j]);
        Instance *k = &inst[dst[j].inst];
        if (k->set_real(k->c, &dst[j].vr, 1, &v) > 1) {
            printf("failed\tfmi2SetReal\t%s\t3\n", k->name);
            return 2;
        }
    }
    for (int i = 0; i < n_inst; ++i)
        if (inst[i].exit_init(inst[i].c) > 1) {
            printf("failed\tfmi2ExitInitializationMode\t%s\t3\n", inst[i].name);
            return 2;
        }
    static double values[4 * MAX];
    for (long n = 0;; ++n) {
        printf("row");
        for (int r = 0; r < n_rec; ++r) printf("\t%.17g", read_value(&rec[r]));
        printf("\n");
        if (n == steps) break;
        for (int j = 0; j < n_con; ++j) values[j] = read_value(&src[j]);
        for (int j = 0; j < n_con; ++j) {
            Instance *k = &inst[dst[j].inst];
            if (k->set_real(k->c, &dst[j].vr, 1, &values[j]) > 1) {
                printf("failed\tfmi2SetReal\t%s\t3\n", k->name);
                return 2;
            }
        }
        for (int i = 0; i < n_inst; ++i) {
            int st = inst[i].do_step(inst[i].c, n * h, h, 1);
            if (st > 1) { printf("failed\tfmi2DoStep\t%s\t%d\n", inst[i].name, st); return 2; }
        }
    }
    for (int i = 0; i < n_inst; ++i) {
        inst[i].terminate(inst[i].c);
        inst[i].free_instance(inst[i].c);
    }
    return 0;
}
