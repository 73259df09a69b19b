/*
 * The Biped7 model behind the generic FMI 2.0 wrapper (fmi/: fmi2_common.c, fmi2_cs.c for
 * Co-Simulation, fmi2_me.c for Model Exchange): the variable table of biped7_fmu_vars.h expanded
 * into the wrapper's fmu_var rows, and the mapping of the FMI life cycle onto the physics core
 * (biped7.h). This file knows no physics: every number comes from a core call.
 *
 *   fmi2ExitInitializationMode  b7_model_init(knee, parameters), then b7_sim_init from the
 *                               states' start values and the contacts (positions projected onto
 *                               the ground, velocities onto the contacts; a change > 1e-6 is
 *                               logged as a warning), then the outputs (b7_sim_outputs)
 *   fmi2DoStep                  b7_sim_step over the communication step (DOPRI5 with step
 *                               control, positions and velocities projected onto the contacts
 *                               after every internal step), then the forward dynamics at the new
 *                               point (failure, contact warnings); the other outputs when read
 *   contact_left/right changed  at once, at the current communication point, by the fmi2SetInteger
 *   after initialisation        call that changes them (both feet of one call switch together):
 *                               b7_sim_set_contacts (an added contact must stand on the ground
 *                               within contact_tolerance, is anchored there and the plastic
 *                               impact map applied; a removed contact frees the foot)
 * Model Exchange (the importer integrates X, X' with its own solver):
 *   fmi2GetDerivatives          [X', X''], X'' = b7_forward_dynamics in the current mode with the
 *                               Baumgarte terms of baumgarte_alpha, baumgarte_beta
 *                               (b7_forward_dynamics_stabilized; zero on the contacts); the outputs
 *                               ddq*, F* are the same numbers
 *   fmi2GetEventIndicators      contact_auto: b7_event_indicators (heights of free corners, normal
 *                               forces of active ones) minus the thresholds b7_event_thresholds
 *                               (set at every event, cleared in fmi2CompletedIntegratorStep);
 *                               contact_auto false: 1, 1, 1, 1 (no state events)
 *   fmi2NewDiscreteStates       contact_auto: the indicators that triggered (b7_event_trigger) go
 *                               to b7_contact_resolve (unilateral impact, mode selection, states
 *                               projected onto the new mode), as fmi2DoStep's integrator does at a
 *                               located event; valuesOfContinuousStatesChanged when X or X' changed
 *                               (also by a mode switch of contact_left/right set in event mode);
 *                               newDiscreteStatesNeeded while an indicator of the new mode still
 *                               triggers (at most B7_MAX_CLOSE_EVENTS iterations, then an error)
 * On any core error the previous state and values are kept and the core's reason is logged.
 */
#include "fmu_model.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* ---- the table, expanded ---------------------------------------------------------------- */
#define NOUNIT NULL
#define NOMIN (-INFINITY)
#define NOMAX INFINITY
#define NOSTART NAN

enum {
#define B7_ENUM(name, description) B7E_##name,
#include "biped7_fmu_vars.h"
    B7E_COUNT
};

enum {
#define B7_VAR(name, ...) B7V_##name,
#include "biped7_fmu_vars.h"
    B7V_COUNT
};

#define B7T_REAL FMU_REAL, -1
#define B7T_INTEGER FMU_INTEGER, -1
#define B7T_BOOLEAN FMU_BOOLEAN, -1
/* named Integers: Integer in the XML, their values checked against the list B7_ITEM gives */
#define B7T_KneeType FMU_INTEGER, B7E_KneeType
#define B7T_ContactKind FMU_INTEGER, B7E_ContactKind
#define B7B_REAL FMU_REAL
#define B7B_INTEGER FMU_INTEGER
#define B7B_BOOLEAN FMU_BOOLEAN
#define B7B_KneeType FMU_INTEGER
#define B7B_ContactKind FMU_INTEGER
#define B7SIZE_REAL sizeof(double)
#define B7SIZE_INTEGER sizeof(int)
#define B7SIZE_BOOLEAN sizeof(int)
#define B7SIZE_KneeType sizeof(int)
#define B7SIZE_ContactKind sizeof(int)
#define B7I_EXACT FMU_EXACT
#define B7I_CALCULATED FMU_CALCULATED
#define B7I_NONE FMU_INITIAL_NONE
#define B7D_NONE FMU_DEP_NONE
#define B7D_STATE FMU_DEP_STATE
#define B7D_INPUTS FMU_DEP_INPUTS
#define B7D_MODEL FMU_DEP_MODEL
#define B7D_NUMERICS FMU_DEP_NUMERICS

/* compile-time check: the storage of each variable has the size of its type */
#define B7_VAR(name, vr, type, causality, variability, initial, unit, start, min, max, deps, storage, description) \
    typedef char b7_storage_check_##name[sizeof(((fmu_model_data *)0)->storage) == B7SIZE_##type ? 1 : -1];
#include "biped7_fmu_vars.h"

static const fmu_var vars[] = {
#define B7_VAR(name, vr, type, causality, variability, initial, unit, start, min, max, deps, storage, description) \
    {#name, vr, B7T_##type, FMU_##causality, FMU_##variability, B7I_##initial, unit, min, max, B7D_##deps, \
     offsetof(fmu_model_data, storage), description},
#include "biped7_fmu_vars.h"
};

static const fmu_enum_type enums[] = {
#define B7_ENUM(name, description) {#name, description},
#include "biped7_fmu_vars.h"
};

static const fmu_enum_item items[] = {
#define B7_ITEM(type, name, value, description) {#type, #name, value, description},
#include "biped7_fmu_vars.h"
};

static const fmu_unit units[] = {
#define B7_UNIT(name, kg, m, s, rad) {name, kg, m, s, rad},
#include "biped7_fmu_vars.h"
};

static const char *const log_categories[] = {
    "logEvents", "mode switches and contact events (contact_auto: one line per corner: time, foot, corner, what, impulse), the projection of the initial state",
    "logStatusWarning", "notices of conditions the model handles by its documented rule (the call returns fmi2OK) and warnings (the call returns fmi2Warning: a start the FMU moved onto the contacts); always logged",
    "logStatusError", "errors (always logged)",
};

static const fmu_state_var states[] = {
#define B7_STATE(state, derivative, nominal) {B7V_##state, B7V_##derivative, nominal},
#include "biped7_fmu_vars.h"
};
typedef char b7_states_check[sizeof states / sizeof states[0] == 2 * B7_NX ? 1 : -1];

static const fmu_tables tables = {
    vars, (int)(sizeof vars / sizeof vars[0]),
    states, (int)(sizeof states / sizeof states[0]),
    B7_NIND,
    enums, (int)(sizeof enums / sizeof enums[0]),
    items, (int)(sizeof items / sizeof items[0]),
    units, (int)(sizeof units / sizeof units[0]),
    log_categories, (int)(sizeof log_categories / sizeof log_categories[0] / 2),
};

const fmu_tables *fmu_model_tables(void) { return &tables; }

int fmu_model_find(fmi2ValueReference vr)
{
    switch (vr) {   /* a duplicate value reference is a duplicate case label: a compile error */
#define B7_VAR(name, vr, ...) case vr: return B7V_##name;
#include "biped7_fmu_vars.h"
    default: return -1;
    }
}

/* ---- start values ----------------------------------------------------------------------- */
static void store_start(fmu_model_data *d, size_t offset, fmu_type type, double value)
{
    if (isnan(value)) return;   /* NOSTART */
    if (type == FMU_REAL) *(double *)((char *)d + offset) = value;
    else *(int *)((char *)d + offset) = (int)value;
}

void fmu_model_start_values(fmu_model_data *d)
{
    /* D: the core's defaults, which the table's start column refers to */
    struct { b7_params p; b7_sim_options o; double X[B7_NX], Xd[B7_NX]; } D;
    b7_model m;
    b7_params_default(&D.p);
    b7_sim_options_default(&D.o);
    if (b7_model_init(&m, B7_RK, &D.p, NULL, 0) == B7_OK) b7_default_state(&m, D.X, D.Xd);
    else { memset(D.X, 0, sizeof D.X); memset(D.Xd, 0, sizeof D.Xd); }
    memset(d, 0, sizeof *d);
#define B7_VAR(name, vr, type, causality, variability, initial, unit, start, min, max, deps, storage, description) \
    store_start(d, offsetof(fmu_model_data, storage), B7B_##type, (double)(start));
#include "biped7_fmu_vars.h"
    d->outputs_stale = 1;
    d->forces_unique = 1;
}

double fmu_model_time(const fmu_model_data *d) { return d->sim.t; }

/* ---- helpers ---------------------------------------------------------------------------- */
#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
static fmi2Status fail(fmu_instance *inst, const char *fmt, ...)
{
    char msg[2 * B7_REASON_LEN];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmu_log(inst, fmi2Error, "logStatusError", "%s", msg);
    return fmi2Error;
}

static const char *kind_name(int k) { return b7_contact_name((b7_contact)k); }

/* the name of the variable stored at an offset (for messages about the state) */
static const char *name_at(size_t offset)
{
    int i;
    for (i = 0; i < (int)(sizeof vars / sizeof vars[0]); i++)
        if (vars[i].offset == offset) return vars[i].name;
    return "?";
}

fmi2Status fmu_model_setup_experiment(fmu_instance *inst, int tolerance_defined, double tolerance, double start_time)
{
    fmu_model_data *d = &inst->data;
    if (tolerance_defined) {
        b7_sim_options o = d->o;
        char reason[B7_REASON_LEN];
        o.tolerance = tolerance;
        if (b7_sim_options_check(&o, reason, sizeof reason) != B7_OK)
            return fail(inst, "fmi2SetupExperiment: tolerance = %g taken as solver_tolerance: %s", tolerance, reason);
        d->o.tolerance = tolerance;
        fmu_log(inst, fmi2OK, "logEvents", "solver_tolerance = %g (the tolerance of fmi2SetupExperiment)", tolerance);
    }
    d->sim.t = start_time;
    return fmi2OK;
}

int fmu_model_check_value(const fmu_instance *inst, const fmu_var *v, double value, char *why, size_t n)
{
    const size_t o0 = offsetof(fmu_model_data, o);
    if (v->offset >= o0 && v->offset < o0 + sizeof(b7_sim_options)) {
        b7_sim_options o = inst->data.o;
        if (v->type == FMU_REAL) *(double *)((char *)&o + (v->offset - o0)) = value;
        else *(int *)((char *)&o + (v->offset - o0)) = (int)value;
        if (b7_sim_options_check(&o, why, n) != B7_OK) return 0;
    }
    return 1;
}

/* ---- outputs ---------------------------------------------------------------------------- */
/* What the contact forces fd at s say, with track set (an accepted state): a stretch of redundant
 * contacts or of a foot needing more than friction (contact_auto) is logged once. Both are conditions
 * the model handles by its documented rule (minimum-norm forces, forces_unique false; the foot sticks,
 * contact_ok_L/R false): the notice is a logger message of status fmi2Warning (category
 * logStatusWarning, always delivered), the call's status stays fmi2OK (README_FMU.md "Status codes"). */
static fmi2Status contact_warnings(fmu_instance *inst, const b7_sim *s, const b7_fd_result *fd, int track)
{
    fmu_model_data *d = &inst->data;
    fmi2Status status = fmi2OK;
    d->forces_unique = !fd->redundant;
    if (track && fd->redundant && !d->redundant_reported) {
        fmu_log(inst, fmi2Warning, "logStatusWarning",
                "t = %s: the contact forces are not unique in mode (left %s, right %s): the %d contact rows have "
                "rank %d; the accelerations are unique, the forces reported are the minimum-norm ones "
                "(forces_unique = false until the rows are independent again)",
                shortest_num(s->t).s, kind_name(s->ct.kind[0]), kind_name(s->ct.kind[1]), fd->nrows, fd->rank);
        d->redundant_reported = 1;
    } else if (track && !fd->redundant) {
        d->redundant_reported = 0;
    }
    /* contact_auto: the feet slide where friction does not suffice (Coulomb friction, biped7_contact.c):
     * nothing to warn about; contact_ok_L/R stay a check (false while a foot slides: |Fx| = mu Fz) */
    d->solver_steps = s->n_steps > 2147483647L ? 2147483647 : (int)s->n_steps;
    d->solver_rejected = s->n_rejected > 2147483647L ? 2147483647 : (int)s->n_rejected;
    return status;
}

/* The outputs at s; with track set, the warnings of contact_warnings. On failure the reason is
 * written to why (the caller logs it with its context). */
static fmi2Status outputs_at(fmu_instance *inst, const b7_sim *s, int track, char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    char reason[B7_REASON_LEN];
    b7_outputs out;
    b7_status st;
    memset(&out, 0, sizeof out);   /* padding too: serialised states are deterministic */
    st = b7_sim_outputs(&d->m, s, &out, reason, sizeof reason);
    if (st == B7_OK && inst->model_exchange) {
        /* ME: the accelerations and forces are those of the stabilised dynamics (= fmi2GetDerivatives) */
        int f;
        st = b7_baumgarte_apply(&d->m, s->X, s->Xd, &s->ct, d->baumgarte_alpha, d->baumgarte_beta, &out.fd, reason,
                                sizeof reason);
        for (f = 0; f < 2 && st == B7_OK; f++) {
            out.cop_defined[f] = b7_center_of_pressure(&d->m, s->X, f, s->ct.kind[f], out.fd.F + 3 * f, &out.xCoP[f]);
            out.contact_ok[f] = b7_contact_ok(&d->m, s->X, f, s->ct.kind[f], out.fd.F + 3 * f);
        }
    }
    if (st == B7_OK) d->out = out;   /* on failure the previous outputs stay */
    if (st != B7_OK) {
        snprintf(why, n, "outputs at t = %s in mode (left %s, right %s): %s", shortest_num(s->t).s, kind_name(s->ct.kind[0]),
                 kind_name(s->ct.kind[1]), reason);
        return fmi2Error;
    }
    return contact_warnings(inst, s, &d->out.fd, track);
}

/* Not initialised yet: the state fmi2ExitInitializationMode will make of the start values (model
 * built, state projected onto the contacts, contact_auto's initial mode). */
static fmi2Status start_sim(fmu_instance *inst, b7_sim *s, char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    char reason[B7_REASON_LEN];
    b7_status st = b7_model_init(&d->m, (b7_knee)d->knee, &d->p, reason, sizeof reason);
    if (st == B7_OK)
        st = b7_sim_init(&d->m, s, &d->o, d->sim.t, d->sim.X, d->sim.Xd, (b7_contact)d->contact[0],
                         (b7_contact)d->contact[1], NULL, reason, sizeof reason);
    if (st != B7_OK) {
        snprintf(why, n, "outputs of the start values: %s", reason);
        return fmi2Error;
    }
    memcpy(s->Gamma, d->sim.Gamma, sizeof s->Gamma);
    if (d->o.contact_auto &&
        b7_contact_resolve(&d->m, s->t, s->X, s->Xd, s->Gamma, &s->ct, 0, NULL, reason, sizeof reason) != B7_OK) {
        snprintf(why, n, "outputs of the start values: contact_auto: %s", reason);
        return fmi2Error;
    }
    return fmi2OK;
}

/* The outputs of the current state (lazily: only when stale); the reason of a failure in why. */
static fmi2Status update_outputs(fmu_instance *inst, char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    fmi2Status status;
    if (!d->outputs_stale) return fmi2OK;
    if (inst->state == FMU_ST_INITIALIZATION) {
        b7_sim s;
        if (start_sim(inst, &s, why, n) != fmi2OK) return fmi2Error;
        status = outputs_at(inst, &s, 0, why, n);
    } else {
        /* ME in continuous-time mode: the solver's trial states are not logged (warnings of redundant
         * contacts or friction come from fmi2CompletedIntegratorStep, at the accepted states) */
        status = outputs_at(inst, &d->sim, inst->state != FMU_ST_CONTINUOUS_TIME, why, n);
    }
    if (status <= fmi2Warning) d->outputs_stale = 0;
    return status;
}

fmi2Status fmu_model_update_outputs(fmu_instance *inst)
{
    char why[2 * B7_REASON_LEN];
    fmi2Status status = update_outputs(inst, why, sizeof why);
    return status > fmi2Warning ? fail(inst, "%s", why) : status;
}

/* The event indicators' thresholds after an event or the start (contact_auto only: without it
 * there are no state events and a free corner may be anywhere) */
static void set_thresholds(fmu_model_data *d)
{
    if (d->o.contact_auto) b7_event_thresholds(&d->m, d->sim.X, d->sim.Xd, &d->sim.ct, 1, d->ev_thr);
    else memset(d->ev_thr, 0, sizeof d->ev_thr);
}

/* ---- initialisation --------------------------------------------------------------------- */
#define B7_FMU_START_CORRECTION_MAX 0.5   /* m or rad: the largest change of a start position by the projection */
fmi2Status fmu_model_exit_initialization(fmu_instance *inst)
{
    fmu_model_data *d = &inst->data;
    char reason[B7_REASON_LEN], why[2 * B7_REASON_LEN];
    double X0[B7_NX], Xd0[B7_NX], corr, dx = 0, dv = 0;
    int i, ix = 0, iv = 0;
    b7_sim s;
    fmi2Status status = fmi2OK, out_status;
    b7_status st = b7_model_init(&d->m, (b7_knee)d->knee, &d->p, reason, sizeof reason);
    if (st != B7_OK) return fail(inst, "fmi2ExitInitializationMode: %s", reason);
    memcpy(X0, d->sim.X, sizeof X0);
    memcpy(Xd0, d->sim.Xd, sizeof Xd0);
    st = b7_sim_init(&d->m, &s, &d->o, d->sim.t, X0, Xd0, (b7_contact)d->contact[0], (b7_contact)d->contact[1],
                     &corr, reason, sizeof reason);
    if (st != B7_OK)
        return fail(inst, "fmi2ExitInitializationMode: the initial state in mode (left %s, right %s) is rejected: %s",
                    kind_name(d->contact[0]), kind_name(d->contact[1]), reason);
    memcpy(s.Gamma, d->sim.Gamma, sizeof s.Gamma);   /* b7_sim_init starts with zero torques */
    if (d->o.contact_auto) {
        /* the initial mode selection again, with the torques that will act */
        st = b7_contact_resolve(&d->m, s.t, s.X, s.Xd, s.Gamma, &s.ct, 0, NULL, reason, sizeof reason);
        s.ind_valid = 0;
        if (st != B7_OK)
            return fail(inst, "fmi2ExitInitializationMode: contact_auto: no initial contact mode: %s", reason);
        if (s.ct.kind[0] != (b7_contact)d->contact[0] || s.ct.kind[1] != (b7_contact)d->contact[1])
            fmu_log(inst, fmi2OK, "logEvents", "t = %s: contact_auto: initial mode (left %s, right %s) from the given (left %s, right %s)",
                    shortest_num(s.t).s, kind_name(s.ct.kind[0]), kind_name(s.ct.kind[1]), kind_name(d->contact[0]),
                    kind_name(d->contact[1]));
    }
    for (i = 0; i < B7_NX; i++) {
        if (fabs(s.X[i] - X0[i]) > dx) { dx = fabs(s.X[i] - X0[i]); ix = i; }
        if (fabs(s.Xd[i] - Xd0[i]) > dv) { dv = fabs(s.Xd[i] - Xd0[i]); iv = i; }
    }
    /* a start far off the contacts is an error, not a pose the projection invents (legs wound past a
     * turn, hip below the ground): README_FMU.md "Limits" */
    if (dx > B7_FMU_START_CORRECTION_MAX)
        return fail(inst, "fmi2ExitInitializationMode: the start positions are far off the contacts (left %s, right %s): "
                    "placing them there would change %s by %.6g (%s -> %s), more than the %g (m or rad) a start may be "
                    "corrected; give a start closer to the contacts", kind_name(d->contact[0]), kind_name(d->contact[1]),
                    name_at(offsetof(fmu_model_data, sim.X[0]) + (size_t)ix * sizeof(double)), dx, shortest_num(X0[ix]).s,
                    shortest_num(s.X[ix]).s, B7_FMU_START_CORRECTION_MAX);
    if (dx > 1e-6) {
        fmu_log(inst, fmi2Warning, "logStatusWarning",
                "the start positions violate the contacts (left %s, right %s): projected onto them, largest change "
                "%.6g (m or rad) in %s (%s -> %s)", kind_name(d->contact[0]), kind_name(d->contact[1]), dx,
                name_at(offsetof(fmu_model_data, sim.X[0]) + (size_t)ix * sizeof(double)), shortest_num(X0[ix]).s,
                shortest_num(s.X[ix]).s);
        status = fmi2Warning;
    }
    if (dv > 1e-6) {
        fmu_log(inst, fmi2Warning, "logStatusWarning",
                "the start velocities violate the contacts (left %s, right %s): projected onto them, largest change "
                "%.6g (m/s or rad/s) in %s (%s -> %s)", kind_name(d->contact[0]), kind_name(d->contact[1]), dv,
                name_at(offsetof(fmu_model_data, sim.Xd[0]) + (size_t)iv * sizeof(double)), shortest_num(Xd0[iv]).s,
                shortest_num(s.Xd[iv]).s);
        status = fmi2Warning;
    }
    if (dx > 0 || dv > 0)
        fmu_log(inst, fmi2OK, "logEvents", "initial state projected onto the contacts: position change %.3g, velocity change %.3g",
                dx, dv);
    d->sim = s;
    d->initialized = 1;
    d->event_count = 0;
    d->contact_initial[0] = d->contact[0];
    d->contact_initial[1] = d->contact[1];
    d->friction_reported[0] = d->friction_reported[1] = 0;
    d->policy_reported = 0;
    memset(d->impulse, 0, sizeof d->impulse);
    d->redundant_reported = 0;
    set_thresholds(d);
    d->me_values_changed = 0;
    d->me_iterations = 0;
    d->outputs_stale = 1;
    out_status = outputs_at(inst, &d->sim, 1, why, sizeof why);
    if (out_status > fmi2Warning) {
        d->initialized = 0;
        return fail(inst, "fmi2ExitInitializationMode: the initial state cannot be simulated: %s", why);
    }
    d->outputs_stale = 0;
    return out_status > status ? out_status : status;
}

/* ---- mode switch ------------------------------------------------------------------------ */
fmi2Status fmu_model_values_changed(fmu_instance *inst)
{
    fmu_model_data *d = &inst->data;
    const b7_sim before = d->sim;
    const int old[2] = {(int)before.ct.kind[0], (int)before.ct.kind[1]};
    double imp[B7_MAXROWS], old_imp[B7_MAXROWS];
    char reason[B7_REASON_LEN], why[2 * B7_REASON_LEN];
    b7_kinematics k0;
    b7_status st;
    fmi2Status status;
    d->outputs_stale = 1;
    if ((inst->state != FMU_ST_STEP_COMPLETE && inst->state != FMU_ST_EVENT_MODE) || !d->initialized) return fmi2OK;
    if (d->o.contact_auto) {
        if (d->contact[0] == d->contact_initial[0] && d->contact[1] == d->contact_initial[1]) return fmi2OK;
        {
            const int want[2] = {d->contact[0], d->contact[1]};
            d->contact[0] = d->contact_initial[0];
            d->contact[1] = d->contact_initial[1];
            return fail(inst, "contact_left = %s, contact_right = %s at t = %s rejected: contact_auto is on, the FMU decides "
                        "the contacts itself (contact_left/contact_right are only the initial modes; the current ones are "
                        "mode_left = %s, mode_right = %s)", kind_name(want[0]), kind_name(want[1]), shortest_num(before.t).s,
                        kind_name(old[0]), kind_name(old[1]));
        }
    }
    if (d->contact[0] == old[0] && d->contact[1] == old[1]) return fmi2OK;
    st = b7_sim_set_contacts(&d->m, &d->sim, &d->o, (b7_contact)d->contact[0], (b7_contact)d->contact[1], imp,
                             reason, sizeof reason);
    if (st != B7_OK) {
        const int want[2] = {d->contact[0], d->contact[1]};
        d->contact[0] = old[0];
        d->contact[1] = old[1];
        return fail(inst, "mode switch at t = %s (left %s -> %s, right %s -> %s) rejected, contacts kept: %s",
                    shortest_num(before.t).s, kind_name(old[0]), kind_name(want[0]), kind_name(old[1]), kind_name(want[1]), reason);
    }
    memcpy(old_imp, d->impulse, sizeof old_imp);
    memcpy(d->impulse, imp, sizeof imp);
    status = update_outputs(inst, why, sizeof why);
    if (status > fmi2Warning) {
        const int want[2] = {d->contact[0], d->contact[1]};
        d->sim = before;
        d->contact[0] = old[0];
        d->contact[1] = old[1];
        memcpy(d->impulse, old_imp, sizeof old_imp);
        d->outputs_stale = 1;
        return fail(inst, "mode switch at t = %s to (left %s, right %s) undone, contacts kept: the new mode cannot be simulated: %s",
                    shortest_num(before.t).s, kind_name(want[0]), kind_name(want[1]), why);
    }
    b7_kinematics_eval(&d->m, before.X, before.Xd, &k0);
    if (inst->model_exchange) {
        /* the continuous states were re-initialised: fmi2NewDiscreteStates says so */
        d->me_values_changed = 1;
        set_thresholds(d);
    }
    fmu_log(inst, fmi2OK, "logEvents",
            "t = %s: mode switch (left %s -> %s, right %s -> %s); impulse left (%.6g N.s, %.6g N.s, %.6g N.m.s), "
            "right (%.6g N.s, %.6g N.s, %.6g N.m.s); kinetic energy %.9g J -> %.9g J",
            shortest_num(before.t).s, kind_name(old[0]), kind_name(d->contact[0]), kind_name(old[1]), kind_name(d->contact[1]),
            imp[0], imp[1], imp[2], imp[3], imp[4], imp[5], k0.Ekin, d->out.kin.Ekin);
    return status;
}

/* ---- stepping --------------------------------------------------------------------------- */
/* One logEvents line per corner that changed (time, foot, corner, what, impulse); an ill-posed
 * case resolved by the policy of biped7_contact.c is a logger warning naming time, foot and corner
 * (once per stretch), the call's status fmi2OK: the policy is the model's answer there. */
static fmi2Status log_events(fmu_instance *inst, const b7_event_log *log)
{
    static const char *const foot[2] = {"left", "right"}, *const corner[2] = {"heel", "toe"};
    fmi2Status status = fmi2OK;
    int i, c, ill = 0;
    for (i = 0; i < log->n; i++) {
        const b7_event *e = &log->ev[i];
        for (c = 0; c < B7_NCORNERS; c++) {
            const int f = c / 2;
            const char *what;
            if (e->what[c] == B7_EV_NONE) continue;
            what = (e->before[f] != B7_NONE && e->after[f] != B7_NONE) ? "roll-over"
                   : e->what[c] == B7_EV_TOUCHDOWN ? "touchdown" : "lift-off";
            fmu_log(inst, fmi2OK, "logEvents",
                    "event: t = %s s, foot = %s, corner = %s, what = %s, impulse = %.9g N.s, mode %s -> %s "
                    "(left %s -> %s, right %s -> %s), kinetic energy %.9g J -> %.9g J",
                    shortest_num(e->t).s, foot[f], corner[c % 2], what, e->impulse_n[c], kind_name(e->before[f]),
                    kind_name(e->after[f]), kind_name(e->before[0]), kind_name(e->after[0]), kind_name(e->before[1]),
                    kind_name(e->after[1]), e->Ekin_before, e->Ekin_after);
        }
        for (c = 0; c < 2; c++) {
            /* a foot that starts or stops sliding (Coulomb friction) without changing its corners */
            if (e->slip_before[c] == e->slip_after[c] || e->before[c] != e->after[c]) continue;
            fmu_log(inst, fmi2OK, "logEvents",
                    "event: t = %s s, foot = %s, corner = sole, what = %s, impulse = 0 N.s, mode %s -> %s "
                    "(left %s -> %s, right %s -> %s; slip %d -> %d), kinetic energy %.9g J -> %.9g J",
                    shortest_num(e->t).s, foot[c], e->slip_after[c] ? "slip" : "stick", kind_name(e->before[c]),
                    kind_name(e->after[c]), kind_name(e->before[0]), kind_name(e->after[0]), kind_name(e->before[1]),
                    kind_name(e->after[1]), e->slip_before[c], e->slip_after[c], e->Ekin_before, e->Ekin_after);
        }
        if (e->policy == B7_POLICY_FORCES_NONE || e->policy == B7_POLICY_IMPACT_NONE) ill = 1;
        if ((e->policy == B7_POLICY_FORCES_NONE || e->policy == B7_POLICY_IMPACT_NONE) && !inst->data.policy_reported) {
            const int pc = e->policy_corner >= 0 ? e->policy_corner : 0;
            inst->data.policy_reported = 1;
            fmu_log(inst, fmi2Warning, "logStatusWarning", "t = %s: contact_auto, %s %s: %s (mode now left %s, right %s)",
                    shortest_num(e->t).s, foot[pc / 2], corner[pc % 2], b7_policy_text(e->policy),
                    kind_name(e->after[0]), kind_name(e->after[1]));
        } else if (e->policy) {
            fmu_log(inst, fmi2OK, "logEvents", "t = %s: contact_auto: %s", shortest_num(e->t).s, b7_policy_text(e->policy));
        }
    }
    if (log->n_lost) {
        fmu_log(inst, fmi2OK, "logEvents", "%d more events in this step not logged", log->n_lost);
        ill = ill || inst->data.policy_reported;
    }
    /* a stretch of ill-posed events is warned once: until a communication step without one */
    if (!ill) inst->data.policy_reported = 0;
    return status;
}

fmi2Status fmu_model_do_step(fmu_instance *inst, double h)
{
    fmu_model_data *d = &inst->data;
    const double t0 = d->sim.t;
    char reason[B7_REASON_LEN];
    fmi2Status status;
    b7_event_log log;
    const double imp_before[B7_MAXROWS] = {d->sim.impulse[0], d->sim.impulse[1], d->sim.impulse[2],
                                           d->sim.impulse[3], d->sim.impulse[4], d->sim.impulse[5]};
    /* On error the core leaves the state unchanged (state kept); on success its end state is finite
     * and carries the forward dynamics there: the contact warnings come from their forces. The other
     * outputs are computed when read. */
    const b7_status st = b7_sim_step_events(&d->m, &d->sim, &d->o, h, d->o.contact_auto ? &log : NULL, reason,
                                            sizeof reason);
    if (st != B7_OK) return fail(inst, "fmi2DoStep from t = %s over %g s: %s; state kept", shortest_num(t0).s, h, reason);
    d->outputs_stale = 1;
    status = contact_warnings(inst, &d->sim, &d->sim.fd, 1);
    if (d->o.contact_auto) {
        const fmi2Status st_ev = log_events(inst, &log);
        if (st_ev > status) status = st_ev;
        if (memcmp(imp_before, d->sim.impulse, sizeof imp_before) != 0) memcpy(d->impulse, d->sim.impulse, sizeof d->impulse);
        d->event_count = d->sim.event_count > 2147483647L ? 2147483647 : (int)d->sim.event_count;
    }
    return status;
}

/* ---- Model Exchange --------------------------------------------------------------------- */
fmi2Status fmu_model_set_time(fmu_instance *inst, double t)
{
    inst->data.sim.t = t;   /* nothing depends on the time itself: the outputs stay current */
    return fmi2OK;
}

void fmu_model_get_continuous_states(const fmu_instance *inst, double x[])
{
    memcpy(x, inst->data.sim.X, B7_NX * sizeof x[0]);
    memcpy(x + B7_NX, inst->data.sim.Xd, B7_NX * sizeof x[0]);
}

fmi2Status fmu_model_set_continuous_states(fmu_instance *inst, const double x[])
{
    fmu_model_data *d = &inst->data;
    char reason[B7_REASON_LEN];
    if (b7_state_check(x, x + B7_NX, reason, sizeof reason) != B7_OK)
        return fail(inst, "fmi2SetContinuousStates at t = %s: %s; states kept", shortest_num(d->sim.t).s, reason);
    memcpy(d->sim.X, x, sizeof d->sim.X);
    memcpy(d->sim.Xd, x + B7_NX, sizeof d->sim.Xd);
    d->outputs_stale = 1;
    return fmi2OK;
}

/* ME calls that need the model built (after fmi2ExitInitializationMode) */
static int need_initialized(fmu_instance *inst, const char *function)
{
    if (inst->data.initialized) return 1;
    fail(inst, "%s: the instance was never initialised (the error state was entered before "
         "fmi2ExitInitializationMode succeeded); fmi2Reset it", function);
    return 0;
}

fmi2Status fmu_model_get_derivatives(fmu_instance *inst, double dx[])
{
    fmu_model_data *d = &inst->data;
    fmi2Status status;
    if (!need_initialized(inst, "fmi2GetDerivatives")) return fmi2Error;
    status = fmu_model_update_outputs(inst);
    if (status > fmi2Warning) return status;
    memcpy(dx, d->sim.Xd, B7_NX * sizeof dx[0]);
    memcpy(dx + B7_NX, d->out.fd.Xdd, B7_NX * sizeof dx[0]);
    return status;
}

/* the indicators of the current state, thresholds subtracted (contact_auto false: all 1) */
static fmi2Status indicators(fmu_instance *inst, const b7_sim *s, double z[B7_NIND])
{
    fmu_model_data *d = &inst->data;
    char reason[B7_REASON_LEN];
    int c;
    if (!d->o.contact_auto) {
        for (c = 0; c < B7_NIND; c++) z[c] = 1;
        return fmi2OK;
    }
    if (b7_event_indicators_all(&d->m, s->X, s->Xd, s->Gamma, &s->ct, z, reason, sizeof reason) != B7_OK)
        return fail(inst, "fmi2GetEventIndicators at t = %s in mode (left %s, right %s): %s", shortest_num(s->t).s,
                    kind_name(s->ct.kind[0]), kind_name(s->ct.kind[1]), reason);
    for (c = 0; c < B7_NIND; c++) z[c] -= d->ev_thr[c];
    return fmi2OK;
}

fmi2Status fmu_model_get_event_indicators(fmu_instance *inst, double z[])
{
    fmu_model_data *d = &inst->data;
    if (inst->state == FMU_ST_INITIALIZATION) {
        /* those of the state fmi2ExitInitializationMode will start from */
        char why[2 * B7_REASON_LEN];
        double thr[B7_NIND];
        b7_sim s;
        fmi2Status st;
        if (!d->o.contact_auto) return indicators(inst, &d->sim, z);
        if (start_sim(inst, &s, why, sizeof why) != fmi2OK) return fail(inst, "fmi2GetEventIndicators: %s", why);
        memcpy(thr, d->ev_thr, sizeof thr);
        b7_event_thresholds(&d->m, s.X, s.Xd, &s.ct, 1, d->ev_thr);
        st = indicators(inst, &s, z);
        memcpy(d->ev_thr, thr, sizeof thr);
        return st;
    }
    if (!need_initialized(inst, "fmi2GetEventIndicators")) return fmi2Error;
    return indicators(inst, &d->sim, z);
}

fmi2Status fmu_model_enter_event_mode(fmu_instance *inst)
{
    inst->data.me_iterations = 0;
    return fmi2OK;
}

fmi2Status fmu_model_completed_integrator_step(fmu_instance *inst, int *enter_event_mode)
{
    fmu_model_data *d = &inst->data;
    char why[2 * B7_REASON_LEN];
    fmi2Status status;
    *enter_event_mode = 0;
    if (!need_initialized(inst, "fmi2CompletedIntegratorStep")) return fmi2Error;
    if (d->o.contact_auto) b7_event_thresholds(&d->m, d->sim.X, d->sim.Xd, &d->sim.ct, 0, d->ev_thr);
    /* the accepted state: its warnings (redundant contacts, friction) logged once per stretch, as CS does */
    status = outputs_at(inst, &d->sim, 1, why, sizeof why);
    if (status > fmi2Warning) return fail(inst, "fmi2CompletedIntegratorStep at t = %s: %s", shortest_num(d->sim.t).s, why);
    d->outputs_stale = 0;
    return status;
}

fmi2Status fmu_model_new_discrete_states(fmu_instance *inst, fmi2EventInfo *info)
{
    fmu_model_data *d = &inst->data;
    const b7_sim before = d->sim;
    char reason[B7_REASON_LEN], why[2 * B7_REASON_LEN];
    double g[B7_NIND];
    b7_event_log *log;
    b7_event ev;
    fmi2Status status = fmi2OK, st_ev;
    int trigger, changed;
    info->valuesOfContinuousStatesChanged = d->me_values_changed ? fmi2True : fmi2False;
    d->me_values_changed = 0;
    if (!d->o.contact_auto) return fmi2OK;
    if (indicators(inst, &d->sim, g) != fmi2OK) return fmi2Error;
    trigger = b7_event_trigger(&d->m, &d->sim.ct, g);
    if (!trigger) return fmi2OK;   /* nothing crossed: a time, step or input event, or a settled instant */
    if (++d->me_iterations > B7_MAX_CLOSE_EVENTS)
        return fail(inst, "fmi2NewDiscreteStates at t = %s: the event iteration does not settle: %d iterations at this "
                    "instant (limit B7_MAX_CLOSE_EVENTS = %d), mode now left %s, right %s: the sticking contact has no "
                    "admissible continuation here", shortest_num(d->sim.t).s, d->me_iterations, B7_MAX_CLOSE_EVENTS,
                    kind_name(d->sim.ct.kind[0]), kind_name(d->sim.ct.kind[1]));
    /* as the CS integrator at a located event: the state onto the current mode first (the importer's
     * solver leaves the Baumgarte drift), so that the event sees the slip velocities and forces CS sees */
    if (b7_project_ct(&d->m, d->sim.X, d->sim.Xd, &d->sim.ct, 1e-13, reason, sizeof reason) != B7_OK ||
        b7_contact_resolve(&d->m, d->sim.t, d->sim.X, d->sim.Xd, d->sim.Gamma, &d->sim.ct, trigger, &ev, reason,
                           sizeof reason) != B7_OK) {
        d->sim = before;
        return fail(inst, "fmi2NewDiscreteStates at t = %s: contact event in mode (left %s, right %s): %s; state kept",
                    shortest_num(before.t).s, kind_name(before.ct.kind[0]), kind_name(before.ct.kind[1]), reason);
    }
    changed = ev.impact || ev.after[0] != ev.before[0] || ev.after[1] != ev.before[1] ||
              ev.slip_after[0] != ev.slip_before[0] || ev.slip_after[1] != ev.slip_before[1];
    if (changed) {
        if (d->sim.event_count < LONG_MAX) d->sim.event_count++;   /* saturates, never overflows */
        d->sim.last_event_time = d->sim.t;
        d->event_count = d->sim.event_count > 2147483647L ? 2147483647 : (int)d->sim.event_count;
    }
    if (ev.impact) {
        memcpy(d->sim.impulse, ev.impulse, sizeof d->sim.impulse);
        memcpy(d->impulse, ev.impulse, sizeof d->impulse);
    }
    d->sim.ind_valid = 0;
    set_thresholds(d);
    d->outputs_stale = 1;
    status = update_outputs(inst, why, sizeof why);
    if (status > fmi2Warning) {
        d->sim = before;
        d->outputs_stale = 1;
        return fail(inst, "fmi2NewDiscreteStates at t = %s: the new mode (left %s, right %s) cannot be evaluated, state "
                    "kept: %s", shortest_num(before.t).s, kind_name(ev.after[0]), kind_name(ev.after[1]), why);
    }
    if (memcmp(before.X, d->sim.X, sizeof before.X) != 0 || memcmp(before.Xd, d->sim.Xd, sizeof before.Xd) != 0)
        info->valuesOfContinuousStatesChanged = fmi2True;
    log = (b7_event_log *)inst->cb.allocateMemory(1, sizeof *log);
    if (log) {
        log->n = changed ? 1 : 0;
        log->n_lost = 0;
        log->ev[0] = ev;
        st_ev = log_events(inst, log);
        if (st_ev > status) status = st_ev;
        inst->cb.freeMemory(log);
    }
    /* another iteration while the new mode's indicators still trigger (a cascade at this instant) */
    if (changed) {
        if (indicators(inst, &d->sim, g) != fmi2OK) return fmi2Error;
        info->newDiscreteStatesNeeded = b7_event_trigger(&d->m, &d->sim.ct, g) ? fmi2True : fmi2False;
    }
    return status;
}

/* ---- directional derivatives (fmi2GetDirectionalDerivative, both interfaces; issue 8) ------ */
/* Exact, from the core (b7_outputs_dir, biped7_derivatives.c), at the state the outputs are read at.
 * Knowns: the continuous states (q0..zH, dq0..dzH) and the inputs Gamma1..Gamma6. The derivatives are
 * written into a scratch fmu_model_data at the storage of the values they are derivatives of (states,
 * inputs, outputs), and every unknown is read at its own variable's offset: the variable table stays
 * the one place that says where a value lives (der(q) = dq reads the dq direction, der(dq) = ddq the
 * accelerations: in Model Exchange those of the Baumgarte-stabilised dynamics, as fmi2GetDerivatives).
 * Every other Real (parameters, discrete outputs, time) has derivative 0. */
static int index_in(size_t off, size_t base, int n)
{
    return off >= base && off < base + (size_t)n * sizeof(double) && (off - base) % sizeof(double) == 0
         ? (int)((off - base) / sizeof(double)) : -1;
}

fmi2Status fmu_model_directional_derivative(fmu_instance *inst, const fmi2ValueReference vUnknown_ref[],
                                            size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                            const fmi2Real dvKnown[], fmi2Real dvUnknown[], char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    const fmu_tables *t = fmu_model_tables();
    const size_t oX = offsetof(fmu_model_data, sim.X), oXd = offsetof(fmu_model_data, sim.Xd);
    const size_t oG = offsetof(fmu_model_data, sim.Gamma);
    double dX[B7_NX] = {0}, dXd[B7_NX] = {0}, dG[B7_NU] = {0};
    fmu_model_data dd;
    char reason[B7_REASON_LEN];
    const b7_sim *s = &d->sim;
    size_t k;
    b7_status st;
    if (!d->initialized) {
        snprintf(why, n, "the directional derivatives are those of the initialised model: call it after "
                 "fmi2ExitInitializationMode");
        return fmi2Error;
    }
    for (k = 0; k < nKnown; k++) {
        const fmu_var *v = &t->vars[fmu_model_find(vKnown_ref[k])];
        int i;
        if ((i = index_in(v->offset, oX, B7_NX)) >= 0) dX[i] += dvKnown[k];
        else if ((i = index_in(v->offset, oXd, B7_NX)) >= 0) dXd[i] += dvKnown[k];
        else if ((i = index_in(v->offset, oG, B7_NU)) >= 0 && v->causality == FMU_INPUT) dG[i] += dvKnown[k];
        else {
            snprintf(why, n, "vKnown_ref[%lu] = %u (%s): not a continuous state or an input (the knowns are "
                     "q0..zH, dq0..dzH and Gamma1..Gamma6)", (unsigned long)k, (unsigned)vKnown_ref[k], v->name);
            return fmi2Error;
        }
    }
    for (k = 0; k < nUnknown; k++) {
        const fmu_var *v = &t->vars[fmu_model_find(vUnknown_ref[k])];
        if (v->type != FMU_REAL) {
            snprintf(why, n, "vUnknown_ref[%lu] = %u (%s): not a Real variable", (unsigned long)k,
                     (unsigned)vUnknown_ref[k], v->name);
            return fmi2Error;
        }
    }
    memset(&dd, 0, sizeof dd);
    memcpy(dd.sim.X, dX, sizeof dX);
    memcpy(dd.sim.Xd, dXd, sizeof dXd);
    memcpy(dd.sim.Gamma, dG, sizeof dG);
    st = b7_outputs_dir(&d->m, s->X, s->Xd, s->Gamma, &s->ct, inst->model_exchange ? d->baumgarte_alpha : 0,
                        inst->model_exchange ? d->baumgarte_beta : 0, dX, dXd, dG, &dd.out, NULL, reason, sizeof reason);
    if (st != B7_OK) {
        snprintf(why, n, "at t = %s in mode (left %s, right %s): %s", shortest_num(s->t).s, kind_name(s->ct.kind[0]),
                 kind_name(s->ct.kind[1]), reason);
        return fmi2Error;
    }
    for (k = 0; k < nUnknown; k++) {
        const fmu_var *v = &t->vars[fmu_model_find(vUnknown_ref[k])];
        memcpy(&dvUnknown[k], (const char *)&dd + v->offset, sizeof(double));
    }
    return fmi2OK;
}

/* ---- a restored FMU state --------------------------------------------------------------- */
/* What no variable shows, checked; what derives from the parameters, rebuilt (fmu_model.h). The
 * variables themselves have passed the setters' checks in the wrapper. */
int fmu_model_state_restored(fmu_instance *inst, char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    const int flags[8] = {d->initialized, d->outputs_stale, d->forces_unique, d->redundant_reported, d->me_values_changed,
                          d->friction_reported[0], d->friction_reported[1], d->policy_reported};
    static const char *const flag_names[8] = {"initialized", "outputs_stale", "forces_unique", "redundant_reported",
                                              "me_values_changed", "friction_reported[0]", "friction_reported[1]",
                                              "policy_reported"};
    const int after_init = inst->state == FMU_ST_STEP_COMPLETE || inst->state == FMU_ST_EVENT_MODE ||
                           inst->state == FMU_ST_CONTINUOUS_TIME || inst->state == FMU_ST_TERMINATED;
    char reason[B7_REASON_LEN];
    b7_model m;
    int i, f;
    for (i = 0; i < 8; i++)
        if (flags[i] != 0 && flags[i] != 1) { snprintf(why, n, "internal flag %s = %d (must be 0 or 1)", flag_names[i], flags[i]); return 0; }
    if (d->initialized != after_init) {
        snprintf(why, n, "initialized = %d in machine state %d", d->initialized, (int)inst->state);
        return 0;
    }
    for (f = 0; f < 2; f++)
        if ((int)d->sim.ct.kind[f] < B7_NONE || (int)d->sim.ct.kind[f] > B7_TOE) {
            snprintf(why, n, "integrator contact kind %d of the %s foot", (int)d->sim.ct.kind[f], f ? "right" : "left");
            return 0;
        }
    if (d->solver_steps < 0 || d->solver_rejected < 0 || d->sim.n_steps < 0 || d->sim.n_rejected < 0 || d->sim.n_eval < 0) {
        snprintf(why, n, "negative step counters");
        return 0;
    }
    if (d->me_iterations < 0 || d->me_iterations > B7_MAX_CLOSE_EVENTS) {
        snprintf(why, n, "event iteration count %d (must be in [0, %d])", d->me_iterations, B7_MAX_CLOSE_EVENTS);
        return 0;
    }
    for (i = 0; i < B7_NIND; i++)
        if (!(d->ev_thr[i] <= 0 && d->ev_thr[i] >= -2 * B7_TOUCH_TOL - d->o.ground_tol)) {
            snprintf(why, n, "event indicator threshold %d = %s (must be in [-(2e-9 + contact_tolerance), 0] m)", i,
                     shortest_num(d->ev_thr[i]).s);
            return 0;
        }
    d->outputs_stale = 1;   /* the outputs are recomputed from the state, never taken from the blob */
    d->sim.fd_valid = 0;    /* and so is the integrator's cache of the dynamics */
    if (!d->initialized) return 1;   /* start values: checked by fmi2ExitInitializationMode as when set */
    /* the model constants come from the parameters, not from the blob */
    if (b7_model_init(&m, (b7_knee)d->knee, &d->p, reason, sizeof reason) != B7_OK) {
        snprintf(why, n, "%s", reason);
        return 0;
    }
    d->m = m;
    if (b7_state_check(d->sim.X, d->sim.Xd, reason, sizeof reason) != B7_OK) { snprintf(why, n, "%s", reason); return 0; }
    /* Model Exchange: the importer's solver integrates without projection and fmi2SetContinuousStates
     * accepts any state within the limits (a free corner may be past the ground until the importer
     * locates the event): so does a restored state. Co-Simulation: every check of a start. */
    if (b7_sim_check_restored(&d->m, &d->sim, &d->o, !inst->model_exchange, reason, sizeof reason) != B7_OK) {
        snprintf(why, n, "%s", reason);
        return 0;
    }
    /* the FMI Integer event_count is the integrator's counter, saturated (fmu_model_do_step) */
    if (d->event_count != (d->sim.event_count > 2147483647L ? 2147483647 : (int)d->sim.event_count)) {
        snprintf(why, n, "event_count = %d differs from the integrator's event count %ld", d->event_count,
                 d->sim.event_count);
        return 0;
    }
    for (f = 0; f < 2; f++) {
        /* the modes of initialisation (contact_auto: contact_left/right may not change after it) */
        if (d->contact_initial[f] < B7_NONE || d->contact_initial[f] > B7_TOE) {
            snprintf(why, n, "the initial contact kind of the %s foot (contact_initial) = %d: not a ContactKind (0..3)",
                     f ? "right" : "left", d->contact_initial[f]);
            return 0;
        }
        if (d->o.contact_auto && d->contact[f] != d->contact_initial[f]) {
            snprintf(why, n, "contact_%s = %s differs from its value at initialisation, %s (contact_auto: it cannot change)",
                     f ? "right" : "left", kind_name(d->contact[f]), kind_name(d->contact_initial[f]));
            return 0;
        }
    }
    for (f = 0; f < 2; f++) {
        /* contact_auto: contact_left/right are only the initial modes, the mode is the model's */
        if (!d->o.contact_auto && (int)d->sim.ct.kind[f] != d->contact[f]) {
            snprintf(why, n, "the integrator's %s contact %s differs from contact_%s = %s", f ? "right" : "left",
                     kind_name((int)d->sim.ct.kind[f]), f ? "right" : "left", kind_name(d->contact[f]));
            return 0;
        }
        if (!(d->sim.ct.slip[f] >= -1 && d->sim.ct.slip[f] <= 1) ||
            (d->sim.ct.slip[f] && (!d->o.contact_auto || d->sim.ct.kind[f] == B7_NONE))) {
            snprintf(why, n, "slip state %d of the %s foot (must be -1, 0 or 1; 0 without contact_auto or contact)",
                     d->sim.ct.slip[f], f ? "right" : "left");
            return 0;
        }
        if (!(fabs(d->sim.ct.anchor_x[f]) <= B7_MAX_COORD)) {
            snprintf(why, n, "contact anchor x = %s of the %s foot", shortest_num(d->sim.ct.anchor_x[f]).s, f ? "right" : "left");
            return 0;
        }
    }
    if (!(d->sim.h >= 0 && d->sim.h <= 1)) {
        snprintf(why, n, "integrator step proposal h = %s (must be in [0, 1] s)", shortest_num(d->sim.h).s);
        return 0;
    }
    /* Model Exchange: the importer's solver integrates without projection (Baumgarte holds the drift)
     * and fmi2SetContinuousStates accepts any state within the limits: so does a restored state */
    if (inst->model_exchange) return 1;
    {
        /* on the contacts, positions and velocities, as every accepted step leaves the state */
        const double err = b7_constraint_error(&d->m, d->sim.X, &d->sim.ct);
        double A[3 * B7_NX], vel = 0;
        if (!(err <= d->o.ground_tol)) {
            snprintf(why, n, "the positions violate the contacts by %s (more than contact_tolerance = %s)",
                     shortest_num(err).s, shortest_num(d->o.ground_tol).s);
            return 0;
        }
        for (f = 0; f < 2; f++) {
            const int rows = b7_contact_rows(&d->m, f, d->sim.ct.kind[f], d->sim.X, NULL, A, NULL, NULL);
            int r, j;
            for (r = 0; r < rows; r++) {
                double v = 0;
                if (r == 0 && d->sim.ct.slip[f]) continue;   /* a sliding foot's x velocity is its slip */
                for (j = 0; j < B7_NX; j++) v += A[B7_NX * r + j] * d->sim.Xd[j];
                if (fabs(v) > vel) vel = fabs(v);
            }
        }
        if (!(vel <= d->o.ground_tol)) {
            snprintf(why, n, "the velocities violate the contacts by %s m/s (more than contact_tolerance = %s per s)",
                     shortest_num(vel).s, shortest_num(d->o.ground_tol).s);
            return 0;
        }
    }
    return 1;
}
