/*
 * The Biped7 model behind the generic FMI 2.0 Co-Simulation wrapper (fmi2_cs.c): the variable
 * table of biped7_fmu_vars.h expanded into the wrapper's fmu_var rows, and the mapping of the
 * FMI life cycle onto the physics core (biped7.h). This file knows no physics: every number
 * comes from a core call.
 *
 *   fmi2ExitInitializationMode  b7_model_init(knee, parameters), then b7_sim_init from the
 *                               states' start values and the contacts (positions projected onto
 *                               the ground, velocities onto the contacts; a change > 1e-6 is
 *                               logged as a warning), then the outputs (b7_sim_outputs)
 *   fmi2DoStep                  b7_sim_step over the communication step (DOPRI5 with step
 *                               control, positions and velocities projected onto the contacts
 *                               after every internal step), then the outputs at the new point
 *   contact_left/right changed  at once, at the current communication point, by the fmi2SetInteger
 *   after initialisation        call that changes them (both feet of one call switch together):
 *                               b7_sim_set_contacts (an added contact must stand on the ground
 *                               within contact_tolerance, is anchored there and the plastic
 *                               impact map applied; a removed contact frees the foot)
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
    "logStatusWarning", "warnings (always logged)",
    "logStatusError", "errors (always logged)",
};

static const fmu_tables tables = {
    vars, (int)(sizeof vars / sizeof vars[0]),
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
/* The outputs at s; with track set, a stretch of redundant contacts is logged once. On failure
 * the reason is written to why (the caller logs it with its context). */
static fmi2Status outputs_at(fmu_instance *inst, const b7_sim *s, int track, char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    char reason[B7_REASON_LEN];
    fmi2Status status = fmi2OK;
    b7_outputs out;
    b7_status st;
    memset(&out, 0, sizeof out);   /* padding too: serialised states are deterministic */
    st = b7_sim_outputs(&d->m, s, &out, reason, sizeof reason);
    if (st == B7_OK) d->out = out;   /* on failure the previous outputs stay */
    if (st != B7_OK) {
        snprintf(why, n, "outputs at t = %s in mode (left %s, right %s): %s", shortest_num(s->t).s, kind_name(s->ct.kind[0]),
                 kind_name(s->ct.kind[1]), reason);
        return fmi2Error;
    }
    d->forces_unique = !d->out.fd.redundant;
    if (track && d->out.fd.redundant && !d->redundant_reported) {
        fmu_log(inst, fmi2Warning, "logStatusWarning",
                "t = %s: the contact forces are not unique in mode (left %s, right %s): the %d contact rows have "
                "rank %d; the accelerations are unique, the forces reported are the minimum-norm ones "
                "(forces_unique = false until the rows are independent again)",
                shortest_num(s->t).s, kind_name(s->ct.kind[0]), kind_name(s->ct.kind[1]), d->out.fd.nrows, d->out.fd.rank);
        d->redundant_reported = 1;
        status = fmi2Warning;
    } else if (track && !d->out.fd.redundant) {
        d->redundant_reported = 0;
    }
    if (track && d->o.contact_auto) {
        int f;
        for (f = 0; f < 2; f++) {
            const double *F = d->out.fd.F + 3 * f;
            const int slip = s->ct.kind[f] != B7_NONE && fabs(F[0]) > d->m.p.mu * F[1];
            if (slip && !d->friction_reported[f]) {
                fmu_log(inst, fmi2Warning, "logStatusWarning",
                        "t = %s: the %s foot (%s) needs |Fx| = %.6g N > mu Fz = %.6g N: it would slide; the model has no "
                        "sliding, the foot keeps sticking (contact_ok_%s = false until friction suffices again)",
                        shortest_num(s->t).s, f ? "right" : "left", kind_name(s->ct.kind[f]), fabs(F[0]),
                        d->m.p.mu * F[1], f ? "R" : "L");
                d->friction_reported[f] = 1;
                status = fmi2Warning;
            } else if (!slip) {
                d->friction_reported[f] = 0;
            }
        }
    }
    d->solver_steps = s->n_steps > 2147483647L ? 2147483647 : (int)s->n_steps;
    d->solver_rejected = s->n_rejected > 2147483647L ? 2147483647 : (int)s->n_rejected;
    return status;
}

/* The outputs of the current state (lazily: only when stale); the reason of a failure in why. */
static fmi2Status update_outputs(fmu_instance *inst, char *why, size_t n)
{
    fmu_model_data *d = &inst->data;
    fmi2Status status;
    if (!d->outputs_stale) return fmi2OK;
    if (inst->state == FMU_ST_INITIALIZATION) {
        /* not initialised yet: the outputs of the start values as fmi2ExitInitializationMode
         * will make them (model built, state projected onto the contacts) */
        char reason[B7_REASON_LEN];
        b7_sim s;
        b7_status st = b7_model_init(&d->m, (b7_knee)d->knee, &d->p, reason, sizeof reason);
        if (st == B7_OK)
            st = b7_sim_init(&d->m, &s, &d->o, d->sim.t, d->sim.X, d->sim.Xd, (b7_contact)d->contact[0],
                             (b7_contact)d->contact[1], NULL, reason, sizeof reason);
        if (st != B7_OK) {
            snprintf(why, n, "outputs of the start values: %s", reason);
            return fmi2Error;
        }
        memcpy(s.Gamma, d->sim.Gamma, sizeof s.Gamma);
        if (d->o.contact_auto &&
            b7_contact_resolve(&d->m, s.t, s.X, s.Xd, s.Gamma, &s.ct, 0, NULL, reason, sizeof reason) != B7_OK) {
            snprintf(why, n, "outputs of the start values: contact_auto: %s", reason);
            return fmi2Error;
        }
        status = outputs_at(inst, &s, 0, why, n);
    } else {
        status = outputs_at(inst, &d->sim, 1, why, n);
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

/* ---- initialisation --------------------------------------------------------------------- */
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
    memset(d->impulse, 0, sizeof d->impulse);
    d->redundant_reported = 0;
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
    if (inst->state != FMU_ST_STEP_COMPLETE || !d->initialized) return fmi2OK;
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
    fmu_log(inst, fmi2OK, "logEvents",
            "t = %s: mode switch (left %s -> %s, right %s -> %s); impulse left (%.6g N.s, %.6g N.s, %.6g N.m.s), "
            "right (%.6g N.s, %.6g N.s, %.6g N.m.s); kinetic energy %.9g J -> %.9g J",
            shortest_num(before.t).s, kind_name(old[0]), kind_name(d->contact[0]), kind_name(old[1]), kind_name(d->contact[1]),
            imp[0], imp[1], imp[2], imp[3], imp[4], imp[5], k0.Ekin, d->out.kin.Ekin);
    return status;
}

/* ---- stepping --------------------------------------------------------------------------- */
/* One logEvents line per corner that changed (time, foot, corner, what, impulse); an ill-posed
 * case resolved by the policy of biped7_contact.c is a warning naming time, foot and corner. */
static fmi2Status log_events(fmu_instance *inst, const b7_event_log *log)
{
    static const char *const foot[2] = {"left", "right"}, *const corner[2] = {"heel", "toe"};
    fmi2Status status = fmi2OK;
    int i, c;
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
        if (e->policy == B7_POLICY_FORCES_NONE || e->policy == B7_POLICY_IMPACT_NONE) {
            const int pc = e->policy_corner >= 0 ? e->policy_corner : 0;
            fmu_log(inst, fmi2Warning, "logStatusWarning", "t = %s: contact_auto, %s %s: %s (mode now left %s, right %s)",
                    shortest_num(e->t).s, foot[pc / 2], corner[pc % 2], b7_policy_text(e->policy),
                    kind_name(e->after[0]), kind_name(e->after[1]));
            status = fmi2Warning;
        } else if (e->policy) {
            fmu_log(inst, fmi2OK, "logEvents", "t = %s: contact_auto: %s", shortest_num(e->t).s, b7_policy_text(e->policy));
        }
    }
    if (log->n_lost)
        fmu_log(inst, fmi2OK, "logEvents", "%d more events in this step not logged", log->n_lost);
    return status;
}

fmi2Status fmu_model_do_step(fmu_instance *inst, double h)
{
    fmu_model_data *d = &inst->data;
    const b7_sim before = d->sim;
    char reason[B7_REASON_LEN], why[2 * B7_REASON_LEN];
    fmi2Status status;
    int i;
    b7_event_log log;
    const double imp_before[B7_MAXROWS] = {before.impulse[0], before.impulse[1], before.impulse[2],
                                           before.impulse[3], before.impulse[4], before.impulse[5]};
    b7_status st = b7_sim_step_events(&d->m, &d->sim, &d->o, h, d->o.contact_auto ? &log : NULL, reason, sizeof reason);
    if (st != B7_OK) {
        d->sim = before;   /* the core leaves it unchanged; restated for clarity */
        return fail(inst, "fmi2DoStep from t = %s over %g s: %s", shortest_num(before.t).s, h, reason);
    }
    for (i = 0; i < 2 * B7_NX; i++) {
        const double v = i < B7_NX ? d->sim.X[i] : d->sim.Xd[i - B7_NX];
        if (!isfinite(v)) {
            const size_t off = i < B7_NX ? offsetof(fmu_model_data, sim.X[0]) + (size_t)i * sizeof(double)
                                         : offsetof(fmu_model_data, sim.Xd[0]) + (size_t)(i - B7_NX) * sizeof(double);
            d->sim = before;
            return fail(inst, "fmi2DoStep from t = %s over %g s: the state became non-finite (%s = %g); state kept",
                        shortest_num(before.t).s, h, name_at(off), v);
        }
    }
    d->outputs_stale = 1;
    status = update_outputs(inst, why, sizeof why);
    if (status > fmi2Warning) {
        d->sim = before;
        d->outputs_stale = 1;
        return fail(inst, "fmi2DoStep from t = %s over %g s: the new state cannot be evaluated, state kept: %s",
                    shortest_num(before.t).s, h, why);
    }
    if (d->o.contact_auto) {
        const fmi2Status st_ev = log_events(inst, &log);
        if (st_ev > status) status = st_ev;
        if (memcmp(imp_before, d->sim.impulse, sizeof imp_before) != 0) memcpy(d->impulse, d->sim.impulse, sizeof d->impulse);
        d->event_count = d->sim.event_count > 2147483647L ? 2147483647 : (int)d->sim.event_count;
    }
    return status;
}
