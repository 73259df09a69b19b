/*
 * Time integration of the constrained dynamics: Dormand-Prince 5(4) with step-size control on the
 * state (X, X'), then, after every accepted internal step, projection of X onto the position
 * constraints (Gauss-Newton of least D-norm change) and of X' onto the velocity constraints (the
 * D-metric projection, i.e. the impact map). The projections hold the drift of the index-reduced
 * (acceleration-level) constraints at round-off; they do no work on an unconstrained robot.
 */
#include "biped7_internal.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define NY (2 * B7_NX)
#define POS_TOL 1e-13   /* position projection target, m and rad */

void b7_sim_options_default(b7_sim_options *o)
{
    o->tolerance = 1e-10;
    o->max_step = 1e-3;
    o->ground_tol = 1e-6;
    o->event_tol = 1e-10;
    o->contact_auto = 0;
}

b7_status b7_sim_options_check(const b7_sim_options *o, char *reason, size_t n)
{
    if (!(o->tolerance >= B7_MIN_TOLERANCE && o->tolerance <= B7_MAX_TOLERANCE)) {
        b7_reason(reason, n, "solver_tolerance = %g: must be in [%g, %g]", o->tolerance, B7_MIN_TOLERANCE, B7_MAX_TOLERANCE);
        return B7_ERR_INPUT;
    }
    if (!(o->max_step >= B7_MIN_MAX_STEP && o->max_step <= B7_MAX_MAX_STEP)) {
        b7_reason(reason, n, "solver_max_step = %g: must be in [%g, %g] s (smaller internal steps serve no physical use: "
                  "the doubles of the time lose them, and the work of one step would be unbounded)",
                  o->max_step, B7_MIN_MAX_STEP, B7_MAX_MAX_STEP);
        return B7_ERR_INPUT;
    }
    if (!(o->ground_tol >= B7_MIN_GROUND_TOL && o->ground_tol <= B7_MAX_GROUND_TOL)) {
        b7_reason(reason, n, "contact_tolerance = %g: must be in [%g, %g] m", o->ground_tol, B7_MIN_GROUND_TOL,
                  B7_MAX_GROUND_TOL);
        return B7_ERR_INPUT;
    }
    if (!(o->event_tol >= B7_MIN_EVENT_TOL && o->event_tol <= B7_MAX_EVENT_TOL)) {
        b7_reason(reason, n, "event_tolerance = %g: must be in [%g, %g] s", o->event_tol, B7_MIN_EVENT_TOL, B7_MAX_EVENT_TOL);
        return B7_ERR_INPUT;
    }
    if (o->contact_auto != 0 && o->contact_auto != 1) {
        b7_reason(reason, n, "contact_auto = %d: must be 0 (false) or 1 (true)", o->contact_auto);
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
    if (o->contact_auto) {
        /* Coulomb friction: a foot in contact that starts moving sideways slides (its slip velocity is
         * kept; only the normal rows project), one at rest sticks until the mode selection says otherwise */
        double v[2];
        memcpy(w.Xd, Xd, sizeof w.Xd);
        b7_slip_velocity(m, w.X, w.Xd, &w.ct, v);
        for (f = 0; f < 2; f++) w.ct.slip[f] = w.ct.kind[f] != B7_NONE && fabs(v[f]) > 1e-9 ? (v[f] > 0 ? 1 : -1) : 0;
        if (w.ct.slip[0] || w.ct.slip[1]) st = b7_project_ct(m, w.X, w.Xd, &w.ct, POS_TOL, reason, n);
        else st = b7_impact(m, w.X, Xd, left, right, w.Xd, impulse, reason, n);
    } else {
        st = b7_impact(m, w.X, Xd, left, right, w.Xd, impulse, reason, n);
    }
    if (st != B7_OK) return st;
    w.last_event_time = t0;
    if (o->contact_auto) {
        /* the initial modes are a guess: no free corner below the ground, then the consistent mode */
        static const char *const side[2] = {"left", "right"}, *const corner[2] = {"heel", "toe"};
        double depth;
        const int c = b7_corner_below_ground(m, w.X, o->ground_tol, &depth);
        if (c >= 0) {
            b7_reason(reason, n, "contact_auto: the %s %s starts %.6g m below the ground (contact_%s = %s; "
                      "more than contact_tolerance = %g m)", side[c / 2], corner[c % 2], depth, side[c / 2],
                      b7_contact_name(w.ct.kind[c / 2]), o->ground_tol);
            return B7_ERR_CONTACT;
        }
        st = b7_contact_resolve(m, t0, w.X, w.Xd, w.Gamma, &w.ct, 0, NULL, reason, n);
        if (st != B7_OK) return st;
        for (i = 0; i < B7_NX; i++) if (fabs(w.X[i] - X[i]) > corr) corr = fabs(w.X[i] - X[i]);
    }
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
    if (o->contact_auto && (left != s->ct.kind[0] || right != s->ct.kind[1])) {
        b7_reason(reason, n, "contact_auto is on: the model decides the contacts itself (no mode switch from outside)");
        return B7_ERR_INPUT;
    }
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
    w.ind_valid = 0;
    *s = w;
    return B7_OK;
}

/* dy = [X', X''] at y = [X, X'] with s's torques and mode; the whole result in *fd_out (may be NULL).
 * The step's states are finite combinations of the checked start and of checked accelerations, and
 * its torques and mode were checked when it began: the stages skip the input checks (a non-finite
 * stage, by overflow, fails the evaluation; the reason is then the checked call's). */
static b7_status deriv(const b7_model *m, const b7_sim *s, const double *y, double *dy, b7_fd_result *fd_out,
                       char *reason, size_t n)
{
    b7_fd_result fd;
    b7_fd_result *r = fd_out ? fd_out : &fd;
    b7_status st = b7_forward_dynamics_ct_trusted(m, y, y + B7_NX, s->Gamma, &s->ct, r, reason, n);
    if (st != B7_OK) {
        /* the checked call names a non-finite state, if that is the cause */
        const b7_status st2 = b7_forward_dynamics_ct(m, y, y + B7_NX, s->Gamma, &s->ct, r, reason, n);
        return st2 != B7_OK ? st2 : st;
    }
    memcpy(dy, y + B7_NX, B7_NX * sizeof dy[0]);
    memcpy(dy + B7_NX, r->Xdd, B7_NX * sizeof dy[0]);
    return B7_OK;
}

/* corner c (0 heel, 1 toe) is active in contact kind k */
static int corner_active(b7_contact k, int c)
{
    return k == B7_FLAT || (c == 0 && k == B7_HEEL) || (c == 1 && k == B7_TOE);
}

/* ---- the forward dynamics cache of b7_sim (b7_sim.fd) -------------------------------------- */
/* s->fd holds the forward dynamics at s's current state, torques and mode (compared bit for bit:
 * a miss only costs an evaluation) */
static int same_bits(const double *a, const double *b, int n)
{
    uint64_t diff = 0, u, v;
    int i;
    for (i = 0; i < n; i++) {
        memcpy(&u, a + i, sizeof u);
        memcpy(&v, b + i, sizeof v);
        diff |= u ^ v;
    }
    return diff == 0;
}

/* the cache's mode key: the kind, and the slip state (+4 sliding forward, +8 backward; 0 sticking) */
static int fd_key(const b7_contacts *ct, int f)
{
    return (int)ct->kind[f] + (ct->slip[f] > 0 ? 4 : ct->slip[f] < 0 ? 8 : 0);
}

static int fd_cached(const b7_sim *s)
{
    return s->fd_valid == 1 && s->fd_kind[0] == fd_key(&s->ct, 0) && s->fd_kind[1] == fd_key(&s->ct, 1) &&
           same_bits(s->fd_X, s->X, B7_NX) && same_bits(s->fd_Xd, s->Xd, B7_NX) && same_bits(s->fd_Gamma, s->Gamma, B7_NU);
}

/* fd is the forward dynamics at s's current state, torques and mode: keep it */
static void fd_store(b7_sim *s, const b7_fd_result *fd)
{
    /* member by member: the padding of s stays as initialised (serialised FMU states are hashed) */
    memcpy(s->fd.Xdd, fd->Xdd, sizeof fd->Xdd);
    memcpy(s->fd.F, fd->F, sizeof fd->F);
    s->fd.nrows = fd->nrows;
    s->fd.rank = fd->rank;
    s->fd.redundant = fd->redundant;
    memcpy(s->fd_X, s->X, sizeof s->X);
    memcpy(s->fd_Xd, s->Xd, sizeof s->Xd);
    memcpy(s->fd_Gamma, s->Gamma, sizeof s->Gamma);
    s->fd_kind[0] = fd_key(&s->ct, 0);
    s->fd_kind[1] = fd_key(&s->ct, 1);
    s->fd_valid = 1;
}

int b7_corner_below_ground(const b7_model *m, const double X[B7_NX], double ground_tol, double *depth)
{
    double z[B7_NCORNERS];
    int c;
    b7_corners(m, X, NULL, z, NULL);
    for (c = 0; c < B7_NCORNERS; c++)
        if (!(z[c] >= -ground_tol)) {
            *depth = -z[c];
            return c;
        }
    *depth = 0;
    return -1;
}

b7_status b7_sim_check_restored(const b7_model *m, b7_sim *s, const b7_sim_options *o, int integrated, char *reason,
                                size_t n)
{
    static const char *const side[2] = {"left", "right"}, *const corner[2] = {"heel", "toe"};
    const double ground_tol = o->ground_tol;
    double z[B7_NCORNERS];
    int c;
    s->fd_valid = 0;
    /* the event counter: never negative, and far from the end of its range, so that no run from here
     * overflows it (B7_EVENT_COUNT_MAX) */
    if (!(s->event_count >= 0 && s->event_count <= B7_EVENT_COUNT_MAX)) {
        b7_reason(reason, n, "event_count = %ld: must be in [0, %ld] (B7_EVENT_COUNT_MAX)", s->event_count,
                  (long)B7_EVENT_COUNT_MAX);
        return B7_ERR_INPUT;
    }
    if (!(isfinite(s->last_event_time) && s->last_event_time <= s->t)) {
        b7_reason(reason, n, "last_event_time = %s s at t = %s s: must be a finite time not after t",
                  shortest_num(s->last_event_time).s, shortest_num(s->t).s);
        return B7_ERR_INPUT;
    }
    for (c = 0; c < B7_MAXROWS; c++)
        if (!isfinite(s->impulse[c])) {
            b7_reason(reason, n, "impulse[%d] of the latest impact = %s: not a finite number", c, shortest_num(s->impulse[c]).s);
            return B7_ERR_INPUT;
        }
    if (s->ind_valid != 0 && s->ind_valid != 1) {
        b7_reason(reason, n, "event indicator flag ind_valid = %d (must be 0 or 1)", s->ind_valid);
        return B7_ERR_INPUT;
    }
    /* a state the integrator itself produced starts as b7_sim_init lets a start: with contact_auto no
     * corner more than contact_tolerance below the ground (the check of a start, the same function) */
    if (integrated && o->contact_auto) {
        double depth;
        c = b7_corner_below_ground(m, s->X, ground_tol, &depth);
        if (c >= 0) {
            b7_reason(reason, n, "contact_auto: the %s %s is %.6g m below the ground (mode left %s, right %s; more than "
                      "contact_tolerance = %g m, which a start is refused for)", side[c / 2], corner[c % 2], depth,
                      b7_contact_name(s->ct.kind[0]), b7_contact_name(s->ct.kind[1]), ground_tol);
            return B7_ERR_CONTACT;
        }
    }
    if (!s->ind_valid) return B7_OK;
    /* a free corner's indicator sets where its touchdown is detected: it must be the corner's height */
    b7_corners(m, s->X, NULL, z, NULL);
    for (c = 0; c < B7_NCORNERS; c++) {
        if (!isfinite(s->ind[c])) {
            b7_reason(reason, n, "event indicator of the %s %s = %s: not a finite number", side[c / 2], corner[c % 2],
                      shortest_num(s->ind[c]).s);
            return B7_ERR_INPUT;
        }
        if (!corner_active(s->ct.kind[c / 2], c % 2) && !(fabs(s->ind[c] - z[c]) <= ground_tol)) {
            b7_reason(reason, n, "event indicator of the free %s %s = %s m: not its height %s m (within contact_tolerance "
                      "= %g m)", side[c / 2], corner[c % 2], shortest_num(s->ind[c]).s, shortest_num(z[c]).s, ground_tol);
            return B7_ERR_INPUT;
        }
    }
    return B7_OK;
}

b7_status b7_sim_forward_dynamics(const b7_model *m, b7_sim *s, b7_fd_result *out, char *reason, size_t n)
{
    b7_fd_result fd;
    b7_status st;
    if (fd_cached(s)) {
        if (out) *out = s->fd;
        return B7_OK;
    }
    st = b7_forward_dynamics_ct(m, s->X, s->Xd, s->Gamma, &s->ct, &fd, reason, n);
    s->n_eval++;
    if (st != B7_OK) return st;
    fd_store(s, &fd);
    if (out) *out = fd;
    return B7_OK;
}

/* Dormand-Prince 5(4) tableau, and Hairer's dense output (DOPRI5 contd5: a 4th-order continuous
 * extension) */
static const double a21 = 1.0 / 5;
static const double a31 = 3.0 / 40, a32 = 9.0 / 40;
static const double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
static const double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
static const double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                    a65 = -5103.0 / 18656;
static const double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784, b6 = 11.0 / 84;
static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                    e6 = 22.0 / 525, e7 = -1.0 / 40;
static const double d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
                    d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
                    d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;

typedef struct {
    double k1[NY], k2[NY], k3[NY], k4[NY], k5[NY], k6[NY], k7[NY], y5[NY];
    b7_fd_result fd7;   /* the forward dynamics of k7 (its contact forces feed the event indicators) */
} dp_work;

/* One Dormand-Prince step of size h from y: the stages, y5 and the scaled error norm. k1_ready:
 * K->k1 already holds the derivative at y (a retry after a rejection, or the last accepted step's k7
 * when nothing moved its end state: DOPRI5's first-same-as-last stage), so it is not evaluated again. */
static b7_status dp_attempt(const b7_model *m, b7_sim *w, const double *y, double h, double tol,
                            dp_work *K, int k1_ready, double *err_out, char *reason, size_t n)
{
    double yt[NY], err = 0;
    int i;
    b7_status st;
#define STAGE(k, expr) \
    do { \
        for (i = 0; i < NY; i++) yt[i] = y[i] + h * (expr); \
        if ((st = deriv(m, w, yt, K->k, NULL, reason, n)) != B7_OK) return st; \
        w->n_eval++; \
    } while (0)
    if (!k1_ready) {
        if ((st = deriv(m, w, y, K->k1, NULL, reason, n)) != B7_OK) return st;
        w->n_eval++;
    }
    STAGE(k2, a21 * K->k1[i]);
    STAGE(k3, a31 * K->k1[i] + a32 * K->k2[i]);
    STAGE(k4, a41 * K->k1[i] + a42 * K->k2[i] + a43 * K->k3[i]);
    STAGE(k5, a51 * K->k1[i] + a52 * K->k2[i] + a53 * K->k3[i] + a54 * K->k4[i]);
    STAGE(k6, a61 * K->k1[i] + a62 * K->k2[i] + a63 * K->k3[i] + a64 * K->k4[i] + a65 * K->k5[i]);
#undef STAGE
    for (i = 0; i < NY; i++)
        K->y5[i] = y[i] + h * (b1 * K->k1[i] + b3 * K->k3[i] + b4 * K->k4[i] + b5 * K->k5[i] + b6 * K->k6[i]);
    if ((st = deriv(m, w, K->y5, K->k7, &K->fd7, reason, n)) != B7_OK) return st;
    w->n_eval++;
    for (i = 0; i < NY; i++) {
        const double ei = h * (e1 * K->k1[i] + e3 * K->k3[i] + e4 * K->k4[i] + e5 * K->k5[i] + e6 * K->k6[i] + e7 * K->k7[i]);
        const double a0 = fabs(y[i]), a1 = fabs(K->y5[i]);
        const double sc = tol * (1 + (a0 > a1 ? a0 : a1));
        err += (ei / sc) * (ei / sc);
    }
    *err_out = sqrt(err / NY);
    return B7_OK;
}

/* the continuous extension at theta in [0, 1] of the step y -> K->y5 of size h */
static void dense(const double *y, const dp_work *K, double h, double theta, double *out)
{
    const double t1 = 1 - theta;
    int i;
    for (i = 0; i < NY; i++) {
        const double r2 = K->y5[i] - y[i], r3 = h * K->k1[i] - r2, r4 = r2 - h * K->k7[i] - r3;
        const double r5 = h * (d1 * K->k1[i] + d3 * K->k3[i] + d4 * K->k4[i] + d5 * K->k5[i] + d6 * K->k6[i] + d7 * K->k7[i]);
        out[i] = y[i] + theta * (r2 + t1 * (r3 + theta * (r4 + t1 * r5)));
    }
}

/* min over the indicators of mask at the dense state of theta (all B7_NIND: corners, feet's friction) */

static b7_status ind_at(const b7_model *m, const b7_sim *w, const double *y, const dp_work *K, double h, double theta,
                        int mask, const double thr[B7_NIND], double *val, double g[B7_NIND], char *reason, size_t n)
{
    double yt[NY];
    int c;
    b7_status st;
    dense(y, K, h, theta, yt);
    st = b7_event_indicators_all(m, yt, yt + B7_NX, w->Gamma, &w->ct, g, reason, n);
    if (st != B7_OK) return st;
    *val = INFINITY;
    for (c = 0; c < B7_NIND; c++) {
        g[c] -= thr[c];
        if ((mask & (1 << c)) && g[c] < *val) *val = g[c];
    }
    return B7_OK;
}

static const char *const side_name[2] = {"left", "right"};
static const char *const corner_name[2] = {"heel", "toe"};

b7_status b7_sim_step(const b7_model *m, b7_sim *s, const b7_sim_options *o, double hcom,
                      char *reason, size_t n)
{
    return b7_sim_step_events(m, s, o, hcom, NULL, reason, n);
}

b7_status b7_sim_step_events(const b7_model *m, b7_sim *s, const b7_sim_options *o, double hcom,
                             b7_event_log *log, char *reason, size_t n)
{
    b7_sim w = *s;
    const double t_end = s->t + hcom, tol = o->tolerance;
    const double hmin = 16 * DBL_EPSILON * fmax(1.0, fabs(s->t) + fabs(hcom));
    const int autoc = o->contact_auto != 0;
    double y[NY], h, hprop, g0[B7_NIND];
    long guard = 0;
    int i, n_events = 0, n_close = 0;
    /* what K.k1 holds for the next attempt: 0 nothing (evaluate it), 1 the derivative at y (after a
     * rejection y did not move), 2 K.k7 is it (the accepted step's end state was not changed by a
     * projection or an event: copy it). The torques and the mode are fixed between events, so the
     * reuse is exact: the results are bit-identical, with one evaluation less per step. */
    int k1_state = 0;
    double last_t = -INFINITY;
    dp_work K;
    b7_status st = b7_sim_options_check(o, reason, n);
    if (st != B7_OK) return st;
    if (log) { log->n = 0; log->n_lost = 0; }
    if (!(hcom > 0) || !isfinite(hcom)) {
        b7_reason(reason, n, "communication step = %g: must be a finite number > 0", hcom);
        return B7_ERR_INPUT;
    }
    if (!(t_end > s->t)) {
        b7_reason(reason, n, "communication step = %g at t = %s: below the resolution of the time there (t + h == t)",
                  hcom, shortest_num(s->t).s);
        return B7_ERR_INPUT;
    }
    if (hcom > (double)B7_MAX_STEPS_PER_CALL * o->max_step) {
        b7_reason(reason, n, "communication step = %g s: longer than B7_MAX_STEPS_PER_CALL = %ld internal steps of "
                  "solver_max_step = %g s (the work bound of one step); use shorter communication steps or a larger solver_max_step",
                  hcom, B7_MAX_STEPS_PER_CALL, o->max_step);
        return B7_ERR_INPUT;
    }
    for (i = 0; i < B7_NU; i++)
        if (!isfinite(w.Gamma[i])) {
            b7_reason(reason, n, "Gamma%d = %g: not a finite number", i + 1, w.Gamma[i]);
            return B7_ERR_INPUT;
        }
    /* the mode and the start state, once: the stages evaluate without checks (deriv) */
    if ((st = b7_check_input(w.ct.kind[0], w.ct.kind[1], w.X, w.Xd, reason, n)) != B7_OK) return st;
    memcpy(y, w.X, sizeof w.X);
    memcpy(y + B7_NX, w.Xd, sizeof w.Xd);
    /* the indicators at the start: those the last call ended with (a changed torque that turns a
     * force negative at once is then located at the start by the root finder), else computed */
    if (autoc) {
        /* (the dynamics at the start evaluated into the cache: they are also the first stage below) */
        double g6[B7_NIND];
        if ((st = b7_sim_forward_dynamics(m, &w, NULL, reason, n)) != B7_OK) goto fail;
        b7_event_indicators_F(m, w.X, &w.ct, w.fd.F, g6);
        b7_friction_indicators(m, w.X, w.Xd, &w.ct, w.fd.F, g6 + B7_NCORNERS);
        if (w.ind_valid) memcpy(g0, w.ind, B7_NCORNERS * sizeof g0[0]);
        else memcpy(g0, g6, B7_NCORNERS * sizeof g0[0]);
        memcpy(g0 + B7_NCORNERS, g6 + B7_NCORNERS, B7_NFRICTION * sizeof g0[0]);
    }
    /* the first stage from the cache: the last stage of the previous call when nothing changed since */
    if (fd_cached(&w)) {
        memcpy(K.k1, w.Xd, sizeof w.Xd);
        memcpy(K.k1 + B7_NX, w.fd.Xdd, sizeof w.fd.Xdd);
        k1_state = 1;
    }
    hprop = w.h > 0 ? w.h : 0.1 * o->max_step;   /* proposed step, carried across calls */
    while (w.t < t_end) {
        double err = 0;
        const double rest = t_end - w.t;
        int last = 0, tiny;
        h = hprop < o->max_step ? hprop : o->max_step;
        if (h * (1 + 1e-9) >= rest) { h = rest; last = 1; }
        else if (h > 0.5 * rest) h = 0.5 * rest;   /* avoid a sliver of a last step */
        /* a last piece shorter than the smallest controlled step is taken as one explicit sub-step */
        tiny = last && h < hmin;
        if (!tiny && h < hmin) {
            b7_reason(reason, n, "integrator step size underflow at t = %s (h = %g) in mode (left %s, right %s)",
                      shortest_num(w.t).s, h, b7_contact_name(w.ct.kind[0]), b7_contact_name(w.ct.kind[1]));
            return B7_ERR_STEP;
        }
        if (++guard > B7_MAX_STEPS_PER_CALL) {
            b7_reason(reason, n, "the step needed more than B7_MAX_STEPS_PER_CALL = %ld internal steps (stopped at t = %s, "
                      "h = %g, mode (left %s, right %s)): the dynamics are too fast for this step (huge torques?)",
                      B7_MAX_STEPS_PER_CALL, shortest_num(w.t).s, h, b7_contact_name(w.ct.kind[0]),
                      b7_contact_name(w.ct.kind[1]));
            return B7_ERR_STEP;
        }
        if (k1_state == 2) memcpy(K.k1, K.k7, sizeof K.k1);
        if ((st = dp_attempt(m, &w, y, h, tol, &K, k1_state != 0, &err, reason, n)) != B7_OK) goto fail;
        k1_state = 0;
        if (!isfinite(err)) {
            b7_reason(reason, n, "the state became non-finite at t = %s in mode (left %s, right %s)",
                      shortest_num(w.t).s, b7_contact_name(w.ct.kind[0]), b7_contact_name(w.ct.kind[1]));
            return B7_ERR_STEP;
        }
        if (err <= 1 || tiny) {
            if (autoc) {
                double g1[B7_NIND], thr[B7_NIND];
                int c, cross = 0;
                b7_event_indicators_F(m, K.y5, &w.ct, K.fd7.F, g1);
                b7_friction_indicators(m, K.y5, K.y5 + B7_NX, &w.ct, K.fd7.F, g1 + B7_NCORNERS);
                /* A free corner that starts at the ground (just released or sliding, |z| <= B7_TOUCH_TOL)
                 * touches down when it goes B7_TOUCH_TOL below where it started (and below 0):
                 * round-off of a release makes no event, and such events are at least a fall of
                 * B7_TOUCH_TOL apart. */
                /* Likewise a foot that starts to slide (slip velocity within B7_SLIP_TOL of 0) sticks when
                 * its slip velocity goes B7_SLIP_TOL against the slip (and past 0). */
                for (c = 0; c < B7_NIND; c++) {
                    if (c < B7_NCORNERS)
                        thr[c] = (!corner_active(w.ct.kind[c / 2], c % 2) && g0[c] <= B7_TOUCH_TOL)
                                 ? fmin(g0[c], 0.0) - B7_TOUCH_TOL : 0;
                    else
                        thr[c] = (w.ct.kind[c - B7_NCORNERS] != B7_NONE && w.ct.slip[c - B7_NCORNERS] && g0[c] <= B7_SLIP_TOL)
                                 ? fmin(g0[c], 0.0) - B7_SLIP_TOL : 0;
                    g0[c] -= thr[c];
                    g1[c] -= thr[c];
                    if (g1[c] < 0) cross |= 1 << c;
                }
                if (cross) {
                    /* locate the first crossing on the dense output: Illinois on min_c g_c(theta) */
                    double ta = 0, tb = 1, fa = INFINITY, fb, gb[B7_NIND], yb[NY], tev;
                    int it, side = 0, trig = -1, started = 0, trig_was_active, changed;
                    b7_event ev;
                    for (c = 0; c < B7_NIND; c++) if ((cross & (1 << c)) && g0[c] < fa) fa = g0[c];
                    fb = INFINITY;
                    for (c = 0; c < B7_NIND; c++) if ((cross & (1 << c)) && g1[c] < fb) fb = g1[c];
                    memcpy(gb, g1, sizeof gb);
                    if (!(fa > 0)) { tb = 0; started = 1; }   /* already at or past zero at the start */
                    for (it = 0; !started && it < 200 && (tb - ta) * h > o->event_tol; it++) {
                        double tm, fm, gm[B7_NIND];
                        tm = (ta * fb - tb * fa) / (fb - fa);
                        if (!(tm > ta && tm < tb)) tm = 0.5 * (ta + tb);
                        if ((st = ind_at(m, &w, y, &K, h, tm, cross, thr, &fm, gm, reason, n)) != B7_OK) goto fail;
                        if (fm < 0) {
                            tb = tm; fb = fm; memcpy(gb, gm, sizeof gb);
                            if (side == -1) fa *= 0.5;
                            side = -1;
                        } else {
                            ta = tm; fa = fm;
                            if (side == 1) fb *= 0.5;
                            side = 1;
                        }
                        /* the bracket may shrink from one side only: bisect once in a while */
                        if (it % 8 == 7 && (tb - ta) * h > o->event_tol) {
                            tm = 0.5 * (ta + tb);
                            if ((st = ind_at(m, &w, y, &K, h, tm, cross, thr, &fm, gm, reason, n)) != B7_OK) goto fail;
                            if (fm < 0) { tb = tm; fb = fm; memcpy(gb, gm, sizeof gb); }
                            else { ta = tm; fa = fm; }
                            side = 0;
                        }
                    }
                    for (c = 0; c < B7_NIND; c++) if ((cross & (1 << c)) && (trig < 0 || gb[c] < gb[trig])) trig = c;
                    if (tb <= 0) memcpy(yb, y, sizeof yb);
                    else if (tb >= 1) memcpy(yb, K.y5, sizeof yb);
                    else dense(y, &K, h, tb, yb);
                    tev = tb >= 1 ? (last ? t_end : w.t + h) : w.t + tb * h;
                    if (tev > t_end) tev = t_end;
                    memcpy(w.X, yb, sizeof w.X);
                    memcpy(w.Xd, yb + B7_NX, sizeof w.Xd);
                    st = b7_project_ct(m, w.X, w.Xd, &w.ct, POS_TOL, reason, n);
                    if (st != B7_OK) goto fail;
                    w.t = tev;
                    trig_was_active = trig < B7_NCORNERS ? corner_active(w.ct.kind[trig / 2], trig % 2) : 0;
                    {
                        /* the indicators that crossed at tb (the trigger of this event) */
                        int trigger = 0;
                        for (c = 0; c < B7_NIND; c++) if ((cross & (1 << c)) && gb[c] < 0) trigger |= 1 << c;
                        st = b7_contact_resolve(m, tev, w.X, w.Xd, w.Gamma, &w.ct, trigger, &ev, reason, n);
                    }
                    if (st != B7_OK) goto fail;
                    n_events++;
                    n_close = (tev - last_t <= 10 * o->event_tol) ? n_close + 1 : 1;
                    last_t = tev;
                    changed = ev.impact || ev.after[0] != ev.before[0] || ev.after[1] != ev.before[1] ||
                              ev.slip_after[0] != ev.slip_before[0] || ev.slip_after[1] != ev.slip_before[1];
                    w.fd_valid = 0;
                    if (changed) {
                        w.event_count++;
                        w.last_event_time = tev;
                    }
                    if (ev.impact) memcpy(w.impulse, ev.impulse, sizeof w.impulse);
                    if (log && changed) {
                        if (log->n < (int)(sizeof log->ev / sizeof log->ev[0])) log->ev[log->n++] = ev;
                        else log->n_lost++;
                    }
                    if (n_close > B7_MAX_CLOSE_EVENTS || n_events > B7_MAX_EVENTS_PER_CALL) {
                        const int many = n_events > B7_MAX_EVENTS_PER_CALL;
                        b7_reason(reason, n, "contact event cascade at t = %s: %d events %s (the %s %s %s last; "
                                  "mode now left %s, right %s; %s); limit %s = %d: %s",
                                  shortest_num(tev).s, many ? n_events : n_close,
                                  many ? "in one communication step" : "each within 10 event_tolerance of the previous",
                                  side_name[trig < B7_NCORNERS ? trig / 2 : trig - B7_NCORNERS],
                                  trig < B7_NCORNERS ? corner_name[trig % 2] : "sole",
                                  trig >= B7_NCORNERS ? "started or stopped sliding"
                                  : trig_was_active ? "lifted off (normal force 0)" : "touched down",
                                  b7_contact_name(w.ct.kind[0]), b7_contact_name(w.ct.kind[1]), b7_policy_text(ev.policy),
                                  many ? "B7_MAX_EVENTS_PER_CALL" : "B7_MAX_CLOSE_EVENTS",
                                  many ? B7_MAX_EVENTS_PER_CALL : B7_MAX_CLOSE_EVENTS,
                                  many ? "use shorter communication steps" : "the sticking contact has no admissible continuation here");
                        return B7_ERR_CONTACT;
                    }
                    memcpy(y, w.X, sizeof w.X);
                    memcpy(y + B7_NX, w.Xd, sizeof w.Xd);
                    if ((st = b7_event_indicators_all(m, w.X, w.Xd, w.Gamma, &w.ct, g0, reason, n)) != B7_OK) goto fail;
                    w.n_steps++;
                    continue;
                }
                for (c = 0; c < B7_NIND; c++) g0[c] = g1[c] + thr[c];
            }
            {
                double Xn[B7_NX], Xdn[B7_NX];
                memcpy(Xn, K.y5, sizeof Xn);
                memcpy(Xdn, K.y5 + B7_NX, sizeof Xdn);
                if (w.ct.kind[0] != B7_NONE || w.ct.kind[1] != B7_NONE) {
                    st = b7_project_ct(m, Xn, Xdn, &w.ct, POS_TOL, reason, n);
                    if (st != B7_OK) {
                        /* the accepted step left the contacts too far to project: retry it smaller */
                        if (tiny || h <= 4 * hmin) goto fail;
                        w.n_rejected++;
                        hprop = 0.25 * h;
                        k1_state = 1;   /* y is where it was */
                        continue;
                    }
                }
                w.t = last ? t_end : w.t + h;
                memcpy(w.X, Xn, sizeof w.X);
                memcpy(w.Xd, Xdn, sizeof w.Xd);
            }
            memcpy(y, w.X, sizeof w.X);
            memcpy(y + B7_NX, w.Xd, sizeof w.Xd);
            if (memcmp(y, K.y5, sizeof y) == 0) k1_state = 2;
            w.n_steps++;
            if (!tiny) {
                /* a last step shortened to land on t_end does not shrink the proposal */
                const double grown = h * fmin(5.0, fmax(0.2, 0.9 * pow(err > 1e-30 ? err : 1e-30, -0.2)));
                hprop = last && grown < hprop ? hprop : grown;
            }
            w.h = hprop;
        } else {
            w.n_rejected++;
            hprop = h * fmax(0.2, 0.9 * pow(err, -0.2));
            k1_state = 1;
        }
    }
    if (autoc) {
        memcpy(w.ind, g0, sizeof w.ind);   /* the corners' (the friction indicators are recomputed at a call's start) */
        w.ind_valid = 1;
    }
    /* The dynamics at the end state: the last stage when no projection or event moved it, else
     * evaluated here (checked: the end state is finite and one they can be evaluated at, or the call
     * fails with s unchanged). They are the next call's first stage and the outputs' dynamics. */
    if (k1_state == 2) fd_store(&w, &K.fd7);
    else if ((st = b7_sim_forward_dynamics(m, &w, NULL, reason, n)) != B7_OK) goto fail;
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
    if (fd_cached(s)) out->fd = s->fd;
    else {
        const b7_status st = b7_forward_dynamics_ct(m, s->X, s->Xd, s->Gamma, &s->ct, &out->fd, reason, n);
        if (st != B7_OK) return st;
    }
    b7_slip_velocity(m, s->X, s->Xd, &s->ct, out->vslip);
    for (f = 0; f < 2; f++) {
        out->slip[f] = s->ct.kind[f] == B7_NONE ? 0 : s->ct.slip[f];
        if (!out->slip[f]) out->vslip[f] = 0;
    }
    b7_kinematics_eval(m, s->X, s->Xd, &out->kin);
    for (f = 0; f < 2; f++) {
        out->cop_defined[f] = b7_center_of_pressure(m, s->X, f, s->ct.kind[f], out->fd.F + 3 * f, &out->xCoP[f]);
        out->contact_ok[f] = b7_contact_ok(m, s->X, f, s->ct.kind[f], out->fd.F + 3 * f);
    }
    out->constraint_error = b7_constraint_error(m, s->X, &s->ct);
    return B7_OK;
}
