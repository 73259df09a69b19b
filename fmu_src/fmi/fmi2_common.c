/*
 * Generic FMI 2.0 wrapper, the part both interfaces share (in the style of the Modelica
 * Reference-FMUs: shared files for the FMI side over a small per-model file, here biped7_fmu.c).
 * fmi2_cs.c adds Co-Simulation, fmi2_me.c Model Exchange; fmu_model.h is the model's side.
 *
 * The state machine (masks in fmi2_internal.h):
 *
 *     fmi2Instantiate -> instantiated -> fmi2EnterInitializationMode -> initialization mode
 *     -> fmi2ExitInitializationMode -> CS: step complete (fmi2DoStep ...)
 *                                      ME: event mode <-> continuous-time mode
 *     -> fmi2Terminate -> terminated
 *
 * plus the error state: every call that returns fmi2Error leaves the instance in "error", where
 * only fmi2Get*, fmi2SetFMUstate (back to a saved state), fmi2Reset and fmi2FreeInstance remain
 * (fmi2Reset brings it back to "instantiated" with every start value). Getters return outputs of
 * the current state and inputs in every state they are allowed in, terminated and error too. This
 * file checks every call against the state it is made in, checks every value reference, type,
 * causality/variability and value (finite, enumeration item, min/max) before anything is stored
 * (an fmi2Set* call is all or nothing: on error the previous values are kept), logs every error
 * with the instance name and a reason naming the variable and the value, and implements the FMU
 * state (get/set and a versioned, size-checked, checksummed serialisation).
 *
 * No globals: all mutable data lives in the fmu_instance allocated by fmi2Instantiate; several
 * instances in one process are independent.
 */
#include "fmi2_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *fmu_state_name(fmu_machine_state s)
{
    switch (s) {
    case FMU_ST_INSTANTIATED: return "instantiated";
    case FMU_ST_INITIALIZATION: return "initialization mode";
    case FMU_ST_STEP_COMPLETE: return "step complete";
    case FMU_ST_EVENT_MODE: return "event mode";
    case FMU_ST_CONTINUOUS_TIME: return "continuous-time mode";
    case FMU_ST_TERMINATED: return "terminated";
    case FMU_ST_ERROR: return "error";
    }
    return "unknown";
}

static void allowed_states(unsigned mask, char *buf, size_t n)
{
    static const fmu_machine_state all[] = {FMU_ST_INSTANTIATED, FMU_ST_INITIALIZATION, FMU_ST_STEP_COMPLETE,
                                            FMU_ST_EVENT_MODE, FMU_ST_CONTINUOUS_TIME, FMU_ST_TERMINATED, FMU_ST_ERROR};
    size_t i, len = 0;
    buf[0] = '\0';
    for (i = 0; i < sizeof all / sizeof all[0]; i++)
        if (mask & (unsigned)all[i]) {
            int k = snprintf(buf + len, n - len, "%s%s", len ? ", " : "", fmu_state_name(all[i]));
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

fmi2Status fmu_error(fmu_instance *inst, const char *function, const char *fmt, ...)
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
fmi2Status fmu_finish(fmu_instance *inst, fmi2Status status)
{
    if (inst && status == fmi2Error && inst->state != FMU_ST_ERROR) {
        inst->error_from = inst->state;
        inst->state = FMU_ST_ERROR;
    }
    return status;
}

int fmu_check_state(fmu_instance *inst, const char *function, unsigned mask)
{
    char allowed[200];
    if ((unsigned)inst->state & mask) return 1;
    allowed_states(mask, allowed, sizeof allowed);
    fmu_error(inst, function, "not allowed in state %s (allowed in: %s)", fmu_state_name(inst->state), allowed);
    return 0;
}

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

const fmu_var *fmu_find_var(fmu_instance *inst, const char *function, fmi2ValueReference vr)
{
    const fmu_tables *t = fmu_model_tables();
    int i = fmu_model_find(vr);
    if (i < 0 || i >= t->n_vars) {
        fmu_error(inst, function, "unknown value reference %u", vr);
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
    if (v->causality == FMU_INDEPENDENT) why = "it is set by fmi2SetupExperiment and fmi2DoStep (Co-Simulation) or fmi2SetTime (Model Exchange)";
    else if (v->causality == FMU_OUTPUT && v->initial != FMU_EXACT && v->initial != FMU_APPROX) why = "it is computed by the FMU";
    else if (inst->state == FMU_ST_CONTINUOUS_TIME && v->causality != FMU_INPUT)
        why = "in continuous-time mode only inputs can be set (parameters and mode switches in event mode: fmi2EnterEventMode first)";
    else if (inst->state & ST_RUNNING) {
        if (v->causality == FMU_PARAMETER && v->variability == FMU_FIXED)
            why = "fixed parameters can only be set before fmi2ExitInitializationMode";
        else if (v->causality == FMU_OUTPUT)
            why = "a state's start value can only be set before fmi2ExitInitializationMode";
    }
    if (!why) return 1;
    fmu_error(inst, function, "cannot set %s, %s: %s (state %s)", v->name, kind_name(v), why, fmu_state_name(inst->state));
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
        return fmu_error(inst, function, "%s = %s: not a finite number (value kept: %s)", v->name, shortest_num(value).s, shortest_num(old).s);
    if (v->enum_type >= 0 && !enum_has(v, (int)value)) {
        enum_items(v, items, sizeof items);
        return fmu_error(inst, function, "%s = %d: not one of the values of %s (%s); value kept: %d", v->name, (int)value,
                     fmu_model_tables()->enums[v->enum_type].name, items, (int)old);
    }
    if (value < v->min)
        return fmu_error(inst, function, "%s = %s: below its minimum %s (value kept: %s)", v->name, shortest_num(value).s,
                     shortest_num(v->min).s, shortest_num(old).s);
    if (value > v->max)
        return fmu_error(inst, function, "%s = %s: above its maximum %s (value kept: %s)", v->name, shortest_num(value).s,
                     shortest_num(v->max).s, shortest_num(old).s);
    if (!fmu_model_check_value(inst, v, value, items, sizeof items))
        return fmu_error(inst, function, "%s = %s rejected (value kept: %s): %s", v->name, shortest_num(value).s, shortest_num(old).s, items);
    return fmi2OK;
}

/* One fmi2Set* call: check all, then store all, then let the model react. */
static fmi2Status set_values(fmu_instance *inst, const char *function, fmu_type type, const fmi2ValueReference vr[],
                             size_t nvr, const double *rv, const fmi2Integer *iv, const fmi2Boolean *bv)
{
    size_t k;
    if (nvr == 0) return fmi2OK;
    if (!vr || (!rv && !iv && !bv)) return fmu_error(inst, function, "NULL array with nvr = %lu", (unsigned long)nvr);
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = fmu_find_var(inst, function, vr[k]);
        double value;
        if (!v) return fmi2Error;
        if (!type_matches(v, type))
            return fmu_error(inst, function, "%s (value reference %u) is of type %s, not %s", v->name, vr[k],
                         type_name(v->type), type_name(type));
        if (!settable(inst, function, v)) return fmi2Error;
        /* fmi2Boolean has two values, fmi2True (1) and fmi2False (0): any other is refused, as in an
         * FMU state (validate_snapshot), not read as true */
        if (bv && bv[k] != fmi2False && bv[k] != fmi2True)
            return fmu_error(inst, function, "%s = %d: not a Boolean value (fmi2True = 1 or fmi2False = 0); value kept: %s",
                             v->name, (int)bv[k], *int_at(inst, v) ? "true" : "false");
        value = rv ? rv[k] : iv ? (double)iv[k] : (double)bv[k];
        if (check_value(inst, function, v, value) != fmi2OK) return fmi2Error;
    }
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = &fmu_model_tables()->vars[fmu_model_find(vr[k])];
        if (rv) *real_at(inst, v) = rv[k];
        else if (iv) *int_at(inst, v) = iv[k];
        else *int_at(inst, v) = bv[k] == fmi2True;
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
    if (!vr || (!rv && !iv && !bv)) return fmu_error(inst, function, "NULL array with nvr = %lu", (unsigned long)nvr);
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = fmu_find_var(inst, function, vr[k]);
        if (!v) return fmi2Error;
        if (!type_matches(v, type))
            return fmu_error(inst, function, "%s (value reference %u) is of type %s, not %s", v->name, vr[k],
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
        if (as != FMU_ST_INITIALIZATION && !(as & ST_RUNNING) && as != FMU_ST_TERMINATED)
            return fmu_error(inst, function, "computed outputs are not available: the instance entered the error state "
                         "in state %s, before fmi2EnterInitializationMode (no start values were taken); fmi2Reset it",
                         fmu_state_name(as));
        inst->state = as;
        status = fmu_model_update_outputs(inst);
        inst->state = now;
        if (status > fmi2Warning) return status;
    }
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = &fmu_model_tables()->vars[fmu_model_find(vr[k])];
        if (v->type == FMU_REAL && !isfinite(*real_at(inst, v)))
            return fmu_error(inst, function, "%s = %s: not a finite number at the current state and inputs (refused: "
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
        fmu_error(&tmp, "fmi2Instantiate", "missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        fmu_error(&tmp, "fmi2Instantiate", "fmuType = %d: %s supports Model Exchange (fmi2ModelExchange = %d) and "
                  "Co-Simulation (fmi2CoSimulation = %d)", (int)fmuType, MODEL_IDENTIFIER, (int)fmi2ModelExchange,
                  (int)fmi2CoSimulation);
        return NULL;
    }
    tmp.model_exchange = fmuType == fmi2ModelExchange;
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        fmu_error(&tmp, "fmi2Instantiate", "fmuGUID = %s does not match this binary's %s (modelDescription.xml from another build?)",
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
        fmu_error(&tmp, "fmi2Instantiate", "out of memory");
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
        return fmu_finish(inst, fmu_error(inst, "fmi2SetDebugLogging", "categories = NULL with nCategories = %lu", (unsigned long)nCategories));
    for (k = 0; k < nCategories; k++)
        if (category_index(t, categories[k]) < 0)
            return fmu_finish(inst, fmu_error(inst, "fmi2SetDebugLogging", "unknown log category %s",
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
        return fmu_finish(inst, fmu_error(inst, "fmi2SetupExperiment", "startTime = %g: not a finite number", startTime));
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return fmu_finish(inst, fmu_error(inst, "fmi2SetupExperiment", "stopTime = %g: must be a finite number >= startTime = %g",
                                  stopTime, startTime));
    if (toleranceDefined && !(isfinite(tolerance) && tolerance > 0))
        return fmu_finish(inst, fmu_error(inst, "fmi2SetupExperiment", "tolerance = %g: must be a finite number > 0", tolerance));
    inst->stop_time_defined = stopTimeDefined != fmi2False;
    inst->stop_time = stopTime;
    return fmu_finish(inst, fmu_model_setup_experiment(inst, toleranceDefined != fmi2False, tolerance, startTime));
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
    /* ME: the initial event instant follows (fmi2NewDiscreteStates until it settles) */
    if (s <= fmi2Warning) inst->state = inst->model_exchange ? FMU_ST_EVENT_MODE : FMU_ST_STEP_COMPLETE;
    return fmu_finish(inst, s);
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
    return fmu_finish(inst, get_values(inst, "fmi2GetReal", FMU_REAL, vr, nvr, value, NULL, NULL));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    BEGIN(fmi2GetInteger, MASK_Get);
    return fmu_finish(inst, get_values(inst, "fmi2GetInteger", FMU_INTEGER, vr, nvr, NULL, value, NULL));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    BEGIN(fmi2GetBoolean, MASK_Get);
    return fmu_finish(inst, get_values(inst, "fmi2GetBoolean", FMU_BOOLEAN, vr, nvr, NULL, NULL, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    size_t k;
    BEGIN(fmi2GetString, MASK_Get);
    (void)value;
    if (nvr > 0 && !vr) return fmu_finish(inst, fmu_error(inst, "fmi2GetString", "vr = NULL with nvr = %lu", (unsigned long)nvr));
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = fmu_find_var(inst, "fmi2GetString", vr[k]);
        if (!v) return fmu_finish(inst, fmi2Error);
        return fmu_finish(inst, fmu_error(inst, "fmi2GetString", "%s (value reference %u) is of type %s, not String (%s has no String variables)",
                                  v->name, vr[k], type_name(v->type), MODEL_IDENTIFIER));
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BEGIN(fmi2SetReal, MASK_Set);
    return fmu_finish(inst, set_values(inst, "fmi2SetReal", FMU_REAL, vr, nvr, value, NULL, NULL));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    BEGIN(fmi2SetInteger, MASK_Set);
    return fmu_finish(inst, set_values(inst, "fmi2SetInteger", FMU_INTEGER, vr, nvr, NULL, value, NULL));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    BEGIN(fmi2SetBoolean, MASK_Set);
    return fmu_finish(inst, set_values(inst, "fmi2SetBoolean", FMU_BOOLEAN, vr, nvr, NULL, NULL, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    size_t k;
    BEGIN(fmi2SetString, MASK_Set);
    (void)value;
    if (nvr > 0 && !vr) return fmu_finish(inst, fmu_error(inst, "fmi2SetString", "vr = NULL with nvr = %lu", (unsigned long)nvr));
    for (k = 0; k < nvr; k++) {
        const fmu_var *v = fmu_find_var(inst, "fmi2SetString", vr[k]);
        if (!v) return fmu_finish(inst, fmi2Error);
        return fmu_finish(inst, fmu_error(inst, "fmi2SetString", "%s (value reference %u) is of type %s, not String (%s has no String variables)",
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

/* a machine state a saved state may hold, in an instance of this interface */
static int machine_state_ok(const fmu_instance *inst, int32_t s)
{
    if (s == FMU_ST_INSTANTIATED || s == FMU_ST_INITIALIZATION || s == FMU_ST_TERMINATED) return 1;
    return inst->model_exchange ? (s == FMU_ST_EVENT_MODE || s == FMU_ST_CONTINUOUS_TIME) : s == FMU_ST_STEP_COMPLETE;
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
    if (!machine_state_ok(inst, s->machine_state))
        return fmu_error(inst, function, "invalid machine state %ld in the FMU state (for a %s instance)",
                         (long)s->machine_state, inst->model_exchange ? "Model Exchange" : "Co-Simulation");
    tmp = (fmu_instance *)inst->cb.allocateMemory(1, sizeof *tmp);
    if (!tmp) return fmu_error(inst, function, "out of memory");
    memcpy(tmp, inst, sizeof *tmp);
    memcpy(&tmp->data, &s->data, sizeof tmp->data);
    tmp->state = (fmu_machine_state)s->machine_state;
    /* every variable's own checks first (so that the variable named is the one at fault), then the
     * model's checks of the values together (its reason names the variable) */
    for (i = 0; i < 2 * t->n_vars; i++) {
        const fmu_var *v = &t->vars[i % t->n_vars];
        const double value = v->type == FMU_REAL ? *real_at(tmp, v) : (double)*int_at(tmp, v);
        const char *bad = NULL;
        if (i < t->n_vars) {
            if (v->type == FMU_REAL && !isfinite(value)) bad = "not a finite number";
            else if (v->enum_type >= 0 && !enum_has(v, (int)value)) bad = "not one of its named values";
            else if (v->type == FMU_BOOLEAN && value != 0 && value != 1) bad = "a Boolean must be 0 or 1";
            else if (value < v->min) bad = "below its minimum";
            else if (value > v->max) bad = "above its maximum";
        } else if (!fmu_model_check_value(tmp, v, value, why, sizeof why)) {
            inst->cb.freeMemory(tmp);
            return fmu_error(inst, function, "the FMU state's values are rejected: %s; state refused", why);
        }
        if (bad) {
            char shown[40];
            if (v->type == FMU_REAL) snprintf(shown, sizeof shown, "%s", shortest_num(value).s);
            else snprintf(shown, sizeof shown, "%d", *int_at(tmp, v));
            inst->cb.freeMemory(tmp);
            return fmu_error(inst, function, "the FMU state holds %s = %s: %s; state refused", v->name, shown, bad);
        }
    }
    ok = fmu_model_state_restored(tmp, why, sizeof why);
    if (ok) memcpy(&s->data, &tmp->data, sizeof s->data);
    inst->cb.freeMemory(tmp);
    if (!ok) return fmu_error(inst, function, "the FMU state is inconsistent: %s; state refused", why);
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    fmu_snapshot *s;
    BEGIN(fmi2GetFMUstate, MASK_GetFMUstate);
    if (!FMUstate) return fmu_finish(inst, fmu_error(inst, "fmi2GetFMUstate", "FMUstate = NULL"));
    s = (fmu_snapshot *)*FMUstate;
    if (s && !snapshot_ok(s))
        return fmu_finish(inst, fmu_error(inst, "fmi2GetFMUstate", "*FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    if (!s) {
        s = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *s);
        if (!s) return fmu_finish(inst, fmu_error(inst, "fmi2GetFMUstate", "out of memory"));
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
    if (!snapshot_ok(s) || !machine_state_ok(inst, s->machine_state))
        return fmu_finish(inst, fmu_error(inst, "fmi2SetFMUstate", "FMUstate %s", s ? "is not an FMU state of this FMU" : "= NULL"));
    w = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *w);
    if (!w) return fmu_finish(inst, fmu_error(inst, "fmi2SetFMUstate", "out of memory"));
    memcpy(w, s, sizeof *w);
    status = validate_snapshot(inst, "fmi2SetFMUstate", w);
    if (status == fmi2OK) {
        memcpy(&inst->data, &w->data, sizeof inst->data);
        inst->state = (fmu_machine_state)w->machine_state;
    }
    inst->cb.freeMemory(w);
    return fmu_finish(inst, status);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(fmi2FreeFMUstate, MASK_FreeFMUstate);
    if (!FMUstate) return fmu_finish(inst, fmu_error(inst, "fmi2FreeFMUstate", "FMUstate = NULL"));
    if (*FMUstate) {
        if (!snapshot_ok((const fmu_snapshot *)*FMUstate))
            return fmu_finish(inst, fmu_error(inst, "fmi2FreeFMUstate", "*FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
        inst->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN(fmi2SerializedFMUstateSize, MASK_Serialize);
    if (!size) return fmu_finish(inst, fmu_error(inst, "fmi2SerializedFMUstateSize", "size = NULL"));
    if (!snapshot_ok((const fmu_snapshot *)FMUstate))
        return fmu_finish(inst, fmu_error(inst, "fmi2SerializedFMUstateSize", "FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    *size = sizeof(fmu_snapshot) + sizeof(uint64_t);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    const size_t need = sizeof(fmu_snapshot) + sizeof(uint64_t);
    uint64_t sum;
    BEGIN(fmi2SerializeFMUstate, MASK_Serialize);
    if (!snapshot_ok((const fmu_snapshot *)FMUstate))
        return fmu_finish(inst, fmu_error(inst, "fmi2SerializeFMUstate", "FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    if (!serializedState) return fmu_finish(inst, fmu_error(inst, "fmi2SerializeFMUstate", "serializedState = NULL"));
    if (size < need)
        return fmu_finish(inst, fmu_error(inst, "fmi2SerializeFMUstate", "size = %lu: the serialized state needs %lu bytes",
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
        return fmu_finish(inst, fmu_error(inst, F, "%s = NULL", serializedState ? "FMUstate" : "serializedState"));
    if (size != need)
        return fmu_finish(inst, fmu_error(inst, F, "the serialized state has %lu bytes, a %s state has %lu (truncated, or from another build)",
                                  (unsigned long)size, MODEL_IDENTIFIER, (unsigned long)need));
    memcpy(&head, serializedState, sizeof head);
    if (head.magic != SNAP_MAGIC)
        return fmu_finish(inst, fmu_error(inst, F, "bad magic number 0x%08lx (expected 0x%08lx): not a serialized %s state",
                                  (unsigned long)head.magic, (unsigned long)SNAP_MAGIC, MODEL_IDENTIFIER));
    if (head.version != SNAP_VERSION || head.size != sizeof(fmu_snapshot))
        return fmu_finish(inst, fmu_error(inst, F, "serialized state format version %lu, size %lu: this FMU reads version %lu, size %lu",
                                  (unsigned long)head.version, (unsigned long)head.size, (unsigned long)SNAP_VERSION,
                                  (unsigned long)sizeof(fmu_snapshot)));
    if (head.guid_hash != guid_hash())
        return fmu_finish(inst, fmu_error(inst, F, "the serialized state comes from another FMU or build (GUID hash differs from %s)", MODEL_GUID));
    sum = fnv1a(serializedState, sizeof(fmu_snapshot), FNV_OFFSET);
    memcpy(&stored, serializedState + sizeof(fmu_snapshot), sizeof stored);
    if (sum != stored)
        return fmu_finish(inst, fmu_error(inst, F, "checksum mismatch (0x%016llx stored, 0x%016llx computed): the serialized state is corrupted",
                                  (unsigned long long)stored, (unsigned long long)sum));
    if (!machine_state_ok(inst, head.machine_state))
        return fmu_finish(inst, fmu_error(inst, F, "invalid machine state %ld in the serialized state (for a %s instance)",
                                          (long)head.machine_state, inst->model_exchange ? "Model Exchange" : "Co-Simulation"));
    s = (fmu_snapshot *)*FMUstate;
    if (s && !snapshot_ok(s))
        return fmu_finish(inst, fmu_error(inst, F, "*FMUstate is not an FMU state of %s", MODEL_IDENTIFIER));
    w = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *w);
    if (!w) return fmu_finish(inst, fmu_error(inst, F, "out of memory"));
    memcpy(w, serializedState, sizeof *w);
    status = validate_snapshot(inst, F, w);
    if (status == fmi2OK && !s) {
        s = (fmu_snapshot *)inst->cb.allocateMemory(1, sizeof *s);
        if (!s) status = fmu_error(inst, F, "out of memory");
    }
    if (status == fmi2OK) memcpy(s, w, sizeof *s);
    inst->cb.freeMemory(w);
    if (status != fmi2OK) return fmu_finish(inst, status);
    *FMUstate = s;
    return fmi2OK;
}

/* ---- directional derivatives: the model's hook (fmu_model_directional_derivative) ---------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    const char *F = "fmi2GetDirectionalDerivative";
    char why[MSG_LEN];
    size_t k;
    fmi2Status status;
    BEGIN(fmi2GetDirectionalDerivative, MASK_GetDirectionalDerivative);
    if ((nUnknown && (!vUnknown_ref || !dvUnknown)) || (nKnown && (!vKnown_ref || !dvKnown)))
        return fmu_finish(inst, fmu_error(inst, F, "NULL array with nUnknown = %lu, nKnown = %lu", (unsigned long)nUnknown,
                                          (unsigned long)nKnown));
    for (k = 0; k < nUnknown; k++) if (!fmu_find_var(inst, F, vUnknown_ref[k])) return fmu_finish(inst, fmi2Error);
    for (k = 0; k < nKnown; k++) {
        if (!fmu_find_var(inst, F, vKnown_ref[k])) return fmu_finish(inst, fmi2Error);
        if (!isfinite(dvKnown[k]))
            return fmu_finish(inst, fmu_error(inst, F, "dvKnown[%lu] = %s: not a finite number", (unsigned long)k,
                                              shortest_num(dvKnown[k]).s));
    }
    why[0] = '\0';
    status = fmu_model_directional_derivative(inst, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown, why,
                                              sizeof why);
    if (status > fmi2Warning) return fmu_finish(inst, fmu_error(inst, F, "%s", why));
    return status;
}
