/*
 * Generic FMI 2.0 Co-Simulation wrapper (in the style of the Modelica Reference-FMUs: one shared
 * file for the FMI side over a small per-model file, here biped7_fmu.c).
 *
 * This file owns the whole FMI state machine
 *
 *     fmi2Instantiate -> instantiated -> fmi2EnterInitializationMode -> initialization mode
 *     -> fmi2ExitInitializationMode -> step complete (fmi2DoStep ...) -> fmi2Terminate -> terminated
 *
 * plus the error state: every call that returns fmi2Error leaves the instance in "error", where
 * only fmi2Get*, fmi2SetFMUstate (back to a saved state), fmi2Reset and fmi2FreeInstance remain
 * (fmi2Reset brings it back to "instantiated" with every start value). Getters return outputs of
 * the current state and inputs in every state they are allowed in, terminated and error too. It checks every call
 * against the state it is made in, checks every value reference, type, causality/variability and
 * value (finite, enumeration item, min/max) before anything is stored (an fmi2Set* call is all or
 * nothing: on error the previous values are kept), logs every error with the instance name and a
 * reason naming the variable and the value, and implements the FMU state (get/set and a
 * versioned, size-checked, checksummed serialisation).
 *
 * No globals: all mutable data lives in the fmu_instance allocated by fmi2Instantiate; several
 * instances in one process are independent.
 */
#include "fmu_model.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MSG_LEN 1024

/* ---- state machine ---------------------------------------------------------------------- */
#define ST_ALL (FMU_ST_INSTANTIATED | FMU_ST_INITIALIZATION | FMU_ST_STEP_COMPLETE | FMU_ST_TERMINATED | FMU_ST_ERROR)
#define MASK_SetDebugLogging ST_ALL
#define MASK_SetupExperiment FMU_ST_INSTANTIATED
#define MASK_EnterInitializationMode FMU_ST_INSTANTIATED
#define MASK_ExitInitializationMode FMU_ST_INITIALIZATION
#define MASK_Terminate FMU_ST_STEP_COMPLETE
#define MASK_Reset ST_ALL
#define MASK_Get (FMU_ST_INITIALIZATION | FMU_ST_STEP_COMPLETE | FMU_ST_TERMINATED | FMU_ST_ERROR)
#define MASK_Set (FMU_ST_INSTANTIATED | FMU_ST_INITIALIZATION | FMU_ST_STEP_COMPLETE)
#define MASK_GetFMUstate (FMU_ST_INSTANTIATED | FMU_ST_INITIALIZATION | FMU_ST_STEP_COMPLETE | FMU_ST_TERMINATED)
#define MASK_SetFMUstate ST_ALL
#define MASK_FreeFMUstate ST_ALL
#define MASK_Serialize ST_ALL
#define MASK_DoStep FMU_ST_STEP_COMPLETE
#define MASK_Status (FMU_ST_STEP_COMPLETE | FMU_ST_TERMINATED | FMU_ST_ERROR)

static const char *state_name(fmu_machine_state s)
{
    switch (s) {
    case FMU_ST_INSTANTIATED: return "instantiated";
    case FMU_ST_INITIALIZATION: return "initialization mode";
    case FMU_ST_STEP_COMPLETE: return "step complete";
    case FMU_ST_TERMINATED: return "terminated";
    case FMU_ST_ERROR: return "error";
    }
    return "unknown";
}

static void allowed_states(unsigned mask, char *buf, size_t n)
{
    static const fmu_machine_state all[] = {FMU_ST_INSTANTIATED, FMU_ST_INITIALIZATION, FMU_ST_STEP_COMPLETE,
                                            FMU_ST_TERMINATED, FMU_ST_ERROR};
    size_t i, len = 0;
    buf[0] = '\0';
    for (i = 0; i < sizeof all / sizeof all[0]; i++)
        if (mask & (unsigned)all[i]) {
            int k = snprintf(buf + len, n - len, "%s%s", len ? ", " : "", state_name(all[i]));
            if (k < 0 || (size_t)k >= n - len) break;
            len += (size_t)k;
        }
}

/* ---- logging ---------------------------------------------------------------------------- */
static int category_index(const fmu_tables *t, const char *category)
{
    int i;
    if (!category) return -1;
    for (i = 0; i < t->n_log_categories && i < FMU_LOG_CATEGORIES_MAX; i++)
        if (strcmp(t->log_categories[2 * i], category) == 0) return i;
    return -1;
}

static void vlog(fmu_instance *inst, fmi2Status status, const char *category, const char *fmt, va_list ap)
{
    char msg[MSG_LEN], esc[2 * MSG_LEN];
    size_t i, j;
    if (!inst || !inst->cb.logger) return;
    if (status == fmi2OK || status == fmi2Pending) {
        int k = category_index(fmu_model_tables(), category);
        if (k < 0 || !inst->log_category_on[k]) return;
    }
    vsnprintf(msg, sizeof msg, fmt, ap);
    /* the logger's message is itself a printf format: escape '%' */
    for (i = 0, j = 0; msg[i] && j + 2 < sizeof esc; i++) {
        if (msg[i] == '%') esc[j++] = '%';
        esc[j++] = msg[i];
    }
    esc[j] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, inst->instance_name ? inst->instance_name : "", status,
                    category ? category : "", esc);
}

void fmu_log(fmu_instance *inst, fmi2Status status, const char *category, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, category, fmt, ap);
    va_end(ap);
}

#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static fmi2Status error(fmu_instance *inst, const char *function, const char *fmt, ...)
{
    char msg[MSG_LEN];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmu_log(inst, fmi2Error, "logStatusError", "%s: %s", function, msg);
    return fmi2Error;
}

/* Every API function ends through here: an error moves the instance to the error state. */
static fmi2Status finish(fmu_instance *inst, fmi2Status status)
{
    if (inst && status == fmi2Error && inst->state != FMU_ST_ERROR) {
        inst->error_from = inst->state;
        inst->state = FMU_ST_ERROR;
    }
    return status;
}

static int check_state(fmu_instance *inst, const char *function, unsigned mask)
{
    char allowed[200];
    if ((unsigned)inst->state & mask) return 1;
    allowed_states(mask, allowed, sizeof allowed);
    error(inst, function, "not allowed in state %s (allowed in: %s)", state_name(inst->state), allowed);
    return 0;
}

#define BEGIN(F, MASK)                                                    \
    fmu_instance *inst = (fmu_instance *)c;                               \
    if (!inst) return fmi2Error;                                          \
    if (!check_state(inst, #F, MASK)) return finish(inst, fmi2Error)

/* ---- variables -------------------------------------------------------------------------- */
static const char *type_name(fmu_type t)
{
    switch (t) {
    case FMU_REAL: return "Real";
    case FMU_INTEGER: return "Integer";
    case FMU_BOOLEAN: return "Boolean";
    case FMU_ENUMERATION: return "Enumeration";
    }
    return "?";
}

static const char *kind_name(const fmu_var *v)
{
    if (v->causality == FMU_INDEPENDENT) return "the independent variable";
    if (v->causality == FMU_INPUT) return "an input";
    if (v->causality == FMU_PARAMETER) return v->variability == FMU_FIXED ? "a fixed parameter" : "a tunable parameter";
    if (v->causality == FMU_OUTPUT && v->initial == FMU_EXACT) return "a state (an output with initial=\"exact\")";
    if (v->causality == FMU_OUTPUT) return "a computed output";
    return "a local variable";
}

static const fmu_var *find_var(fmu_instance *inst, const char *function, fmi2ValueReference vr)
{
    const fmu_tables *t = fmu_model_tables();
    int i = fmu_model_find(vr);
    if (i < 0 || i >= t->n_vars) {
        error(inst, function, "unknown value reference %u", vr);
        return NULL;
    }
    return &t->vars[i];
}

/* fmi2Get/SetInteger serve Integer and Enumeration variables */
static int type_matches(const fmu_var *v, fmu_type asked)
{
    return v->type == asked || (asked == FMU_INTEGER && v->type == FMU_ENUMERATION);
}

static double *real_at(fmu_instance *inst, const fmu_var *v) { return (double *)((char *)&inst->data + v->offset); }
static int *int_at(fmu_instance *inst, const fmu_var *v) { return (int *)((char *)&inst->data + v->offset); }

/* May this variable be set in the current state? */
static int settable(fmu_instance *inst, const char *function, const fmu_var *v)
{
    const char *why = NULL;
    if (v->causality == FMU_INDEPENDENT) why = "it is set by fmi2SetupExperiment and fmi2DoStep";
    else if (v->causality == FMU_OUTPUT && v->initial != FMU_EXACT && v->initial != FMU_APPROX) why = "it is computed by the FMU";
    else if (inst->state == FMU_ST_STEP_COMPLETE) {
        if (v->causality == FMU_PARAMETER && v->variability == FMU_FIXED)
            why = "fixed parameters can only be set before fmi2ExitInitializationMode";
        else if (v->causality == FMU_OUTPUT)
            why = "a state's start value can only be set before fmi2ExitInitializationMode";
    }
    if (!why) return 1;
    error(inst, function, "cannot set %s, %s: %s (state %s)", v->name, kind_name(v), why, state_name(inst->state));
    return 0;
}

/* Is value an item of v's enumeration type? */
static int enum_has(const fmu_var *v, int value)
{
    const fmu_tables *t = fmu_model_tables();
    int i;
    for (i = 0; i < t->n_items; i++)
        if (strcmp(t->items[i].type, t->enums[v->enum_type].name) == 0 && t->items[i].value == value) return 1;
    return 0;
}

static void enum_items(const fmu_var *v, char *buf, size_t n)
{
    const fmu_tables *t = fmu_model_tables();
    size_t len = 0;
    int i;
    buf[0] = '\0';
    for (i = 0; i < t->n_items; i++)
        if (strcmp(t->items[i].type, t->enums[v->enum_type].name) == 0) {
            int k = snprintf(buf + len, n - len, "%s%s = %d", len ? ", " : "", t->items[i].name, t->items[i].value);
            if (k < 0 || (size_t)k >= n - len) break;
            len += (size_t)k;
        }
}

/* The checks every value passes before anything is stored. */
static fmi2Status check_value(fmu_instance *inst, const char *function, const fmu_var *v, double value)
{
    char items[600];
    const double old = v->type == FMU_REAL ? *real_at(inst, v) : (double)*int_at(inst, v);
    if (v->type == FMU_REAL && !isfinite(value))
        return error(inst, function, "%s = %s: not a finite number (value kept: %s)", v->name, shortest_num(value).s, shortest_num(old).s);
    if (v->enum_type >= 0 && !enum_has(v, (int)value)) {
        enum_items(v, items, sizeof items);
        return error(inst, function, "%s = %d: not one of the values of %s (%s); value kept: %d", v->name, (int)value,
                     fmu_model_tables()->enums[v->enum_type].name, items, (int)old);
    }
    if (value < v->min)
        return error(inst, function, "%s = %s: below its minimum %s (value kept: %s)", v->name, shortest_num(value).s,
                     shortest_num(v->min).s, shortest_num(old).s);
    if (value > v->max)
        return error(inst, function, "%s = %s: above its maximum %s (value kept: %s)", v->name, shortest_num(value).s,
                     shortest_num(v->max).s, shortest_num(old).s);
    if (!fmu_model_check_value(inst, v, value, items, sizeof items))
        return error(inst, function, "%s = %s rejected (value kept: %s): %s", v->name, shortest_num(value).s, shortest_num(old).s, items);
    return fmi2OK;
}

/* One fmi2Set* call: check all, then store all, then let the model react. */
static fmi2Status set_values(fmu_instance *inst, const char *function, fmu_type type, const fmi2ValueReference vr[],
                             size_t nvr, const double *rv, const fmi2Integer *iv, const fmi2Boolean *bv)
{
    size_t k;
    if (nvr == 0) return fmi2OK;
    if (!vr || (!rv && !iv && !bv)) return error(inst, function, "NULL array with nvr = %lu", (unsigned long)nvr);
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = find_var(inst, function, vr[k]);
        double value;
        if (!v) return fmi2Error;
        if (!type_matches(v, type))
            return error(inst, function, "%s (value reference %u) is of type %s, not %s", v->name, vr[k],
                         type_name(v->type), type_name(type));
        if (!settable(inst, function, v)) return fmi2Error;
        value = rv ? rv[k] : iv ? (double)iv[k] : (double)(bv[k] != fmi2False);
        if (check_value(inst, function, v, value) != fmi2OK) return fmi2Error;
    }
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = &fmu_model_tables()->vars[fmu_model_find(vr[k])];
        if (rv) *real_at(inst, v) = rv[k];
        else if (iv) *int_at(inst, v) = iv[k];
        else *int_at(inst, v) = bv[k] != fmi2False;
    }
    return fmu_model_values_changed(inst);
}

static fmi2Status get_values(fmu_instance *inst, const char *function, fmu_type type, const fmi2ValueReference vr[],
                             size_t nvr, double *rv, fmi2Integer *iv, fmi2Boolean *bv)
{
    size_t k;
    int need_outputs = 0;
    fmi2Status status = fmi2OK;
    if (nvr == 0) return fmi2OK;
    if (!vr || (!rv && !iv && !bv)) return error(inst, function, "NULL array with nvr = %lu", (unsigned long)nvr);
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = find_var(inst, function, vr[k]);
        if (!v) return fmi2Error;
        if (!type_matches(v, type))
            return error(inst, function, "%s (value reference %u) is of type %s, not %s", v->name, vr[k],
                         type_name(v->type), type_name(type));
        if (v->causality == FMU_OUTPUT && v->initial == FMU_CALCULATED) need_outputs = 1;
    }
    /* Computed outputs are always those of the current state and inputs, in every state where they
     * can be read: stale ones are recomputed, in the terminated and the error states too (an input set
     * before fmi2Terminate, or the state a failed call left, which is the one before it). In the
     * error state the model evaluates them as in the state the failing call was made in. */
    if (need_outputs) {
        const fmu_machine_state now = inst->state;
        const fmu_machine_state as = now == FMU_ST_ERROR ? inst->error_from : now;
        if (as != FMU_ST_INITIALIZATION && as != FMU_ST_STEP_COMPLETE && as != FMU_ST_TERMINATED)
            return error(inst, function, "computed outputs are not available: the instance entered the error state "
                         "in state %s, before fmi2EnterInitializationMode (no start values were taken); fmi2Reset it",
                         state_name(as));
        inst->state = as;
        status = fmu_model_update_outputs(inst);
        inst->state = now;
        if (status > fmi2Warning) return status;
    }
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = &fmu_model_tables()->vars[fmu_model_find(vr[k])];
        if (v->type == FMU_REAL && !isfinite(*real_at(inst, v)))
            return error(inst, function, "%s = %s: not a finite number at the current state and inputs (refused: "
                         "no value is returned non-finite)", v->name, shortest_num(*real_at(inst, v)).s);
    }
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = &fmu_model_tables()->vars[fmu_model_find(vr[k])];
        if (rv) rv[k] = *real_at(inst, v);
        else if (iv) iv[k] = *int_at(inst, v);
        else bv[k] = *int_at(inst, v) ? fmi2True : fmi2False;
    }
    return status;
}

/* ---- inquiry, instantiation ------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

static void *default_alloc(size_t n, size_t size) { return calloc(n, size); }
static void default_free(void *p) { free(p); }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmu_instance tmp, *inst;
    size_t len;
    int i;
    (void)fmuResourceLocation;
    (void)visible;
    /* a temporary instance, so that errors before allocation can be logged */
    memset(&tmp, 0, sizeof tmp);
    if (functions) tmp.cb = *functions;
    if (!tmp.cb.allocateMemory || !tmp.cb.freeMemory) {
        tmp.cb.allocateMemory = default_alloc;
        tmp.cb.freeMemory = default_free;
    }
    tmp.instance_name = (char *)(instanceName ? instanceName : "");
    tmp.state = FMU_ST_INSTANTIATED;
    if (!instanceName || !instanceName[0]) {
        error(&tmp, "fmi2Instantiate", "missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        error(&tmp, "fmi2Instantiate", "fmuType = %d: %s supports Co-Simulation (fmi2CoSimulation = %d) only",
              (int)fmuType, MODEL_IDENTIFIER, (int)fmi2CoSimulation);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        error(&tmp, "fmi2Instantiate", "fmuGUID = %s does not match this binary's %s (modelDescription.xml from another build?)",
              fmuGUID ? fmuGUID : "NULL", MODEL_GUID);
        return NULL;
    }
    inst = (fmu_instance *)tmp.cb.allocateMemory(1, sizeof *inst);
    len = strlen(instanceName) + 1;
    if (inst) {
        memcpy(inst, &tmp, sizeof *inst);
        inst->instance_name = (char *)tmp.cb.allocateMemory(len, 1);
    }
    if (!inst || !inst->instance_name) {
        if (inst) tmp.cb.freeMemory(inst);
        error(&tmp, "fmi2Instantiate", "out of memory");
        return NULL;
    }
    memcpy(inst->instance_name, instanceName, len);
    for (i = 0; i < FMU_LOG_CATEGORIES_MAX; i++) inst->log_category_on[i] = loggingOn != fmi2False;
    fmu_model_start_values(&inst->data);
    inst->state = FMU_ST_INSTANTIATED;
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    fmi2CallbackFreeMemory release;
    if (!inst) return;
    release = inst->cb.freeMemory;
    if (inst->instance_name) release(inst->instance_name);
    release(inst);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    /* nCategories = 0: every category on or off; else the listed ones (the others keep their
     * setting, which fmi2Instantiate initialises to its loggingOn) */
    const fmu_tables *t = fmu_model_tables();
    size_t k;
    int i;
    BEGIN(fmi2SetDebugLogging, MASK_SetDebugLogging);
    if (nCategories > 0 && !categories)
        return finish(inst, error(inst, "fmi2SetDebugLogging", "categories = NULL with nCategories = %lu", (unsigned long)nCategories));
    for (k = 0; k < nCategories; k++)
        if (category_index(t, categories[k]) < 0)
            return finish(inst, error(inst, "fmi2SetDebugLogging", "unknown log category %s",
                                      categories[k] ? categories[k] : "NULL"));
    if (nCategories == 0)
        for (i = 0; i < FMU_LOG_CATEGORIES_MAX; i++) inst->log_category_on[i] = loggingOn != fmi2False;
    for (k = 0; k < nCategories; k++) inst->log_category_on[category_index(t, categories[k])] = loggingOn != fmi2False;
    return fmi2OK;
}

/* ---- initialisation, termination, reset ------------------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    BEGIN(fmi2SetupExperiment, MASK_SetupExperiment);
    if (!isfinite(startTime))
        return finish(inst, error(inst, "fmi2SetupExperiment", "startTime = %g: not a finite number", startTime));
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return finish(inst, error(inst, "fmi2SetupExperiment", "stopTime = %g: must be a finite number >= startTime = %g",
                                  stopTime, startTime));
    if (toleranceDefined && !(isfinite(tolerance) && tolerance > 0))
        return finish(inst, error(inst, "fmi2SetupExperiment", "tolerance = %g: must be a finite number > 0", tolerance));
    inst->stop_time_defined = stopTimeDefined != fmi2False;
    inst->stop_time = stopTime;
    return finish(inst, fmu_model_setup_experiment(inst, toleranceDefined != fmi2False, tolerance, startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN(fmi2EnterInitializationMode, MASK_EnterInitializationMode);
    inst->state = FMU_ST_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    fmi2Status s;
    BEGIN(fmi2ExitInitializationMode, MASK_ExitInitializationMode);
    s = fmu_model_exit_initialization(inst);
    if (s <= fmi2Warning) inst->state = FMU_ST_STEP_COMPLETE;
    return finish(inst, s);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN(fmi2Terminate, MASK_Terminate);
    inst->state = FMU_ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN(fmi2Reset, MASK_Reset);
    fmu_model_start_values(&inst->data);
    inst->stop_time_defined = 0;
    inst->stop_time = 0;
    inst->state = FMU_ST_INSTANTIATED;
    return fmi2OK;
}

/* ---- getting and setting values --------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    BEGIN(fmi2GetReal, MASK_Get);
    return finish(inst, get_values(inst, "fmi2GetReal", FMU_REAL, vr, nvr, value, NULL, NULL));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    BEGIN(fmi2GetInteger, MASK_Get);
    return finish(inst, get_values(inst, "fmi2GetInteger", FMU_INTEGER, vr, nvr, NULL, value, NULL));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    BEGIN(fmi2GetBoolean, MASK_Get);
    return finish(inst, get_values(inst, "fmi2GetBoolean", FMU_BOOLEAN, vr, nvr, NULL, NULL, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    size_t k;
    BEGIN(fmi2GetString, MASK_Get);
    (void)value;
    if (nvr > 0 && !vr) return finish(inst, error(inst, "fmi2GetString", "vr = NULL with nvr = %lu", (unsigned long)nvr));
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = find_var(inst, "fmi2GetString", vr[k]);
        if (!v) return finish(inst, fmi2Error);
        return finish(inst, error(inst, "fmi2GetString", "%s (value reference %u) is of type %s, not String (%s has no String variables)",
                                  v->name, vr[k], type_name(v->type), MODEL_IDENTIFIER));
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BEGIN(fmi2SetReal, MASK_Set);
    return finish(inst, set_values(inst, "fmi2SetReal", FMU_REAL, vr, nvr, value, NULL, NULL));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    BEGIN(fmi2SetInteger, MASK_Set);
    return finish(inst, set_values(inst, "fmi2SetInteger", FMU_INTEGER, vr, nvr, NULL, value, NULL));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    BEGIN(fmi2SetBoolean, MASK_Set);
    return finish(inst, set_values(inst, "fmi2SetBoolean", FMU_BOOLEAN, vr, nvr, NULL, NULL, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    size_t k;
    BEGIN(fmi2SetString, MASK_Set);
    (void)value;
    if (nvr > 0 && !vr) return finish(inst, error(inst, "fmi2SetString", "vr = NULL with nvr = %lu", (unsigned long)nvr));
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = find_var(inst, "fmi2SetString", vr[k]);
        if (!v) return finish(inst, fmi2Error);
        return finish(inst, error(inst, "fmi2SetString", "%s (value reference %u) is of type %s, not String (%s has no String variables)",
                                  v->name, vr[k], type_name(v->type), MODEL_IDENTIFIER));
    }
    return fmi2OK;
}

/* ---- FMU state -------------------------------------------------------------------------- */
/* A snapshot: the model's data and the state machine. Serialised as the snapshot's bytes
 * followed by a 64-bit FNV-1a checksum of them. The header makes a blob self-describing: a
 * magic number, a format version, the snapshot's size and a hash of the GUID (which itself
 * hashes every source file, so a blob never crosses builds with a different layout). */
#define SNAP_MAGIC 0x42375331u   /* "B7S1" */
#define SNAP_VERSION 1u

typedef struct {
    uint32_t magic, version;
    uint64_t size;
    uint64_t guid_hash;
    int32_t machine_state;
    int32_t reserved;
    fmu_model_data data;
} fmu_snapshot;

static uint64_t fnv1a(const void *p, size_t n, uint64_t h)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; i++) { h ^= b[i]; h *= 1099511628211ull; }
    return h;
}
#define FNV_OFFSET 14695981039346656037ull

static uint64_t guid_hash(void) { return fnv1a(MODEL_GUID, strlen(MODEL_GUID), FNV_OFFSET); }

static int snapshot_ok(const fmu_snapshot *s)
{
    return s && s->magic == SNAP_MAGIC && s->version == SNAP_VERSION && s->size == sizeof(fmu_snapshot)
        && s->guid_hash == guid_hash();
}

static int machine_state_ok(int32_t s)
{
    return s == FMU_ST_INSTANTIATED || s == FMU_ST_INITIALIZATION || s == FMU_ST_STEP_COMPLETE || s == FMU_ST_TERMINATED;
}

/* The content of a state that enters an instance is checked as a setter checks values (a blob
 * with a recomputed checksum, or an FMUstate whose memory was written to, may hold anything): every
 * variable of the table (finite, named values, Booleans 0 or 1, min/max, the model's check), then
 * the model's own check and rebuild (fmu_model_state_restored) in a scratch instance. On success s
 * holds the rebuilt content. */
static fmi2Status validate_snapshot(fmu_instance *inst, const char *function, fmu_snapshot *s)
{
    const fmu_tables *t = fmu_model_tables();
    fmu_instance *tmp;
    char why[600];
    int i, ok;
    if (!machine_state_ok(s->machine_state))
        return error(inst, function, "invalid machine state %ld in the FMU state", (long)s->machine_state);
    tmp = (fmu_instance *)inst->cb.allocateMemory(1, sizeof *tmp);
    if (!tmp) return error(inst, function, "out of memory");
    memcpy(tmp, inst, sizeof *tmp);
    memcpy(&tmp->data, &s->data, sizeof tmp->data);
    tmp->state = (fmu_machine_state)s->machine_state;
    for (i = 0; i < t->n_vars; i++) {
        const fmu_var *v = &t->vars[i];
        const double value = v->type == FMU_REAL ? *real_at(tmp, v) : (double)*int_at(tmp, v);
        const char *bad = NULL;
        if (v->type == FMU_REAL && !isfinite(value)) bad = "not a finite number";
        else if (v->enum_type >= 0 && !enum_has(v, (int)value)) bad = "not one of its named values";
        else if (v->type == FMU_BOOLEAN && value != 0 && value != 1) bad = "a Boolean must be 0 or 1";
        else if (value < v->min) bad = "below its minimum";
        else if (value > v->max) bad = "above its maximum";
        else if (!fmu_model_check_value(tmp, v, value, why, sizeof why)) bad = why;
        if (bad) {
            char shown[40];
            if (v->type == FMU_REAL) snprintf(shown, sizeof shown, "%s", shortest_num(value).s);
            else snprintf(shown, sizeof shown, "%d", *int_at(tmp, v));
            inst->cb.freeMemory(tmp);
            return error(inst, function, "the FMU state holds %s = %s: %s; state refused", v->name, shown, bad);
        }
    }
    ok = fmu_model_state_restored(tmp, why, sizeof why);
    if (ok) memcpy(&s->data, &tmp->data, sizeof s->data);
    inst->cb.freeMemory(tmp);
    if (!ok) return error(inst, function, "the FMU state is inconsistent: %s; state refused", why);
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    fmu_snapshot *s;
    BEGIN(fmi2GetFMUstate, MASK_GetFMUstate);
    if (!FMUstate) return finish(inst, error(inst, "fmi2GetFMUstate", "FMUstate = NULL"));
    s = (fmu_snapshot *)*FMUstate;
    if (s && !snapshot_ok(s))
        return finish(inst, error(inst, "fmi2GetFMUstate", "*FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    if (!s) {
        s = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *s);
        if (!s) return finish(inst, error(inst, "fmi2GetFMUstate", "out of memory"));
    }
    memset(s, 0, sizeof *s);
    s->magic = SNAP_MAGIC;
    s->version = SNAP_VERSION;
    s->size = sizeof *s;
    s->guid_hash = guid_hash();
    s->machine_state = (int32_t)inst->state;
    memcpy(&s->data, &inst->data, sizeof s->data);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const fmu_snapshot *s = (const fmu_snapshot *)FMUstate;
    fmu_snapshot *w;
    fmi2Status status;
    BEGIN(fmi2SetFMUstate, MASK_SetFMUstate);
    if (!snapshot_ok(s) || !machine_state_ok(s->machine_state))
        return finish(inst, error(inst, "fmi2SetFMUstate", "FMUstate %s", s ? "is not an FMU state of this FMU" : "= NULL"));
    w = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *w);
    if (!w) return finish(inst, error(inst, "fmi2SetFMUstate", "out of memory"));
    memcpy(w, s, sizeof *w);
    status = validate_snapshot(inst, "fmi2SetFMUstate", w);
    if (status == fmi2OK) {
        memcpy(&inst->data, &w->data, sizeof inst->data);
        inst->state = (fmu_machine_state)w->machine_state;
    }
    inst->cb.freeMemory(w);
    return finish(inst, status);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2FreeFMUstate, MASK_FreeFMUstate);
    if (!FMUstate) return finish(inst, error(inst, "fmi2FreeFMUstate", "FMUstate = NULL"));
    if (*FMUstate) {
        if (!snapshot_ok((const fmu_snapshot *)*FMUstate))
            return finish(inst, error(inst, "fmi2FreeFMUstate", "*FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
        inst->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN(fmi2SerializedFMUstateSize, MASK_Serialize);
    if (!size) return finish(inst, error(inst, "fmi2SerializedFMUstateSize", "size = NULL"));
    if (!snapshot_ok((const fmu_snapshot *)FMUstate))
        return finish(inst, error(inst, "fmi2SerializedFMUstateSize", "FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    *size = sizeof(fmu_snapshot) + sizeof(uint64_t);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    const size_t need = sizeof(fmu_snapshot) + sizeof(uint64_t);
    uint64_t sum;
    BEGIN(fmi2SerializeFMUstate, MASK_Serialize);
    if (!snapshot_ok((const fmu_snapshot *)FMUstate))
        return finish(inst, error(inst, "fmi2SerializeFMUstate", "FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    if (!serializedState) return finish(inst, error(inst, "fmi2SerializeFMUstate", "serializedState = NULL"));
    if (size < need)
        return finish(inst, error(inst, "fmi2SerializeFMUstate", "size = %lu: the serialized state needs %lu bytes",
                                  (unsigned long)size, (unsigned long)need));
    memcpy(serializedState, FMUstate, sizeof(fmu_snapshot));
    sum = fnv1a(serializedState, sizeof(fmu_snapshot), FNV_OFFSET);
    memcpy(serializedState + sizeof(fmu_snapshot), &sum, sizeof sum);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate)
{
    const size_t need = sizeof(fmu_snapshot) + sizeof(uint64_t);
    const char *F = "fmi2DeSerializeFMUstate";
    fmu_snapshot head, *s, *w;
    uint64_t sum, stored;
    fmi2Status status;
    BEGIN(fmi2DeSerializeFMUstate, MASK_Serialize);
    if (!serializedState || !FMUstate)
        return finish(inst, error(inst, F, "%s = NULL", serializedState ? "FMUstate" : "serializedState"));
    if (size != need)
        return finish(inst, error(inst, F, "the serialized state has %lu bytes, a %s state has %lu (truncated, or from another build)",
                                  (unsigned long)size, MODEL_IDENTIFIER, (unsigned long)need));
    memcpy(&head, serializedState, sizeof head);
    if (head.magic != SNAP_MAGIC)
        return finish(inst, error(inst, F, "bad magic number 0x%08lx (expected 0x%08lx): not a serialized %s state",
                                  (unsigned long)head.magic, (unsigned long)SNAP_MAGIC, MODEL_IDENTIFIER));
    if (head.version != SNAP_VERSION || head.size != sizeof(fmu_snapshot))
        return finish(inst, error(inst, F, "serialized state format version %lu, size %lu: this FMU reads version %lu, size %lu",
                                  (unsigned long)head.version, (unsigned long)head.size, (unsigned long)SNAP_VERSION,
                                  (unsigned long)sizeof(fmu_snapshot)));
    if (head.guid_hash != guid_hash())
        return finish(inst, error(inst, F, "the serialized state comes from another FMU or build (GUID hash differs from %s)", MODEL_GUID));
    sum = fnv1a(serializedState, sizeof(fmu_snapshot), FNV_OFFSET);
    memcpy(&stored, serializedState + sizeof(fmu_snapshot), sizeof stored);
    if (sum != stored)
        return finish(inst, error(inst, F, "checksum mismatch (0x%016llx stored, 0x%016llx computed): the serialized state is corrupted",
                                  (unsigned long long)stored, (unsigned long long)sum));
    if (!machine_state_ok(head.machine_state))
        return finish(inst, error(inst, F, "invalid machine state %ld in the serialized state", (long)head.machine_state));
    s = (fmu_snapshot *)*FMUstate;
    if (s && !snapshot_ok(s))
        return finish(inst, error(inst, F, "*FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    w = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *w);
    if (!w) return finish(inst, error(inst, F, "out of memory"));
    memcpy(w, serializedState, sizeof *w);
    status = validate_snapshot(inst, F, w);
    if (status == fmi2OK && !s) {
        s = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *s);
        if (!s) status = error(inst, F, "out of memory");
    }
    if (status == fmi2OK) memcpy(s, w, sizeof *s);
    inst->cb.freeMemory(w);
    if (status != fmi2OK) return finish(inst, status);
    *FMUstate = s;
    return fmi2OK;
}

/* ---- not provided (capability flags false) ---------------------------------------------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    fmu_instance *inst = (fmu_instance *)c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (!inst) return fmi2Error;
    return finish(inst, error(inst, "fmi2GetDirectionalDerivative", "not provided (providesDirectionalDerivative = false)"));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!inst) return fmi2Error;
    return finish(inst, error(inst, "fmi2SetRealInputDerivatives", "not provided (canInterpolateInputs = false): inputs are held constant over a step"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    fmu_instance *inst = (fmu_instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!inst) return fmi2Error;
    return finish(inst, error(inst, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder = 0)"));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    fmu_instance *inst = (fmu_instance *)c;
    if (!inst) return fmi2Error;
    return finish(inst, error(inst, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending: nothing to cancel"));
}

/* ---- stepping --------------------------------------------------------------------------- */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    const char *F = "fmi2DoStep";
    double t;
    BEGIN(fmi2DoStep, MASK_DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    t = fmu_model_time(&inst->data);
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize))
        return finish(inst, error(inst, F, "communicationStepSize = %g: must be a finite number > 0", communicationStepSize));
    if (!isfinite(currentCommunicationPoint) || fabs(currentCommunicationPoint - t) > 1e-9 * (1 + fabs(t)))
        return finish(inst, error(inst, F, "currentCommunicationPoint = %s differs from the FMU's time %s",
                                  shortest_num(currentCommunicationPoint).s, shortest_num(t).s));
    if (inst->stop_time_defined && t + communicationStepSize > inst->stop_time + 1e-9 * (1 + fabs(inst->stop_time)))
        return finish(inst, error(inst, F, "a step of %s from t = %s passes the stop time %s set by fmi2SetupExperiment",
                                  shortest_num(communicationStepSize).s, shortest_num(t).s, shortest_num(inst->stop_time).s));
    return finish(inst, fmu_model_do_step(inst, communicationStepSize));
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
