/*
 * A C master that attacks an extracted rom2fmu FMU the way an FMI tester would (no Python in
 * the process): every call out of order, with undeclared value references, types the FMU does
 * not have, NULL, foreign and freed states, bad serialized bytes, two instances. Prints one
 * "name value" line per check (value: the call's status, or 1/0 for a yes/no), then "done".
 * With CYCLES and SAVES it measures memory instead: beside a live instance, CYCLES
 * instantiate/initialise/step/terminate/free cycles, then SAVES fmi2GetFMUstate calls into one
 * slot, each after 20 of the same to warm up; it prints "cycles_kB", "saves_kB" (growth of the
 * resident set) and "same_state" (1: the slot kept its state), then "done".
 * Used by tests/test_fmu_robustness.py; a crash shows as a missing "done".
 *
 *   attack_host DIR MODEL_IDENTIFIER GUID INPUT_VR [CYCLES SAVES]
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)category;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, name, message);
}

#define LOAD(name) fmi2##name##TYPE *name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name)
#define SHOW(name, value) printf("%s %d\n", name, (int)(value))

static long resident_kB(void)
{
    long pages = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (f == NULL) return -1;
    if (fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = -1;
    fclose(f);
    return resident * 4;
}

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2DoStepTYPE *DoStep;
    fmi2TerminateTYPE *Terminate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
} Calls;

static fmi2Component started(const Calls *f, const char *name, const char *guid, const char *uri,
                             const fmi2CallbackFunctions *cb)
{
    fmi2Component c = f->Instantiate(name, fmi2CoSimulation, guid, uri, cb, 0, 0);
    if (c == NULL || f->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK
        || f->EnterInitializationMode(c) != fmi2OK || f->ExitInitializationMode(c) != fmi2OK) {
        fprintf(stderr, "instance %s did not start\n", name);
        exit(2);
    }
    return c;
}

static int memory(const Calls *f, const char *guid, const char *uri, const fmi2CallbackFunctions *cb,
                  long cycles, long saves)
{
    fmi2Component a = started(f, "a", guid, uri, cb);
    fmi2FMUstate s = NULL, first = NULL;
    long before = 0;
    for (long k = -20; k < cycles; ++k) {
        if (k == 0) before = resident_kB();
        fmi2Component c = started(f, "cycle", guid, uri, cb);
        if (f->DoStep(c, 0.0, 0.001, fmi2True) != fmi2OK || f->Terminate(c) != fmi2OK) return 2;
        f->FreeInstance(c);
    }
    printf("cycles_kB %ld\n", resident_kB() - before);
    for (long k = -20; k < saves; ++k) {
        if (k == 0) before = resident_kB();
        if (f->GetFMUstate(a, &s) != fmi2OK) return 2;
        if (k == -20) first = s;
    }
    printf("saves_kB %ld\nsame_state %d\n", resident_kB() - before, s == first);
    f->FreeFMUstate(a, &s);
    f->FreeInstance(a);
    printf("done\n");
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 5 && argc != 7) {
        fprintf(stderr, "usage: attack_host DIR MODEL_IDENTIFIER GUID INPUT_VR [CYCLES SAVES]\n");
        return 1;
    }
    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
    LOAD(Instantiate); LOAD(FreeInstance); LOAD(SetupExperiment); LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode); LOAD(Terminate); LOAD(SetDebugLogging); LOAD(GetReal); LOAD(SetReal);
    LOAD(GetInteger); LOAD(GetBoolean); LOAD(GetString); LOAD(SetInteger); LOAD(SetBoolean); LOAD(SetString);
    LOAD(GetFMUstate); LOAD(SetFMUstate); LOAD(FreeFMUstate); LOAD(SerializedFMUstateSize);
    LOAD(SerializeFMUstate); LOAD(DeSerializeFMUstate); LOAD(DoStep); LOAD(SetRealInputDerivatives);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    const char *guid = argv[3];
    fmi2ValueReference in_vr = (fmi2ValueReference)strtoul(argv[4], NULL, 10), vr0 = 0;
    fmi2Real value = 0.0, one = 1.0;
    fmi2Integer integer = 0, order = 1;
    fmi2Boolean boolean = 0;
    fmi2String string = NULL;
    if (argc == 7) {
        Calls calls = {Instantiate, SetupExperiment, EnterInitializationMode, ExitInitializationMode, DoStep,
                       Terminate, FreeInstance, GetFMUstate, FreeFMUstate};
        return memory(&calls, guid, uri, &cb, strtol(argv[5], NULL, 10), strtol(argv[6], NULL, 10));
    }

    SHOW("instantiate_model_exchange_is_null", Instantiate("me", fmi2ModelExchange, guid, uri, &cb, 0, 0) == NULL);
    SHOW("instantiate_wrong_guid_is_null", Instantiate("g", fmi2CoSimulation, "{not-the-guid}", uri, &cb, 0, 0) == NULL);
    fmi2Component a = Instantiate("a", fmi2CoSimulation, guid, uri, &cb, 0, 0);
    SHOW("instantiate", a != NULL);
    if (a == NULL) return 2;
    SHOW("instantiate_missing_resources_is_null",
         Instantiate("m", fmi2CoSimulation, guid, "file:///nonexistent/rom2fmu/resources", &cb, 0, 0) == NULL);
    SHOW("get_real_before_initialization", GetReal(a, &vr0, 1, &value));
    SHOW("terminate_before_initialization", Terminate(a));
    fmi2String nonsense[] = {"nonsense"}, known[] = {"logAll"};
    SHOW("debug_logging_unknown_category", SetDebugLogging(a, fmi2True, 1, nonsense));
    SHOW("debug_logging_known_category", SetDebugLogging(a, fmi2False, 1, known));
    SHOW("setup_experiment", SetupExperiment(a, fmi2False, 0.0, 0.0, fmi2True, 0.01));
    SHOW("enter_initialization", EnterInitializationMode(a));
    SHOW("exit_initialization", ExitInitializationMode(a));
    fmi2ValueReference undeclared[] = {4294967295u, 0x60000000u, 0x40000000u};
    for (int i = 0; i < 3; ++i) {
        char name[64];
        snprintf(name, sizeof name, "get_real_undeclared_%u", undeclared[i]);
        SHOW(name, GetReal(a, &undeclared[i], 1, &value));
        snprintf(name, sizeof name, "set_real_undeclared_%u", undeclared[i]);
        SHOW(name, SetReal(a, &undeclared[i], 1, &one));
    }
    SHOW("get_integer_1", GetInteger(a, &vr0, 1, &integer)); SHOW("get_integer_0", GetInteger(a, NULL, 0, NULL));
    SHOW("get_boolean_1", GetBoolean(a, &vr0, 1, &boolean)); SHOW("get_boolean_0", GetBoolean(a, NULL, 0, NULL));
    SHOW("get_string_1", GetString(a, &vr0, 1, &string)); SHOW("get_string_0", GetString(a, NULL, 0, NULL));
    SHOW("set_integer_1", SetInteger(a, &vr0, 1, &integer)); SHOW("set_integer_0", SetInteger(a, NULL, 0, NULL));
    SHOW("set_boolean_1", SetBoolean(a, &vr0, 1, &boolean)); SHOW("set_boolean_0", SetBoolean(a, NULL, 0, NULL));
    SHOW("set_string_1", SetString(a, &vr0, 1, &string)); SHOW("set_string_0", SetString(a, NULL, 0, NULL));

    fmi2FMUstate s = NULL, first;
    SHOW("get_state", GetFMUstate(a, &s));
    first = s;
    SHOW("get_state_again", GetFMUstate(a, &s));
    SHOW("get_state_updates_in_place", s == first);
    SHOW("set_state_null", SetFMUstate(a, NULL));
    void *foreign = calloc(1, 256);
    SHOW("set_state_foreign", SetFMUstate(a, foreign));
    size_t size = 0;
    SHOW("serialized_size", SerializedFMUstateSize(a, s, &size));
    fmi2Byte *bytes = (fmi2Byte *)malloc(size + 16);
    SHOW("serialize_too_small", SerializeFMUstate(a, s, bytes, size / 2));
    SHOW("serialize", SerializeFMUstate(a, s, bytes, size));
    fmi2FMUstate t = NULL;
    fmi2Byte garbage[200];
    memset(garbage, 0x5a, sizeof garbage);
    SHOW("deserialize_garbage", DeSerializeFMUstate(a, garbage, sizeof garbage, &t));
    SHOW("deserialize_header_only", DeSerializeFMUstate(a, bytes, 88, &t));
    SHOW("deserialize_truncated", DeSerializeFMUstate(a, bytes, size - 1, &t));
    bytes[30] ^= 1;  /* in the identity (from byte 24): another FMU's state */
    SHOW("deserialize_foreign", DeSerializeFMUstate(a, bytes, size, &t));
    bytes[30] ^= 1;
    SHOW("deserialize_null", DeSerializeFMUstate(a, NULL, size, &t));
    SHOW("deserialize", DeSerializeFMUstate(a, bytes, size, &t));
    fmi2Component b = Instantiate("b", fmi2CoSimulation, guid, uri, &cb, 0, 0);
    SHOW("second_instance", b != NULL);
    SHOW("set_state_of_a_in_b", SetFMUstate(b, t));
    SHOW("step_b", DoStep(b, 0.0, 0.005, fmi2True));
    SHOW("free_state_of_a_in_b", FreeFMUstate(b, &t));
    SHOW("free_state_null", FreeFMUstate(a, &t));
    SHOW("set_input", SetReal(a, &in_vr, 1, &one));
    SHOW("step", DoStep(a, 0.0, 0.005, fmi2True));
    SHOW("step_past_stop_time", DoStep(a, 0.005, 0.01, fmi2True));
    SHOW("set_state_back", SetFMUstate(a, s));
    SHOW("step_after_restore", DoStep(a, 0.0, 0.005, fmi2True));
    SHOW("free_state", FreeFMUstate(a, &s));
    SHOW("set_state_freed", SetFMUstate(a, first));
    SHOW("terminate", Terminate(a));
    SHOW("set_input_after_terminate", SetReal(a, &in_vr, 1, &one));
    SHOW("set_derivative_after_terminate", SetRealInputDerivatives(a, &in_vr, 1, &order, &one));
    SHOW("step_after_terminate", DoStep(a, 0.005, 0.001, fmi2True));
    SHOW("terminate_again", Terminate(a));
    SHOW("get_real_after_terminate", GetReal(a, &vr0, 1, &value));
    FreeInstance(a);
    FreeInstance(b);
    free(bytes);
    free(foreign);
    printf("done\n");
    return 0;
}
