/*
 * Interface between the generic FMI 2.0 Co-Simulation wrapper (fmi2_cs.c) and one model.
 *
 * The wrapper owns everything FMI: the state machine (instantiated, initialization mode, step
 * complete, terminated, error), the type, state and value checks of every get/set, logging, and
 * the FMU state (get/set, serialisation). It reads and writes variables through the model's
 * variable table (fmu_var, one row per variable, value at an offset into fmu_model_data) and
 * asks the model only for what is physics: start values, initialisation, a communication step,
 * the outputs and the reaction to changed parameters.
 *
 * A model supplies fmu_config.h (MODEL_IDENTIFIER, MODEL_GUID, the struct fmu_model_data) and
 * implements the functions declared at the end of this file. C99, no globals: every instance
 * holds its own fmu_instance, the tables are read-only.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include "num_format.h"
#include <stddef.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "fmu_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- the variable table ----------------------------------------------------------------- */
typedef enum { FMU_REAL, FMU_INTEGER, FMU_BOOLEAN, FMU_ENUMERATION } fmu_type;
typedef enum { FMU_PARAMETER, FMU_INPUT, FMU_OUTPUT, FMU_LOCAL, FMU_INDEPENDENT } fmu_causality;
typedef enum { FMU_CONSTANT, FMU_FIXED, FMU_TUNABLE, FMU_DISCRETE, FMU_CONTINUOUS } fmu_variability;
typedef enum { FMU_INITIAL_NONE, FMU_EXACT, FMU_APPROX, FMU_CALCULATED } fmu_initial;
/* What a variable depends on, for the ModelStructure: computed outputs depend on the state and
 * the parameters (STATE) or also directly on the inputs (INPUTS); parameters are MODEL (the
 * outputs depend on them) or NUMERICS (they only steer the integration); NONE otherwise. */
typedef enum { FMU_DEP_NONE, FMU_DEP_STATE, FMU_DEP_INPUTS, FMU_DEP_MODEL, FMU_DEP_NUMERICS } fmu_deps;

typedef struct {
    const char *name;
    fmi2ValueReference vr;
    fmu_type type;                 /* Real: double; Integer, Boolean, Enumeration: int */
    int enum_type;                 /* index into the model's value lists (fmu_enum_type), -1 if none:
                                      an Enumeration's type, or the names of an Integer's values */
    fmu_causality causality;
    fmu_variability variability;
    fmu_initial initial;
    const char *unit;              /* NULL: dimensionless or mixed */
    double min, max;               /* -INFINITY / INFINITY: no bound */
    fmu_deps deps;
    size_t offset;                 /* where the value lives: offsetof(fmu_model_data, ...) */
    const char *description;
} fmu_var;

typedef struct { const char *type, *name; int value; const char *description; } fmu_enum_item;
typedef struct { const char *name, *description; } fmu_enum_type;
typedef struct { const char *name; int kg, m, s, rad; } fmu_unit;   /* SI base-unit exponents */

typedef struct {
    const fmu_var *vars;          int n_vars;
    const fmu_enum_type *enums;   int n_enums;
    const fmu_enum_item *items;   int n_items;
    const fmu_unit *units;        int n_units;
    const char *const *log_categories;   /* name, description pairs */
    int n_log_categories;
} fmu_tables;

/* ---- the instance (owned by the wrapper) -------------------------------------------------- */
typedef enum {
    FMU_ST_INSTANTIATED = 1 << 0,
    FMU_ST_INITIALIZATION = 1 << 1,
    FMU_ST_STEP_COMPLETE = 1 << 2,
    FMU_ST_TERMINATED = 1 << 3,
    FMU_ST_ERROR = 1 << 4
} fmu_machine_state;

#define FMU_LOG_CATEGORIES_MAX 16

typedef struct {
    char *instance_name;
    fmi2CallbackFunctions cb;      /* a copy; allocateMemory/freeMemory replaced by calloc/free if NULL */
    int log_category_on[FMU_LOG_CATEGORIES_MAX];   /* fmi2OK messages of that category are logged */
    fmu_machine_state state;
    fmu_machine_state error_from;  /* in the error state: the state the failing call was made in */
    int stop_time_defined;
    double stop_time;
    fmu_model_data data;           /* every value of the model: the part an FMU state saves */
} fmu_instance;

/* Logging for the model: errors and warnings always reach the logger, fmi2OK messages only if
 * their category is enabled (fmi2Instantiate's loggingOn, fmi2SetDebugLogging). The message is formatted here (printf), '%' escaped. */
void fmu_log(fmu_instance *inst, fmi2Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* ---- what a model implements ------------------------------------------------------------- */
const fmu_tables *fmu_model_tables(void);
/* Index into fmu_model_tables()->vars of the variable with value reference vr, -1 if none. */
int fmu_model_find(fmi2ValueReference vr);
/* Every variable to its start value; the instance's time to 0. */
void fmu_model_start_values(fmu_model_data *d);
double fmu_model_time(const fmu_model_data *d);
/* fmi2SetupExperiment: start time and, if defined, the importer's tolerance. */
fmi2Status fmu_model_setup_experiment(fmu_instance *inst, int tolerance_defined, double tolerance, double start_time);
/* A value that passed the generic checks (state, type, finite, enumeration range, min/max):
 * the model may reject it (return 0 with the reason in why; the wrapper logs it). */
int fmu_model_check_value(const fmu_instance *inst, const fmu_var *v, double value, char *why, size_t n);
/* After the values of one fmi2Set* call were stored: react (e.g. a mode switch). On error the
 * model restores the previous values. */
fmi2Status fmu_model_values_changed(fmu_instance *inst);
fmi2Status fmu_model_exit_initialization(fmu_instance *inst);
/* Make the outputs current (called before outputs are read). */
fmi2Status fmu_model_update_outputs(fmu_instance *inst);
/* One communication step of length h (h > 0 and finite, checked by the wrapper). */
fmi2Status fmu_model_do_step(fmu_instance *inst, double h);
/* An FMU state entering an instance (fmi2SetFMUstate, fmi2DeSerializeFMUstate), every variable of
 * which has passed the setters' checks (finite, named values, min/max, fmu_model_check_value):
 * inst is a scratch instance holding the candidate (its data and machine state). The model checks
 * the rest of the content (what no variable shows) and rebuilds what derives from the parameters,
 * trusting nothing it can recompute. Returns 0 with the reason in why to refuse the state. */
int fmu_model_state_restored(fmu_instance *inst, char *why, size_t n);

#ifdef __cplusplus
}
#endif
#endif
