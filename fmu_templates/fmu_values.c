/*
 * The FMI entry points the loader serves itself with the slave's struct (rom2fmu_protocol.h):
 * values (undeclared value references and the types the FMU does not have are refused here),
 * input derivatives, doStep's direct path and the status queries. FMU states: fmu_states.c.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_loader.h"

/* 1 if every value reference is declared (a count without an array is refused too). */
static int declared(Instance *in, const char *function, const fmi2ValueReference vr[], size_t nvr,
                    const void *values)
{
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        loader_log(in, fmi2Error, "%s: %zu values but no array", function, nvr);
        return 0;
    }
    for (size_t i = 0; i < nvr; ++i)
        if (vr[i] >= in->shared->n) {
            loader_log(in, fmi2Error, "%s: value reference %u is not declared (the FMU has 0 .. %llu)", function,
                       vr[i], (unsigned long long)in->shared->n - 1);
            return 0;
        }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (in->shared->mode == ROM2FMU_INSTANTIATED) {
        loader_log(in, fmi2Error, "fmi2GetReal: called before fmi2EnterInitializationMode");
        return fmi2Error;
    }
    if (!declared(in, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; ++i) value[i] = in->shared->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *in = instance_of(c);
    size_t i = 0;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (!declared(in, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    while (i < nvr && in->shared->settable[vr[i]] && isfinite(value[i])) ++i;
    if (i < nvr) FORWARD(c, SetReal(in_->inner, vr, nvr, value));  /* the slave decides, and says why */
    for (i = 0; i < nvr; ++i) {
        in->shared->values[vr[i]] = value[i];
        in->shared->invalid[vr[i]] = 0;
    }
    return fmi2OK;
}

/* The FMU has no Integer, Boolean or String variables: any value reference is undeclared. */
static fmi2Status no_such_type(fmi2Component c, const char *function, size_t nvr, const fmi2ValueReference vr[])
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (nvr == 0) return fmi2OK;
    loader_log(in, fmi2Error, "%s: value reference %u is not declared: the FMU has Real variables only",
               function, vr != NULL ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)value;
    return no_such_type(c, "fmi2GetInteger", nvr, vr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)value;
    return no_such_type(c, "fmi2GetBoolean", nvr, vr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    return no_such_type(c, "fmi2GetString", nvr, vr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void)value;
    return no_such_type(c, "fmi2SetInteger", nvr, vr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)value;
    return no_such_type(c, "fmi2SetBoolean", nvr, vr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return no_such_type(c, "fmi2SetString", nvr, vr);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *in = instance_of(c);
    fmi2Status status = fmi2OK;
    if (in == NULL) return fmi2Error;
    in->logged = fmi2OK;
    if (!declared(in, "fmi2SetRealInputDerivatives", vr, nvr, value) || (nvr > 0 && order == NULL)) {
        if (nvr > 0 && order == NULL) loader_log(in, fmi2Error, "fmi2SetRealInputDerivatives: no order array");
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; ++i)
        if (!in->shared->settable[vr[i]] || order[i] < 1) {
            loader_log(in, fmi2Error, "fmi2SetRealInputDerivatives: value reference %u order %d: %s; nothing set",
                       vr[i], (int)order[i], order[i] < 1 ? "orders start at 1"
                       : in->shared->mode >= ROM2FMU_TERMINATED ? "no input is set after fmi2Terminate or an error"
                       : "not an input");
            return fmi2Error;
        }
    for (size_t i = 0; i < nvr; ++i) {
        if (order[i] > 1) {
            if (value[i] != 0.0) {
                loader_log(in, fmi2Warning, "fmi2SetRealInputDerivatives: only first derivatives are used; "
                           "order %d of value reference %u ignored", (int)order[i], vr[i]);
                if (status < fmi2Warning) status = fmi2Warning;
            }
        } else if (isfinite(value[i])) {
            in->shared->slopes[vr[i]] = value[i];
        } else {
            in->shared->invalid[vr[i]] = in->shared->invalid[in->shared->n] = 1;  /* doStep says why it stops */
            loader_log(in, fmi2Error, "fmi2SetRealInputDerivatives: value reference %u: derivative %g is not "
                       "finite; the next doStep is refused until it is set again", vr[i], value[i]);
            status = fmi2Error;
        }
    }
    return status;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *in = instance_of(c);
    (void)vr; (void)order; (void)value;
    if (in == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    loader_log(in, fmi2Error, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *in = instance_of(c);
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (in == NULL) return fmi2Error;
    loader_log(in, fmi2Error, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *in = instance_of(c);
    fmi2Status status;
    if (in == NULL) return fmi2Error;
    if (direct_step(in, currentCommunicationPoint, communicationStepSize)) {
        in->discarded = fmi2False;
        in->last_successful_time = currentCommunicationPoint + communicationStepSize;
        return fmi2OK;
    }
    /* declined (misuse, a refused input, a failing step): through pythonfmu to do_step, which says why */
    enter_python(in);
    status = merged(in, real.DoStep(in->inner, currentCommunicationPoint, communicationStepSize,
                                    noSetFMUStatePriorToCurrentPoint));
    in->discarded = status == fmi2Discard;
    if (status <= fmi2Warning) in->last_successful_time = currentCommunicationPoint + communicationStepSize;
    else if (status == fmi2Discard) in->last_successful_time = currentCommunicationPoint;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    loader_log(in, fmi2Error, "fmi2CancelStep: doStep never returns fmi2Pending here (canRunAsynchronuously=false)");
    return fmi2Error;
}

/* Status queries: fmi2Terminated is true after a discarded doStep and fmi2LastSuccessfulTime is
 * the time the FMU stayed at, so a master such as fmpy stops instead of retrying the same step
 * for ever (a later doStep is still accepted); nothing else is available (fmi2Discard). */
static fmi2Status no_status(fmi2Component c, const char *function)
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    loader_log(in, fmi2Discard, "%s: this status is not available (doStep is synchronous)", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL) return no_status(c, "fmi2GetRealStatus");
    *value = in->last_successful_time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *in = instance_of(c);
    if (in == NULL) return fmi2Error;
    if (s != fmi2Terminated || value == NULL) return no_status(c, "fmi2GetBooleanStatus");
    *value = in->discarded;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}
