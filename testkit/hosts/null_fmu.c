/*
 * A null FMI 2.0 co-simulation binary: every function a master calls, doing next to nothing
 * (setReal stores, doStep advances the time, getReal copies). benchmarks/bench_fmu.py drives it
 * exactly as it drives a network FMU, so its time per communication step is what the master
 * itself (fmpy, ctypes, the C host) costs, the floor under any FMU. Not copied into FMUs.
 *
 *   cc -shared -fPIC -O2 -I<fmpy>/c-code -o null.so null_fmu.c
 *
 * Value references 0 .. NULL_FMU_SIZE - 1 exist; any other is refused.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define NULL_FMU_SIZE 4096

typedef struct {
    fmi2Real values[NULL_FMU_SIZE];
    fmi2Real time;
} NullInstance;

#define UNUSED(x) (void)(x)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    UNUSED(instanceName); UNUSED(fmuType); UNUSED(fmuGUID); UNUSED(fmuResourceLocation);
    UNUSED(functions); UNUSED(visible); UNUSED(loggingOn);
    return calloc(1, sizeof(NullInstance));
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    UNUSED(c); UNUSED(on); UNUSED(n); UNUSED(categories);
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    UNUSED(toleranceDefined); UNUSED(tolerance); UNUSED(stopTimeDefined); UNUSED(stopTime);
    ((NullInstance *)c)->time = startTime;
    return fmi2OK;
}

#define NO_OP(name)                          \
    fmi2Status name(fmi2Component c)         \
    {                                        \
        UNUSED(c);                           \
        return fmi2OK;                       \
    }
NO_OP(fmi2EnterInitializationMode)
NO_OP(fmi2ExitInitializationMode)
NO_OP(fmi2Terminate)
NO_OP(fmi2Reset)
NO_OP(fmi2CancelStep)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    NullInstance *in = (NullInstance *)c;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] >= NULL_FMU_SIZE) return fmi2Error;
        value[i] = in->values[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    NullInstance *in = (NullInstance *)c;
    for (size_t i = 0; i < nvr; ++i) {
        if (vr[i] >= NULL_FMU_SIZE) return fmi2Error;
        in->values[vr[i]] = value[i];
    }
    return fmi2OK;
}

/* Integer, Boolean and String variables: none. */
#define NO_VARIABLES(name, type)                                                       \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) \
    {                                                                                  \
        UNUSED(c); UNUSED(vr); UNUSED(value);                                          \
        return nvr == 0 ? fmi2OK : fmi2Error;                                          \
    }
NO_VARIABLES(fmi2GetInteger, fmi2Integer)
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean)
NO_VARIABLES(fmi2GetString, fmi2String)
NO_VARIABLES(fmi2SetInteger, const fmi2Integer)
NO_VARIABLES(fmi2SetBoolean, const fmi2Boolean)
NO_VARIABLES(fmi2SetString, const fmi2String)

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    ((NullInstance *)c)->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

/* What a null FMU does not provide. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    UNUSED(c); UNUSED(s); UNUSED(size);
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size)
{
    UNUSED(c); UNUSED(s); UNUSED(bytes); UNUSED(size);
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s)
{
    UNUSED(c); UNUSED(bytes); UNUSED(size); UNUSED(s);
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    UNUSED(c); UNUSED(vUnknown); UNUSED(nUnknown); UNUSED(vKnown); UNUSED(nKnown); UNUSED(dvKnown);
    UNUSED(dvUnknown);
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    UNUSED(c); UNUSED(vr); UNUSED(nvr); UNUSED(order); UNUSED(value);
    return fmi2OK;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    UNUSED(c); UNUSED(vr); UNUSED(nvr); UNUSED(order); UNUSED(value);
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    UNUSED(c); UNUSED(s); UNUSED(value);
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((NullInstance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    UNUSED(c); UNUSED(s); UNUSED(value);
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    UNUSED(c);
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    UNUSED(c); UNUSED(s); UNUSED(value);
    return fmi2Discard;
}
