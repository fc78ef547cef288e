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
 * A library from 2-4 is first opened privately and its version checked (one older
 * than 3.RT_MIN_MINOR ends the search with that message), then opened with RTLD_NOW |
 * RTLD_GLOBAL: the interpreter's extension modules (math, _json, ...) resolve their
 * Python symbols in the global scope.  Its interpreter is started with an isolated
 * configuration (start_isolated): the host's environment cannot change it, and a
 * start that fails is a message, never Py_FatalError.
 *
 * The Windows build (mingw-w64, win64) is the same code over the Windows loader
 * (LoadLibraryExW with the library's own folder searched first for its
 * dependencies, GetProcAddress; every path UTF-8 inside, wide characters at the
 * system's calls).  There, the names of step 4 are python3X.dll, a Python host is
 * one that has a python3X.dll loaded, the runtime keys of the configuration are
 * the ones prefixed "win64." (the others are the Linux binary's), and a
 * self-contained FMU's interpreter takes its module paths from the python3X._pth
 * file beside its DLL (CPython's embeddable layout).
 */
#define _GNU_SOURCE
#include "python_runtime.h"
#include "python_config_layout.h"

#include <ctype.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define RT_PLATFORM_KEYS "win64."       /* this binary's keys in the configuration */
#define RT_LIBRARY_NAME "python3%d.dll"
#else
#include <dlfcn.h>
#include <unistd.h>
#define RT_LIBRARY_NAME "libpython3.%d.so.1.0"
#endif

#define RT_STR_(x) #x
#define RT_STR(x) RT_STR_(x)

PythonApi py;

static pthread_mutex_t start_lock = PTHREAD_MUTEX_INITIALIZER;
static int api_ready = 0;

static void copy_str(char *dst, size_t len, const char *src) {
    snprintf(dst, len, "%s", src);
}

/* ------------------------------------------------------------------ the loader */
#ifdef _WIN32
/* `path` (UTF-8) as a wide-character string with backslashes; 0, or -1 if too long. */
static int to_wide(const char *path, wchar_t *out, int len) {
    if (!MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, out, len)) return -1;
    for (wchar_t *c = out; *c; ++c)
        if (*c == L'/') *c = L'\\';
    return 0;
}

static char last_error[512];

static void strip_end(char *s) {
    size_t n = strlen(s);
    while (n && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' ' || s[n - 1] == '\t' ||
                 s[n - 1] == '.'))
        s[--n] = 0;
}

static void remember_error(void) {
    DWORD code = GetLastError();
    int n = snprintf(last_error, sizeof last_error, "Windows error %lu: ", (unsigned long)code);
    if (n < 0) n = 0;
    if (!FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code,
                        0, last_error + n, (DWORD)(sizeof last_error - (size_t)n), NULL))
        last_error[n] = 0;
    strip_end(last_error);
}

/* A library by path (its own folder searched first for what it needs) or by name
 * (the system's search).  `global` has no meaning on Windows: every loaded DLL's
 * exports are there for whoever asks for them. */
static void *lib_open(const char *path, int global) {
    (void)global;
    wchar_t wide[1100];
    if (to_wide(path, wide, sizeof wide / sizeof wide[0]) != 0) {
        snprintf(last_error, sizeof last_error, "the path is not UTF-8 or is too long");
        return NULL;
    }
    int has_folder = strchr(path, '/') || strchr(path, '\\');
    HMODULE h = LoadLibraryExW(wide, NULL, has_folder ? LOAD_WITH_ALTERED_SEARCH_PATH : 0);
    if (!h) remember_error();
    return (void *)h;
}

static void *lib_symbol(void *handle, const char *name) {
    return (void *)GetProcAddress((HMODULE)handle, name);
}

static void lib_close(void *handle) { FreeLibrary((HMODULE)handle); }

static const char *lib_error(void) { return last_error; }

static FILE *open_text(const char *path) {
    wchar_t wide[4200];
    return to_wide(path, wide, sizeof wide / sizeof wide[0]) == 0 ? _wfopen(wide, L"r") : NULL;
}

/* The Python of the host process: 1 with its handle in *handle when a python3X.dll
 * is loaded already, else 0. */
static int host_python(void **handle) {
    for (int m = 13; m >= RT_MIN_MINOR; --m) {
        wchar_t name[32];
        swprintf(name, sizeof name / sizeof name[0], L"python3%d.dll", m);
        HMODULE h = GetModuleHandleW(name);
        if (h && GetProcAddress(h, "Py_IsInitialized")) {
            *handle = (void *)h;
            return 1;
        }
    }
    return 0;
}

static int is_absolute(const char *path) {
    return path[0] == '/' || path[0] == '\\' || (isalpha((unsigned char)path[0]) && path[1] == ':');
}
#else
static void *lib_open(const char *path, int global) {
    return dlopen(path, RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL));
}

static void *lib_symbol(void *handle, const char *name) { return dlsym(handle, name); }

static void lib_close(void *handle) { dlclose(handle); }

static const char *lib_error(void) { return dlerror(); }

static FILE *open_text(const char *path) { return fopen(path, "r"); }

/* The Python of the host process (its C API in the global scope): 1 with the
 * handle to take it from (RTLD_DEFAULT) in *handle, else 0. */
static int host_python(void **handle) {
    *handle = RTLD_DEFAULT;
    return dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL &&
           dlsym(RTLD_DEFAULT, "PyGILState_Ensure") != NULL;
}

static int is_absolute(const char *path) { return path[0] == '/'; }
#endif

static void strip(char *s) {
    size_t n = strlen(s);
    while (n && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' ' || s[n - 1] == '\t'))
        s[--n] = 0;
}

/* A path of the configuration: an absolute one as it is, a relative one inside the
 * FMU's resources folder. */
static void in_resources(char *dst, size_t len, const char *resources, const char *path) {
    if (is_absolute(path) || !path[0]) copy_str(dst, len, path);
    else snprintf(dst, len, "%s/%s", resources, path);
}

int rt_read_config(const char *resources, RuntimeConfig *cfg, char *err, size_t errlen) {
    char path[4200];
    char line[1400];
    memset(cfg, 0, sizeof *cfg);
    snprintf(path, sizeof path, "%s/rendezvous_runtime.cfg", resources);
    FILE *f = open_text(path);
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
        int mine = 1;   /* a runtime key of this platform's binary */
#ifdef RT_PLATFORM_KEYS
        mine = !strncmp(key, RT_PLATFORM_KEYS, strlen(RT_PLATFORM_KEYS));
        if (mine) key += strlen(RT_PLATFORM_KEYS);
#endif
        if (!strcmp(key, "guid")) copy_str(cfg->guid, sizeof cfg->guid, val);
        else if (!strcmp(key, "self_contained")) cfg->self_contained = !strcmp(val, "1");
        else if (!strcmp(key, "module")) copy_str(cfg->module, sizeof cfg->module, val);
        else if (!mine) continue;
        else if (!strcmp(key, "python_library"))
            in_resources(cfg->python_library, sizeof cfg->python_library, resources, val);
        else if (!strcmp(key, "python_executable"))
            copy_str(cfg->python_executable, sizeof cfg->python_executable, val);
        else if (!strcmp(key, "python_version"))
            copy_str(cfg->python_version, sizeof cfg->python_version, val);
        else if (!strcmp(key, "preload") && cfg->n_preload < 4)
            in_resources(cfg->preload[cfg->n_preload++], sizeof cfg->preload[0], resources, val);
        else if (!strcmp(key, "site") && cfg->n_sites < RT_MAX_SITES)
            in_resources(cfg->sites[cfg->n_sites++], sizeof cfg->sites[0], resources, val);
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
        *(void **)(&py.name) = lib_symbol(handle, #name);                 \
        if (!py.name) { copy_str(missing, len, #name); return -1; }       \
    } while (0)
    NEED(Py_IsInitialized);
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
#undef NEED
    py.none = (PyObj *)lib_symbol(handle, "_Py_NoneStruct");
    if (!py.none) { copy_str(missing, len, "_Py_NoneStruct"); return -1; }
    return 0;
}

/* CPython's version from the library `handle` (Py_GetVersion, "3.11.7 (main, ...)"):
 * 0 with *major, *minor and the version's text, else -1 (not a libpython). */
static int library_version(void *handle, int *major, int *minor, char *text, size_t len) {
    const char *(*get_version)(void);
    *(void **)(&get_version) = lib_symbol(handle, "Py_GetVersion");
    if (!get_version) return -1;
    const char *v = get_version();
    if (!v || sscanf(v, "%d.%d", major, minor) != 2) return -1;
    size_t n = strcspn(v, " ");
    snprintf(text, len, "%.*s", (int)(n < 40 ? n : 40), v);
    return 0;
}

/* Open the first usable libpython of the candidates (see the top of this file) with
 * RTLD_NOW | RTLD_GLOBAL; NULL with the reason in err.  Each candidate is first
 * opened privately and its version read: one older than 3.RT_MIN_MINOR is refused
 * before anything of it runs. */
static void *open_library(const RuntimeConfig *cfg, int *is_build_lib, int *minor,
                          char *version, size_t vlen, char *err, size_t errlen) {
    const char *candidates[8];
    char names[6][64];
    char tried[3000];
    int n = 0;
    const char *env = getenv("RENDEZVOUS_FMU_PYTHON_LIBRARY");
    if (cfg->self_contained) {
        candidates[n++] = cfg->python_library;   /* the FMU's own runtime, nothing else */
        /* the libraries its extension modules need, loaded first: they then find
         * them by name, wherever the FMU is unpacked (kept loaded for good) */
        for (int i = 0; i < cfg->n_preload; ++i)
            if (!lib_open(cfg->preload[i], 0)) {
                const char *why = lib_error();
                snprintf(err, errlen, "the FMU's own library %s cannot be loaded (%s): "
                         "unpack the FMU again", cfg->preload[i], why ? why : "not found");
                return NULL;
            }
    } else if (env && *env) {
        candidates[n++] = env;   /* the user's explicit choice: that one or none */
    } else {
        if (cfg->python_library[0]) candidates[n++] = cfg->python_library;
        int k = 0;
        if (cfg->python_version[0])
            snprintf(names[k++], sizeof names[0], RT_LIBRARY_NAME,
                     atoi(strchr(cfg->python_version, '.') ? strchr(cfg->python_version, '.') + 1
                                                          : cfg->python_version));
        for (int m = 13; m >= RT_MIN_MINOR; --m)
            snprintf(names[k++], sizeof names[0], RT_LIBRARY_NAME, m);
        for (int i = 0; i < k; ++i) candidates[n++] = names[i];
    }
    const char *built = cfg->python_version[0] ? cfg->python_version : "3";
    const char *how = "Point the FMU at a shared libpython (CPython >= 3." RT_STR(RT_MIN_MINOR)
                      " built with --enable-shared; the FMU's Python packages must be "
                      "importable by it) with the environment variable "
                      "RENDEZVOUS_FMU_PYTHON_LIBRARY=/path/to/libpython3.X.so.1.0, or edit "
                      "python_library in the FMU's resources/rendezvous_runtime.cfg";

    size_t used = 0;
    tried[0] = 0;
    for (int i = 0; i < n; ++i) {
        void *probe = lib_open(candidates[i], 0);
        const char *why = probe ? NULL : lib_error();
        int major = 0;
        if (probe && library_version(probe, &major, minor, version, vlen) != 0) {
            lib_close(probe);
            probe = NULL;
            why = "not a libpython: it has no Py_GetVersion";
        }
        if (probe && (major != 3 || *minor < RT_MIN_MINOR)) {
            snprintf(err, errlen,
                     "%s is Python %s, and this FMU needs CPython 3.%d or newer (it was "
                     "built with %s). %s", candidates[i], version, RT_MIN_MINOR, built, how);
            lib_close(probe);
            return NULL;
        }
        if (probe) {
            void *h = lib_open(candidates[i], 1);   /* now global */
            lib_close(probe);
            if (h) {
                *is_build_lib = (candidates[i] == cfg->python_library);
                return h;
            }
            why = lib_error();
        }
        int w = snprintf(tried + used, sizeof tried - used, "%s  %s (%s)", used ? "\n" : "",
                         candidates[i], why ? why : "not found");
        if (w > 0 && (size_t)w < sizeof tried - used) used += (size_t)w;
    }
    if (cfg->self_contained)
        snprintf(err, errlen,
                 "this self-contained FMU's own Python runtime cannot be loaded:\n%s\n"
#ifdef _WIN32
                 "The machine must be 64-bit Windows 10 or newer (or Windows 7/8.1 with the "
                 "Universal C Runtime update), and the FMU must be unpacked whole", tried);
#else
                 "The machine must be x86-64 Linux with a GNU C library at least as new as "
                 "the one the FMU was built against (the loader's reason above names what "
                 "is missing), and the FMU must be unpacked whole", tried);
#endif
    else
        snprintf(err, errlen,
                 "no usable Python runtime: this FMU runs Python %s code and the host "
                 "process has no Python. Looked for:\n%s\n%s", built, tried, how);
    return NULL;
}

#ifndef _WIN32
/* The installation the library `handle` belongs to: the nearest folder above the
 * library's real path that holds lib/python3.<minor>/os.py (or the zipped
 * lib/python3<minor>.zip); 0 with it in home, else -1. */
static int library_home(void *handle, int minor, char *home, size_t len) {
    Dl_info info;
    void *sym = dlsym(handle, "Py_GetVersion");
    char real[PATH_MAX];
    if (!sym || !dladdr(sym, &info) || !info.dli_fname || !realpath(info.dli_fname, real))
        return -1;
    char probe[PATH_MAX + 64];
    for (char *slash = strrchr(real, '/'); slash; slash = strrchr(real, '/')) {
        *slash = 0;
        const char *dir = real[0] ? real : "";
        snprintf(probe, sizeof probe, "%s/lib/python3.%d/os.py", dir, minor);
        int found = access(probe, R_OK) == 0;
        if (!found) {
            snprintf(probe, sizeof probe, "%s/lib/python3%d.zip", dir, minor);
            found = access(probe, R_OK) == 0;
        }
        if (found) {
            snprintf(home, len, "%s", real[0] ? real : "/");
            return 0;
        }
    }
    return -1;
}
#endif

/* The initialization API of the library `handle`. */
typedef struct {
    void (*pre_init_isolated)(RtPyPreConfig *);
    RtPyStatus (*pre_initialize)(const RtPyPreConfig *);
    void (*init_isolated)(void *);
    RtPyStatus (*set_bytes_string)(void *, void *, const char *);
    RtPyStatus (*initialize_from_config)(void *);
    void (*clear)(void *);
    int (*is_exception)(RtPyStatus);
} InitApi;

static int resolve_init(void *handle, InitApi *api, char *missing, size_t len) {
#define NEED_INIT(field, name)                                            \
    do {                                                                  \
        *(void **)(&api->field) = lib_symbol(handle, name);               \
        if (!api->field) { copy_str(missing, len, name); return -1; }     \
    } while (0)
    NEED_INIT(pre_init_isolated, "PyPreConfig_InitIsolatedConfig");
    NEED_INIT(pre_initialize, "Py_PreInitialize");
    NEED_INIT(init_isolated, "PyConfig_InitIsolatedConfig");
    NEED_INIT(set_bytes_string, "PyConfig_SetBytesString");
    NEED_INIT(initialize_from_config, "Py_InitializeFromConfig");
    NEED_INIT(clear, "PyConfig_Clear");
    NEED_INIT(is_exception, "PyStatus_Exception");
#undef NEED_INIT
    return 0;
}

static void status_text(RtPyStatus st, char *out, size_t len) {
    snprintf(out, len, "%s%s%s", st.func ? st.func : "", st.func ? ": " : "",
             st.err_msg ? st.err_msg : (st._type == 2 ? "the interpreter asked to exit"
                                                      : "unknown error"));
}

/* Start the interpreter of `handle` (CPython 3.<minor>) with an isolated configuration:
 * no environment variable, user site folder or current directory of the host's counts,
 * the file-system encoding is UTF-8 whatever the locale, the locale is left alone, no
 * signal handler is installed.  The interpreter is the installation's the library
 * belongs to; the library the FMU was built with starts as that build's executable
 * (a venv's python: the venv's packages).  0, or -1 with the reason in err. */
static int start_isolated(void *handle, int minor, const char *version, const char *program,
                          const char *own_home, char *err, size_t errlen) {
    const RtConfigLayout *layout = NULL;
    for (size_t i = 0; i < sizeof RT_CONFIG_LAYOUTS / sizeof RT_CONFIG_LAYOUTS[0]; ++i)
        if (RT_CONFIG_LAYOUTS[i].minor == minor) layout = &RT_CONFIG_LAYOUTS[i];
    if (!layout) {
        snprintf(err, errlen,
                 "this FMU's binary can start CPython 3.%d to 3.%d in a host without Python, "
                 "and the library found is Python %s: point RENDEZVOUS_FMU_PYTHON_LIBRARY "
                 "or python_library in the FMU's resources/rendezvous_runtime.cfg at one of "
                 "those, or run the FMU in a Python host", RT_CONFIG_LAYOUTS[0].minor,
                 RT_CONFIG_LAYOUTS[sizeof RT_CONFIG_LAYOUTS / sizeof RT_CONFIG_LAYOUTS[0] - 1].minor,
                 version);
        return -1;
    }
    InitApi api;
    char missing[128] = "", why[1024];
    if (resolve_init(handle, &api, missing, sizeof missing) != 0) {
        snprintf(err, errlen, "the Python runtime (Python %s) lacks %s", version, missing);
        return -1;
    }
    RtPyPreConfig pre;
    memset(&pre, 0, sizeof pre);
    api.pre_init_isolated(&pre);
    if (pre.isolated != 1 || pre.use_environment != 0) {
        snprintf(err, errlen, "the Python runtime (Python %s) has a start-up structure "
                 "this FMU's binary does not know", version);
        return -1;
    }
    pre.utf8_mode = 1;
    RtPyStatus st = api.pre_initialize(&pre);
    if (api.is_exception(st)) goto failed;

    _Alignas(16) unsigned char config[RT_CONFIG_ROOM];
    memset(config, 0, sizeof config);
    api.init_isolated(config);
#ifdef _WIN32
    /* the module paths: CPython's own search from its DLL's folder (the python3X._pth
     * file there, in a self-contained FMU) */
    (void)own_home;
    (void)program;
#else
    char home[PATH_MAX];
    if (own_home)
        st = api.set_bytes_string(config, config + layout->home, own_home);
    else if (program && program[0] && access(program, X_OK) == 0)
        st = api.set_bytes_string(config, config + layout->program_name, program);
    else if (library_home(handle, minor, home, sizeof home) == 0)
        st = api.set_bytes_string(config, config + layout->home, home);
#endif
    if (!api.is_exception(st)) st = api.initialize_from_config(config);
    api.clear(config);
    if (!api.is_exception(st)) return 0;
failed:
    status_text(st, why, sizeof why);
    snprintf(err, errlen,
             "the Python interpreter (Python %s) did not start: %s. Its installation "
             "(standard library) must be complete: point RENDEZVOUS_FMU_PYTHON_LIBRARY or "
             "python_library in the FMU's resources/rendezvous_runtime.cfg at the "
             "libpython of a complete CPython 3.%d or newer", version, why, RT_MIN_MINOR);
    return -1;
}

int rt_start_python(const RuntimeConfig *cfg, int *own, char *err, size_t errlen) {
    static char start_failed[4096];   /* a start that failed: the same answer for good */
    char missing[128] = "";
    *own = 0;
    pthread_mutex_lock(&start_lock);
    if (api_ready) {
        pthread_mutex_unlock(&start_lock);
        return 0;
    }
    if (start_failed[0]) {
        copy_str(err, errlen, start_failed);
        pthread_mutex_unlock(&start_lock);
        return -1;
    }
    void *handle = NULL;
    int from_host = host_python(&handle);
    int is_build_lib = 0, minor = 0;
    char version[48] = "";
    if (!from_host) {
        handle = open_library(cfg, &is_build_lib, &minor, version, sizeof version, err, errlen);
        if (!handle) {
            pthread_mutex_unlock(&start_lock);
            return -1;
        }
    }
    if (resolve(handle, missing, sizeof missing) != 0) {
        snprintf(err, errlen, "the Python runtime lacks the C API function %s "
                 "(CPython >= 3.%d is needed)", missing, RT_MIN_MINOR);
        pthread_mutex_unlock(&start_lock);
        return -1;
    }
    if (!py.Py_IsInitialized()) {
        /* A host without Python: start the interpreter and release the GIL for
         * PyGILState_Ensure.  It is never finalized: the process exit ends it. */
        char own_home[sizeof cfg->python_library];
        if (cfg->self_contained) {   /* resources/python/lib/libpython... -> resources/python */
            copy_str(own_home, sizeof own_home, cfg->python_library);
            for (int up = 0; up < 2; ++up) {
                char *slash = strrchr(own_home, '/');
                if (slash) *slash = 0;
            }
        }
        if (start_isolated(handle, minor, version,
                           is_build_lib ? cfg->python_executable : NULL,
                           cfg->self_contained ? own_home : NULL, err, errlen) != 0) {
            copy_str(start_failed, sizeof start_failed, err);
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
#ifdef _WIN32
    HMODULE self;
    if (!pinned && GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                                      GET_MODULE_HANDLE_EX_FLAG_PIN, (LPCWSTR)address, &self))
        pinned = 1;
#else
    Dl_info info;
    if (pinned || !dladdr(address, &info) || !info.dli_fname) return;
    if (dlopen(info.dli_fname, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE)) pinned = 1;
#endif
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
#ifndef _WIN32
        else if (!strncmp(p, "//", 2)) return -1;          /* another host */
#endif                                  /* Windows: file://host/share -> //host/share */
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
#ifdef _WIN32
    if (out[0] == '/' && isalpha((unsigned char)out[1]) && out[2] == ':')
        memmove(out, out + 1, o);                          /* /C:/x -> C:/x */
#endif
    return 0;
}

int rt_native_folder(const char *path, char *out, size_t len) {
    if (!path || !is_absolute(path)) return -1;
    size_t n = strlen(path);
    if (n + 1 > len) return -1;
    memcpy(out, path, n + 1);
#ifdef _WIN32
    while (n > 3 && (out[n - 1] == '/' || out[n - 1] == '\\')) out[--n] = 0;
#else
    while (n > 1 && out[n - 1] == '/') out[--n] = 0;
#endif
    return 0;
}
