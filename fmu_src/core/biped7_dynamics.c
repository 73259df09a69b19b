/*
 * Constrained dynamics on top of the paper's matrices: the KKT system of the contacts (forward
 * dynamics), inverse dynamics, the plastic impact map, projection onto the contacts, centre of
 * pressure and contact validity.
 *
 * Every solve goes through the same reduction: with D = L L^T (arrowhead Cholesky) and
 * Y = L^{-1} A^T, the system  D x - A^T lam = r,  A x = c  becomes
 *     Y^T Y lam = c - Y^T z,   x = L^{-T} (z + Y lam),   z = L^{-1} r.
 * Three paths, from fast to careful: (1) Cholesky of the Gram matrix Y^T Y, taken only when every
 * column of Y keeps more than GRAM_TOL of its squared norm off the span of the previous ones, so that
 * squaring the condition costs at most a few digits; (2) otherwise Y is orthogonalised (Gram-Schmidt
 * twice, so cond(Y), not cond(Y)^2, governs the error); (3) when a column is nearly dependent on the
 * previous ones, a Jacobi SVD of Y decides the rank and gives the minimum-norm lam (redundant
 * contacts), never NaN.
 */
#include "biped7_internal.h"

#include <float.h>
#include <math.h>
#include <string.h>

#define RANK_TOL 1e-10      /* sigma_k <= RANK_TOL sigma_max: a dependent direction */
#define GRAM_TOL 1e-3       /* Gram-Cholesky pivot below this fraction of the column's squared norm: orthogonalise */
#define ILL_TOL 1e-7        /* Gram-Schmidt pivot below this fraction of the column: use the SVD */
#define CONSIST_TOL 1e-8    /* redundant rows whose right-hand sides disagree by more: singular */

typedef struct {
    int n;                              /* stacked rows */
    int nrow[2];                        /* rows of each foot */
    double A[B7_MAXROWS][B7_NX];
    double adot[B7_MAXROWS];
    double c[B7_MAXROWS];               /* constrained coordinates */
} b7_stack;

static int valid_kind(b7_contact k) { return k == B7_NONE || k == B7_FLAT || k == B7_HEEL || k == B7_TOE; }

static b7_status check_kinds(b7_contact left, b7_contact right, char *reason, size_t n)
{
    if (!valid_kind(left)) { b7_reason(reason, n, "contact_left = %d: must be 0 (none), 1 (flat), 2 (heel) or 3 (toe)", (int)left); return B7_ERR_INPUT; }
    if (!valid_kind(right)) { b7_reason(reason, n, "contact_right = %d: must be 0 (none), 1 (flat), 2 (heel) or 3 (toe)", (int)right); return B7_ERR_INPUT; }
    return B7_OK;
}

static const char *const x_names[B7_NX] = {"q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH"};

/* 0 * v is +-0 for every finite v and NaN for NaN or Inf: two independent sums of those (short
 * dependency chains, no branch per element) are 0 iff every v is finite. */
static inline int all_finite(const double *v, int n)
{
    double a = 0, b = 0;
    int i;
    for (i = 0; i + 1 < n; i += 2) { a += 0 * v[i]; b += 0 * v[i + 1]; }
    if (i < n) a += 0 * v[i];
    return a + b == 0;
}

static b7_status check_finite(const double *v, int n, const char *prefix, const char *const *names,
                              char *reason, size_t rn)
{
    int i;
    if (all_finite(v, n)) return B7_OK;
    for (i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            if (names) b7_reason(reason, rn, "%s%s = %s: not a finite number", prefix, names[i], shortest_num(v[i]).s);
            else b7_reason(reason, rn, "%s%d = %s: not a finite number", prefix, i + 1, shortest_num(v[i]).s);
            return B7_ERR_INPUT;
        }
    }
    return B7_OK;
}

static b7_status check_state(const double X[B7_NX], const double *Xd, char *reason, size_t n)
{
    b7_status st;
    if (all_finite(X, B7_NX) && (!Xd || all_finite(Xd, B7_NX))) return B7_OK;   /* the common case, inline */
    st = check_finite(X, B7_NX, "", x_names, reason, n);
    if (st == B7_OK && Xd) st = check_finite(Xd, B7_NX, "d", x_names, reason, n);
    return st;
}

b7_status b7_state_check(const double X[B7_NX], const double *Xd, char *reason, size_t n)
{
    /* README_FMU.md "Limits": far beyond any walk (1000 km, a thousand turns of a joint; a rate no
     * motor reaches), near enough that every derived number (points, CoM, energies) stays finite and
     * the contacts keep their 1e-10 m resolution. */
    int i;
    b7_status st = check_state(X, Xd, reason, n);
    if (st != B7_OK) return st;
    for (i = 0; i < B7_NX; i++)
        if (!(fabs(X[i]) <= B7_MAX_COORD)) {
            b7_reason(reason, n, "%s = %s: outside the physical range |%s| <= %g %s", x_names[i], shortest_num(X[i]).s,
                      x_names[i], B7_MAX_COORD, i < 7 ? "rad" : "m");
            return B7_ERR_INPUT;
        }
    for (i = 0; Xd && i < B7_NX; i++)
        if (!(fabs(Xd[i]) <= B7_MAX_RATE)) {
            b7_reason(reason, n, "d%s = %s: outside the physical range |d%s| <= %g %s", x_names[i], shortest_num(Xd[i]).s,
                      x_names[i], B7_MAX_RATE, i < 7 ? "rad/s" : "m/s");
            return B7_ERR_INPUT;
        }
    return B7_OK;
}

b7_status b7_check_input(b7_contact left, b7_contact right, const double X[B7_NX], const double *Xd,
                         char *reason, size_t n)
{
    b7_status st = check_kinds(left, right, reason, n);
    return st == B7_OK ? check_state(X, Xd, reason, n) : st;
}

static void stack_rows(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double *Xd,
                       b7_contact left, b7_contact right, b7_stack *S)
{
    if (left == B7_NONE && right == B7_NONE) { S->n = S->nrow[0] = S->nrow[1] = 0; return; }
    S->nrow[0] = b7_contact_rows_trig(m, t, X, Xd, B7_LEFT, left, S->A[0], S->adot, S->c);
    S->nrow[1] = b7_contact_rows_trig(m, t, X, Xd, B7_RIGHT, right, S->A[S->nrow[0]],
                                      S->adot + S->nrow[0], S->c + S->nrow[0]);
    S->n = S->nrow[0] + S->nrow[1];
}

/* Stacked multipliers -> FxL FzL MyL FxR FzR MyR */
static void unstack(const b7_stack *S, const double *lam, double F[B7_MAXROWS])
{
    int i;
    memset(F, 0, B7_MAXROWS * sizeof F[0]);
    for (i = 0; i < S->nrow[0]; i++) F[i] = lam[i];
    for (i = 0; i < S->nrow[1]; i++) F[3 + i] = lam[S->nrow[0] + i];
}

static inline double dot9(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4]
         + a[5] * b[5] + a[6] * b[6] + a[7] * b[7] + a[8] * b[8];
}

/* The reduction of the file comment. Returns B7_OK (and *rank), or B7_ERR_SINGULAR when redundant
 * rows ask for incompatible right-hand sides. */
static b7_status kkt_solve(const double L[81], const b7_stack *S, const double r[B7_NX],
                           const double *c, double x[B7_NX], double *lam, int *rank)
{
    const int n = S->n;
    double z[B7_NX], Y[B7_MAXROWS][B7_NX], Qm[B7_MAXROWS][B7_NX], R[B7_MAXROWS][B7_MAXROWS];
    int i, j, k, ill = 0;
    memcpy(z, r, sizeof z);
    b7_chol9_solve_L(L, z);
    *rank = n;
    if (n == 0) {
        memcpy(x, z, sizeof z);
        b7_chol9_solve_Lt(L, x);
        return B7_OK;
    }
    for (k = 0; k < n; k++) {
        memcpy(Y[k], S->A[k], sizeof Y[k]);
        b7_chol9_solve_L(L, Y[k]);
    }
    {
        /* (1) S = Y^T Y = G diag(d) G^T (G unit lower, LDL^T: one division per pivot and no square
         * root in the chain), S lam = c - Y^T z. d_k is the squared norm of column k off the span of
         * the previous ones, the pivot the GRAM_TOL test is about. */
        double G[B7_MAXROWS][B7_MAXROWS], W[B7_MAXROWS][B7_MAXROWS], dinv[B7_MAXROWS], b[B7_MAXROWS];
        int gram_ok = 1;
        for (k = 0; k < n && gram_ok; k++) {
            double d = dot9(Y[k], Y[k]);
            const double skk = d;
            for (j = 0; j < k; j++) {
                double w = dot9(Y[k], Y[j]);
                for (i = 0; i < j; i++) w -= W[k][i] * G[j][i];
                W[k][j] = w;
                G[k][j] = w * dinv[j];
                d -= w * G[k][j];
            }
            if (!(d > GRAM_TOL * skk)) gram_ok = 0;
            else dinv[k] = 1 / d;
        }
        if (gram_ok) {
            for (k = 0; k < n; k++) {
                double sum = c[k] - dot9(Y[k], z);
                for (j = 0; j < k; j++) sum -= G[k][j] * b[j];
                b[k] = sum;
            }
            for (k = n - 1; k >= 0; k--) {
                double sum = b[k] * dinv[k];
                for (j = k + 1; j < n; j++) sum -= G[j][k] * lam[j];
                lam[k] = sum;
            }
            goto solved;
        }
    }
    memset(R, 0, sizeof R);
    for (k = 0; k < n && !ill; k++) {
        double v[B7_NX], nrm0 = sqrt(dot9(Y[k], Y[k])), nrm;
        int pass;
        memcpy(v, Y[k], sizeof v);
        for (pass = 0; pass < 2; pass++) {
            for (j = 0; j < k; j++) {
                const double d = dot9(Qm[j], v);
                R[j][k] += d;
                for (i = 0; i < B7_NX; i++) v[i] -= d * Qm[j][i];
            }
        }
        nrm = sqrt(dot9(v, v));
        if (!(nrm > ILL_TOL * nrm0)) { ill = 1; break; }
        R[k][k] = nrm;
        for (i = 0; i < B7_NX; i++) Qm[k][i] = v[i] / nrm;
    }
    if (!ill) {
        /* R lam = R^{-T} c - Q^T z */
        double w[B7_MAXROWS];
        for (k = 0; k < n; k++) {
            double sum = c[k];
            for (j = 0; j < k; j++) sum -= R[j][k] * w[j];
            w[k] = sum / R[k][k];
        }
        for (k = 0; k < n; k++) w[k] -= dot9(Qm[k], z);
        for (k = n - 1; k >= 0; k--) {
            double sum = w[k];
            for (j = k + 1; j < n; j++) sum -= R[k][j] * lam[j];
            lam[k] = sum / R[k][k];
        }
    } else {
        /* Y = U S V^T: (V^T lam)_k = ((V_k . c)/s_k - U_k . z)/s_k on the range, 0 on the null space */
        double W[B7_MAXROWS * B7_NX], sig[B7_MAXROWS], V[B7_MAXROWS * B7_MAXROWS], smax = 0;
        double cn = 0, zn = sqrt(dot9(z, z));
        for (k = 0; k < n; k++) memcpy(W + B7_NX * k, Y[k], sizeof Y[k]);
        b7_svd_jacobi(B7_NX, n, W, sig, V);
        for (k = 0; k < n; k++) { if (sig[k] > smax) smax = sig[k]; cn += c[k] * c[k]; }
        cn = sqrt(cn);
        memset(lam, 0, (size_t)n * sizeof lam[0]);
        *rank = 0;
        for (k = 0; k < n; k++) {
            const double *vk = V + n * k, *wk = W + B7_NX * k;
            double vc = 0, coef;
            for (i = 0; i < n; i++) vc += vk[i] * c[i];
            if (sig[k] > RANK_TOL * smax) {
                (*rank)++;
                coef = (vc / sig[k] - dot9(wk, z) / sig[k]) / sig[k];
                for (i = 0; i < n; i++) lam[i] += coef * vk[i];
            } else if (fabs(vc) > CONSIST_TOL * (cn + smax * zn) + 1e-300) {
                return B7_ERR_SINGULAR;
            }
        }
    }
solved:
    memcpy(x, z, sizeof z);
    for (k = 0; k < n; k++)
        for (i = 0; i < B7_NX; i++) x[i] += Y[k][i] * lam[k];
    b7_chol9_solve_Lt(L, x);
    return B7_OK;
}

static void format_pose(char *buf, size_t n, const double X[B7_NX])
{
    b7_reason(buf, n, "q0=%.6g q1=%.6g q2=%.6g q3=%.6g q4=%.6g q5=%.6g q6=%.6g xH=%.6g zH=%.6g",
              X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8]);
}

static b7_status singular(char *reason, size_t n, const char *what, b7_contact left, b7_contact right,
                          const double X[B7_NX])
{
    char pose[256];
    format_pose(pose, sizeof pose, X);
    b7_reason(reason, n, "%s in mode (left %s, right %s) at %s", what, b7_contact_name(left),
              b7_contact_name(right), pose);
    return B7_ERR_SINGULAR;
}

/* Shared set-up: checks, trigonometry, D (factored), H + Q, and the stacked contact rows. */
typedef struct {
    b7_trig t;
    double D[81], L[81], HQ[B7_NX];
    b7_stack S;
} b7_eval;

/* the set-up of inputs already checked (kinds valid, X and Xd finite) */
static b7_status eval_setup_trusted(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                    b7_contact left, b7_contact right, int need_hq, b7_eval *e,
                                    char *reason, size_t n)
{
    int i;
    b7_trig_eval(m, X, &e->t);
    if (need_hq) {
        double H[B7_NX], Q[B7_NX];
        b7_terms_from_trig(m, &e->t, Xd, e->D, H, Q);
        for (i = 0; i < B7_NX; i++) e->HQ[i] = H[i] + Q[i];
    } else {
        b7_terms_from_trig(m, &e->t, NULL, e->D, NULL, NULL);
    }
    if (!b7_chol9(e->D, e->L)) return singular(reason, n, "inertia matrix D not positive definite", left, right, X);
    stack_rows(m, &e->t, X, Xd, left, right, &e->S);
    return B7_OK;
}

static b7_status eval_setup(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                            b7_contact left, b7_contact right, int need_hq, b7_eval *e,
                            char *reason, size_t n)
{
    const b7_status st = b7_check_input(left, right, X, Xd, reason, n);
    return st == B7_OK ? eval_setup_trusted(m, X, Xd, left, right, need_hq, e, reason, n) : st;
}

/* The forward dynamics of inputs known to be valid (kinds, finite X, Xd, Gamma): the integrator's
 * stages (biped7_sim.c), whose states are finite combinations of checked ones; their outputs are
 * checked here as always (non-finite accelerations are an error). */
b7_status b7_forward_dynamics_trusted(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                      const double Gamma[B7_NU], b7_contact left, b7_contact right,
                                      b7_fd_result *out, char *reason, size_t n)
{
    b7_eval e;
    double r[B7_NX], c[B7_MAXROWS], lam[B7_MAXROWS];
    int i;
    b7_status st;
    if (left == B7_NONE && right == B7_NONE) {
        /* flight, the hot case: D X'' = B Gamma - H - Q by LDL^T (no constraint rows, no Cholesky) */
        double H[B7_NX], Q[B7_NX], L[81];
        b7_trig_eval(m, X, &e.t);
        b7_terms_from_trig(m, &e.t, Xd, e.D, H, Q);
        if (!b7_ldl9(e.D, L)) return singular(reason, n, "inertia matrix D not positive definite", left, right, X);
        b7_apply_input(m, Gamma, out->Xdd);
        for (i = 0; i < B7_NX; i++) out->Xdd[i] -= H[i] + Q[i];
        b7_ldl9_solve(L, out->Xdd);
        if (!all_finite(out->Xdd, B7_NX)) return singular(reason, n, "non-finite accelerations", left, right, X);
        memset(out->F, 0, sizeof out->F);
        out->nrows = out->rank = out->redundant = 0;
        return B7_OK;
    }
    st = eval_setup_trusted(m, X, Xd, left, right, 1, &e, reason, n);
    if (st != B7_OK) return st;
    /* r = B Gamma - H - Q;  c = -A_c' X' */
    b7_apply_input(m, Gamma, r);
    for (i = 0; i < B7_NX; i++) r[i] -= e.HQ[i];
    for (i = 0; i < e.S.n; i++) c[i] = -e.S.adot[i];
    if (kkt_solve(e.L, &e.S, r, c, out->Xdd, lam, &out->rank) != B7_OK)
        return singular(reason, n, "constrained dynamics singular (dependent contact rows with incompatible accelerations)", left, right, X);
    if (!all_finite(out->Xdd, B7_NX)) return singular(reason, n, "non-finite accelerations", left, right, X);
    unstack(&e.S, lam, out->F);
    out->nrows = e.S.n;
    out->redundant = out->rank < e.S.n;
    return B7_OK;
}

b7_status b7_forward_dynamics(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                              const double Gamma[B7_NU], b7_contact left, b7_contact right,
                              b7_fd_result *out, char *reason, size_t n)
{
    b7_status st = all_finite(Gamma, B7_NU) ? B7_OK : check_finite(Gamma, B7_NU, "Gamma", NULL, reason, n);
    if (st == B7_OK) st = b7_check_input(left, right, X, Xd, reason, n);
    return st == B7_OK ? b7_forward_dynamics_trusted(m, X, Xd, Gamma, left, right, out, reason, n) : st;
}

b7_status b7_inverse_dynamics(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                              const double Xdd[B7_NX], b7_contact left, b7_contact right,
                              b7_id_result *out, char *reason, size_t n)
{
    /* Minimise |P L^{-1} (B Gamma - tau)|, tau = D X'' + H + Q, P the projector off range(Y): that is
     * the D-norm of the acceleration error (file comment). Minimum-norm solution by Jacobi SVD. */
    b7_eval e;
    double U[B7_MAXROWS][B7_NX], t[B7_NX], G[B7_NU * B7_NX], sig[B7_NU], V[B7_NU * B7_NU];
    double smax = 0;
    int i, j, k, nu = 0;
    b7_fd_result fd;
    b7_status st = check_finite(Xdd, B7_NX, "dd", x_names, reason, n);
    if (st == B7_OK) st = eval_setup(m, X, Xd, left, right, 1, &e, reason, n);
    if (st != B7_OK) return st;
    if (e.S.n > 0) {
        double W[B7_MAXROWS * B7_NX], s[B7_MAXROWS], Vy[B7_MAXROWS * B7_MAXROWS], ymax = 0;
        for (k = 0; k < e.S.n; k++) {
            memcpy(W + B7_NX * k, e.S.A[k], B7_NX * sizeof(double));
            b7_chol9_solve_L(e.L, W + B7_NX * k);
        }
        b7_svd_jacobi(B7_NX, e.S.n, W, s, Vy);
        for (k = 0; k < e.S.n; k++) if (s[k] > ymax) ymax = s[k];
        for (k = 0; k < e.S.n; k++)
            if (s[k] > RANK_TOL * ymax) {
                for (i = 0; i < B7_NX; i++) U[nu][i] = W[B7_NX * k + i] / s[k];
                nu++;
            }
    }
    for (i = 0; i < B7_NX; i++) {
        double sum = e.HQ[i];
        for (j = 0; j < B7_NX; j++) sum += e.D[9 * i + j] * Xdd[j];
        t[i] = sum;
    }
    b7_chol9_solve_L(e.L, t);
    for (j = 0; j < B7_NU; j++) {
        double *gj = G + B7_NX * j;
        for (i = 0; i < B7_NX; i++) gj[i] = m->B[B7_NU * i + j];
        b7_chol9_solve_L(e.L, gj);
    }
    for (k = 0; k < nu; k++) {
        const double dt = dot9(U[k], t);
        for (i = 0; i < B7_NX; i++) t[i] -= dt * U[k][i];
        for (j = 0; j < B7_NU; j++) {
            double *gj = G + B7_NX * j;
            const double d = dot9(U[k], gj);
            for (i = 0; i < B7_NX; i++) gj[i] -= d * U[k][i];
        }
    }
    b7_svd_jacobi(B7_NX, B7_NU, G, sig, V);
    for (k = 0; k < B7_NU; k++) if (sig[k] > smax) smax = sig[k];
    memset(out->Gamma, 0, sizeof out->Gamma);
    out->torque_rank = 0;
    for (k = 0; k < B7_NU; k++) {
        if (sig[k] > RANK_TOL * smax) {
            const double coef = dot9(G + B7_NX * k, t) / (sig[k] * sig[k]);
            for (j = 0; j < B7_NU; j++) out->Gamma[j] += coef * V[B7_NU * k + j];
            out->torque_rank++;
        }
    }
    out->unique = out->torque_rank == B7_NU;
    st = b7_forward_dynamics(m, X, Xd, out->Gamma, left, right, &fd, reason, n);
    if (st != B7_OK) return st;
    memcpy(out->F, fd.F, sizeof out->F);
    for (i = 0; i < B7_NX; i++) out->residual[i] = fd.Xdd[i] - Xdd[i];
    return B7_OK;
}

b7_status b7_impact(const b7_model *m, const double X[B7_NX], const double Xd_minus[B7_NX],
                    b7_contact left, b7_contact right, double Xd_plus[B7_NX],
                    double impulse[B7_MAXROWS], char *reason, size_t n)
{
    /* D (Xd+ - Xd-) = A^T Lambda, A Xd+ = 0: the KKT system with r = D Xd-, c = 0 */
    b7_eval e;
    double r[B7_NX], c[B7_MAXROWS] = {0}, lam[B7_MAXROWS], x[B7_NX];
    int i, j, rank;
    b7_status st = check_kinds(left, right, reason, n);
    if (st == B7_OK) st = b7_state_check(X, Xd_minus, reason, n);
    if (st == B7_OK) st = eval_setup(m, X, Xd_minus, left, right, 0, &e, reason, n);
    if (st != B7_OK) return st;
    for (i = 0; i < B7_NX; i++) {
        double sum = 0;
        for (j = 0; j < B7_NX; j++) sum += e.D[9 * i + j] * Xd_minus[j];
        r[i] = sum;
    }
    if (kkt_solve(e.L, &e.S, r, c, x, lam, &rank) != B7_OK)
        return singular(reason, n, "impact map singular", left, right, X);
    memcpy(Xd_plus, x, sizeof x);
    if (impulse) unstack(&e.S, lam, impulse);
    return B7_OK;
}

/* Residuals of the active contacts: constrained coordinates minus their targets (header).
 *
 * Computed without cancellation far from the origin: S holds the rows at X with the hip moved to
 * (0, 0) (D, A_c and the sole's offsets from the hip do not depend on xH, zH), so a row is
 * (xH - anchor_x) + offset and (zH - target) + offset: the large parts cancel exactly first
 * (Sterbenz), then a small offset is added. Where X itself is large (a robot 1e4 m from the origin,
 * legs wound by many turns) a coordinate can move only by its own spacing of doubles, so no
 * projection can push a row below sum_j |A_kj| ulp(X_j); floor[k] (may be NULL) receives that
 * round-off floor, with a margin: ROUND_FLOOR eps (sum_j |A_kj| |X_j| + |target_k|). */
#define ROUND_FLOOR 8.0
static int contact_residual(const b7_model *m, const b7_stack *S, const double X[B7_NX], const b7_contacts *ct,
                            double *phi, double *floor)
{
    int f, k = 0, i, j;
    for (f = 0; f < 2; f++) {
        for (i = 0; i < S->nrow[f]; i++, k++) {
            double target = 0, base = 0, q_t = 0, z_t = 0;
            if (ct->kind[f] == B7_FLAT) b7_flat_target(m, X[f == 0 ? 0 : 5], &q_t, &z_t);
            if (i == 0) { target = ct->anchor_x[f]; base = X[7] - target; }
            else if (i == 1) { target = z_t; base = X[8] - target; }
            else if (q_t != 0) { target = q_t; base = -q_t; }   /* flat angle row (b7_flat_target) */
            phi[k] = base + S->c[k];
            if (floor) {
                double mag = fabs(target);
                for (j = 0; j < B7_NX; j++) mag += fabs(S->A[k][j]) * fabs(X[j]);
                floor[k] = ROUND_FLOOR * DBL_EPSILON * mag;
            }
        }
    }
    return k;
}

/* X with the hip at the origin: the rows' offsets from the hip (see contact_residual) */
static void hip_at_origin(const double X[B7_NX], double Xr[B7_NX])
{
    memcpy(Xr, X, B7_NX * sizeof Xr[0]);
    Xr[7] = Xr[8] = 0;
}

double b7_constraint_error(const b7_model *m, const double X[B7_NX], const b7_contacts *ct)
{
    b7_trig t;
    b7_stack S;
    double phi[B7_MAXROWS], Xr[B7_NX], err = 0;
    int k, n;
    if (!valid_kind(ct->kind[0]) || !valid_kind(ct->kind[1])) return NAN;
    hip_at_origin(X, Xr);
    b7_trig_eval(m, Xr, &t);
    stack_rows(m, &t, Xr, NULL, ct->kind[0], ct->kind[1], &S);
    n = contact_residual(m, &S, X, ct, phi, NULL);
    for (k = 0; k < n; k++) if (fabs(phi[k]) > err || !isfinite(phi[k])) err = fabs(phi[k]);
    return err;
}

b7_status b7_project_position(const b7_model *m, double X[B7_NX], const b7_contacts *ct, double tol,
                              char *reason, size_t n)
{
    int it, k, rank;
    b7_status st = check_kinds(ct->kind[0], ct->kind[1], reason, n);
    if (st == B7_OK) st = b7_state_check(X, NULL, reason, n);
    if (st != B7_OK) return st;
    for (it = 0; it < 50; it++) {
        b7_eval e;
        double phi[B7_MAXROWS], floor[B7_MAXROWS], r[B7_NX] = {0}, dx[B7_NX], lam[B7_MAXROWS], Xr[B7_NX];
        int i, done = 1;
        hip_at_origin(X, Xr);
        /* the residual first (trigonometry and rows only): after an integration step it is nearly
         * always within the tolerance already, and D is factored only when a step is needed */
        b7_trig_eval(m, Xr, &e.t);
        stack_rows(m, &e.t, Xr, NULL, ct->kind[0], ct->kind[1], &e.S);
        contact_residual(m, &e.S, X, ct, phi, floor);
        /* |phi_k| <= tol, or at the round-off floor of the coordinates involved (far from the origin) */
        for (k = 0; k < e.S.n; k++) {
            if (!(fabs(phi[k]) <= (tol > floor[k] ? tol : floor[k]))) done = 0;
            phi[k] = -phi[k];
        }
        if (done) return B7_OK;
        st = eval_setup(m, Xr, NULL, ct->kind[0], ct->kind[1], 0, &e, reason, n);
        if (st != B7_OK) return st;
        /* Gauss-Newton step of least D-norm: D dx - A^T lam = 0, A dx = -phi */
        if (kkt_solve(e.L, &e.S, r, phi, dx, lam, &rank) != B7_OK) break;
        for (i = 0; i < B7_NX; i++) X[i] += dx[i];
        if (b7_state_check(X, NULL, reason, n) != B7_OK) break;
    }
    b7_reason(reason, n, "cannot place the feet on their contacts (left %s at x = %s, right %s at x = %s): "
              "the projection did not converge", b7_contact_name(ct->kind[0]), shortest_num(ct->anchor_x[0]).s,
              b7_contact_name(ct->kind[1]), shortest_num(ct->anchor_x[1]).s);
    return B7_ERR_CONTACT;
}

/* The centre of pressure from one evaluation of the trigonometry (b7_center_of_pressure). */
static int cop_trig(const b7_model *m, const b7_trig *t, const double X[B7_NX], int foot, b7_contact kind,
                    const double F[3], double *x)
{
    double c[3];
    if (kind == B7_NONE || b7_contact_rows_trig(m, t, X, NULL, foot, kind, NULL, NULL, c) == 0) {
        double a[3];
        b7_contact_rows_trig(m, t, X, NULL, foot, B7_FLAT, NULL, NULL, a);
        *x = a[0];
        return 0;
    }
    *x = c[0];
    if (!(F[1] > 0)) return 0;
    if (kind == B7_FLAT) *x = c[0] + (F[2] - c[1] * F[0]) / F[1];
    return 1;
}

int b7_center_of_pressure(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind,
                          const double F[3], double *x)
{
    b7_trig t;
    b7_trig_eval(m, X, &t);
    return cop_trig(m, &t, X, foot == B7_RIGHT ? B7_RIGHT : B7_LEFT, kind, F, x);
}

int b7_contact_ok(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind, const double F[3])
{
    double x;
    if (kind == B7_NONE) return 1;
    if (!(F[1] >= 0) || !(fabs(F[0]) <= m->p.mu * F[1])) return 0;
    if (kind == B7_FLAT) {
        double heel[2], toe[2];
        b7_trig t;
        foot = foot == B7_RIGHT ? B7_RIGHT : B7_LEFT;
        b7_trig_eval(m, X, &t);
        if (!cop_trig(m, &t, X, foot, kind, F, &x)) return F[1] == 0 && F[2] == 0;
        b7_contact_rows_trig(m, &t, X, NULL, foot, B7_HEEL, NULL, NULL, heel);
        b7_contact_rows_trig(m, &t, X, NULL, foot, B7_TOE, NULL, NULL, toe);
        return x >= fmin(heel[0], toe[0]) && x <= fmax(heel[0], toe[0]);   /* an upside-down sole: heel ahead */
    }
    return 1;
}
