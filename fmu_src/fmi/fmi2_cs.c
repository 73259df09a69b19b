/*
 * Generic FMI 2.0 wrapper, Co-Simulation: fmi2DoStep (the model's fmu_model_do_step over one
 * communication step) and the status functions. The state machine, the variables and the FMU
 * state are shared with Model Exchange in fmi2_common.c.
 */
#include "fmi2_internal.h"

#include <math.h>
#include <stdio.h>

/* ---- not provided (capability flags false) ---------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!inst) return fmi2Error;
    return fmu_finish(inst, fmu_error(inst, "fmi2SetRealInputDerivatives", "not provided (canInterpolateInputs = false): inputs are held constant over a step"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!inst) return fmi2Error;
    return fmu_finish(inst, fmu_error(inst, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder = 0)"));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (!inst) return fmi2Error;
    return fmu_finish(inst, fmu_error(inst, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending: nothing to cancel"));
}

/* ---- stepping --------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    const char *F = "fmi2DoStep";
    double t;
    BEGIN_IF(fmi2DoStep, MASK_DoStep, 0);
    (void)noSetFMUStatePriorToCurrentPoint;
    t = fmu_model_time(&inst->data);
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize))
        return fmu_finish(inst, fmu_error(inst, F, "communicationStepSize = %g: must be a finite number > 0", communicationStepSize));
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - t) > 1e-9 * (1 + fabs(t)))
        return fmu_finish(inst, fmu_error(inst, F, "currentCommunicationPoint = %s differs from the FMU's time %s",
                                  shortest_num(currentCommunicationPoint).s, shortest_num(t).s));
    if (inst->stop_time_defined && t + communicationStepSize > inst->stop_time + 1e-9 * (1 + fabs(inst->stop_time)))
        return fmu_finish(inst, fmu_error(inst, F, "a step of %s from t = %s passes the stop time %s set by fmi2SetupExperiment",
                                  shortest_num(communicationStepSize).s, shortest_num(t).s, shortest_num(inst->stop_time).s));
    return fmu_finish(inst, fmu_model_do_step(inst, communicationStepSize));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    BEGIN(fmi2GetStatus, MASK_Status);
    (void)s; (void)value;
    return fmi2Discard;   /* fmi2DoStep is synchronous: there is never a pending status */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BEGIN(fmi2GetRealStatus, MASK_Status);
    if (s != fmi2LastSuccessfulTime || !value) return fmi2Discard;
    *value = fmu_model_time(&inst->data);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    BEGIN(fmi2GetIntegerStatus, MASK_Status);
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BEGIN(fmi2GetBooleanStatus, MASK_Status);
    if (s != fmi2Terminated || !value) return fmi2Discard;
    *value = fmi2False;   /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    BEGIN(fmi2GetStringStatus, MASK_Status);
    (void)s; (void)value;
    return fmi2Discard;
}
