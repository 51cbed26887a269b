/*
 * rom2fmu FMU loader: the FMU's binaries/linux64/<modelIdentifier>.so (with fmu_instance.c,
 * fmu_values.c, fmu_states.c and fmu_python.c).
 *
 * pythonfmu's binary (kept as resources/pythonfmu_export.so) needs the symbols of libpython
 * at load time and, in hosts that are not Python programs, a Python's site-packages with numpy
 * and scipy. This library stands in front of it:
 *   - when no interpreter is in the process it loads the libpython of the Python chosen by
 *     fmu_python.c (the exporting environment's while it has numpy and scipy, else
 *     $ROM2FMU_PYTHON's, else the first python3 or python on PATH that has them) with
 *     RTLD_GLOBAL and starts the interpreter itself with that Python's home and paths, whatever
 *     the host's PYTHONHOME, PYTHONPATH or user site say (see start_python); it
 *     never finalizes it (pythonfmu would, at exit, under numpy's and scipy's feet: that
 *     aborted the process now and then); then it loads the real binary;
 *   - it keeps one Python thread state per host thread, so a C master's call does not create
 *     and destroy a thread state every time (pythonfmu calls PyGILState_Ensure per call);
 *   - fmi2Instantiate checks what pythonfmu does not: the interface type (co-simulation only),
 *     the GUID against modelDescription.xml and that the resources exist, and answers NULL with
 *     a message otherwise;
 *   - the slave hands over one struct while it is constructed (rom2fmu_protocol.h: its value
 *     arrays, its step function, its FMI state), checked for version and size on both sides;
 *     an instance whose slave did not attach is refused. With it, fmu_values.c serves
 *     fmi2GetReal, writes of finite values and first derivatives to inputs, and plain doSteps
 *     in C (entering Python through pythonfmu costs microseconds per call), refuses
 *     undeclared value references, answers the Integer, Boolean and String accessors (the FMU
 *     has none), and wraps FMU states so that a foreign or freed state is refused;
 *   - the slave reports refused calls by logging with status error or discard; the loader
 *     always enables the real binary's logging, returns the worst status logged during a
 *     call as the call's status, and passes messages to the master (ok-level messages only
 *     when the master enabled logging);
 *   - when the loader is unloaded or the process exits, it frees instances the master left
 *     alive (while the interpreter still runs) and calls the real binary's
 *     finalizePythonInterpreter itself. The real binary cannot be unloaded (it has GNU unique
 *     symbols), so at exit() glibc runs its static destructors before its destructor function,
 *     which then releases pythonfmu 0.7.0's already destroyed shared_ptr and corrupts the heap
 *     (seen under valgrind, and as aborts in libgfortran's exit handlers); released early, the
 *     pointer is null by then and both are harmless.
 * Compiled at export by rom2fmu with the system C compiler; the FMI headers come from fmpy.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_loader.h"

RealBinary real;
pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static void *real_handle;

/* Python C API entry points (stable ABI), resolved once Python is in the process. */
static int (*py_is_initialized)(void);
static void *(*py_this_thread_state)(void);
static int (*py_gil_ensure)(void);
static void (*py_gil_release)(int);
static void *(*py_save_thread)(void);
static void *(*py_float)(double);
static void *(*py_call)(void *, ...);
static void (*py_decref)(void *);
static void (*py_err_clear)(void);
static void *py_true;
static __thread int thread_state_kept;

void keep_thread_state(void)
{
    if (thread_state_kept || !py_is_initialized || !py_is_initialized()) return;
    if (py_this_thread_state() == NULL) {
        py_gil_ensure();   /* creates this thread's state and takes the GIL ... */
        py_save_thread();  /* ... then releases the GIL, keeping the state for later calls */
    }
    thread_state_kept = 1;
}
/* Registered with atexit() once the real binary is loaded, so it runs before that binary's own
 * exit handlers, or when the host unloads this library. */
static void unload_real(void)
{
    pthread_mutex_lock(&load_lock);
    if (py_is_initialized && py_is_initialized()) {  /* else a Python host has finalized already */
        free_live_instances();
    }
    if (real_handle != NULL) {
        void (*finalize)(void) = (void (*)(void))dlsym(real_handle, "finalizePythonInterpreter");
        if (finalize != NULL) finalize();
        dlclose(real_handle);
    }
    real_handle = NULL;
    pthread_mutex_unlock(&load_lock);
}
int direct_step(Instance *in, fmi2Real t, fmi2Real h)
{
    int gil, taken;
    void *t_obj, *h_obj, *result = NULL;
    keep_thread_state();
    gil = py_gil_ensure();
    t_obj = py_float(t);
    h_obj = py_float(h);
    if (t_obj != NULL && h_obj != NULL)
        result = py_call(in->shared->step_function, in->shared->slave, t_obj, h_obj, NULL);
    taken = result == py_true;
    if (result == NULL) py_err_clear();  /* do_step meets the same problem and reports it */
    py_decref(result);
    py_decref(t_obj);
    py_decref(h_obj);
    py_gil_release(gil);
    return taken;
}

/* file:///a/b%20c/ -> /a/b c/ */
int uri_to_path(const char *uri, char *out, size_t size)
{
    const char *p = uri;
    size_t j = 0;
    if (strncmp(p, "file://", 7) == 0) p += 7;
    else if (strncmp(p, "file:", 5) == 0) p += 5;
    if (strncmp(p, "localhost/", 10) == 0) p += 9;
    for (; *p && j + 1 < size; ++p) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            out[j++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[j++] = *p;
        }
    }
    out[j] = '\0';
    while (j > 1 && out[j - 1] == '/') out[--j] = '\0';
    return j > 0;
}

int read_line(const char *dir, const char *file, char *out, size_t size)
{
    char path[MAX_PATH_LEN];
    FILE *f;
    snprintf(path, sizeof path, "%s/%s", dir, file);
    f = fopen(path, "r");
    if (f == NULL) return 0;
    if (fgets(out, (int)size, f) == NULL) out[0] = '\0';
    fclose(f);
    out[strcspn(out, "\r\n")] = '\0';
    return out[0] != '\0';
}

/* Start the chosen interpreter with its own PYTHONHOME and PYTHONPATH and without the user's
 * site-packages: a stray PYTHONHOME in the host's environment kills the process at start
 * ("init_fs_encoding"), a stray PYTHONPATH shadows numpy or scipy. The host's variables are
 * given back once the interpreter has read them. */
static void start_python(const PythonChoice *choice, void (*initialize)(int))
{
    static const char *names[] = {"PYTHONHOME", "PYTHONPATH", "PYTHONNOUSERSITE"};
    const char *values[] = {choice->home, choice->path, "1"};
    char *saved[3];
    for (int i = 0; i < 3; ++i) {
        const char *value = getenv(names[i]);
        saved[i] = value != NULL ? strdup(value) : NULL;
        if (values[i][0] != '\0') setenv(names[i], values[i], 1);
        else unsetenv(names[i]);
    }
    initialize(0);  /* 0: leave the host's signal handlers alone */
    for (int i = 0; i < 3; ++i) {
        if (saved[i] != NULL) setenv(names[i], saved[i], 1);
        else unsetenv(names[i]);
        free(saved[i]);
    }
}

#define RESOLVE(field, symbol)                                                           \
    if ((real.field = (void *)dlsym(real_handle, symbol)) == NULL) {                     \
        snprintf(error, error_size, "the real binary does not export %s", symbol);       \
        return 0;                                                                        \
    }
#define PY(var, type, symbol) (var = (type)dlsym(RTLD_DEFAULT, symbol)) != NULL

/* Load libpython if needed, then the real binary; returns 0 with a message on failure. */
int load_real(const char *resources, char *error, size_t error_size)
{
    static PythonChoice choice;  /* under load_lock */
    char path[MAX_PATH_LEN];
    int start_interpreter = 0;
    if (real_handle != NULL) return 1;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        if (!choose_python(resources, &choice, error, error_size)) return 0;
        if (dlopen(choice.libpython, RTLD_NOW | RTLD_GLOBAL) == NULL) {
            snprintf(error, error_size, "cannot load libpython %s: %s", choice.libpython, dlerror());
            return 0;
        }
        start_interpreter = 1;
    }
    if (!(PY(py_is_initialized, int (*)(void), "Py_IsInitialized")
          && PY(py_this_thread_state, void *(*)(void), "PyGILState_GetThisThreadState")
          && PY(py_gil_ensure, int (*)(void), "PyGILState_Ensure")
          && PY(py_gil_release, void (*)(int), "PyGILState_Release")
          && PY(py_save_thread, void *(*)(void), "PyEval_SaveThread")
          && PY(py_float, void *(*)(double), "PyFloat_FromDouble")
          && PY(py_call, void *(*)(void *, ...), "PyObject_CallFunctionObjArgs")
          && PY(py_decref, void (*)(void *), "Py_DecRef") && PY(py_err_clear, void (*)(void), "PyErr_Clear")
          && PY(py_true, void *, "_Py_TrueStruct"))) {
        py_is_initialized = NULL;
        snprintf(error, error_size, "the Python in this process lacks a stable-ABI function the loader needs");
        return 0;
    }
    if (start_interpreter && !py_is_initialized()) {
        void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
        if (initialize == NULL) {
            snprintf(error, error_size, "libpython %s has no Py_InitializeEx", choice.libpython);
            return 0;
        }
        start_python(&choice, initialize);
        py_save_thread();  /* release the GIL; this thread keeps its state */
        thread_state_kept = 1;
    }
    snprintf(path, sizeof path, "%s/pythonfmu_export.so", resources);
    real_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (real_handle == NULL) {
        snprintf(error, error_size, "cannot load %s: %s", path, dlerror());
        return 0;
    }
    atexit(unload_real);
    RESOLVE(Instantiate, "fmi2Instantiate") RESOLVE(FreeInstance, "fmi2FreeInstance")
    RESOLVE(SetupExperiment, "fmi2SetupExperiment")
    RESOLVE(EnterInitializationMode, "fmi2EnterInitializationMode")
    RESOLVE(ExitInitializationMode, "fmi2ExitInitializationMode")
    RESOLVE(Terminate, "fmi2Terminate") RESOLVE(Reset, "fmi2Reset")
    RESOLVE(GetReal, "fmi2GetReal") RESOLVE(SetReal, "fmi2SetReal")
    RESOLVE(GetFMUstate, "fmi2GetFMUstate") RESOLVE(SetFMUstate, "fmi2SetFMUstate")
    RESOLVE(FreeFMUstate, "fmi2FreeFMUstate")
    RESOLVE(SerializedFMUstateSize, "fmi2SerializedFMUstateSize")
    RESOLVE(SerializeFMUstate, "fmi2SerializeFMUstate")
    RESOLVE(DeSerializeFMUstate, "fmi2DeSerializeFMUstate")
    RESOLVE(DoStep, "fmi2DoStep")
    return 1;
}
