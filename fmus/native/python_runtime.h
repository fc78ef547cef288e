/* The Python runtime of the project's FMU binaries.
 *
 * The FMU binary does not link libpython: it finds the Python C API at run time.
 * In a host that already runs Python (fmpy, ecospy in-process) it uses the host's
 * interpreter.  In a host without Python (a native FMI tool) it loads a libpython
 * with global symbol visibility (so the interpreter's own extension modules resolve
 * against it), starts the interpreter once per process and never finalizes it.
 *
 * Every Python object is an opaque pointer here: the functions are taken from the
 * stable ABI and called through the table `py`, so one binary works with any
 * CPython 3.10 or newer.
 */
#ifndef RENDEZVOUS_PYTHON_RUNTIME_H
#define RENDEZVOUS_PYTHON_RUNTIME_H

#include <stddef.h>
#include <stdint.h>

typedef struct PyObj PyObj;              /* PyObject, opaque */
typedef intptr_t PySsize;                /* Py_ssize_t (64 bits on Linux and Windows) */

/* What the build recorded in resources/rendezvous_runtime.cfg. */
#define RT_MAX_SITES 16
typedef struct {
    char guid[128];            /* the model description's guid / instantiationToken */
    char module[256];          /* the FMU script's module name */
    char python_library[1024]; /* libpython of the Python the FMU was built with */
    char python_executable[1024]; /* its sys.executable (a venv's python: the venv) */
    char python_version[16];   /* "3.11" */
    int self_contained;        /* 1: python_library is the FMU's own runtime, the only one */
    int n_preload;
    char preload[4][1024];     /* self-contained: libraries its extension modules need */
    int n_sites;
    char sites[RT_MAX_SITES][1024]; /* its site-packages folders (third-party modules) */
} RuntimeConfig;

/* The Python C API functions the FMU uses (stable ABI). */
typedef struct {
    int (*Py_IsInitialized)(void);
    void *(*PyEval_SaveThread)(void);
    int (*PyGILState_Ensure)(void);
    void (*PyGILState_Release)(int);
    void (*Py_IncRef)(PyObj *);
    void (*Py_DecRef)(PyObj *);
    PyObj *(*PyImport_ImportModule)(const char *);
    PyObj *(*PyObject_GetAttrString)(PyObj *, const char *);
    PyObj *(*PyObject_CallFunctionObjArgs)(PyObj *, ...);
    PyObj *(*PyObject_Str)(PyObj *);
    int (*PyObject_IsTrue)(PyObj *);
    PyObj *(*PyLong_FromLong)(long);
    PyObj *(*PyLong_FromUnsignedLong)(unsigned long);
    long (*PyLong_AsLong)(PyObj *);
    PyObj *(*PyLong_FromLongLong)(long long);
    long long (*PyLong_AsLongLong)(PyObj *);
    PyObj *(*PyLong_FromUnsignedLongLong)(unsigned long long);
    unsigned long long (*PyLong_AsUnsignedLongLong)(PyObj *);
    PyObj *(*PyFloat_FromDouble)(double);
    double (*PyFloat_AsDouble)(PyObj *);
    PyObj *(*PyBool_FromLong)(long);
    PyObj *(*PyList_New)(PySsize);
    PySsize (*PyList_Size)(PyObj *);
    PyObj *(*PyList_GetItem)(PyObj *, PySsize);
    int (*PyList_SetItem)(PyObj *, PySsize, PyObj *);
    int (*PyList_SetSlice)(PyObj *, PySsize, PySsize, PyObj *);
    PyObj *(*PyTuple_GetItem)(PyObj *, PySsize);
    PySsize (*PyTuple_Size)(PyObj *);
    PyObj *(*PyDict_New)(void);
    int (*PyDict_SetItem)(PyObj *, PyObj *, PyObj *);
    PyObj *(*PyDict_GetItemString)(PyObj *, const char *);
    PyObj *(*PyUnicode_FromString)(const char *);
    const char *(*PyUnicode_AsUTF8)(PyObj *);
    PyObj *(*PyBytes_FromStringAndSize)(const char *, PySsize);
    int (*PyBytes_AsStringAndSize)(PyObj *, char **, PySsize *);
    PyObj *(*PyErr_Occurred)(void);
    void (*PyErr_Fetch)(PyObj **, PyObj **, PyObj **);
    void (*PyErr_Clear)(void);
    PyObj *none;                                      /* &_Py_NoneStruct */
} PythonApi;

extern PythonApi py;

/* Parse resources/rendezvous_runtime.cfg; 0 on success, else a message in err. */
int rt_read_config(const char *resources, RuntimeConfig *cfg, char *err, size_t errlen);

/* Make the Python C API usable (idempotent, thread-safe).  *own is set to 1 when
 * this call started the interpreter.  Returns 0 on success, else a message in err
 * saying what was looked for and how to point the FMU at a Python. */
int rt_start_python(const RuntimeConfig *cfg, int *own, char *err, size_t errlen);

/* Keep the FMU binary that contains `address` loaded for the life of the process
 * (dlopen RTLD_NODELETE): its instances and the Python objects they refer to must
 * outlive a host that unloads and reloads the library while instances exist (Ecos
 * does).  Idempotent. */
void rt_pin_library(const void *address);

/* Describe the pending Python exception (type and message) into buf, clearing it. */
void rt_exception_text(char *buf, size_t len);

/* Resources folder from an FMI resource location URI ("file:///a%20b" -> "/a b"; on
 * Windows "file:///C:/a%20b" -> "C:/a b" and "file://host/share" -> "//host/share"). */
int rt_resources_path(const char *uri, char *out, size_t len);

/* An absolute folder path of this platform ("/a/b/", on Windows also "C:\\a\\" or
 * "\\\\host\\share\\") into out without its trailing separators; 0, or -1 if not absolute
 * or too long. */
int rt_native_folder(const char *path, char *out, size_t len);

#endif
