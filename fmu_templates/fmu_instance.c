/*
 * The loader's instances (see fmu_loader.c): the handshake with the slave, logging, and the FMI
 * entry points of an instance's life (instantiate, reset, free, set-up, mode changes).
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_loader.h"

static Instance *live_instances;
static __thread Instance *attaching; /* the instance whose slave is being constructed */

/* The layout this loader was compiled with, read by the slave before it attaches. */
__attribute__((visibility("default"))) const uint32_t rom2fmu_protocol[2] = {ROM2FMU_PROTOCOL_VERSION,
                                                                            (uint32_t)sizeof(Rom2fmuShared)};

/* Called by the slave's constructor (through ctypes) with its struct: 0 when accepted. */
__attribute__((visibility("default"))) int rom2fmu_attach(Rom2fmuShared *shared)
{
    if (attaching == NULL || shared == NULL) return -1;
    if (shared->version != ROM2FMU_PROTOCOL_VERSION || shared->size != sizeof(Rom2fmuShared)) return -2;
    attaching->shared = shared;
    return 0;
}
Instance *instance_of(fmi2Component c)
{
    Instance *in = (Instance *)c;
    return in != NULL && in->magic == INSTANCE_MAGIC && in->shared != NULL ? in : NULL;
}

static void unlink_instance(Instance *in)
{
    for (Instance **p = &live_instances; *p; p = &(*p)->next)
        if (*p == in) {
            *p = in->next;
            return;
        }
}

static void release(Instance *in)
{
    free_states_of(in);
    real.FreeInstance(in->inner);
    in->magic = 0;
    free(in);
}

/* At exit or unload (fmu_loader.c, under load_lock): the instances the master left alive. */
void free_live_instances(void)
{
    while (live_instances != NULL) {
        Instance *in = live_instances;
        live_instances = in->next;
        keep_thread_state();
        release(in);
    }
}

static const char *category_of(fmi2Status status)
{
    static const char *names[] = {"logAll", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                  "logStatusFatal", "logAll"};
    return names[status <= fmi2Pending ? status : fmi2Pending];
}

/* Pass text to a master's logger, which formats its message: '%' escaped. */
static void pass_on(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status, const char *category,
                    const char *message)
{
    char text[MAX_MESSAGE_LEN];
    size_t j = 0;
    if (cb == NULL || cb->logger == NULL) return;
    for (const char *p = message ? message : ""; *p && j + 2 < sizeof text; ++p) {
        if (*p == '%') text[j++] = '%';
        text[j++] = *p;
    }
    text[j] = '\0';
    cb->logger(cb->componentEnvironment, name, status, category, text);
}

void loader_log(Instance *in, fmi2Status status, const char *format, ...)
{
    char text[MAX_MESSAGE_LEN];
    va_list args;
    if (status > in->logged) in->logged = status;
    if (status == fmi2OK && !in->host_logging) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    pass_on(&in->host, in->name, status, category_of(status), text);
}

static void relay_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    Instance *in = (Instance *)env;
    if (status > in->logged) in->logged = status;
    if (status == fmi2OK && !in->host_logging) return;
    pass_on(&in->host, name, status, category ? category : "", message);
}

void enter_python(Instance *in)
{
    keep_thread_state();
    in->logged = fmi2OK;
}

fmi2Status merged(Instance *in, fmi2Status status)
{
    fmi2Status logged = in->logged;
    if (logged >= fmi2Discard && logged > status) status = logged;
    return status == fmi2Fatal ? fmi2Error : status;  /* the slave never dies: see its _guarded */
}
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* Why an instance cannot be made (into error), or 0. */
static int refuse_instantiation(fmi2Type type, fmi2String guid, const char *location, char *resources,
                                char *error, size_t size)
{
    char expected[128], line[MAX_PATH_LEN];
    if (type != fmi2CoSimulation)
        snprintf(error, size, "fmi2Instantiate: this FMU is for co-simulation only (fmuType %d given)", (int)type);
    else if (location == NULL || !uri_to_path(location, resources, MAX_PATH_LEN))
        snprintf(error, size, "fmi2Instantiate: no fmuResourceLocation given");
    else if (!read_line(resources, "slavemodule.txt", line, sizeof line))
        snprintf(error, size, "fmi2Instantiate: %s is not this FMU's resources folder (no slavemodule.txt)",
                 resources);
    else if (!read_line(resources, "guid.txt", expected, sizeof expected))  /* masters may extract only resources/ */
        snprintf(error, size, "fmi2Instantiate: cannot read the GUID from %s/guid.txt", resources);
    else if (guid == NULL || strcmp(guid, expected) != 0)
        snprintf(error, size, "fmi2Instantiate: GUID %s is not this FMU's %s", guid ? guid : "(null)", expected);
    else
        return 0;
    return 1;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char resources[MAX_PATH_LEN], error[4 * MAX_PATH_LEN];
    Instance *in;
    int loaded;
    const char *name = instanceName ? instanceName : "";
    if (functions == NULL) return NULL;
    if (refuse_instantiation(fmuType, fmuGUID, fmuResourceLocation, resources, error, sizeof error)) {
        pass_on(functions, name, fmi2Error, "logStatusError", error);
        return NULL;
    }
    pthread_mutex_lock(&load_lock);
    loaded = load_real(resources, error, sizeof error);
    pthread_mutex_unlock(&load_lock);
    if (!loaded) {
        pass_on(functions, name, fmi2Error, "logStatusError", error);
        return NULL;
    }
    in = (Instance *)calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    in->magic = INSTANCE_MAGIC;
    in->host = *functions;
    in->relay = *functions;
    in->relay.logger = relay_logger;
    in->relay.componentEnvironment = in;
    in->host_logging = loggingOn;
    snprintf(in->name, sizeof in->name, "%s", name);
    enter_python(in);
    attaching = in;
    in->inner = real.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &in->relay,
                                 visible, fmi2True);
    attaching = NULL;
    keep_thread_state();  /* the first instance has just started the interpreter */
    if (in->inner != NULL && in->shared == NULL) {
        loader_log(in, fmi2Error, "fmi2Instantiate: the slave did not attach to this loader (protocol version "
                   "%u, %u bytes): the FMU's files do not belong together; export it again",
                   ROM2FMU_PROTOCOL_VERSION, (unsigned)sizeof(Rom2fmuShared));
        real.FreeInstance(in->inner);
        in->inner = NULL;
    }
    if (in->inner == NULL) {
        free(in);
        return NULL;
    }
    pthread_mutex_lock(&load_lock);
    in->next = live_instances;
    live_instances = in;
    pthread_mutex_unlock(&load_lock);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (in == NULL || in->magic != INSTANCE_MAGIC) return;
    pthread_mutex_lock(&load_lock);
    unlink_instance(in);
    pthread_mutex_unlock(&load_lock);
    keep_thread_state();
    release(in);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = instance_of(c);
    fmi2Status status;
    if (in == NULL) return fmi2Error;
    enter_python(in);
    in->shared = NULL;  /* pythonfmu makes a new slave object, which attaches its own arrays */
    attaching = in;
    status = merged(in, real.Reset(in->inner));
    attaching = NULL;
    in->discarded = fmi2False;
    in->last_successful_time = 0.0;
    if (in->shared == NULL) {  /* instance_of refuses it from now on: only fmi2FreeInstance is left */
        loader_log(in, fmi2Error, "fmi2Reset: the new slave did not attach; free this instance");
        return fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    static const char *known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
                                  "logAll"};
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (nCategories > 0 && categories == NULL) {
        loader_log(in, fmi2Error, "fmi2SetDebugLogging: %zu categories but no array", nCategories);
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; ++i) {
        size_t k = 0;
        while (k < sizeof known / sizeof *known && (categories[i] == NULL || strcmp(categories[i], known[k]) != 0))
            ++k;
        if (k == sizeof known / sizeof *known) {
            loader_log(in, fmi2Error, "fmi2SetDebugLogging: unknown log category %s; the FMU has %s, %s, %s, %s, %s",
                       categories[i] ? categories[i] : "(null)", known[0], known[1], known[2], known[3], known[4]);
            return fmi2Error;
        }
    }
    in->host_logging = loggingOn;  /* the real binary keeps logging everything to the relay */
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    /* pythonfmu passes on only the start time: the slave reads the stop time from here */
    if (in->shared->mode == ROM2FMU_INSTANTIATED) in->shared->stop_time = stopTimeDefined ? stopTime : INFINITY;
    FORWARD(c, SetupExperiment(in_->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(c, EnterInitializationMode(in_->inner)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(c, ExitInitializationMode(in_->inner)); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(c, Terminate(in_->inner)); }
