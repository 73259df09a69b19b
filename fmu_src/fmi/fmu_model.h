/*
 * Interface between the generic FMI 2.0 wrapper and one model. The wrapper is three files:
 *
 *   fmi2_common.c  instantiation, logging, the shared state machine, get/set of variables, the
 *                  FMU state (get/set, serialisation), fmi2GetDirectionalDerivative (routed to
 *                  the model's hook)
 *   fmi2_cs.c      Co-Simulation: fmi2DoStep and the status functions
 *   fmi2_me.c      Model Exchange: time, continuous states, derivatives, event indicators,
 *                  event mode and continuous-time mode
 *
 * (fmi2_internal.h is what the three share.) The wrapper owns everything FMI: the state machine
 * (instantiated, initialization mode, then step complete for CS or event mode / continuous-time
 * mode for ME, terminated, error), the type, state and value checks of every get/set, logging,
 * and the FMU state. It reads and writes variables through the model's variable table (fmu_var,
 * one row per variable, value at an offset into fmu_model_data) and asks the model only for what
 * is physics: start values, initialisation, a communication step (CS), the derivatives, event
 * indicators and discrete-state updates (ME), the outputs and the reaction to changed parameters.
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

/* A continuous state of Model Exchange: indices into vars of the state and of its derivative
 * (whose XML row gets derivative="index of the state"). The order is the order of the state
 * vector of fmi2GetContinuousStates / fmi2GetDerivatives. */
typedef struct { int state, derivative; double nominal; } fmu_state_var;

typedef struct {
    const fmu_var *vars;          int n_vars;
    const fmu_state_var *states;  int n_states;      /* Model Exchange: the continuous states */
    int n_event_indicators;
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
    FMU_ST_STEP_COMPLETE = 1 << 2,      /* Co-Simulation, after initialisation */
    FMU_ST_TERMINATED = 1 << 3,
    FMU_ST_ERROR = 1 << 4,
    FMU_ST_EVENT_MODE = 1 << 5,         /* Model Exchange */
    FMU_ST_CONTINUOUS_TIME = 1 << 6     /* Model Exchange */
} fmu_machine_state;

#define FMU_LOG_CATEGORIES_MAX 16

typedef struct {
    char *instance_name;
    fmi2CallbackFunctions cb;      /* a copy; allocateMemory/freeMemory replaced by calloc/free if NULL */
    int log_category_on[FMU_LOG_CATEGORIES_MAX];   /* fmi2OK messages of that category are logged */
    int model_exchange;            /* fmi2Instantiate's fmuType: 1 fmi2ModelExchange, 0 fmi2CoSimulation */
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

/* Model Exchange. The continuous states are tables->states (n_states values); the wrapper has
 * checked the state (event or continuous-time mode), the array sizes and that every value set
 * is finite. */
fmi2Status fmu_model_set_time(fmu_instance *inst, double t);
void fmu_model_get_continuous_states(const fmu_instance *inst, double x[]);
/* x has passed the wrapper's checks; the model may refuse it (e.g. beyond its limits: return
 * fmi2Error after logging with fmu_log, states kept). */
fmi2Status fmu_model_set_continuous_states(fmu_instance *inst, const double x[]);
fmi2Status fmu_model_get_derivatives(fmu_instance *inst, double dx[]);
fmi2Status fmu_model_get_event_indicators(fmu_instance *inst, double z[]);
/* fmi2EnterEventMode (a new event instant begins) */
fmi2Status fmu_model_enter_event_mode(fmu_instance *inst);
/* One iteration of the event instant: the model fills the event info (the wrapper zeroed it). */
fmi2Status fmu_model_new_discrete_states(fmu_instance *inst, fmi2EventInfo *info);
fmi2Status fmu_model_completed_integrator_step(fmu_instance *inst, int *enter_event_mode);

/* fmi2GetDirectionalDerivative (both interfaces), after the wrapper's checks of the state and of
 * the arrays: the model returns fmi2OK with dvUnknown filled, or fmi2Error with the reason in why
 * (e.g. "not provided" while providesDirectionalDerivative is false). */
fmi2Status fmu_model_directional_derivative(fmu_instance *inst, const fmi2ValueReference vUnknown_ref[],
                                            size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                            const fmi2Real dvKnown[], fmi2Real dvUnknown[], char *why, size_t n);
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
