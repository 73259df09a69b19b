/*
 * Automatic contact (contact_auto): unilateral feet touching the ground at the two corners of the
 * sole, heel and toe. A foot's mode is its set of active corners (flat = heel + toe, heel, toe,
 * none); an active corner sticks where it touched (its x and z are held).
 *
 *   Event indicators   b7_event_indicators: the height z of every free corner and the normal force
 *                      N of every active one (a flat foot's Fz split onto heel and toe by the
 *                      statics of the sole: Nh + Nt = Fz, moment about the ankle = My). An event
 *                      is an indicator turning negative: touchdown (z = 0 moving down) or
 *                      lift-off (N = 0); roll-overs are the lift-off of one corner of a flat foot
 *                      (flat -> toe, flat -> heel) or the touchdown of the other corner of a
 *                      heel/toe foot (heel -> flat, toe -> flat).
 *   Unilateral impact  over the touching corners T (active ones and those within B7_TOUCH_TOL of the
 *                      ground) when one approaches the ground: the velocity-level complementarity
 *                      problem  Lambda_c >= 0, vz+_c >= 0, Lambda_c vz+_c = 0  (c in T), with the
 *                      plastic (sticking) impact map b7_impact onto each candidate set S of T,
 *                      solved by enumerating the <= 16 sets.
 *   Mode selection     the acceleration-level complementarity problem over the corners that touch
 *                      at rest (vz = 0):  N_c >= 0, az_c >= 0, N_c az_c = 0, solved by enumerating
 *                      the <= 16 sets with b7_forward_dynamics.
 * Ill-posed cases (rigid sticking contact has states with several solutions or none):
 *   several  forces: the current mode if it is among them (nothing changes without need), else the
 *            one with the most active corners (the most support: no corner left out that could
 *            carry load), then the first in enumeration order (left before right, heel before toe).
 *            Impact: the set with the most corners (plastic: everything that can stick sticks).
 *   none     impact: sequential pull-free impacts at the same instant (each onto the set of
 *            non-negative impulses that leaves the smallest approach velocity; each a projection
 *            in the kinetic metric, so the energy never increases, and the sum of non-negative
 *            impulses is non-negative) until no corner approaches the ground.
 *            Forces: of the modes whose active corners all push (N >= 0), the one whose left-out
 *            corners accelerate least into the ground. If one does, it touches down at once and is
 *            handled as a touchdown; a cascade that does not end meets the guard of the integrator
 *            (B7_MAX_CLOSE_EVENTS): nothing admissible exists in a sticking model there.
 *   Every ill-posed case is reported in b7_event.policy (the FMU logs it as a warning).
 * Reentrant, no globals, no allocation.
 */
#include "biped7_internal.h"

#include <math.h>
#include <string.h>

#define VEL_TOL 1e-9        /* m/s: a touching corner slower than this rests on the ground */
#define POS_TOL 1e-13       /* projection target after an event, as the integrator's */

static const int foot_index[2] = {0, 5};   /* q0, q5 */

void b7_corners(const b7_model *m, const double X[B7_NX], const double *Xd, double z[B7_NCORNERS], double *vz)
{
    int f;
    for (f = 0; f < 2; f++) {
        double A[3 * B7_NX], c[3];
        const double q = X[foot_index[f]], sq = sin(q), cq = cos(q);
        const double ox[2] = {-m->p.lp, m->lp1}, oz = -m->p.hp;
        int k;
        b7_contact_rows(m, f, B7_FLAT, X, NULL, Xd ? A : NULL, NULL, c);
        for (k = 0; k < 2; k++) {
            z[2 * f + k] = c[1] + ox[k] * sq + oz * cq;
            if (Xd) {
                double va = 0;
                int i;
                for (i = 0; i < B7_NX; i++) va += A[B7_NX + i] * Xd[i];
                vz[2 * f + k] = va + Xd[foot_index[f]] * (ox[k] * cq - oz * sq);
            }
        }
    }
}

void b7_corner_forces(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind,
                      const double F[3], double N[2])
{
    N[0] = N[1] = 0;
    if (kind == B7_HEEL) N[0] = F[1];
    else if (kind == B7_TOE) N[1] = F[1];
    else if (kind == B7_FLAT) {
        /* corners relative to the ankle: r = R(q) (ox, -hp); moment about the ankle of the corner
         * forces: sum (r_x N - r_z fx) = My, sum N = Fz (the sole's two heights are equal when flat) */
        const double q = X[foot_index[foot]], sq = sin(q), cq = cos(q), hp = m->p.hp;
        const double hx = -m->p.lp * cq + hp * sq, tx = m->lp1 * cq + hp * sq;
        const double rz = 0.5 * ((-m->p.lp * sq - hp * cq) + (m->lp1 * sq - hp * cq));
        N[1] = (F[2] + rz * F[0] - hx * F[1]) / (tx - hx);
        N[0] = F[1] - N[1];
    }
}

void b7_event_indicators_F(const b7_model *m, const double X[B7_NX], const b7_contacts *ct,
                           const double F[B7_MAXROWS], double g[B7_NCORNERS])
{
    int f;
    int need_z = 0;
    double z[B7_NCORNERS];
    for (f = 0; f < 2; f++) if (ct->kind[f] != B7_FLAT) need_z = 1;
    if (need_z) b7_corners(m, X, NULL, z, NULL);
    for (f = 0; f < 2; f++) {
        double N[2];
        const b7_contact k = ct->kind[f];
        b7_corner_forces(m, X, f, k, F + 3 * f, N);
        g[2 * f] = (k == B7_FLAT || k == B7_HEEL) ? N[0] : z[2 * f];
        g[2 * f + 1] = (k == B7_FLAT || k == B7_TOE) ? N[1] : z[2 * f + 1];
    }
}

b7_status b7_event_indicators(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                              const double Gamma[B7_NU], const b7_contacts *ct, double g[B7_NCORNERS],
                              char *reason, size_t n)
{
    b7_fd_result fd;
    b7_status st = b7_forward_dynamics_ct(m, X, Xd, Gamma, ct, &fd, reason, n);
    if (st != B7_OK) return st;
    b7_event_indicators_F(m, X, ct, fd.F, g);
    return B7_OK;
}

const char *b7_policy_text(int policy)
{
    switch (policy) {
    case B7_POLICY_FORCES_SEVERAL: return "several consistent contact modes: kept the current one, else took the one with the most active corners";
    case B7_POLICY_FORCES_NONE: return "no consistent contact mode (sticking contact is ill-posed here): took the mode whose corners all push and whose free corners accelerate least into the ground";
    case B7_POLICY_IMPACT_SEVERAL: return "several consistent impact sets: took the one with the most corners";
    case B7_POLICY_ZENO: return "the Zeno rule: touching corners the impact would leave slower than B7_ZENO_VELOCITY = 1e-3 m/s were held in the impact (sustained contact)";
    case B7_POLICY_IMPACT_NONE: return "no set of non-negative sticking impulses (sticking impact is ill-posed here): the landing corner took a frictionless impact (normal impulse only) and slides free of the ground";
    }
    return "well posed";
}

/* ---- Coulomb friction: sliding feet ----------------------------------------------------------- */
/* Solves the n x n system W x = W[.][n] (rows of stride B7_MAXROWS + 1... given as an array of rows)
 * by Gaussian elimination with partial pivoting; 0 if singular. */
#define LS_MAX 8
static int lin_solve(int nr, double W[][LS_MAX + 1], double *x)
{
    int k, r, j;
    double wmax = 0;
    for (r = 0; r < nr; r++) for (j = 0; j < nr; j++) if (fabs(W[r][j]) > wmax) wmax = fabs(W[r][j]);
    for (k = 0; k < nr; k++) {
        int piv = k;
        for (r = k + 1; r < nr; r++) if (fabs(W[r][k]) > fabs(W[piv][k])) piv = r;
        if (!(fabs(W[piv][k]) > 1e-14 * wmax)) return 0;
        if (piv != k) for (j = 0; j <= LS_MAX; j++) { const double tmp = W[k][j]; W[k][j] = W[piv][j]; W[piv][j] = tmp; }
        for (r = k + 1; r < nr; r++) {
            const double f = W[r][k] / W[k][k];
            if (f == 0) continue;
            for (j = k; j < nr; j++) W[r][j] -= f * W[k][j];
            W[r][LS_MAX] -= f * W[k][LS_MAX];
        }
    }
    for (k = nr - 1; k >= 0; k--) {
        double sum = W[k][LS_MAX];
        for (j = k + 1; j < nr; j++) sum -= W[k][j] * x[j];
        x[k] = sum / W[k][k];
    }
    return 1;
}

/* height of a flat sole's corners relative to the ankle (b7_corner_forces' rz) */
static double sole_rz(const b7_model *m, const double X[B7_NX], int f)
{
    const double q = X[foot_index[f]], sq = sin(q), cq = cos(q);
    return 0.5 * ((-m->p.lp * sq - m->p.hp * cq) + (m->lp1 * sq - m->p.hp * cq));
}

void b7_slip_velocity(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                      double v[2])
{
    int f, i;
    for (f = 0; f < 2; f++) {
        double A[3 * B7_NX];
        v[f] = 0;
        if (ct->kind[f] == B7_NONE) continue;
        b7_contact_rows(m, f, ct->kind[f], X, NULL, A, NULL, NULL);
        for (i = 0; i < B7_NX; i++) v[f] += A[i] * Xd[i];
    }
}

void b7_friction_indicators(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                            const double F[B7_MAXROWS], double g[B7_NFRICTION])
{
    double v[2] = {0, 0};
    int f;
    if (ct->slip[0] || ct->slip[1]) b7_slip_velocity(m, X, Xd, ct, v);
    for (f = 0; f < 2; f++) {
        if (ct->kind[f] == B7_NONE) g[f] = 1;
        else if (ct->slip[f] == 0) g[f] = m->p.mu * F[3 * f + 1] - fabs(F[3 * f]);
        else g[f] = ct->slip[f] * v[f];
    }
}

/* The dynamics with sliding feet (b7_forward_dynamics_ct): rows A_k kept (a sliding foot's x row
 * dropped), force directions At_k = A_k except a sliding foot's z row, At_z = A_z - slip mu (A_x - rz A_q)
 * (the friction Fx = -slip mu Fz at the sole: the ankle wrench (Fx, 0, -rz Fx); point contacts: at the
 * point, rz = 0). D X'' = f + At^T lam, A X'' + adot = 0: (A D^-1 At^T) lam = -(adot + A D^-1 f). */
static b7_status fd_slide(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const double Gamma[B7_NU],
                          const b7_contacts *ct, b7_fd_result *out, char *reason, size_t n)
{
    double D[81], H[B7_NX], Q[B7_NX], L[81], u[B7_NX], v[B7_NX], Y[B7_MAXROWS][B7_NX], Yt[B7_MAXROWS][B7_NX];
    double W[LS_MAX][LS_MAX + 1], lam[LS_MAX], Af[2][3 * B7_NX], ad[2][3], rz[2] = {0, 0};
    int foot_of[B7_MAXROWS], row_of[B7_MAXROWS], nr = 0, f, r, i, k, j;
    b7_dynamics_terms(m, X, Xd, D, H, Q);
    if (!b7_chol9(D, L)) { b7_reason(reason, n, "inertia matrix D not positive definite"); return B7_ERR_SINGULAR; }
    b7_apply_input(m, Gamma, u);
    for (i = 0; i < B7_NX; i++) u[i] -= H[i] + Q[i];
    b7_chol9_solve_L(L, u);
    for (f = 0; f < 2; f++) {
        const int nf = ct->kind[f] == B7_NONE ? 0 : b7_contact_rows(m, f, ct->kind[f], X, Xd, Af[f], ad[f], NULL);
        if (ct->kind[f] == B7_FLAT) rz[f] = sole_rz(m, X, f);
        for (r = 0; r < nf; r++) {
            if (ct->slip[f] && r == 0) continue;
            memcpy(Y[nr], Af[f] + B7_NX * r, sizeof Y[nr]);
            memcpy(Yt[nr], Y[nr], sizeof Yt[nr]);
            if (ct->slip[f] && r == 1) {
                const double c = -ct->slip[f] * m->p.mu;
                for (i = 0; i < B7_NX; i++)
                    Yt[nr][i] += c * (Af[f][i] - (ct->kind[f] == B7_FLAT ? rz[f] * Af[f][2 * B7_NX + i] : 0));
            }
            W[nr][LS_MAX] = -ad[f][r];
            foot_of[nr] = f;
            row_of[nr] = r;
            nr++;
        }
    }
    for (k = 0; k < nr; k++) { b7_chol9_solve_L(L, Y[k]); b7_chol9_solve_L(L, Yt[k]); }
    for (j = 0; j < nr; j++) {
        double s = 0;
        for (i = 0; i < B7_NX; i++) s += Y[j][i] * u[i];
        W[j][LS_MAX] -= s;
        for (k = 0; k < nr; k++) {
            s = 0;
            for (i = 0; i < B7_NX; i++) s += Y[j][i] * Yt[k][i];
            W[j][k] = s;
        }
    }
    if (!lin_solve(nr, W, lam)) {
        b7_reason(reason, n, "the dynamics with sliding feet are singular (mode left %s slip %d, right %s slip %d)",
                  b7_contact_name(ct->kind[0]), ct->slip[0], b7_contact_name(ct->kind[1]), ct->slip[1]);
        return B7_ERR_SINGULAR;
    }
    memcpy(v, u, sizeof v);
    for (k = 0; k < nr; k++) for (i = 0; i < B7_NX; i++) v[i] += lam[k] * Yt[k][i];
    b7_chol9_solve_Lt(L, v);
    for (i = 0; i < B7_NX; i++)
        if (!isfinite(v[i])) { b7_reason(reason, n, "non-finite accelerations with sliding feet"); return B7_ERR_SINGULAR; }
    memcpy(out->Xdd, v, sizeof v);
    memset(out->F, 0, sizeof out->F);
    for (k = 0; k < nr; k++) out->F[3 * foot_of[k] + row_of[k]] = lam[k];
    for (f = 0; f < 2; f++)
        if (ct->slip[f] && ct->kind[f] != B7_NONE) {
            out->F[3 * f] = -ct->slip[f] * m->p.mu * out->F[3 * f + 1];
            if (ct->kind[f] == B7_FLAT) out->F[3 * f + 2] -= rz[f] * out->F[3 * f];
        }
    out->nrows = out->rank = nr;
    out->redundant = 0;
    return B7_OK;
}

static int any_slip(const b7_contacts *ct)
{
    return (ct->slip[0] && ct->kind[0] != B7_NONE) || (ct->slip[1] && ct->kind[1] != B7_NONE);
}

b7_status b7_forward_dynamics_ct_trusted(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                         const double Gamma[B7_NU], const b7_contacts *ct, b7_fd_result *out,
                                         char *reason, size_t n)
{
    if (!any_slip(ct)) return b7_forward_dynamics_trusted(m, X, Xd, Gamma, ct->kind[0], ct->kind[1], out, reason, n);
    return fd_slide(m, X, Xd, Gamma, ct, out, reason, n);
}

b7_status b7_forward_dynamics_ct(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                 const double Gamma[B7_NU], const b7_contacts *ct, b7_fd_result *out,
                                 char *reason, size_t n)
{
    b7_status st;
    int i;
    if (!any_slip(ct)) return b7_forward_dynamics(m, X, Xd, Gamma, ct->kind[0], ct->kind[1], out, reason, n);
    st = b7_check_input(ct->kind[0], ct->kind[1], X, Xd, reason, n);
    if (st != B7_OK) return st;
    for (i = 0; i < B7_NU; i++)
        if (!isfinite(Gamma[i])) { b7_reason(reason, n, "Gamma%d = %g: not a finite number", i + 1, Gamma[i]); return B7_ERR_INPUT; }
    if (!(ct->slip[0] >= -1 && ct->slip[0] <= 1 && ct->slip[1] >= -1 && ct->slip[1] <= 1)) {
        b7_reason(reason, n, "slip states %d, %d: must be -1, 0 or 1", ct->slip[0], ct->slip[1]);
        return B7_ERR_INPUT;
    }
    return fd_slide(m, X, Xd, Gamma, ct, out, reason, n);
}

b7_status b7_project_ct(const b7_model *m, double X[B7_NX], double Xd[B7_NX], b7_contacts *ct, double tol,
                        char *reason, size_t n)
{
    double D[81], L[81], Y[B7_MAXROWS][B7_NX], W[LS_MAX][LS_MAX + 1], lam[LS_MAX], dv[B7_NX];
    int f, r, i, j, k, nr = 0;
    b7_status st;
    if (ct->kind[0] == B7_NONE && ct->kind[1] == B7_NONE) return B7_OK;
    if (!any_slip(ct)) {
        st = b7_project_position(m, X, ct, tol, reason, n);
        return st == B7_OK ? b7_impact(m, X, Xd, ct->kind[0], ct->kind[1], Xd, NULL, reason, n) : st;
    }
    for (f = 0; f < 2; f++)
        if (ct->slip[f] && ct->kind[f] != B7_NONE) {
            double c[3];
            b7_contact_rows(m, f, ct->kind[f], X, NULL, NULL, NULL, c);
            ct->anchor_x[f] = c[0];
        }
    st = b7_project_position(m, X, ct, tol, reason, n);
    if (st != B7_OK) return st;
    /* velocities: the D-metric projection onto the kept rows (frictionless: a drift correction) */
    b7_dynamics_terms(m, X, NULL, D, NULL, NULL);
    if (!b7_chol9(D, L)) { b7_reason(reason, n, "inertia matrix D not positive definite"); return B7_ERR_SINGULAR; }
    for (f = 0; f < 2; f++) {
        double A[3 * B7_NX];
        const int nf = ct->kind[f] == B7_NONE ? 0 : b7_contact_rows(m, f, ct->kind[f], X, NULL, A, NULL, NULL);
        for (r = 0; r < nf; r++) {
            double s = 0;
            if (ct->slip[f] && r == 0) continue;
            memcpy(Y[nr], A + B7_NX * r, sizeof Y[nr]);
            for (i = 0; i < B7_NX; i++) s += Y[nr][i] * Xd[i];
            W[nr][LS_MAX] = -s;
            b7_chol9_solve_L(L, Y[nr]);
            nr++;
        }
    }
    for (j = 0; j < nr; j++)
        for (k = 0; k < nr; k++) {
            double s = 0;
            for (i = 0; i < B7_NX; i++) s += Y[j][i] * Y[k][i];
            W[j][k] = s;
        }
    if (!lin_solve(nr, W, lam)) { b7_reason(reason, n, "sliding contact rows dependent: cannot project the velocities"); return B7_ERR_SINGULAR; }
    memset(dv, 0, sizeof dv);
    for (k = 0; k < nr; k++) for (i = 0; i < B7_NX; i++) dv[i] += lam[k] * Y[k][i];
    b7_chol9_solve_Lt(L, dv);
    for (i = 0; i < B7_NX; i++) Xd[i] += dv[i];
    return B7_OK;
}

/* ---- helpers over corner sets (4-bit masks, bit 2 foot + c) ------------------------------- */
static b7_contact kind_of(int mask, int f)
{
    const int b = (mask >> (2 * f)) & 3;
    return b == 3 ? B7_FLAT : b == 1 ? B7_HEEL : b == 2 ? B7_TOE : B7_NONE;
}

static int mask_of(const b7_contact kind[2])
{
    int f, mask = 0;
    for (f = 0; f < 2; f++) {
        const b7_contact k = kind[f];
        if (k == B7_FLAT || k == B7_HEEL) mask |= 1 << (2 * f);
        if (k == B7_FLAT || k == B7_TOE) mask |= 2 << (2 * f);
    }
    return mask;
}

static int popcount4(int m) { return (m & 1) + ((m >> 1) & 1) + ((m >> 2) & 1) + ((m >> 3) & 1); }

/* normal quantities of all corners from a wrench layout (impulses or forces) */
static void normals(const b7_model *m, const double X[B7_NX], int mask, const double F[B7_MAXROWS], double N[B7_NCORNERS])
{
    int f;
    for (f = 0; f < 2; f++) b7_corner_forces(m, X, f, kind_of(mask, f), F + 3 * f, N + 2 * f);
}

/* vertical accelerations of the corners from X'' */
static void corner_acc(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const double Xdd[B7_NX],
                       double a[B7_NCORNERS])
{
    int f, k, i;
    for (f = 0; f < 2; f++)
        for (k = 0; k < 2; k++) {
            double A[2 * B7_NX], ad[2], s = 0;
            b7_contact_rows(m, f, k == 0 ? B7_HEEL : B7_TOE, X, Xd, A, ad, NULL);
            for (i = 0; i < B7_NX; i++) s += A[B7_NX + i] * Xdd[i];
            a[2 * f + k] = s + ad[1];
        }
}

static double ekin(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX])
{
    b7_kinematics k;
    b7_kinematics_eval(m, X, Xd, &k);
    return k.Ekin;
}

/* Impact with rows chosen per corner: every corner of S gets its normal (z) row, the corners of S
 * not in `slide` also their tangential (x) row (sticking); enumerated over S of T, consistent when
 * the normal impulses of S are >= 0 and the corners of T outside S leave with vz >= 0. A
 * frictionless (all sliding) impact always has a solution: its complementarity matrix is positive
 * semidefinite (Gauss's principle at the velocity level). Own KKT solve: the rows differ from the
 * contact kinds of b7_impact. */
static b7_status slide_impact(const b7_model *m, const double X[B7_NX], double Xd[B7_NX], int T, int slide,
                              double imp[B7_MAXROWS], double In[B7_NCORNERS], int *mask_out)
{
    double D[81], L[81], Ycz[B7_NCORNERS][B7_NX], Ycx[B7_NCORNERS][B7_NX], bz[B7_NCORNERS], bx[B7_NCORNERS];
    int c, i, S;
    b7_dynamics_terms(m, X, NULL, D, NULL, NULL);
    if (!b7_chol9(D, L)) return B7_ERR_SINGULAR;
    for (c = 0; c < B7_NCORNERS; c++) {
        double A[2 * B7_NX];
        b7_contact_rows(m, c / 2, c % 2 ? B7_TOE : B7_HEEL, X, NULL, A, NULL, NULL);
        bx[c] = bz[c] = 0;
        for (i = 0; i < B7_NX; i++) { bx[c] += A[i] * Xd[i]; bz[c] += A[B7_NX + i] * Xd[i]; }
        memcpy(Ycx[c], A, sizeof Ycx[c]);
        memcpy(Ycz[c], A + B7_NX, sizeof Ycz[c]);
        b7_chol9_solve_L(L, Ycx[c]);
        b7_chol9_solve_L(L, Ycz[c]);
    }
    for (S = 15; S > 0; S--) {
        const double *Y[8];
        double W[8][9], lam[8], dv[B7_NX], vz[B7_NCORNERS], scale = 0;
        int nr = 0, cz[8], isz[8], r, k, j, ok = 1;
        if ((S & ~T) != 0) continue;
        for (c = 0; c < B7_NCORNERS; c++) {
            if (!(S & (1 << c))) continue;
            Y[nr] = Ycz[c]; W[nr][8] = -bz[c]; cz[nr] = c; isz[nr] = 1; nr++;
            if (!(slide & (1 << c))) { Y[nr] = Ycx[c]; W[nr][8] = -bx[c]; cz[nr] = c; isz[nr] = 0; nr++; }
        }
        for (r = 0; r < nr; r++)
            for (k = 0; k < nr; k++) {
                double sum = 0;
                for (i = 0; i < B7_NX; i++) sum += Y[r][i] * Y[k][i];
                W[r][k] = sum;
            }
        /* Gaussian elimination with partial pivoting on [W | rhs] */
        for (k = 0; k < nr && ok; k++) {
            int piv = k;
            for (r = k + 1; r < nr; r++) if (fabs(W[r][k]) > fabs(W[piv][k])) piv = r;
            if (!(fabs(W[piv][k]) > 1e-14 * (1 + fabs(W[0][0])))) { ok = 0; break; }
            if (piv != k) for (j = 0; j < nr; j++) { double tmp = W[k][j]; W[k][j] = W[piv][j]; W[piv][j] = tmp; }
            if (piv != k) { double tmp = W[k][8]; W[k][8] = W[piv][8]; W[piv][8] = tmp; }
            for (r = k + 1; r < nr; r++) {
                const double f = W[r][k] / W[k][k];
                for (j = k; j < nr; j++) W[r][j] -= f * W[k][j];
                W[r][8] -= f * W[k][8];
            }
        }
        if (!ok) continue;
        for (k = nr - 1; k >= 0; k--) {
            double sum = W[k][8];
            for (j = k + 1; j < nr; j++) sum -= W[k][j] * lam[j];
            lam[k] = sum / W[k][k];
        }
        for (r = 0; r < nr; r++) if (fabs(lam[r]) > scale) scale = fabs(lam[r]);
        for (r = 0; r < nr; r++) if (isz[r] && lam[r] < -1e-9 * scale) ok = 0;
        if (!ok) continue;
        memset(dv, 0, sizeof dv);
        for (r = 0; r < nr; r++) for (i = 0; i < B7_NX; i++) dv[i] += lam[r] * Y[r][i];
        b7_chol9_solve_Lt(L, dv);
        {
            double Xp[B7_NX], z[B7_NCORNERS];
            for (i = 0; i < B7_NX; i++) Xp[i] = Xd[i] + dv[i];
            b7_corners(m, X, Xp, z, vz);
            for (c = 0; c < B7_NCORNERS; c++)
                if ((T & (1 << c)) && !(S & (1 << c)) && vz[c] < -VEL_TOL) ok = 0;
            if (!ok) continue;
            memcpy(Xd, Xp, sizeof Xp);
        }
        memset(In, 0, B7_NCORNERS * sizeof In[0]);
        for (r = 0; r < nr; r++) {
            const int f = cz[r] / 2;
            if (isz[r]) { In[cz[r]] = lam[r]; imp[3 * f + 1] += lam[r]; }
            else imp[3 * f] += lam[r];
        }
        *mask_out = S;
        return B7_OK;
    }
    return B7_ERR_CONTACT;
}

/* Frictional plastic impact over the touching set T: enumerated over S of T and, per foot with
 * corners in S, stick (its first corner of S gets the x row) or slide +-1 (each corner of S takes the
 * friction impulse -slip mu N_c along its x row). Consistent: N_c >= 0 (c in S), a sticking foot's
 * |Px| <= mu Pz, a sliding one leaves with slip * vx >= 0, the corners of T outside S leave with
 * vz >= 0. Preferred: the most corners, then the fewest sliding feet. req: corners every candidate set
 * holds; nosign: corners whose normal impulse may be negative (the Zeno rule). The energy never increases:
 * E+ - E- = v+^T P - |P|^2_{D^-1} / 2 and v+^T P = sum of -mu N |vx+| over sliding corners <= 0.
 * Returns the number of consistent candidates (0: none, Xd unchanged). */
static int frictional_impact(const b7_model *m, const double X[B7_NX], double Xd[B7_NX], int T, int req, int nosign,
                             double imp[B7_MAXROWS], double In[B7_NCORNERS], int *mask_out)
{
    double D[81], L[81], Yz[B7_NCORNERS][B7_NX], Yx[B7_NCORNERS][B7_NX], Ax[B7_NCORNERS][B7_NX];
    double bz[B7_NCORNERS], bx[B7_NCORNERS], rx[B7_NCORNERS], rzc[B7_NCORNERS];
    double best_Xd[B7_NX], best_imp[B7_MAXROWS], best_In[B7_NCORNERS];
    int c, i, S, best = -1, best_pop = -1, best_nslide = 9, n_ok = 0;
    static const int opts[3] = {0, 1, -1};
    b7_dynamics_terms(m, X, NULL, D, NULL, NULL);
    if (!b7_chol9(D, L)) return 0;
    for (c = 0; c < B7_NCORNERS; c++) {
        double A[2 * B7_NX];
        const int f = c / 2;
        const double q = X[foot_index[f]], sq = sin(q), cq = cos(q), ox = c % 2 ? m->lp1 : -m->p.lp, hp = m->p.hp;
        b7_contact_rows(m, f, c % 2 ? B7_TOE : B7_HEEL, X, NULL, A, NULL, NULL);
        bx[c] = bz[c] = 0;
        for (i = 0; i < B7_NX; i++) { bx[c] += A[i] * Xd[i]; bz[c] += A[B7_NX + i] * Xd[i]; }
        memcpy(Ax[c], A, sizeof Ax[c]);
        memcpy(Yx[c], A, sizeof Yx[c]);
        memcpy(Yz[c], A + B7_NX, sizeof Yz[c]);
        b7_chol9_solve_L(L, Yx[c]);
        b7_chol9_solve_L(L, Yz[c]);
        rx[c] = ox * cq + hp * sq;
        rzc[c] = ox * sq - hp * cq;
    }
    for (S = 15; S > 0; S--) {
        int a, b, first[2] = {-1, -1}, f;
        if ((S & ~T) != 0 || (S & req) != req) continue;
        for (c = B7_NCORNERS - 1; c >= 0; c--) if (S & (1 << c)) first[c / 2] = c;
        for (a = 0; a < (first[0] >= 0 ? 3 : 1); a++)
            for (b = 0; b < (first[1] >= 0 ? 3 : 1); b++) {
                const int sl[2] = {opts[a], opts[b]};
                const double *Y[LS_MAX];
                double Yt[LS_MAX][B7_NX], W[LS_MAX][LS_MAX + 1], lam[LS_MAX], dv[B7_NX], Xp[B7_NX];
                double N[B7_NCORNERS] = {0, 0, 0, 0}, Px[2] = {0, 0}, Pz[2] = {0, 0}, scale = 0;
                int nr = 0, cz[LS_MAX], isz[LS_MAX], r, k, ok = 1, nslide = (sl[0] != 0) + (sl[1] != 0);
                for (c = 0; c < B7_NCORNERS; c++) {
                    if (!(S & (1 << c))) continue;
                    f = c / 2;
                    Y[nr] = Yz[c];
                    for (i = 0; i < B7_NX; i++) Yt[nr][i] = Yz[c][i] - sl[f] * m->p.mu * Yx[c][i];
                    W[nr][LS_MAX] = -bz[c]; cz[nr] = c; isz[nr] = 1; nr++;
                    if (sl[f] == 0 && c == first[f]) {
                        Y[nr] = Yx[c];
                        memcpy(Yt[nr], Yx[c], sizeof Yt[nr]);
                        W[nr][LS_MAX] = -bx[c]; cz[nr] = c; isz[nr] = 0; nr++;
                    }
                }
                for (r = 0; r < nr; r++)
                    for (k = 0; k < nr; k++) {
                        double sum = 0;
                        for (i = 0; i < B7_NX; i++) sum += Y[r][i] * Yt[k][i];
                        W[r][k] = sum;
                    }
                if (!lin_solve(nr, W, lam)) continue;
                for (r = 0; r < nr; r++) {
                    f = cz[r] / 2;
                    if (fabs(lam[r]) > scale) scale = fabs(lam[r]);
                    if (isz[r]) { N[cz[r]] = lam[r]; Pz[f] += lam[r]; if (sl[f]) Px[f] -= sl[f] * m->p.mu * lam[r]; }
                    else Px[f] += lam[r];
                }
                for (r = 0; r < nr; r++) if (isz[r] && !(nosign & (1 << cz[r])) && lam[r] < -1e-9 * scale) ok = 0;
                for (f = 0; f < 2 && ok; f++)
                    if (first[f] >= 0 && sl[f] == 0 && fabs(Px[f]) > m->p.mu * Pz[f] + 1e-9 * scale) ok = 0;
                if (!ok) continue;
                memset(dv, 0, sizeof dv);
                for (r = 0; r < nr; r++) for (i = 0; i < B7_NX; i++) dv[i] += lam[r] * Yt[r][i];
                b7_chol9_solve_Lt(L, dv);
                for (i = 0; i < B7_NX; i++) Xp[i] = Xd[i] + dv[i];
                {
                    double z[B7_NCORNERS], vz[B7_NCORNERS];
                    b7_corners(m, X, Xp, z, vz);
                    for (c = 0; c < B7_NCORNERS; c++)
                        if ((T & (1 << c)) && !(S & (1 << c)) && vz[c] < -VEL_TOL) ok = 0;
                    for (f = 0; f < 2 && ok; f++)
                        if (first[f] >= 0 && sl[f]) {
                            double vx = 0;
                            for (i = 0; i < B7_NX; i++) vx += Ax[first[f]][i] * Xp[i];
                            if (sl[f] * vx < -VEL_TOL) ok = 0;
                        }
                }
                if (!ok) continue;
                n_ok++;
                if (popcount4(S) > best_pop || (popcount4(S) == best_pop && nslide < best_nslide)) {
                    best = S; best_pop = popcount4(S); best_nslide = nslide;
                    memcpy(best_Xd, Xp, sizeof best_Xd);
                    memset(best_imp, 0, sizeof best_imp);
                    for (f = 0; f < 2; f++) {
                        best_imp[3 * f] = Px[f];
                        best_imp[3 * f + 1] = Pz[f];
                    }
                    /* the moment about the ankle of the corner impulses (the layout of F) */
                    for (c = 0; c < B7_NCORNERS; c++) {
                        const double px = sl[c / 2] ? -sl[c / 2] * m->p.mu * N[c] : 0;
                        best_imp[3 * (c / 2) + 2] += rx[c] * N[c] - rzc[c] * px;
                    }
                    for (r = 0; r < nr; r++)
                        if (!isz[r]) best_imp[3 * (cz[r] / 2) + 2] -= rzc[cz[r]] * lam[r];
                    memcpy(best_In, N, sizeof best_In);
                }
            }
    }
    if (best < 0) return 0;
    memcpy(Xd, best_Xd, sizeof best_Xd);
    for (c = 0; c < B7_MAXROWS; c++) imp[c] += best_imp[c];
    memcpy(In, best_In, sizeof best_In);
    *mask_out = best;
    return n_ok;
}

/* the impulses of a sticking impact (layout of F) lie in the friction cone of every foot */
static int in_cone(const b7_model *m, int mask, const double P[B7_MAXROWS])
{
    int f;
    for (f = 0; f < 2; f++) {
        double scale = fabs(P[3 * f]) + fabs(P[3 * f + 1]);
        if (kind_of(mask, f) == B7_NONE) continue;
        if (fabs(P[3 * f]) > m->p.mu * P[3 * f + 1] + 1e-12 * scale) return 0;
    }
    return 1;
}

/* The Zeno rule (issue 15 item 3). A plastic impact on some corners can make another touching corner
 * leave the ground, slowly, and come back at once (two corners rocking: a sequence of micro-impacts
 * every few microseconds, thousands of events per second, which the rigid model would continue for
 * ever). A touching corner that the impact leaves with an upward velocity below B7_ZENO_VELOCITY is
 * held: the impact is taken onto the impact set plus these corners (a plastic impact onto more rows:
 * the kinetic energy decreases further; their impulse may be a small pull, at most their effective
 * mass times B7_ZENO_VELOCITY), provided it stays sticking inside the friction cone; the mode
 * selection then decides at the force level whether they stay (sustained contact) or leave from rest.
 * Reported as B7_POLICY_ZENO. */
static void zeno_hold(const b7_model *m, const double X[B7_NX], const double Xd_minus[B7_NX], double Xd[B7_NX], int T,
                      int S, double imp[B7_MAXROWS], double In[B7_NCORNERS], int *mask_out, int *policy)
{
    double z[B7_NCORNERS], vz[B7_NCORNERS], Xp[B7_NX], imp2[B7_MAXROWS] = {0, 0, 0, 0, 0, 0}, In2[B7_NCORNERS];
    int c, Z = 0, S2;
    b7_corners(m, X, Xd, z, vz);
    for (c = 0; c < B7_NCORNERS; c++)
        if ((T & (1 << c)) && !(S & (1 << c)) && vz[c] > VEL_TOL && vz[c] < B7_ZENO_VELOCITY) Z |= 1 << c;
    if (!Z) return;
    /* the frictional impact from the velocities before the impact, onto sets holding S and Z */
    memcpy(Xp, Xd_minus, sizeof Xp);
    if (frictional_impact(m, X, Xp, T, S | Z, Z, imp2, In2, &S2) == 0) return;
    memcpy(Xd, Xp, sizeof Xp);
    memcpy(imp, imp2, sizeof imp2);
    memcpy(In, In2, sizeof In2);
    *mask_out = S2;
    if (!*policy || *policy == B7_POLICY_IMPACT_SEVERAL) *policy = B7_POLICY_ZENO;
}

/* The unilateral impact over the touching set T (see the file comment). Xd updated, impulses
 * accumulated in imp, normal impulses in In; *mask_out the corners the impact made stick. */
static b7_status unilateral_impact(const b7_model *m, const double X[B7_NX], double Xd[B7_NX], int T, int current,
                                   double imp[B7_MAXROWS], double In[B7_NCORNERS], int *mask_out,
                                   int *policy, int *policy_corner, char *reason, size_t n)
{
    int S, best = -1, n_ok = 0, it, c;
    double best_Xd[B7_NX], best_imp[B7_MAXROWS], Xd_minus[B7_NX];
    double vz[B7_NCORNERS], z[B7_NCORNERS];
    memcpy(Xd_minus, Xd, sizeof Xd_minus);
    for (S = 15; S >= 0; S--) {
        double Xp[B7_NX], lam[B7_MAXROWS], L[B7_NCORNERS], scale = 0;
        const b7_contact k[2] = {kind_of(S, 0), kind_of(S, 1)};
        int ok = 1;
        b7_status st;
        if ((S & ~T) != 0) continue;
        st = b7_impact(m, X, Xd, k[0], k[1], Xp, lam, reason, n);
        if (st != B7_OK) continue;   /* a singular set is not a candidate */
        normals(m, X, S, lam, L);
        for (c = 0; c < B7_NCORNERS; c++) if (fabs(L[c]) > scale) scale = fabs(L[c]);
        b7_corners(m, X, Xp, z, vz);
        for (c = 0; c < B7_NCORNERS && ok; c++) {
            if (!(T & (1 << c))) continue;
            if (S & (1 << c)) { if (L[c] < -1e-9 * scale) ok = 0; }
            else if (vz[c] < -VEL_TOL) ok = 0;
        }
        if (!ok) continue;
        n_ok++;
        if (best < 0 || popcount4(S) > popcount4(best)) {
            best = S;
            memcpy(best_Xd, Xp, sizeof best_Xd);
            memcpy(best_imp, lam, sizeof best_imp);
        }
    }
    if (best >= 0 && in_cone(m, best, best_imp)) {
        if (n_ok > 1 && !*policy) *policy = B7_POLICY_IMPACT_SEVERAL;
        memcpy(Xd, best_Xd, sizeof best_Xd);
        for (c = 0; c < B7_MAXROWS; c++) imp[c] += best_imp[c];
        normals(m, X, best, best_imp, In);
        *mask_out = best;
        zeno_hold(m, X, Xd_minus, Xd, T, best, imp, In, mask_out, policy);
        return B7_OK;
    }
    /* the sticking impulses leave the friction cone (or none is admissible): Coulomb friction */
    n_ok = frictional_impact(m, X, Xd, T, 0, 0, imp, In, mask_out);
    if (n_ok > 0) {
        if (n_ok > 1 && !*policy) *policy = B7_POLICY_IMPACT_SEVERAL;
        zeno_hold(m, X, Xd_minus, Xd, T, *mask_out, imp, In, mask_out, policy);
        return B7_OK;
    }
    /* none: an impact in which the corners in `slide` take no tangential impulse (they slide) */
    *policy = B7_POLICY_IMPACT_NONE;
    for (it = 0; it < 2; it++) {
        const int slide = it == 0 ? (T & ~current) : T;
        int S2;
        if (slide_impact(m, X, Xd, T, slide, imp, In, &S2) == B7_OK) {
            for (c = 0; c < B7_NCORNERS; c++)
                if ((S2 & (1 << c)) && (slide & (1 << c)) && *policy_corner < 0) *policy_corner = c;
            if (*policy_corner < 0) *policy_corner = 0;
            *mask_out = S2;
            return B7_OK;
        }
    }
    b7_reason(reason, n, "no admissible impact on the touching corners (not even a frictionless one)");
    return B7_ERR_CONTACT;
}

/* Free corners below the ground (a sliding corner after a frictionless impact, or round-off of a
 * release): X moved by the least D-norm change that puts them at z = 0 (Gauss-Newton on their
 * height rows). */
static void lift_free_corners(const b7_model *m, double X[B7_NX], int mask)
{
    int it;
    for (it = 0; it < 3; it++) {
        double z[B7_NCORNERS], D[81], L[81], Y[B7_NCORNERS][B7_NX], W[B7_NCORNERS][B7_NCORNERS + 1], lam[B7_NCORNERS];
        double dx[B7_NX];
        int rows[B7_NCORNERS], nr = 0, c, i, j, k, r;
        b7_corners(m, X, NULL, z, NULL);
        for (c = 0; c < B7_NCORNERS; c++) if ((mask & (1 << c)) && z[c] < 0) rows[nr++] = c;
        if (nr == 0) return;
        b7_dynamics_terms(m, X, NULL, D, NULL, NULL);
        if (!b7_chol9(D, L)) return;
        for (r = 0; r < nr; r++) {
            double A[2 * B7_NX];
            c = rows[r];
            b7_contact_rows(m, c / 2, c % 2 ? B7_TOE : B7_HEEL, X, NULL, A, NULL, NULL);
            memcpy(Y[r], A + B7_NX, sizeof Y[r]);
            b7_chol9_solve_L(L, Y[r]);
        }
        for (r = 0; r < nr; r++) {
            for (k = 0; k < nr; k++) {
                double sum = 0;
                for (i = 0; i < B7_NX; i++) sum += Y[r][i] * Y[k][i];
                W[r][k] = sum;
            }
            W[r][nr] = -z[rows[r]];
        }
        for (k = 0; k < nr; k++) {   /* W is positive definite for independent rows: no pivoting */
            if (!(W[k][k] > 1e-300)) return;
            for (r = k + 1; r < nr; r++) {
                const double f = W[r][k] / W[k][k];
                for (j = k; j <= nr; j++) W[r][j] -= f * W[k][j];
            }
        }
        for (k = nr - 1; k >= 0; k--) {
            double sum = W[k][nr];
            for (j = k + 1; j < nr; j++) sum -= W[k][j] * lam[j];
            lam[k] = sum / W[k][k];
        }
        memset(dx, 0, sizeof dx);
        for (r = 0; r < nr; r++) for (i = 0; i < B7_NX; i++) dx[i] += lam[r] * Y[r][i];
        b7_chol9_solve_Lt(L, dx);
        for (i = 0; i < B7_NX; i++) X[i] += dx[i];
    }
}

/* The mode selection over the candidate corners C (see the file comment), with Coulomb friction: per
 * foot with corners in the set, stick or slide +-1 (a foot moving sideways, |vs| > VEL_TOL, can only
 * slide that way). Consistent: active N >= 0, free touching corners az >= 0, a sticking foot
 * |Fx| <= mu Fz, a foot starting to slide accelerates the way it slides. forced: corners whose lift-off
 * triggered the event; fforced: feet whose friction indicator triggered it (their current friction
 * state is excluded). Preferred: the current mode (not forced), else the most active corners, then the
 * fewest sliding feet, then the first in enumeration order. */
static b7_status select_mode(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                             const double Gamma[B7_NU], int C, int current, const int cur_slip[2], int forced,
                             int fforced, const double vs[2], const int fdir[2], int *mask_out, int slip_out[2],
                             int *policy, int *policy_corner, char *reason, size_t n)
{
    const double Ftol = 1e-10 * m->M * m->p.g, Atol = 1e-10 * m->p.g;
    static const int opts[3] = {0, 1, -1};
    int S, best = -1, n_ok = 0, fb = -1, fb_corner = -1, c, best_slip[2] = {0, 0}, fb_slip[2] = {0, 0};
    int best_nslide = 9, best_current = 0;
    double fb_worst = -INFINITY;
    b7_status last = B7_OK;
    char why[B7_REASON_LEN];
    for (S = 15; S >= 0; S--) {
        int a, b, nopt[2], opt[2][3], f;
        if ((S & ~C) != 0) continue;
        for (f = 0; f < 2; f++) {
            nopt[f] = 0;
            if (kind_of(S, f) == B7_NONE) { opt[f][nopt[f]++] = 0; continue; }
            if (fabs(vs[f]) > VEL_TOL && !(fforced & (1 << f))) { opt[f][nopt[f]++] = vs[f] > 0 ? 1 : -1; continue; }
            /* slip onset (a sticking foot whose friction indicator triggered): it slides against the sticking
             * force that left the cone (at the crossing the slip acceleration is 0, its sign round-off) */
            if ((fforced & (1 << f)) && fdir[f]) { opt[f][nopt[f]++] = fdir[f]; continue; }
            for (a = 0; a < 3; a++) {
                const int cur = kind_of(current, f) != B7_NONE ? cur_slip[f] : 0;
                if ((fforced & (1 << f)) && opts[a] == cur) continue;
                opt[f][nopt[f]++] = opts[a];
            }
        }
        for (a = 0; a < nopt[0]; a++)
            for (b = 0; b < nopt[1]; b++) {
                b7_fd_result fd;
                b7_contacts tc;
                double N[B7_NCORNERS], acc[B7_NCORNERS], worst = 0;
                int ok = 1, pull_free = 1, worst_c = -1, nslide, is_current;
                b7_status st;
                memset(&tc, 0, sizeof tc);
                tc.kind[0] = kind_of(S, 0);
                tc.kind[1] = kind_of(S, 1);
                tc.slip[0] = opt[0][a];
                tc.slip[1] = opt[1][b];
                nslide = (tc.slip[0] != 0) + (tc.slip[1] != 0);
                st = b7_forward_dynamics_ct(m, X, Xd, Gamma, &tc, &fd, why, sizeof why);
                if (st != B7_OK) { last = st; continue; }
                normals(m, X, S, fd.F, N);
                corner_acc(m, X, Xd, fd.Xdd, acc);
                for (c = 0; c < B7_NCORNERS; c++) {
                    if (!(C & (1 << c))) continue;
                    if (S & (1 << c)) {
                        if (N[c] < -Ftol || ((forced & (1 << c)) && N[c] <= 0)) ok = 0;
                        if (N[c] < -Ftol) pull_free = 0;
                    } else if (acc[c] < -Atol) {
                        ok = 0;
                        if (acc[c] < worst) { worst = acc[c]; worst_c = c; }
                    }
                }
                for (f = 0; f < 2; f++) {
                    if (tc.kind[f] == B7_NONE) continue;
                    if (tc.slip[f] == 0) {
                        if (fabs(fd.F[3 * f]) > m->p.mu * fd.F[3 * f + 1] + Ftol) ok = 0, pull_free = 0;
                    } else if ((fabs(vs[f]) <= VEL_TOL || (fforced & (1 << f))) && !((fforced & (1 << f)) && fdir[f])) {
                        /* starting to slide: the slip accelerates the way the foot slides */
                        double A[3 * B7_NX], ad[3], ax;
                        int i;
                        b7_contact_rows(m, f, tc.kind[f], X, Xd, A, ad, NULL);
                        ax = ad[0];
                        for (i = 0; i < B7_NX; i++) ax += A[i] * fd.Xdd[i];
                        if (tc.slip[f] * ax < -Atol) ok = 0, pull_free = 0;
                    }
                }
                if (S & forced) ok = 0, pull_free = 0;   /* keeping a corner whose force turned negative */
                /* as the current mode: the same corners, every foot whose friction did not trigger in its
                 * friction state (a triggered foot's state is excluded above) */
                is_current = !forced && S == current &&
                             ((fforced & 1) || tc.slip[0] == (kind_of(S, 0) != B7_NONE ? cur_slip[0] : 0)) &&
                             ((fforced & 2) || tc.slip[1] == (kind_of(S, 1) != B7_NONE ? cur_slip[1] : 0));
                if (ok) {
                    n_ok++;
                    if (best < 0 || (is_current && !best_current) ||
                        (!best_current && !is_current &&
                         (popcount4(S) > popcount4(best) || (popcount4(S) == popcount4(best) && nslide < best_nslide)))) {
                        best = S;
                        best_slip[0] = tc.slip[0];
                        best_slip[1] = tc.slip[1];
                        best_nslide = nslide;
                        best_current = is_current;
                    }
                } else if (pull_free && worst > fb_worst) {
                    fb = S;
                    fb_worst = worst;
                    fb_corner = worst_c;
                    fb_slip[0] = tc.slip[0];
                    fb_slip[1] = tc.slip[1];
                }
            }
    }
    if (best >= 0) {
        if (n_ok > 1 && !*policy) *policy = B7_POLICY_FORCES_SEVERAL;
        *mask_out = best;
        slip_out[0] = best_slip[0];
        slip_out[1] = best_slip[1];
        return B7_OK;
    }
    if (fb >= 0) {
        *policy = B7_POLICY_FORCES_NONE;
        *policy_corner = fb_corner;
        *mask_out = fb;
        slip_out[0] = fb_slip[0];
        slip_out[1] = fb_slip[1];
        return B7_OK;
    }
    if (last != B7_OK) b7_reason(reason, n, "no contact mode can be evaluated: %s", why);
    else b7_reason(reason, n, "no contact mode without a pulling corner exists");
    return last != B7_OK ? last : B7_ERR_CONTACT;
}

b7_status b7_contact_resolve(const b7_model *m, double t, double X[B7_NX], double Xd[B7_NX],
                             const double Gamma[B7_NU], b7_contacts *ct, int trigger, b7_event *ev_out,
                             char *reason, size_t n)
{
    double z[B7_NCORNERS], vz[B7_NCORNERS], Xw[B7_NX], Xdw[B7_NX], vs[2];
    b7_contacts w = *ct;
    b7_event ev;
    int c, f, T = 0, approaching = 0, C = 0, mask, impact_mask = 0, forced = 0, slip[2] = {0, 0};
    const int current = mask_of(ct->kind), fforced = (trigger >> B7_NCORNERS) & 3;
    int cur_slip[2], fdir[2] = {0, 0};
    b7_status st;
    for (f = 0; f < 2; f++) {
        if (!(ct->slip[f] >= -1 && ct->slip[f] <= 1)) {
            b7_reason(reason, n, "slip state %d of the %s foot: must be -1, 0 or 1", ct->slip[f], f ? "right" : "left");
            return B7_ERR_INPUT;
        }
        cur_slip[f] = ct->kind[f] == B7_NONE ? 0 : ct->slip[f];
        w.slip[f] = cur_slip[f];
    }
    memset(&ev, 0, sizeof ev);
    ev.t = t;
    ev.policy_corner = -1;
    ev.before[0] = ct->kind[0];
    ev.before[1] = ct->kind[1];
    ev.slip_before[0] = cur_slip[0];
    ev.slip_before[1] = cur_slip[1];
    memcpy(Xw, X, sizeof Xw);
    memcpy(Xdw, Xd, sizeof Xdw);
    ev.Ekin_before = ekin(m, Xw, Xdw);
    b7_corners(m, Xw, Xdw, z, vz);
    for (c = 0; c < B7_NCORNERS; c++) {
        if ((current & (1 << c)) || z[c] <= B7_TOUCH_TOL || (trigger & (1 << c))) T |= 1 << c;
        if ((T & (1 << c)) && !(current & (1 << c)) && vz[c] < -VEL_TOL) approaching = 1;
    }
    /* an active corner whose force has turned negative is the trigger of a lift-off */
    {
        b7_fd_result fd;
        st = b7_forward_dynamics_ct(m, Xw, Xdw, Gamma, &w, &fd, reason, n);
        if (st != B7_OK) return st;
        for (f = 0; f < 2; f++)
            if ((fforced & (1 << f)) && cur_slip[f] == 0 && w.kind[f] != B7_NONE) fdir[f] = fd.F[3 * f] > 0 ? -1 : 1;
        if (!approaching) {
            double N[B7_NCORNERS];
            normals(m, Xw, current, fd.F, N);
            for (c = 0; c < B7_NCORNERS; c++)
                if ((current & (1 << c)) && (N[c] < 0 || (trigger & (1 << c)))) forced |= 1 << c;
        }
    }
    if (approaching) {
        st = unilateral_impact(m, Xw, Xdw, T, current, ev.impulse, ev.impulse_n, &impact_mask, &ev.policy,
                               &ev.policy_corner, reason, n);
        if (st != B7_OK) return st;
        ev.impact = 1;
    }
    /* the candidates: the touching corners at rest vertically (a foot moving sideways slides) */
    b7_corners(m, Xw, Xdw, z, vz);
    for (c = 0; c < B7_NCORNERS; c++)
        if ((T & (1 << c)) && fabs(vz[c]) <= VEL_TOL) C |= 1 << c;
    {
        /* the slip velocity of each foot in its candidate kind (0 for a foot the friction trigger stopped) */
        b7_contacts cand;
        memset(&cand, 0, sizeof cand);
        cand.kind[0] = kind_of(C, 0);
        cand.kind[1] = kind_of(C, 1);
        b7_slip_velocity(m, Xw, Xdw, &cand, vs);
        for (f = 0; f < 2; f++) if ((fforced & (1 << f)) && cur_slip[f]) vs[f] = 0;
    }
    {
        int pol = 0, pc = -1;
        st = select_mode(m, Xw, Xdw, Gamma, C, current & C, cur_slip, forced, fforced, vs, fdir, &mask, slip, &pol, &pc,
                         reason, n);
        if (st != B7_OK) return st;
        if (pol && (pol == B7_POLICY_FORCES_NONE || !ev.policy)) { ev.policy = pol; ev.policy_corner = pc; }
    }
    (void)impact_mask;
    for (f = 0; f < 2; f++) {
        const b7_contact k = kind_of(mask, f);
        const int sf = k == B7_NONE ? 0 : slip[f];
        if (k != w.kind[f] || sf != w.slip[f]) {
            double cc[3];
            b7_contact_rows(m, f, k == B7_NONE ? B7_FLAT : k, Xw, NULL, NULL, NULL, cc);
            w.kind[f] = k;
            w.anchor_x[f] = k == B7_NONE ? 0 : cc[0];
            w.slip[f] = sf;
        }
    }
    for (c = 0; c < B7_NCORNERS; c++) {
        const int was = (current >> c) & 1, is = (mask >> c) & 1;
        ev.what[c] = is && !was ? B7_EV_TOUCHDOWN : was && !is ? B7_EV_LIFTOFF : B7_EV_NONE;
    }
    lift_free_corners(m, Xw, T & ~mask);
    st = b7_project_ct(m, Xw, Xdw, &w, POS_TOL, reason, n);
    if (st != B7_OK) return st;
    ev.after[0] = w.kind[0];
    ev.after[1] = w.kind[1];
    ev.slip_after[0] = w.slip[0];
    ev.slip_after[1] = w.slip[1];
    ev.Ekin_after = ekin(m, Xw, Xdw);
    memcpy(X, Xw, sizeof Xw);
    memcpy(Xd, Xdw, sizeof Xdw);
    *ct = w;
    if (ev_out) *ev_out = ev;
    return B7_OK;
}

/* ---- Model Exchange: stabilised dynamics and event thresholds ------------------------------ */
/* The residuals phi of the active rows (layout of the stacked rows: left then right, x, z, angle),
 * as b7_constraint_error forms them: each row's offset from the hip, computed with the hip at the
 * origin, plus the hip's distance from the target (no cancellation far from the origin). */
static int residuals(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                     double A[B7_MAXROWS][B7_NX], double phi[B7_MAXROWS], double vel[B7_MAXROWS], int foot_of[B7_MAXROWS],
                     int row_of[B7_MAXROWS])
{
    double Xr[B7_NX];
    int f, k = 0, r, i;
    memcpy(Xr, X, sizeof Xr);
    Xr[7] = Xr[8] = 0;
    for (f = 0; f < 2; f++) {
        double Af[3 * B7_NX], c[3];
        const int n = ct->kind[f] == B7_NONE ? 0 : b7_contact_rows(m, f, ct->kind[f], Xr, NULL, Af, NULL, c);
        double q_t = 0, z_t = 0;
        if (ct->kind[f] == B7_FLAT) b7_flat_target(m, X[foot_index[f]], &q_t, &z_t);
        for (r = 0; r < n; r++, k++) {
            if (r == 0 && ct->slip[f]) { k--; continue; }   /* a sliding foot's x row is not held */
            memcpy(A[k], Af + B7_NX * r, sizeof A[k]);
            phi[k] = r == 0 ? (X[7] - ct->anchor_x[f]) + c[0]
                   : r == 1 ? (X[8] - z_t) + c[1] : q_t != 0 ? c[2] - q_t : c[2];
            vel[k] = 0;
            for (i = 0; i < B7_NX; i++) vel[k] += A[k][i] * Xd[i];
            foot_of[k] = f;
            row_of[k] = r;
        }
    }
    return k;
}

b7_status b7_baumgarte_apply(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                             double alpha, double beta, b7_fd_result *out, char *reason, size_t n)
{
    double A[B7_MAXROWS][B7_NX], phi[B7_MAXROWS], vel[B7_MAXROWS], Y[B7_MAXROWS][B7_NX], W[B7_MAXROWS][B7_MAXROWS];
    double rhs[B7_MAXROWS], mu[B7_MAXROWS], D[81], L[81], dx[B7_NX], wmax = 0;
    int foot_of[B7_MAXROWS], row_of[B7_MAXROWS], keep[B7_MAXROWS], nr, r, k, i, j;
    if (!(alpha >= 0 && beta >= 0 && isfinite(alpha) && isfinite(beta))) {
        b7_reason(reason, n, "baumgarte_alpha = %g, baumgarte_beta = %g: must be finite and >= 0", alpha, beta);
        return B7_ERR_INPUT;
    }
    nr = residuals(m, X, Xd, ct, A, phi, vel, foot_of, row_of);
    for (r = 0; r < nr; r++) rhs[r] = -(alpha * vel[r] + beta * phi[r]);
    for (r = 0; r < nr && rhs[r] == 0; r++) {}
    if (r == nr) return B7_OK;   /* on the manifold (or no gains): the core's dynamics unchanged */
    b7_dynamics_terms(m, X, NULL, D, NULL, NULL);
    if (!b7_chol9(D, L)) { b7_reason(reason, n, "the inertia matrix is not positive definite"); return B7_ERR_SINGULAR; }
    for (r = 0; r < nr; r++) { memcpy(Y[r], A[r], sizeof Y[r]); b7_chol9_solve_L(L, Y[r]); }
    for (r = 0; r < nr; r++)
        for (k = 0; k < nr; k++) {
            double s = 0;
            for (i = 0; i < B7_NX; i++) s += Y[r][i] * Y[k][i];
            W[r][k] = s;
        }
    for (r = 0; r < nr; r++) if (W[r][r] > wmax) wmax = W[r][r];
    /* Cholesky of W = A D^-1 A^T, a dependent row (redundant contacts) dropped: its multiplier 0 */
    for (k = 0; k < nr; k++) {
        double d = W[k][k];
        for (j = 0; j < k; j++) if (keep[j]) d -= W[k][j] * W[k][j];
        keep[k] = d > 1e-12 * wmax;
        if (!keep[k]) { for (r = k; r < nr; r++) W[r][k] = 0; continue; }
        W[k][k] = sqrt(d);
        for (r = k + 1; r < nr; r++) {
            double s = W[r][k];
            for (j = 0; j < k; j++) if (keep[j]) s -= W[r][j] * W[k][j];
            W[r][k] = s / W[k][k];
        }
    }
    for (k = 0; k < nr; k++) {
        double s = rhs[k];
        if (!keep[k]) { mu[k] = 0; continue; }
        for (j = 0; j < k; j++) if (keep[j]) s -= W[k][j] * mu[j];
        mu[k] = s / W[k][k];
    }
    for (k = nr - 1; k >= 0; k--) {
        double s = mu[k];
        if (!keep[k]) continue;
        for (j = k + 1; j < nr; j++) if (keep[j]) s -= W[j][k] * mu[j];
        mu[k] = s / W[k][k];
    }
    memset(dx, 0, sizeof dx);
    for (r = 0; r < nr; r++) for (i = 0; i < B7_NX; i++) dx[i] += mu[r] * Y[r][i];
    b7_chol9_solve_Lt(L, dx);
    for (i = 0; i < B7_NX; i++) out->Xdd[i] += dx[i];
    for (r = 0; r < nr; r++) out->F[3 * foot_of[r] + row_of[r]] += mu[r];
    return B7_OK;
}

b7_status b7_forward_dynamics_stabilized(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                         const double Gamma[B7_NU], const b7_contacts *ct, double alpha, double beta,
                                         b7_fd_result *out, char *reason, size_t n)
{
    b7_status st = b7_forward_dynamics_ct(m, X, Xd, Gamma, ct, out, reason, n);
    return st != B7_OK ? st : b7_baumgarte_apply(m, X, Xd, ct, alpha, beta, out, reason, n);
}

void b7_event_thresholds(const b7_model *m, const double X[B7_NX], const double *Xd, const b7_contacts *ct, int at_event,
                         double thr[B7_NIND])
{
    double z[B7_NCORNERS], v[2] = {0, 0};
    const int active = mask_of(ct->kind);
    int c, f;
    b7_corners(m, X, NULL, z, NULL);
    for (c = 0; c < B7_NCORNERS; c++) {
        const int near = !(active & (1 << c)) && z[c] <= B7_TOUCH_TOL;
        if (at_event) thr[c] = near ? fmin(z[c], 0.0) - B7_TOUCH_TOL : 0;
        else if (!near) thr[c] = 0;   /* risen clear of the ground: from now on z = 0 itself */
    }
    /* a foot that starts to slide (slip velocity within B7_SLIP_TOL of 0) sticks when it goes B7_SLIP_TOL
     * against its slip (the integrator's rule); a sticking or free foot: 0 */
    if (Xd) b7_slip_velocity(m, X, Xd, ct, v);
    for (f = 0; f < 2; f++) {
        const double g = ct->slip[f] * v[f];
        const int near = ct->kind[f] != B7_NONE && ct->slip[f] && Xd && g <= B7_SLIP_TOL;
        if (at_event) thr[B7_NCORNERS + f] = near ? fmin(g, 0.0) - B7_SLIP_TOL : 0;
        else if (!near) thr[B7_NCORNERS + f] = 0;
    }
}

int b7_event_trigger(const b7_model *m, const b7_contacts *ct, const double g[B7_NIND])
{
    const double Ftol = 1e-10 * m->M * m->p.g;   /* select_mode's force tolerance */
    const int active = mask_of(ct->kind);
    int c, f, trigger = 0;
    /* a free corner at half B7_TOUCH_TOL: below the offset its threshold gives a corner just released at
     * the ground (g = z + B7_TOUCH_TOL >= B7_TOUCH_TOL there), so that a release is not a touchdown at
     * the same instant (the event iteration cycled flat -> heel -> flat on an ill-posed roll-over) */
    for (c = 0; c < B7_NCORNERS; c++)
        if (g[c] <= ((active & (1 << c)) ? Ftol : 0.5 * B7_TOUCH_TOL)) trigger |= 1 << c;
    /* friction: a sticking foot's mu Fz - |Fx| at the force tolerance; a sliding foot's slip velocity at half
     * B7_SLIP_TOL (below the offset its threshold gives a foot that has just started to slide) */
    for (f = 0; f < 2; f++)
        if (ct->kind[f] != B7_NONE && g[B7_NCORNERS + f] <= (ct->slip[f] ? 0.5 * B7_SLIP_TOL : Ftol))
            trigger |= 1 << (B7_NCORNERS + f);
    return trigger;
}

b7_status b7_event_indicators_all(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                  const double Gamma[B7_NU], const b7_contacts *ct, double g[B7_NIND],
                                  char *reason, size_t n)
{
    b7_fd_result fd;
    b7_status st = b7_forward_dynamics_ct(m, X, Xd, Gamma, ct, &fd, reason, n);
    if (st != B7_OK) return st;
    b7_event_indicators_F(m, X, ct, fd.F, g);
    b7_friction_indicators(m, X, Xd, ct, fd.F, g + B7_NCORNERS);
    return B7_OK;
}
