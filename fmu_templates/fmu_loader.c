/*
 * rom2fmu FMU loader: the FMU's binaries/linux64/<modelIdentifier>.so.
 *
 * pythonfmu's binary (kept as resources/pythonfmu_export.so) needs the symbols of libpython
 * at load time and, in hosts that are not Python programs, the exporting environment's
 * site-packages. This library stands in front of it:
 *   - when no interpreter is in the process it loads the libpython recorded at export
 *     (resources/libpython.txt) with RTLD_GLOBAL, sets PYTHONHOME and PYTHONPATH (when unset)
 *     from resources/pythonhome.txt and pythonpath.txt, and starts the interpreter itself; it
 *     never finalizes it (pythonfmu would, at exit, under numpy's and scipy's feet: that
 *     aborted the process now and then); then it loads the real binary and forwards every call;
 *   - it keeps one Python thread state per host thread, so a C master's call does not create
 *     and destroy a thread state every time (pythonfmu calls PyGILState_Ensure per call);
 *   - fmi2SetRealInputDerivatives (first order) becomes fmi2SetReal on value reference
 *     vr + ROM2FMU_DERIVATIVE_VR_OFFSET, which the slave reads as the input's slope;
 *   - fast path: after instantiation (and reset) it asks the slave for the addresses of its
 *     value arrays (fmi2GetReal of ROM2FMU_ADDRESS_VR_OFFSET + 0..6) and then serves fmi2GetReal,
 *     and writes of finite values (and first derivatives) to inputs, in C: entering Python
 *     costs microseconds per call. fmi2DoStep calls the slave's _plain_step(t, h) itself
 *     (stable-ABI calls only): pythonfmu's binary would look the method up by name, build its
 *     arguments from a format string and scan the log queue on every step (some 6,500
 *     instructions per step under callgrind); only when _plain_step declines (misuse, a
 *     failing step) does the call go through pythonfmu to the slave's do_step, which logs why.
 *     Everything else, refusals included, goes to the slave;
 *   - the slave reports refused calls by logging with status error or discard; the loader
 *     always enables the real binary's logging, returns the worst status logged during a
 *     call as the call's status, and passes messages to the master (ok-level messages only
 *     when the master enabled logging);
 *   - fmi2GetBooleanStatus(fmi2Terminated) is true after a discarded doStep and
 *     fmi2GetRealStatus(fmi2LastSuccessfulTime) is the time the FMU stayed at: a master such
 *     as fmpy then stops instead of retrying the same step for ever (a later doStep is still
 *     accepted);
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
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#if !defined(ROM2FMU_DERIVATIVE_VR_OFFSET) || !defined(ROM2FMU_ADDRESS_VR_OFFSET)
#error "compile with -DROM2FMU_DERIVATIVE_VR_OFFSET=... -DROM2FMU_ADDRESS_VR_OFFSET=... (see interface.json)"
#endif

#define MAX_PATH_LEN 4096
#define MAX_MESSAGE_LEN 4096

typedef struct Instance_ {
    fmi2Component inner;
    fmi2CallbackFunctions host;   /* the master's callbacks */
    fmi2CallbackFunctions relay;  /* ours, handed to the real binary */
    fmi2Status logged;            /* worst status logged during the current call */
    fmi2Boolean host_logging;
    char name[256];
    struct Instance_ *next;  /* live instances, freed at exit if the master did not */
    /* the slave's arrays (fast path), NULL when unavailable */
    double *values, *slopes;
    signed char *settable, *invalid;
    size_t n;
    void *plain_step, *slave;  /* the slave's _plain_step function and the slave (borrowed) */
    fmi2Real last_successful_time;
    fmi2Boolean discarded;  /* the last doStep was discarded */
} Instance;

/* The real binary's entry points. */
static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} real;

static void *real_handle;
static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;

/* Python C API entry points used for the per-thread state (resolved once Python is loaded). */
static int (*py_is_initialized)(void);
static void *(*py_this_thread_state)(void);
static int (*py_gil_ensure)(void);
static void *(*py_save_thread)(void);
/* ... and for the direct doStep call (NULL when any is missing: doStep goes through pythonfmu) */
static void (*py_gil_release)(int);
static void *(*py_float)(double);
static void *(*py_call)(void *, ...);
static void (*py_decref)(void *);
static void (*py_err_clear)(void);
static void *py_true;
static __thread int thread_state_kept;

static void keep_thread_state(void)
{
    if (thread_state_kept || !py_is_initialized || !py_is_initialized()) return;
    if (py_this_thread_state() == NULL) {
        py_gil_ensure();   /* creates this thread's state and takes the GIL ... */
        py_save_thread();  /* ... then releases the GIL, keeping the state for later calls */
    }
    thread_state_kept = 1;
}

static Instance *live_instances;

static void unlink_instance(Instance *in)
{
    for (Instance **p = &live_instances; *p; p = &(*p)->next)
        if (*p == in) {
            *p = in->next;
            return;
        }
}

/* Registered with atexit() once the real binary is loaded, so it runs before that binary's own
 * exit handlers, or when the host unloads this library. */
static void unload_real(void)
{
    pthread_mutex_lock(&load_lock);
    if (py_is_initialized && py_is_initialized()) {  /* else a Python host has finalized already */
        while (live_instances != NULL) {
            Instance *in = live_instances;
            live_instances = in->next;
            keep_thread_state();
            real.FreeInstance(in->inner);
            free(in);
        }
    }
    if (real_handle != NULL) {
        void (*finalize)(void) = (void (*)(void))dlsym(real_handle, "finalizePythonInterpreter");
        if (finalize != NULL) finalize();
        dlclose(real_handle);
    }
    real_handle = NULL;
    pthread_mutex_unlock(&load_lock);
}

static void host_log(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status, const char *text)
{
    if (cb != NULL && cb->logger != NULL) cb->logger(cb->componentEnvironment, name, status, "rom2fmu", text);
}

/* Messages from the real binary are literal text; escape '%' for masters that format them. */
static void relay_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    Instance *in = (Instance *)env;
    char text[MAX_MESSAGE_LEN];
    size_t j = 0;
    if (status > in->logged) in->logged = status;
    if (status == fmi2OK && !in->host_logging) return;
    for (const char *p = message ? message : ""; *p && j + 2 < sizeof text; ++p) {
        if (*p == '%') text[j++] = '%';
        text[j++] = *p;
    }
    text[j] = '\0';
    if (in->host.logger != NULL)
        in->host.logger(in->host.componentEnvironment, name, status, category ? category : "", text);
}

static fmi2Status merged(Instance *in, fmi2Status status)
{
    fmi2Status logged = in->logged;
    if (logged >= fmi2Discard && logged > status) status = logged == fmi2Fatal ? fmi2Error : logged;
    return status;
}

#define FORWARD(c, call)                              \
    do {                                              \
        Instance *in_ = (Instance *)(c);              \
        if (in_ == NULL) return fmi2Error;            \
        keep_thread_state();                          \
        in_->logged = fmi2OK;                         \
        return merged(in_, real.call);                \
    } while (0)

/* Ask the slave where its arrays are; without them every call goes through Python. */
static void fetch_arrays(Instance *in)
{
    fmi2ValueReference vrs[7];
    fmi2Real out[7];
    in->values = NULL;
    in->plain_step = in->slave = NULL;
    for (int i = 0; i < 7; ++i) vrs[i] = ROM2FMU_ADDRESS_VR_OFFSET + (fmi2ValueReference)i;
    in->logged = fmi2OK;
    if (real.GetReal(in->inner, vrs, 7, out) != fmi2OK || in->logged > fmi2Warning) return;
    if (out[0] <= 0 || out[1] <= 0 || out[2] <= 0 || out[3] <= 0 || out[4] < 1) return;
    in->slopes = (double *)(uintptr_t)out[1];
    in->settable = (signed char *)(uintptr_t)out[2];
    in->invalid = (signed char *)(uintptr_t)out[3];
    in->n = (size_t)out[4];
    in->values = (double *)(uintptr_t)out[0];
    if (py_true != NULL && out[5] > 0 && out[6] > 0) {
        in->plain_step = (void *)(uintptr_t)out[5];
        in->slave = (void *)(uintptr_t)out[6];
    }
}

/* The slave's _plain_step(t, h): 1 if it took the step, 0 if do_step must see the call. */
static int plain_step(Instance *in, fmi2Real t, fmi2Real h)
{
    int gil, taken;
    void *t_obj, *h_obj, *result = NULL;
    keep_thread_state();
    gil = py_gil_ensure();
    t_obj = py_float(t);
    h_obj = py_float(h);
    if (t_obj != NULL && h_obj != NULL) result = py_call(in->plain_step, in->slave, t_obj, h_obj, NULL);
    taken = result == py_true;
    if (result == NULL) py_err_clear();  /* do_step meets the same problem and reports it */
    py_decref(result);
    py_decref(t_obj);
    py_decref(h_obj);
    py_gil_release(gil);
    return taken;
}

/* file:///a/b%20c/ -> /a/b c/ */
static int uri_to_path(const char *uri, char *out, size_t size)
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

static int read_line(const char *dir, const char *file, char *out, size_t size)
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

#define RESOLVE(field, symbol)                                                           \
    if ((real.field = (void *)dlsym(real_handle, symbol)) == NULL) {                     \
        snprintf(error, error_size, "the real binary does not export %s", symbol);       \
        return 0;                                                                        \
    }

/* Load libpython if needed, then the real binary; returns 0 with a message on failure. */
static int load_real(const char *resources, char *error, size_t error_size)
{
    char path[MAX_PATH_LEN], line[MAX_PATH_LEN];
    int start_interpreter = 0;
    if (real_handle != NULL) return 1;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        if (!read_line(resources, "libpython.txt", line, sizeof line)) {
            snprintf(error, error_size, "no Python in this process and no %s/libpython.txt", resources);
            return 0;
        }
        if (dlopen(line, RTLD_NOW | RTLD_GLOBAL) == NULL) {
            snprintf(error, error_size, "cannot load libpython %s: %s", line, dlerror());
            return 0;
        }
        if (getenv("PYTHONHOME") == NULL && read_line(resources, "pythonhome.txt", line, sizeof line))
            setenv("PYTHONHOME", line, 0);
        if (getenv("PYTHONPATH") == NULL && read_line(resources, "pythonpath.txt", line, sizeof line))
            setenv("PYTHONPATH", line, 0);
        start_interpreter = 1;
    }
    py_is_initialized = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    py_this_thread_state = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyGILState_GetThisThreadState");
    py_gil_ensure = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    py_save_thread = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!py_this_thread_state || !py_gil_ensure || !py_save_thread) py_is_initialized = NULL;
    py_gil_release = (void (*)(int))dlsym(RTLD_DEFAULT, "PyGILState_Release");
    py_float = (void *(*)(double))dlsym(RTLD_DEFAULT, "PyFloat_FromDouble");
    py_call = (void *(*)(void *, ...))dlsym(RTLD_DEFAULT, "PyObject_CallFunctionObjArgs");
    py_decref = (void (*)(void *))dlsym(RTLD_DEFAULT, "Py_DecRef");
    py_err_clear = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_Clear");
    py_true = dlsym(RTLD_DEFAULT, "_Py_TrueStruct");
    if (!py_is_initialized || !py_gil_release || !py_float || !py_call || !py_decref || !py_err_clear) py_true = NULL;
    if (start_interpreter && py_is_initialized && !py_is_initialized()) {
        void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
        if (initialize == NULL) {
            snprintf(error, error_size, "libpython %s has no Py_InitializeEx", line);
            return 0;
        }
        initialize(0);     /* 0: leave the host's signal handlers alone */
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
    RESOLVE(SetDebugLogging, "fmi2SetDebugLogging") RESOLVE(SetupExperiment, "fmi2SetupExperiment")
    RESOLVE(EnterInitializationMode, "fmi2EnterInitializationMode")
    RESOLVE(ExitInitializationMode, "fmi2ExitInitializationMode")
    RESOLVE(Terminate, "fmi2Terminate") RESOLVE(Reset, "fmi2Reset")
    RESOLVE(GetReal, "fmi2GetReal") RESOLVE(GetInteger, "fmi2GetInteger")
    RESOLVE(GetBoolean, "fmi2GetBoolean") RESOLVE(GetString, "fmi2GetString")
    RESOLVE(SetReal, "fmi2SetReal") RESOLVE(SetInteger, "fmi2SetInteger")
    RESOLVE(SetBoolean, "fmi2SetBoolean") RESOLVE(SetString, "fmi2SetString")
    RESOLVE(GetFMUstate, "fmi2GetFMUstate") RESOLVE(SetFMUstate, "fmi2SetFMUstate")
    RESOLVE(FreeFMUstate, "fmi2FreeFMUstate")
    RESOLVE(SerializedFMUstateSize, "fmi2SerializedFMUstateSize")
    RESOLVE(SerializeFMUstate, "fmi2SerializeFMUstate")
    RESOLVE(DeSerializeFMUstate, "fmi2DeSerializeFMUstate")
    RESOLVE(DoStep, "fmi2DoStep") RESOLVE(CancelStep, "fmi2CancelStep")
    RESOLVE(GetStatus, "fmi2GetStatus") RESOLVE(GetRealStatus, "fmi2GetRealStatus")
    RESOLVE(GetIntegerStatus, "fmi2GetIntegerStatus") RESOLVE(GetBooleanStatus, "fmi2GetBooleanStatus")
    RESOLVE(GetStringStatus, "fmi2GetStringStatus")
    return 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char resources[MAX_PATH_LEN], error[MAX_PATH_LEN + 256];
    Instance *in;
    int loaded;
    const char *name = instanceName ? instanceName : "";
    if (functions == NULL) return NULL;
    if (fmuResourceLocation == NULL || !uri_to_path(fmuResourceLocation, resources, sizeof resources)) {
        host_log(functions, name, fmi2Error, "fmi2Instantiate: no fmuResourceLocation given");
        return NULL;
    }
    pthread_mutex_lock(&load_lock);
    loaded = load_real(resources, error, sizeof error);
    pthread_mutex_unlock(&load_lock);
    if (!loaded) {
        host_log(functions, name, fmi2Error, error);
        return NULL;
    }
    in = (Instance *)calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    in->host = *functions;
    in->relay = *functions;
    in->relay.logger = relay_logger;
    in->relay.componentEnvironment = in;
    in->host_logging = loggingOn;
    snprintf(in->name, sizeof in->name, "%s", name);
    keep_thread_state();
    in->inner = real.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &in->relay,
                                 visible, fmi2True);
    keep_thread_state();  /* the first instance has just started the interpreter */
    if (in->inner == NULL) {
        free(in);
        return NULL;
    }
    fetch_arrays(in);
    pthread_mutex_lock(&load_lock);
    in->next = live_instances;
    live_instances = in;
    pthread_mutex_unlock(&load_lock);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (in == NULL) return;
    pthread_mutex_lock(&load_lock);
    unlink_instance(in);
    pthread_mutex_unlock(&load_lock);
    keep_thread_state();
    real.FreeInstance(in->inner);
    free(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *in = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (in == NULL) return fmi2Error;
    in->host_logging = loggingOn;  /* the real binary keeps logging everything to the relay */
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FORWARD(c, SetupExperiment(in_->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(c, EnterInitializationMode(in_->inner)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(c, ExitInitializationMode(in_->inner)); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(c, Terminate(in_->inner)); }
fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = (Instance *)c;
    fmi2Status status;
    if (in == NULL) return fmi2Error;
    keep_thread_state();
    in->logged = fmi2OK;
    status = merged(in, real.Reset(in->inner));  /* a new slave object: new arrays */
    fetch_arrays(in);
    return status;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *in = (Instance *)c;
    if (in != NULL && in->values != NULL) {
        size_t i = 0;
        while (i < nvr && vr[i] < in->n) {
            value[i] = in->values[vr[i]];
            ++i;
        }
        if (i == nvr) return fmi2OK;
    }
    FORWARD(c, GetReal(in_->inner, vr, nvr, value));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    FORWARD(c, GetInteger(in_->inner, vr, nvr, value));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    FORWARD(c, GetBoolean(in_->inner, vr, nvr, value));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    FORWARD(c, GetString(in_->inner, vr, nvr, value));
}
/* 1 if every value goes to an input the slave lets us write and is finite. */
static int all_plain_inputs(const Instance *in, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    if (in->values == NULL) return 0;
    for (size_t i = 0; i < nvr; ++i)
        if (vr[i] >= in->n || !in->settable[vr[i]] || !isfinite(value[i])) return 0;
    return 1;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *in = (Instance *)c;
    if (in != NULL && all_plain_inputs(in, vr, nvr, value)) {
        for (size_t i = 0; i < nvr; ++i) {
            in->values[vr[i]] = value[i];
            in->invalid[vr[i]] = 0;
        }
        return fmi2OK;
    }
    FORWARD(c, SetReal(in_->inner, vr, nvr, value));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    FORWARD(c, SetInteger(in_->inner, vr, nvr, value));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    FORWARD(c, SetBoolean(in_->inner, vr, nvr, value));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FORWARD(c, SetString(in_->inner, vr, nvr, value));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(c, GetFMUstate(in_->inner, state)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FORWARD(c, SetFMUstate(in_->inner, state)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(c, FreeFMUstate(in_->inner, state)); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    FORWARD(c, SerializedFMUstateSize(in_->inner, state, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    FORWARD(c, SerializeFMUstate(in_->inner, state, bytes, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    FORWARD(c, DeSerializeFMUstate(in_->inner, bytes, size, state));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *in = (Instance *)c;
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (in != NULL) host_log(&in->host, in->name, fmi2Error,
                             "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *in = (Instance *)c;
    fmi2ValueReference vrs[256];
    fmi2Real values[256];
    size_t n = 0;
    fmi2Status status = fmi2OK;
    if (in == NULL) return fmi2Error;
    if (in->values != NULL) {
        int plain = 1;
        for (size_t i = 0; i < nvr && plain; ++i)
            plain = order[i] == 1 && vr[i] < in->n && in->settable[vr[i]] && isfinite(value[i]);
        if (plain) {
            for (size_t i = 0; i < nvr; ++i) in->slopes[vr[i]] = value[i];
            return fmi2OK;
        }
    }
    if (nvr > 256) {
        host_log(&in->host, in->name, fmi2Error, "fmi2SetRealInputDerivatives: more than 256 values in one call");
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; ++i) {
        if (order[i] == 1) {
            vrs[n] = vr[i] + ROM2FMU_DERIVATIVE_VR_OFFSET;
            values[n++] = value[i];
        } else if (value[i] != 0.0) {
            host_log(&in->host, in->name, fmi2Warning,
                     "fmi2SetRealInputDerivatives: only first derivatives are used; higher orders ignored");
            status = fmi2Warning;
        }
    }
    if (n > 0) {
        fmi2Status s;
        keep_thread_state();
        in->logged = fmi2OK;
        s = merged(in, real.SetReal(in->inner, vrs, n, values));
        if (s > status) status = s;
    }
    return status;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *in = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (in != NULL) host_log(&in->host, in->name, fmi2Error,
                             "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *in = (Instance *)c;
    fmi2Status status;
    if (in == NULL) return fmi2Error;
    if (in->plain_step != NULL && plain_step(in, currentCommunicationPoint, communicationStepSize)) {
        in->discarded = fmi2False;
        in->last_successful_time = currentCommunicationPoint + communicationStepSize;
        return fmi2OK;
    }
    keep_thread_state();
    in->logged = fmi2OK;
    status = merged(in, real.DoStep(in->inner, currentCommunicationPoint, communicationStepSize,
                                    noSetFMUStatePriorToCurrentPoint));
    in->discarded = status == fmi2Discard;
    if (status <= fmi2Warning) in->last_successful_time = currentCommunicationPoint + communicationStepSize;
    else if (status == fmi2Discard) in->last_successful_time = currentCommunicationPoint;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(c, CancelStep(in_->inner)); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    FORWARD(c, GetStatus(in_->inner, s, value));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *in = (Instance *)c;
    if (in != NULL && s == fmi2LastSuccessfulTime && value != NULL) {
        *value = in->last_successful_time;
        return fmi2OK;
    }
    FORWARD(c, GetRealStatus(in_->inner, s, value));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    FORWARD(c, GetIntegerStatus(in_->inner, s, value));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *in = (Instance *)c;
    if (in != NULL && s == fmi2Terminated && value != NULL) {
        *value = in->discarded;
        return fmi2OK;
    }
    FORWARD(c, GetBooleanStatus(in_->inner, s, value));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    FORWARD(c, GetStringStatus(in_->inner, s, value));
}
