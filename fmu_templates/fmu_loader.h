/*
 * What the loader's files share: fmu_loader.c (loading Python and pythonfmu's binary),
 * fmu_instance.c (the handshake with the slave, logging, an instance's life), fmu_values.c
 * (values, derivatives, doStep, status queries) and fmu_states.c (FMU states).
 */
#ifndef ROM2FMU_FMU_LOADER_H
#define ROM2FMU_FMU_LOADER_H

#include <pthread.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "rom2fmu_protocol.h"

#define INSTANCE_MAGIC 0x726f6d32666d7531ull /* "rom2fmu1" */
#define MAX_PATH_LEN 4096
#define MAX_MESSAGE_LEN 4096

typedef struct Instance_ {
    uint64_t magic;               /* INSTANCE_MAGIC while alive, 0 once freed */
    fmi2Component inner;          /* pythonfmu's instance */
    fmi2CallbackFunctions host;   /* the master's callbacks */
    fmi2CallbackFunctions relay;  /* ours, handed to the real binary */
    fmi2Status logged;            /* worst status logged during the current call */
    fmi2Boolean host_logging;
    char name[256];
    struct Instance_ *next;       /* live instances, freed at exit if the master did not */
    Rom2fmuShared *shared;        /* the slave's (rom2fmu_attach); NULL: no usable slave */
    fmi2Real last_successful_time;
    fmi2Boolean discarded;        /* the last doStep was discarded */
} Instance;

/* The real binary's entry points (those the loader forwards to). */
typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
} RealBinary;

extern RealBinary real;
extern pthread_mutex_t load_lock;

/* The instance behind a component handle, or NULL (with nothing dereferenced beyond the magic). */
Instance *instance_of(fmi2Component c);
/* Log to the master (status error and above always, lower ones when it enabled logging). */
void loader_log(Instance *in, fmi2Status status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
/* Before a call into Python: this thread's Python state, and no status logged yet. */
void enter_python(Instance *in);
/* The call's status: the worst of what the real binary returned and what the slave logged. */
fmi2Status merged(Instance *in, fmi2Status status);
/* The slave's _plain_step(t, h) called directly: 1 if it took the step. */
int direct_step(Instance *in, fmi2Real t, fmi2Real h);
/* Free every saved state an instance owns (fmu_states.c; called when it is freed). */
void free_states_of(Instance *in);
/* Free the instances the master left alive (fmu_instance.c; at exit, under load_lock). */
void free_live_instances(void);
/* This host thread's Python thread state, kept from its first call on (fmu_loader.c). */
void keep_thread_state(void);
/* fmu_loader.c: libpython (when the process has none) and pythonfmu's binary, once; 0 with a
 * message on failure. */
int load_real(const char *resources, char *error, size_t error_size);
/* The interpreter to start in a host without Python: its shared libpython, PYTHONHOME, PYTHONPATH. */
typedef struct {
    char libpython[MAX_PATH_LEN];
    char home[MAX_PATH_LEN];
    char path[MAX_PATH_LEN];
} PythonChoice;
/* fmu_python.c: the exporting environment, $ROM2FMU_PYTHON or python3/python on PATH, the first with
 * numpy and scipy; 0 with a message saying what to install when none has them. */
int choose_python(const char *resources, PythonChoice *choice, char *error, size_t error_size);
/* file:///a/b%20c/ -> /a/b c/; 0 when empty. */
int uri_to_path(const char *uri, char *out, size_t size);
/* The first line of dir/file; 0 when missing or empty. */
int read_line(const char *dir, const char *file, char *out, size_t size);

#define FORWARD(c, call)                               \
    do {                                               \
        Instance *in_ = instance_of(c);                \
        if (in_ == NULL) return fmi2Error;             \
        enter_python(in_);                             \
        return merged(in_, real.call);                 \
    } while (0)

#endif
