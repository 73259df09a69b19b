/*
 * What the three files of the generic FMI 2.0 wrapper share (fmi2_common.c, fmi2_cs.c,
 * fmi2_me.c): the state machine's masks (which call is allowed in which state, after the state
 * tables of the FMI 2.0 standard, sections 3.2.3 and 4.2.4), the error path and the variable
 * lookup. Not part of the model's interface (that is fmu_model.h).
 */
#ifndef FMI2_INTERNAL_H
#define FMI2_INTERNAL_H

#include "fmu_model.h"

#define MSG_LEN 1024

/* ---- state machine ---------------------------------------------------------------------- */
#define ST_ME (FMU_ST_EVENT_MODE | FMU_ST_CONTINUOUS_TIME)
#define ST_RUNNING (FMU_ST_STEP_COMPLETE | ST_ME)   /* after initialisation, before fmi2Terminate */
#define ST_ALL (FMU_ST_INSTANTIATED | FMU_ST_INITIALIZATION | ST_RUNNING | FMU_ST_TERMINATED | FMU_ST_ERROR)
#define MASK_SetDebugLogging ST_ALL
#define MASK_SetupExperiment FMU_ST_INSTANTIATED
#define MASK_EnterInitializationMode FMU_ST_INSTANTIATED
#define MASK_ExitInitializationMode FMU_ST_INITIALIZATION
#define MASK_Terminate ST_RUNNING
#define MASK_Reset ST_ALL
#define MASK_Get (FMU_ST_INITIALIZATION | ST_RUNNING | FMU_ST_TERMINATED | FMU_ST_ERROR)
#define MASK_Set (FMU_ST_INSTANTIATED | FMU_ST_INITIALIZATION | ST_RUNNING)
#define MASK_GetFMUstate (FMU_ST_INSTANTIATED | FMU_ST_INITIALIZATION | ST_RUNNING | FMU_ST_TERMINATED)
#define MASK_SetFMUstate ST_ALL
#define MASK_FreeFMUstate ST_ALL
#define MASK_Serialize ST_ALL
#define MASK_GetDirectionalDerivative (FMU_ST_INITIALIZATION | ST_RUNNING | FMU_ST_TERMINATED | FMU_ST_ERROR)
/* Co-Simulation */
#define MASK_DoStep FMU_ST_STEP_COMPLETE
#define MASK_Status (FMU_ST_STEP_COMPLETE | FMU_ST_TERMINATED | FMU_ST_ERROR)
/* Model Exchange */
#define MASK_SetTime ST_ME
#define MASK_SetContinuousStates FMU_ST_CONTINUOUS_TIME
#define MASK_EnterEventMode ST_ME
#define MASK_NewDiscreteStates FMU_ST_EVENT_MODE
#define MASK_EnterContinuousTimeMode FMU_ST_EVENT_MODE
#define MASK_CompletedIntegratorStep FMU_ST_CONTINUOUS_TIME
#define MASK_GetDerivatives (ST_ME | FMU_ST_TERMINATED | FMU_ST_ERROR)
#define MASK_GetEventIndicators (FMU_ST_INITIALIZATION | ST_ME | FMU_ST_TERMINATED | FMU_ST_ERROR)
#define MASK_GetContinuousStates MASK_GetEventIndicators
#define MASK_GetNominals (FMU_ST_INSTANTIATED | ST_ME | FMU_ST_TERMINATED | FMU_ST_ERROR)

const char *fmu_state_name(fmu_machine_state s);

/* Logs "function: reason" as an error (category logStatusError) and returns fmi2Error. */
fmi2Status fmu_error(fmu_instance *inst, const char *function, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* Every API function ends through here: an error moves the instance to the error state. */
fmi2Status fmu_finish(fmu_instance *inst, fmi2Status status);
/* 1 if the call is allowed in the instance's state, else logs why (state and allowed states). */
int fmu_check_state(fmu_instance *inst, const char *function, unsigned mask);
/* The variable of a value reference, or NULL after logging "unknown value reference". */
const fmu_var *fmu_find_var(fmu_instance *inst, const char *function, fmi2ValueReference vr);

#define BEGIN(F, MASK)                                                    \
    fmu_instance *inst = (fmu_instance *)c;                               \
    if (!inst) return fmi2Error;                                          \
    if (!fmu_check_state(inst, #F, MASK)) return fmu_finish(inst, fmi2Error)

/* BEGIN for a function of one interface (ME 1: Model Exchange, 0: Co-Simulation): called on an
 * instance of the other, it is refused naming both. */
#define BEGIN_IF(F, MASK, ME)                                                                              \
    fmu_instance *inst = (fmu_instance *)c;                                                                \
    if (!inst) return fmi2Error;                                                                           \
    if (inst->model_exchange != (ME))                                                                      \
        return fmu_finish(inst, fmu_error(inst, #F, "not available: the instance was instantiated for %s "  \
                                          "(fmuType of fmi2Instantiate), and this function is %s's",       \
                                          inst->model_exchange ? "Model Exchange" : "Co-Simulation",       \
                                          (ME) ? "Model Exchange" : "Co-Simulation"));                     \
    if (!fmu_check_state(inst, #F, MASK)) return fmu_finish(inst, fmi2Error)

#endif
