/* The library loader of the tests' native FMI hosts, on Linux and on Windows.
 *
 * On Linux it is the dynamic linker's (dlopen, as FMI Library opens an FMU binary);
 * the same hosts cross-compiled for Windows (mingw-w64, run under Wine) open the
 * binary with LoadLibraryA and take its functions with GetProcAddress, under the
 * names the hosts use.  No Python is linked or loaded by a host itself.
 */
#ifndef TESTS_HOST_LOADER_H
#define TESTS_HOST_LOADER_H

#ifdef _WIN32
#include <stdio.h>
#include <windows.h>
#define RTLD_NOW 0
#define RTLD_LOCAL 0
static void *dlopen(const char *path, int flags) {
    (void)flags;
    return (void *)LoadLibraryA(path);
}
static void *dlsym(void *lib, const char *name) {
    return (void *)GetProcAddress((HMODULE)lib, name);
}
static const char *dlerror(void) {
    static char text[64];
    snprintf(text, sizeof text, "Windows error %lu", (unsigned long)GetLastError());
    return text;
}
#else
#include <dlfcn.h>
#endif

#endif
