/*
 * Time integration of the constrained dynamics: Dormand-Prince 5(4) with step-size control on the
 * state (X, X'), then, after every accepted internal step, projection of X onto the position
 * constraints (Gauss-Newton of least D-norm change) and of X' onto the velocity constraints (the
 * D-metric projection, i.e. the impact map). The projections hold the drift of the index-reduced
 * (acceleration-level) constraints at round-off; they do no work on an unconstrained robot.
 */
#include "biped7_internal.h"

#include <math.h>
#include <string.h>

#define NY (2 * B7_NX)
#define POS_TOL 1e-13   /* position projection target, m and rad */

void b7_sim_options_default(b7_sim_options *o)
{
    o->tolerance = 1e-10;
    o->max_step = 1e-3;
    o->ground_tol = 1e-6;
}

b7_status b7_sim_options_check(const b7_sim_options *o, char *reason, size_t n)
{
    if (!(o->tolerance >= 1e-14 && o->tolerance <= 1e-2)) {
        b7_reason(reason, n, "solver_tolerance = %g: must be in [1e-14, 1e-2]", o->tolerance);
        return B7_ERR_INPUT;
    }
    if (!(o->max_step > 0 && o->max_step <= 1)) {
        b7_reason(reason, n, "solver_max_step = %g: must be in (0, 1] s", o->max_step);
        return B7_ERR_INPUT;
    }
    if (!(o->ground_tol > 0 && o->ground_tol < 1)) {
        b7_reason(reason, n, "contact_tolerance = %g: must be in (0, 1) m", o->ground_tol);
        return B7_ERR_INPUT;
    }
    return B7_OK;
}

/* x of the contacted point (flat: the ankle) and the residual heights of the sole */
static void anchor_of(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind,
                      double *anchor_x, double *height)
{
    double c[3] = {0, 0, 0};
    if (kind == B7_FLAT) {
        double h[3], t[3];
        b7_contact_rows(m, foot, B7_FLAT, X, NULL, NULL, NULL, c);
        b7_contact_rows(m, foot, B7_HEEL, X, NULL, NULL, NULL, h);
        b7_contact_rows(m, foot, B7_TOE, X, NULL, NULL, NULL, t);
        *anchor_x = c[0];
        /* the sole on the ground: both corners at z = 0 */
        *height = fabs(h[1]) > fabs(t[1]) ? h[1] : t[1];
    } else if (kind != B7_NONE) {
        b7_contact_rows(m, foot, kind, X, NULL, NULL, NULL, c);
        *anchor_x = c[0];
        *height = c[1];
    } else {
        *anchor_x = 0;
        *height = 0;
    }
}

b7_status b7_sim_init(const b7_model *m, b7_sim *s, const b7_sim_options *o, double t0,
                      const double X[B7_NX], const double Xd[B7_NX], b7_contact left, b7_contact right,
                      double *correction, char *reason, size_t n)
{
    b7_sim w;
    double impulse[B7_MAXROWS], h, corr = 0;
    int f, i;
    b7_status st = b7_sim_options_check(o, reason, n);
    if (st != B7_OK) return st;
    if (!isfinite(t0)) { b7_reason(reason, n, "start time = %g: not a finite number", t0); return B7_ERR_INPUT; }
    st = b7_check_input(left, right, X, Xd, reason, n);
    if (st != B7_OK) return st;
    memset(&w, 0, sizeof w);
    w.t = t0;
    memcpy(w.X, X, sizeof w.X);
    w.ct.kind[0] = left;
    w.ct.kind[1] = right;
    for (f = 0; f < 2; f++) anchor_of(m, X, f, w.ct.kind[f], &w.ct.anchor_x[f], &h);
    st = b7_project_position(m, w.X, &w.ct, POS_TOL, reason, n);
    if (st != B7_OK) return st;
    for (i = 0; i < B7_NX; i++) if (fabs(w.X[i] - X[i]) > corr) corr = fabs(w.X[i] - X[i]);
    st = b7_impact(m, w.X, Xd, left, right, w.Xd, impulse, reason, n);
    if (st != B7_OK) return st;
    if (correction) *correction = corr;
    *s = w;
    return B7_OK;
}

b7_status b7_sim_set_contacts(const b7_model *m, b7_sim *s, const b7_sim_options *o,
                              b7_contact left, b7_contact right, double impulse[B7_MAXROWS],
                              char *reason, size_t n)
{
    static const char *const side[2] = {"left", "right"};
    const b7_contact kind[2] = {left, right};
    b7_sim w = *s;
    double imp[B7_MAXROWS];
    int f;
    b7_status st = b7_sim_options_check(o, reason, n);
    if (st == B7_OK) st = b7_check_input(left, right, s->X, s->Xd, reason, n);
    if (st != B7_OK) return st;
    for (f = 0; f < 2; f++) {
        double ax, height;
        if (kind[f] == w.ct.kind[f]) continue;
        anchor_of(m, w.X, f, kind[f], &ax, &height);
        if (fabs(height) > o->ground_tol) {
            b7_reason(reason, n, "contact_%s = %s: the %s %s is %.6g m %s the ground (must be within %g m)",
                      side[f], b7_contact_name(kind[f]), side[f],
                      kind[f] == B7_FLAT ? "sole" : kind[f] == B7_HEEL ? "heel" : "toe", fabs(height),
                      height > 0 ? "above" : "below", o->ground_tol);
            return B7_ERR_CONTACT;
        }
        w.ct.kind[f] = kind[f];
        w.ct.anchor_x[f] = ax;
    }
    st = b7_project_position(m, w.X, &w.ct, POS_TOL, reason, n);
    if (st == B7_OK) st = b7_impact(m, w.X, w.Xd, left, right, w.Xd, imp, reason, n);
    if (st != B7_OK) return st;
    if (impulse) memcpy(impulse, imp, sizeof imp);
    *s = w;
    return B7_OK;
}

static b7_status deriv(const b7_model *m, const b7_sim *s, const double *y, double *dy,
                       char *reason, size_t n)
{
    b7_fd_result fd;
    b7_status st = b7_forward_dynamics(m, y, y + B7_NX, s->Gamma, s->ct.kind[0], s->ct.kind[1], &fd, reason, n);
    if (st != B7_OK) return st;
    memcpy(dy, y + B7_NX, B7_NX * sizeof dy[0]);
    memcpy(dy + B7_NX, fd.Xdd, B7_NX * sizeof dy[0]);
    return B7_OK;
}

b7_status b7_sim_step(const b7_model *m, b7_sim *s, const b7_sim_options *o, double hcom,
                      char *reason, size_t n)
{
    /* Dormand-Prince 5(4) tableau */
    static const double a21 = 1.0 / 5;
    static const double a31 = 3.0 / 40, a32 = 9.0 / 40;
    static const double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
    static const double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
    static const double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                        a65 = -5103.0 / 18656;
    static const double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784, b6 = 11.0 / 84;
    static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                        e6 = 22.0 / 525, e7 = -1.0 / 40;
    b7_sim w = *s;
    const double t_end = s->t + hcom, tol = o->tolerance;
    double y[NY], h, hprop;
    long guard = 0;
    int i;
    b7_status st = b7_sim_options_check(o, reason, n);
    if (st != B7_OK) return st;
    if (!(hcom > 0) || !isfinite(hcom)) {
        b7_reason(reason, n, "communication step = %g: must be a finite number > 0", hcom);
        return B7_ERR_INPUT;
    }
    for (i = 0; i < B7_NU; i++)
        if (!isfinite(w.Gamma[i])) {
            b7_reason(reason, n, "Gamma%d = %g: not a finite number", i + 1, w.Gamma[i]);
            return B7_ERR_INPUT;
        }
    memcpy(y, w.X, sizeof w.X);
    memcpy(y + B7_NX, w.Xd, sizeof w.Xd);
    hprop = w.h > 0 ? w.h : 0.1 * o->max_step;   /* proposed step, carried across calls */
    while (w.t < t_end) {
        double k1[NY], k2[NY], k3[NY], k4[NY], k5[NY], k6[NY], k7[NY], yt[NY], y5[NY], err = 0;
        const double rest = t_end - w.t;
        int last = 0;
        h = hprop < o->max_step ? hprop : o->max_step;
        if (h * (1 + 1e-9) >= rest) { h = rest; last = 1; }
        else if (h > 0.5 * rest) h = 0.5 * rest;   /* avoid a sliver of a last step */
        if (++guard > 100000000L || h < 1e-14 * (1 + fabs(w.t))) {
            b7_reason(reason, n, "integrator step size underflow at t = %s (h = %g) in mode (left %s, right %s)",
                      shortest_num(w.t).s, h, b7_contact_name(w.ct.kind[0]), b7_contact_name(w.ct.kind[1]));
            return B7_ERR_STEP;
        }
#define STAGE(k, expr) \
        do { \
            for (i = 0; i < NY; i++) yt[i] = y[i] + h * (expr); \
            if ((st = deriv(m, &w, yt, k, reason, n)) != B7_OK) goto fail; \
            w.n_eval++; \
        } while (0)
        if ((st = deriv(m, &w, y, k1, reason, n)) != B7_OK) goto fail;
        w.n_eval++;
        STAGE(k2, a21 * k1[i]);
        STAGE(k3, a31 * k1[i] + a32 * k2[i]);
        STAGE(k4, a41 * k1[i] + a42 * k2[i] + a43 * k3[i]);
        STAGE(k5, a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]);
        STAGE(k6, a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] + a65 * k5[i]);
        for (i = 0; i < NY; i++) y5[i] = y[i] + h * (b1 * k1[i] + b3 * k3[i] + b4 * k4[i] + b5 * k5[i] + b6 * k6[i]);
        if ((st = deriv(m, &w, y5, k7, reason, n)) != B7_OK) goto fail;
        w.n_eval++;
#undef STAGE
        for (i = 0; i < NY; i++) {
            const double ei = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]);
            const double sc = tol * (1 + fmax(fabs(y[i]), fabs(y5[i])));
            err += (ei / sc) * (ei / sc);
        }
        err = sqrt(err / NY);
        if (!isfinite(err)) {
            b7_reason(reason, n, "the state became non-finite at t = %s in mode (left %s, right %s)",
                      shortest_num(w.t).s, b7_contact_name(w.ct.kind[0]), b7_contact_name(w.ct.kind[1]));
            return B7_ERR_STEP;
        }
        if (err <= 1) {
            w.t = last ? t_end : w.t + h;
            memcpy(w.X, y5, sizeof w.X);
            memcpy(w.Xd, y5 + B7_NX, sizeof w.Xd);
            if (w.ct.kind[0] != B7_NONE || w.ct.kind[1] != B7_NONE) {
                st = b7_project_position(m, w.X, &w.ct, POS_TOL, reason, n);
                if (st == B7_OK) st = b7_impact(m, w.X, w.Xd, w.ct.kind[0], w.ct.kind[1], w.Xd, NULL, reason, n);
                if (st != B7_OK) goto fail;
            }
            memcpy(y, w.X, sizeof w.X);
            memcpy(y + B7_NX, w.Xd, sizeof w.Xd);
            w.n_steps++;
            {
                /* a last step shortened to land on t_end does not shrink the proposal */
                const double grown = h * fmin(5.0, fmax(0.2, 0.9 * pow(err > 1e-30 ? err : 1e-30, -0.2)));
                hprop = last && grown < hprop ? hprop : grown;
            }
            w.h = hprop;
        } else {
            w.n_rejected++;
            hprop = h * fmax(0.2, 0.9 * pow(err, -0.2));
        }
    }
    *s = w;
    return B7_OK;
fail:
    {
        char inner[B7_REASON_LEN];
        b7_reason(inner, sizeof inner, "%s", reason ? reason : "");
        b7_reason(reason, n, "at t = %s: %s", shortest_num(w.t).s, inner);
    }
    return st;
}

b7_status b7_sim_outputs(const b7_model *m, const b7_sim *s, b7_outputs *out, char *reason, size_t n)
{
    int f;
    b7_status st = b7_forward_dynamics(m, s->X, s->Xd, s->Gamma, s->ct.kind[0], s->ct.kind[1], &out->fd, reason, n);
    if (st != B7_OK) return st;
    b7_kinematics_eval(m, s->X, s->Xd, &out->kin);
    for (f = 0; f < 2; f++) {
        out->cop_defined[f] = b7_center_of_pressure(m, s->X, f, s->ct.kind[f], out->fd.F + 3 * f, &out->xCoP[f]);
        out->contact_ok[f] = b7_contact_ok(m, s->X, f, s->ct.kind[f], out->fd.F + 3 * f);
    }
    out->constraint_error = b7_constraint_error(m, s->X, &s->ct);
    return B7_OK;
}
