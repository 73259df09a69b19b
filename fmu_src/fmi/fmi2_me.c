/*
 * Generic FMI 2.0 wrapper, Model Exchange: the importer integrates the model's continuous states
 * with its own solver and handles the events the model's event indicators report.
 *
 *     fmi2ExitInitializationMode -> event mode: fmi2NewDiscreteStates until newDiscreteStatesNeeded
 *     is false -> fmi2EnterContinuousTimeMode -> continuous-time mode: fmi2SetTime,
 *     fmi2SetContinuousStates, fmi2GetDerivatives, fmi2GetEventIndicators,
 *     fmi2CompletedIntegratorStep ... -> (an indicator changes sign, a time or step event)
 *     fmi2EnterEventMode -> event mode -> ...
 *
 * (the pattern of the Modelica Reference-FMUs' BouncingBall). This file checks the state, the
 * array sizes and the values (every continuous state set must be finite; the reason names the
 * state) and asks the model (fmu_model.h) for the rest. The state machine, the variables and the
 * FMU state are shared with Co-Simulation in fmi2_common.c.
 */
#include "fmi2_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static fmi2Status check_size(fmu_instance *inst, const char *function, const char *what, const void *array, size_t n,
                             size_t expected)
{
    if (n != expected)
        return fmu_error(inst, function, "%s = %lu: this model has %lu", what, (unsigned long)n, (unsigned long)expected);
    if (n > 0 && !array) return fmu_error(inst, function, "NULL array with %s = %lu", what, (unsigned long)n);
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    BEGIN_IF(fmi2SetTime, MASK_SetTime, 1);
    if (!isfinite(time)) return fmu_finish(inst, fmu_error(inst, "fmi2SetTime", "time = %s: not a finite number", shortest_num(time).s));
    return fmu_finish(inst, fmu_model_set_time(inst, time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    const char *F = "fmi2SetContinuousStates";
    const fmu_tables *t = fmu_model_tables();
    size_t k;
    BEGIN_IF(fmi2SetContinuousStates, MASK_SetContinuousStates, 1);
    if (check_size(inst, F, "nx", x, nx, (size_t)t->n_states) != fmi2OK) return fmu_finish(inst, fmi2Error);
    for (k = 0; k < nx; k++)
        if (!isfinite(x[k]))
            return fmu_finish(inst, fmu_error(inst, F, "x[%lu] (%s) = %s: not a finite number; states kept", (unsigned long)k,
                                              t->vars[t->states[k].state].name, shortest_num(x[k]).s));
    return fmu_finish(inst, fmu_model_set_continuous_states(inst, x));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    BEGIN_IF(fmi2GetContinuousStates, MASK_GetContinuousStates, 1);
    if (check_size(inst, "fmi2GetContinuousStates", "nx", x, nx, (size_t)fmu_model_tables()->n_states) != fmi2OK)
        return fmu_finish(inst, fmi2Error);
    fmu_model_get_continuous_states(inst, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    const fmu_tables *t = fmu_model_tables();
    size_t k;
    BEGIN_IF(fmi2GetNominalsOfContinuousStates, MASK_GetNominals, 1);
    if (check_size(inst, "fmi2GetNominalsOfContinuousStates", "nx", x_nominal, nx, (size_t)t->n_states) != fmi2OK)
        return fmu_finish(inst, fmi2Error);
    for (k = 0; k < nx; k++) x_nominal[k] = t->states[k].nominal;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    BEGIN_IF(fmi2GetDerivatives, MASK_GetDerivatives, 1);
    if (check_size(inst, "fmi2GetDerivatives", "nx", derivatives, nx, (size_t)fmu_model_tables()->n_states) != fmi2OK)
        return fmu_finish(inst, fmi2Error);
    return fmu_finish(inst, fmu_model_get_derivatives(inst, derivatives));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    BEGIN_IF(fmi2GetEventIndicators, MASK_GetEventIndicators, 1);
    if (check_size(inst, "fmi2GetEventIndicators", "ni", eventIndicators, ni,
                   (size_t)fmu_model_tables()->n_event_indicators) != fmi2OK)
        return fmu_finish(inst, fmi2Error);
    return fmu_finish(inst, fmu_model_get_event_indicators(inst, eventIndicators));
}

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    fmi2Status s;
    BEGIN_IF(fmi2EnterEventMode, MASK_EnterEventMode, 1);
    s = fmu_model_enter_event_mode(inst);
    if (s <= fmi2Warning) inst->state = FMU_ST_EVENT_MODE;
    return fmu_finish(inst, s);
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)
{
    BEGIN_IF(fmi2NewDiscreteStates, MASK_NewDiscreteStates, 1);
    if (!fmi2eventInfo) return fmu_finish(inst, fmu_error(inst, "fmi2NewDiscreteStates", "fmi2eventInfo = NULL"));
    memset(fmi2eventInfo, 0, sizeof *fmi2eventInfo);
    return fmu_finish(inst, fmu_model_new_discrete_states(inst, fmi2eventInfo));
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    BEGIN_IF(fmi2EnterContinuousTimeMode, MASK_EnterContinuousTimeMode, 1);
    inst->state = FMU_ST_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    int event = 0;
    fmi2Status s;
    BEGIN_IF(fmi2CompletedIntegratorStep, MASK_CompletedIntegratorStep, 1);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        return fmu_finish(inst, fmu_error(inst, "fmi2CompletedIntegratorStep", "%s = NULL",
                                          enterEventMode ? "terminateSimulation" : "enterEventMode"));
    s = fmu_model_completed_integrator_step(inst, &event);
    *enterEventMode = event ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;   /* the model never asks to end the simulation */
    return fmu_finish(inst, s);
}
