/* Finding and starting the Python runtime of an FMU binary (see python_runtime.h).
 *
 * Where the Python comes from, first match wins:
 *   1. the host process already has the Python C API (a Python host): use it;
 *   2. the environment variable RENDEZVOUS_FMU_PYTHON_LIBRARY (a libpython path); when
 *      it is set, it is the only candidate (the user chose; no silent fallback);
 *   3. python_library in resources/rendezvous_runtime.cfg (recorded at build time,
 *      editable by the user);
 *   4. libpython3.X.so.1.0 by the dynamic linker's search, X the build-time minor
 *      version first, then 13 down to 10.
 * A library from 2-4 is opened with RTLD_NOW | RTLD_GLOBAL: the interpreter's
 * extension modules (math, _json, ...) resolve their Python symbols in the global
 * scope.
 */
#define _GNU_SOURCE
#include "python_runtime.h"

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

PythonApi py;

static pthread_mutex_t start_lock = PTHREAD_MUTEX_INITIALIZER;
static int api_ready = 0;

static void copy_str(char *dst, size_t len, const char *src) {
    snprintf(dst, len, "%s", src);
}

static void strip(char *s) {
    size_t n = strlen(s);
    while (n && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' ' || s[n - 1] == '\t'))
        s[--n] = 0;
}

int rt_read_config(const char *resources, RuntimeConfig *cfg, char *err, size_t errlen) {
    char path[4200];
    char line[1400];
    memset(cfg, 0, sizeof *cfg);
    snprintf(path, sizeof path, "%s/rendezvous_runtime.cfg", resources);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "cannot open %s: the FMU's resources folder is incomplete "
                 "(rebuild the FMU with 'rendezvous build')", path);
        return -1;
    }
    while (fgets(line, sizeof line, f)) {
        strip(line);
        if (!line[0] || line[0] == '#') continue;
        char *eq = strchr(line, '=');
        if (!eq) continue;
        *eq = 0;
        const char *key = line, *val = eq + 1;
        if (!strcmp(key, "guid")) copy_str(cfg->guid, sizeof cfg->guid, val);
        else if (!strcmp(key, "module")) copy_str(cfg->module, sizeof cfg->module, val);
        else if (!strcmp(key, "python_library"))
            copy_str(cfg->python_library, sizeof cfg->python_library, val);
        else if (!strcmp(key, "python_home"))
            copy_str(cfg->python_home, sizeof cfg->python_home, val);
        else if (!strcmp(key, "python_executable"))
            copy_str(cfg->python_executable, sizeof cfg->python_executable, val);
        else if (!strcmp(key, "python_version"))
            copy_str(cfg->python_version, sizeof cfg->python_version, val);
        else if (!strcmp(key, "site") && cfg->n_sites < RT_MAX_SITES)
            copy_str(cfg->sites[cfg->n_sites++], sizeof cfg->sites[0], val);
    }
    fclose(f);
    if (!cfg->module[0] || !cfg->guid[0]) {
        snprintf(err, errlen, "%s names no module or guid (rebuild the FMU)", path);
        return -1;
    }
    return 0;
}

/* Take every function of the table from `handle`; 0 on success. */
static int resolve(void *handle, char *missing, size_t len) {
#define NEED(name)                                                        \
    do {                                                                  \
        *(void **)(&py.name) = dlsym(handle, #name);                      \
        if (!py.name) { copy_str(missing, len, #name); return -1; }       \
    } while (0)
    NEED(Py_IsInitialized);
    NEED(Py_InitializeEx);
    NEED(PyEval_SaveThread);
    NEED(PyGILState_Ensure);
    NEED(PyGILState_Release);
    NEED(Py_IncRef);
    NEED(Py_DecRef);
    NEED(PyImport_ImportModule);
    NEED(PyObject_GetAttrString);
    NEED(PyObject_CallFunctionObjArgs);
    NEED(PyObject_Str);
    NEED(PyObject_IsTrue);
    NEED(PyLong_FromLong);
    NEED(PyLong_FromUnsignedLong);
    NEED(PyLong_AsLong);
    NEED(PyLong_FromLongLong);
    NEED(PyLong_AsLongLong);
    NEED(PyLong_FromUnsignedLongLong);
    NEED(PyLong_AsUnsignedLongLong);
    NEED(PyFloat_FromDouble);
    NEED(PyFloat_AsDouble);
    NEED(PyBool_FromLong);
    NEED(PyList_New);
    NEED(PyList_Size);
    NEED(PyList_GetItem);
    NEED(PyList_SetItem);
    NEED(PyList_SetSlice);
    NEED(PyTuple_GetItem);
    NEED(PyTuple_Size);
    NEED(PyDict_New);
    NEED(PyDict_SetItem);
    NEED(PyDict_GetItemString);
    NEED(PyUnicode_FromString);
    NEED(PyUnicode_AsUTF8);
    NEED(PyBytes_FromStringAndSize);
    NEED(PyBytes_AsStringAndSize);
    NEED(PyErr_Occurred);
    NEED(PyErr_Fetch);
    NEED(PyErr_Clear);
    NEED(Py_DecodeLocale);
#undef NEED
    *(void **)(&py.Py_SetPythonHome) = dlsym(handle, "Py_SetPythonHome");
    *(void **)(&py.Py_SetProgramName) = dlsym(handle, "Py_SetProgramName");
    py.none = (PyObj *)dlsym(handle, "_Py_NoneStruct");
    if (!py.none) { copy_str(missing, len, "_Py_NoneStruct"); return -1; }
    return 0;
}

static void *open_library(const RuntimeConfig *cfg, char *tried, size_t len, int *is_build_lib) {
    const char *candidates[8];
    char names[6][64];
    int n = 0;
    const char *env = getenv("RENDEZVOUS_FMU_PYTHON_LIBRARY");
    if (env && *env) {
        candidates[n++] = env;   /* the user's explicit choice: that one or none */
    } else {
        if (cfg->python_library[0]) candidates[n++] = cfg->python_library;
        int k = 0;
        if (cfg->python_version[0])
            snprintf(names[k++], sizeof names[0], "libpython%s.so.1.0", cfg->python_version);
        for (int minor = 13; minor >= 10; --minor)
            snprintf(names[k++], sizeof names[0], "libpython3.%d.so.1.0", minor);
        for (int i = 0; i < k; ++i) candidates[n++] = names[i];
    }

    size_t used = 0;
    tried[0] = 0;
    for (int i = 0; i < n; ++i) {
        void *h = dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL);
        if (h) {
            *is_build_lib = (candidates[i] == cfg->python_library);
            return h;
        }
        const char *why = dlerror();
        int w = snprintf(tried + used, len - used, "%s  %s (%s)", used ? "\n" : "",
                         candidates[i], why ? why : "not found");
        if (w > 0 && (size_t)w < len - used) used += (size_t)w;
    }
    return NULL;
}

int rt_start_python(const RuntimeConfig *cfg, int *own, char *err, size_t errlen) {
    char missing[128] = "";
    *own = 0;
    pthread_mutex_lock(&start_lock);
    if (api_ready) {
        pthread_mutex_unlock(&start_lock);
        return 0;
    }
    int from_host = dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL &&
                    dlsym(RTLD_DEFAULT, "PyGILState_Ensure") != NULL;
    void *handle = RTLD_DEFAULT;
    int is_build_lib = 0;
    if (!from_host) {
        char tried[3000];
        handle = open_library(cfg, tried, sizeof tried, &is_build_lib);
        if (!handle) {
            snprintf(err, errlen,
                     "no usable Python runtime: this FMU runs Python %s code and the host "
                     "process has no Python. Looked for:\n%s\nPoint the FMU at a shared "
                     "libpython (CPython >= 3.10 built with --enable-shared; the FMU's "
                     "Python packages must be importable by it) with the environment "
                     "variable RENDEZVOUS_FMU_PYTHON_LIBRARY=/path/to/libpython3.X.so.1.0, "
                     "or edit python_library in the FMU's resources/rendezvous_runtime.cfg",
                     cfg->python_version[0] ? cfg->python_version : "3", tried);
            pthread_mutex_unlock(&start_lock);
            return -1;
        }
    }
    if (resolve(handle, missing, sizeof missing) != 0) {
        snprintf(err, errlen, "the Python runtime lacks the C API function %s "
                 "(CPython >= 3.10 is needed)", missing);
        pthread_mutex_unlock(&start_lock);
        return -1;
    }
    if (!py.Py_IsInitialized()) {
        /* A host without Python: start the interpreter, without signal handlers
         * (the host owns its signals), and release the GIL for PyGILState_Ensure.
         * It is never finalized: the process exit ends it. */
        if (is_build_lib && cfg->python_executable[0] && py.Py_SetProgramName) {
            /* As if started as the building Python: a venv's python makes the
             * interpreter find the venv (pyvenv.cfg), its sys.prefix and packages. */
            void *exe = py.Py_DecodeLocale(cfg->python_executable, NULL); /* kept for life */
            if (exe) py.Py_SetProgramName(exe);
        } else if (is_build_lib && cfg->python_home[0] && py.Py_SetPythonHome) {
            void *home = py.Py_DecodeLocale(cfg->python_home, NULL); /* kept for life */
            if (home) py.Py_SetPythonHome(home);
        }
        py.Py_InitializeEx(0);
        if (!py.Py_IsInitialized()) {
            snprintf(err, errlen, "the Python interpreter did not start");
            pthread_mutex_unlock(&start_lock);
            return -1;
        }
        py.PyEval_SaveThread();
        *own = 1;
    }
    api_ready = 1;
    pthread_mutex_unlock(&start_lock);
    return 0;
}

void rt_pin_library(const void *address) {
    static int pinned = 0;
    Dl_info info;
    if (pinned || !dladdr(address, &info) || !info.dli_fname) return;
    if (dlopen(info.dli_fname, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE)) pinned = 1;
}

void rt_exception_text(char *buf, size_t len) {
    PyObj *type = NULL, *value = NULL, *tb = NULL;
    buf[0] = 0;
    if (!py.PyErr_Occurred()) return;
    py.PyErr_Fetch(&type, &value, &tb);
    const char *tname = "exception";
    PyObj *name = type ? py.PyObject_GetAttrString(type, "__name__") : NULL;
    if (name) tname = py.PyUnicode_AsUTF8(name);
    if (!tname) tname = "exception";
    PyObj *text = value ? py.PyObject_Str(value) : NULL;
    const char *msg = text ? py.PyUnicode_AsUTF8(text) : NULL;
    snprintf(buf, len, "%s: %s", tname, msg ? msg : "");
    py.PyErr_Clear();
    py.Py_DecRef(text);
    py.Py_DecRef(name);
    py.Py_DecRef(type);
    py.Py_DecRef(value);
    py.Py_DecRef(tb);
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

int rt_resources_path(const char *uri, char *out, size_t len) {
    if (!uri || !*uri) return -1;
    const char *p = uri;
    if (!strncmp(p, "file:", 5)) {
        p += 5;
        if (!strncmp(p, "///", 3)) p += 2;                 /* file:///x -> /x */
        else if (!strncmp(p, "//localhost/", 12)) p += 11; /* file://localhost/x */
        else if (!strncmp(p, "//", 2)) return -1;          /* another host */
    }
    size_t o = 0;
    for (; *p && o + 1 < len; ++p) {
        if (*p == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            out[o++] = (char)(hexval(p[1]) * 16 + hexval(p[2]));
            p += 2;
        } else {
            out[o++] = *p;
        }
    }
    if (*p) return -1;
    while (o > 1 && out[o - 1] == '/') --o;
    out[o] = 0;
    return 0;
}
