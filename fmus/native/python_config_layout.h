/* The parts of CPython's start-up structures that the FMU binary fills in itself.
 *
 * The binary is compiled without Python's headers (it must work with any CPython it
 * finds at run time), so the structures of the initialization API are declared here.
 * PyStatus and PyPreConfig have had one layout on Linux from 3.8 on (Windows builds add
 * one field to PyPreConfig); PyConfig grows
 * with every minor version, so the offsets of the two fields set here (home and
 * program_name, both wchar_t *) are listed per version.  tests/test_python_startup.py
 * checks this file against the headers of every CPython it finds on the machine.
 */
#ifndef RENDEZVOUS_PYTHON_CONFIG_LAYOUT_H
#define RENDEZVOUS_PYTHON_CONFIG_LAYOUT_H

#include <stddef.h>

typedef struct {
    int _type;                 /* 0 ok, 1 error, 2 exit */
    const char *func;
    const char *err_msg;
    int exitcode;
} RtPyStatus;

typedef struct {
    int _config_init;
    int parse_argv;
    int isolated;
    int use_environment;
    int configure_locale;
    int coerce_c_locale;
    int coerce_c_locale_warn;
    int utf8_mode;
    int dev_mode;
#ifdef _WIN32
    int legacy_windows_fs_encoding;   /* Windows builds of CPython only */
#endif
    int allocator;
} RtPyPreConfig;

/* PyConfig, per minor version of CPython 3: its size and where home and
 * program_name are. */
typedef struct {
    int minor;
    size_t size;
    size_t home;
    size_t program_name;
} RtConfigLayout;

static const RtConfigLayout RT_CONFIG_LAYOUTS[] = {
    {10, 392, 256, 240},
    {11, 424, 280, 264},
    {12, 432, 288, 272},
    {13, 448, 296, 280},
};

/* Room reserved for a PyConfig (more than any of the sizes above). */
#define RT_CONFIG_ROOM 1024

/* The oldest CPython 3 minor version the FMUs run on. */
#define RT_MIN_MINOR 10

#endif
