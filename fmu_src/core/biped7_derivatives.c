/*
 * Exact directional derivatives and Jacobians of the constrained forward dynamics and of the
 * kinematic outputs (issue 8), without finite differences and without a second copy of the paper's
 * equations.
 *
 * (1) The terms. Given the trigonometry tau = (s_i, c_i, g, sg, cg) of X, the term functions
 * b7_terms_from_trig (D, H, Q) and b7_contact_rows_trig (A_c, A_c' X', c) are polynomials of low
 * degree in tau, X (xH, zH, the foot angles) and X' (D: 2, Q: 2, H: 4, A_c: 1, A_c' X': 3, c: 1;
 * see the comment above b7_terms_from_trig). Along the straight line tau(e) = tau0 + e dtau,
 * X(e) = X + e dX, X'(e) = X' + e dX', with dtau the chain rule of the directions
 * (ds_i = c_i dq_i, dc_i = -s_i dq_i, dg = w1 dq_shin + w2 dq_thigh, dsg = cg dg, dcg = -sg dg),
 * each term is then a polynomial in e of that degree, and its derivative at e = 0 (which is the
 * directional derivative of the term at X, X') is given exactly (to round-off) by a central stencil
 * of 2k points, exact for polynomials of degree <= 2k. The default has 6 points (degree <= 6, a
 * margin of 2 over H), steps of order one (scaled to the direction), so no truncation error and a
 * round-off error of a few ulps of the terms. Along a line that moves X alone or X' alone the degree
 * is at most 2 (every term is of degree <= 2 in the trigonometry and <= 2 in X'): the Jacobians'
 * columns use 4 points. tests/test_core_derivatives.py checks the degree claim:
 * stencils of 4, 6 and 8 points agree to round-off, 2 points do not (H is of degree 4), and 2 points
 * already agree along lines that move X alone or X' alone. Nothing is
 * evaluated off the line tau(e): the points tau(e) are not the trigonometry of any X, which is fine,
 * the term functions are plain polynomials of their arguments.
 *
 * (2) The KKT system. Differentiating D X'' + H + Q = B Gamma + A^T F, A X'' + A' X' = 0 gives
 *     D dX'' - A^T dF = B dGamma - (dD X'' + dH + dQ - dA^T F),   A dX'' = -(dA X'' + d(A' X')),
 * the system of the mode itself with new right-hand sides; both bracketed derivatives come from one
 * stencil of  r(e) = D(e) X'' + H(e) + Q(e) - A(e)^T F  and  a(e) = A(e) X'' + A'X'(e)  at the
 * solution (X'', F) of b7_forward_dynamics. The system is solved as the core solves its own
 * (D = L L^T, Y = L^{-1} A^T; Gram-Schmidt QR of Y for independent rows, the Jacobi SVD of Y and
 * the minimum-norm multiplier when b7_forward_dynamics found them dependent). Redundant contacts (rank A < rows): dX'' is unique (the null space
 * of A^T moves with A and its contribution is absorbed in the range of A^T); dF is the minimum-norm
 * solution of the differentiated system, i.e. a derivative of a multiplier path consistent with
 * dX'' (A^T dF is right), not necessarily the derivative of the core's minimum-norm F.
 *
 * Reentrant, no allocation, no globals.
 */
#include "biped7_internal.h"

#include <math.h>
#include <string.h>

#define RANK_TOL 1e-10      /* as biped7_dynamics.c: sigma_k <= RANK_TOL sigma_max is a dependent direction */
#define MAX_STENCIL 8

static const char *const x_names[B7_NX] = {"q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH"};

static b7_status check_dir(const double *v, int n, const char *what, char *reason, size_t rn)
{
    int i;
    if (!v) { b7_reason(reason, rn, "direction %s: NULL", what); return B7_ERR_INPUT; }
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) {
            if (n == B7_NX) b7_reason(reason, rn, "direction %s[%s] = %s: not a finite number", what, x_names[i], shortest_num(v[i]).s);
            else b7_reason(reason, rn, "direction %s[Gamma%d] = %s: not a finite number", what, i + 1, shortest_num(v[i]).s);
            return B7_ERR_INPUT;
        }
    return B7_OK;
}

/* ---- the line tau(e) and the stencil --------------------------------------------------- */

typedef struct {
    b7_trig t0, dt;
    double X0[B7_NX], dX[B7_NX], Xd0[B7_NX], dXd[B7_NX];
    int has_xd;
    double h;           /* step, scaled so that the excursions stay of order one */
} b7_line;

static double ratio(double d, double v) { return fabs(d) / (fabs(v) > 1 ? fabs(v) : 1); }

static void line_init(const b7_model *m, const b7_trig *t0, const double X[B7_NX], const double *Xd,
                      const double dX[B7_NX], const double *dXd, b7_line *l)
{
    int i, f;
    double a = 0;
    l->t0 = *t0;
    memcpy(l->X0, X, sizeof l->X0);
    memcpy(l->dX, dX, sizeof l->dX);
    l->has_xd = Xd != NULL;
    for (i = 0; i < B7_NX; i++) {
        l->Xd0[i] = Xd ? Xd[i] : 0;
        l->dXd[i] = Xd && dXd ? dXd[i] : 0;
    }
    for (i = 0; i < 7; i++) {
        l->dt.s[i] = t0->c[i] * dX[i];
        l->dt.c[i] = -t0->s[i] * dX[i];
    }
    for (f = 0; f < 2; f++) {
        const int is = f == 0 ? 1 : 4, it = f == 0 ? 2 : 3;
        const double dg = m->w1 * dX[is] + m->w2 * dX[it];
        l->dt.g[f] = dg;
        l->dt.sg[f] = t0->cg[f] * dg;
        l->dt.cg[f] = -t0->sg[f] * dg;
    }
    for (i = 0; i < 7; i++) { a = fmax(a, ratio(l->dt.s[i], t0->s[i])); a = fmax(a, ratio(l->dt.c[i], t0->c[i])); }
    for (f = 0; f < 2; f++) { a = fmax(a, ratio(l->dt.sg[f], t0->sg[f])); a = fmax(a, ratio(l->dt.cg[f], t0->cg[f])); }
    for (i = 0; i < B7_NX; i++) { a = fmax(a, ratio(dX[i], X[i])); a = fmax(a, ratio(l->dXd[i], l->Xd0[i])); }
    l->h = a > 0 ? 0.25 / a : 0;
}

static void line_at(const b7_line *l, double e, b7_trig *t, double X[B7_NX], double Xd[B7_NX])
{
    int i, f;
    for (i = 0; i < 7; i++) { t->s[i] = l->t0.s[i] + e * l->dt.s[i]; t->c[i] = l->t0.c[i] + e * l->dt.c[i]; }
    for (f = 0; f < 2; f++) {
        t->g[f] = l->t0.g[f] + e * l->dt.g[f];
        t->sg[f] = l->t0.sg[f] + e * l->dt.sg[f];
        t->cg[f] = l->t0.cg[f] + e * l->dt.cg[f];
    }
    for (i = 0; i < B7_NX; i++) { X[i] = l->X0[i] + e * l->dX[i]; Xd[i] = l->Xd0[i] + e * l->dXd[i]; }
}

/* Central first-derivative weights for points +-1..+-k (npoints = 2k): f'(0) h = sum_j w_j (f(j) - f(-j)) */
static int stencil_weights(int npoints, double w[MAX_STENCIL / 2])
{
    switch (npoints) {
    case 2: w[0] = 0.5; return 1;
    case 4: w[0] = 8.0 / 12; w[1] = -1.0 / 12; return 2;
    case 6: w[0] = 45.0 / 60; w[1] = -9.0 / 60; w[2] = 1.0 / 60; return 3;
    case 8: w[0] = 672.0 / 840; w[1] = -168.0 / 840; w[2] = 32.0 / 840; w[3] = -3.0 / 840; return 4;
    }
    return 0;
}

/* A function of the line point: writes n values into out. */
typedef void (*line_fn)(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double Xd[B7_NX],
                        const void *ctx, double *out);

#define MAX_VALS 128
static void line_derivative(const b7_model *m, const b7_line *l, int npoints, line_fn fn, const void *ctx,
                            int n, double *deriv)
{
    double w[MAX_STENCIL / 2], vp[MAX_VALS], vm[MAX_VALS];
    b7_trig t;
    double X[B7_NX], Xd[B7_NX];
    int k = stencil_weights(npoints, w), j, i;
    memset(deriv, 0, (size_t)n * sizeof deriv[0]);
    if (l->h == 0) return;
    for (j = 0; j < k; j++) {
        const double e = (j + 1) * l->h;
        line_at(l, e, &t, X, Xd);
        fn(m, &t, X, Xd, ctx, vp);
        line_at(l, -e, &t, X, Xd);
        fn(m, &t, X, Xd, ctx, vm);
        for (i = 0; i < n; i++) deriv[i] += w[j] * (vp[i] - vm[i]);
    }
    for (i = 0; i < n; i++) deriv[i] /= l->h;
}

/* ---- the terms along the line ------------------------------------------------------------- */

static void fn_terms(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double Xd[B7_NX],
                     const void *ctx, double *out)
{
    (void)X; (void)ctx;
    b7_terms_from_trig(m, t, Xd, out, out + 81, out + 90);
}

b7_status b7_dynamics_terms_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                const double dX[B7_NX], const double dXd[B7_NX], int npoints,
                                double dD[B7_NX * B7_NX], double dH[B7_NX], double dQ[B7_NX],
                                char *reason, size_t reason_len)
{
    b7_trig t;
    b7_line l;
    double d[99];
    b7_status st = b7_check_input(B7_NONE, B7_NONE, X, Xd, reason, reason_len);
    if (st == B7_OK) st = check_dir(dX, B7_NX, "dX", reason, reason_len);
    if (st == B7_OK) st = check_dir(dXd, B7_NX, "dXd", reason, reason_len);
    if (st != B7_OK) return st;
    if (!stencil_weights(npoints, (double[4]){0})) {
        b7_reason(reason, reason_len, "npoints = %d: must be 2, 4, 6 or 8", npoints);
        return B7_ERR_INPUT;
    }
    b7_trig_eval(m, X, &t);
    line_init(m, &t, X, Xd, dX, dXd, &l);
    line_derivative(m, &l, npoints, fn_terms, NULL, 99, d);
    if (dD) memcpy(dD, d, 81 * sizeof d[0]);
    if (dH) memcpy(dH, d + 81, 9 * sizeof d[0]);
    if (dQ) memcpy(dQ, d + 90, 9 * sizeof d[0]);
    return B7_OK;
}

typedef struct { int foot; b7_contact kind; } rows_ctx;

static void fn_rows(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double Xd[B7_NX],
                    const void *ctx, double *out)
{
    const rows_ctx *r = ctx;
    memset(out, 0, 33 * sizeof out[0]);
    b7_contact_rows_trig(m, t, X, Xd, r->foot, r->kind, out, out + 27, out + 30);
}

int b7_contact_rows_dir(const b7_model *m, int foot, b7_contact kind, const double X[B7_NX],
                        const double Xd[B7_NX], const double dX[B7_NX], const double dXd[B7_NX],
                        double *dA, double *dadot, double *dc)
{
    static const double zero[B7_NX] = {0};
    b7_trig t;
    b7_line l;
    rows_ctx ctx;
    double d[33];
    int nr;
    if (foot != B7_LEFT && foot != B7_RIGHT) return 0;
    nr = kind == B7_FLAT ? 3 : (kind == B7_HEEL || kind == B7_TOE) ? 2 : 0;
    if (nr == 0) return 0;
    ctx.foot = foot; ctx.kind = kind;
    b7_trig_eval(m, X, &t);
    line_init(m, &t, X, Xd ? Xd : zero, dX, dXd ? dXd : zero, &l);
    line_derivative(m, &l, 6, fn_rows, &ctx, 33, d);
    if (dA) memcpy(dA, d, (size_t)nr * B7_NX * sizeof d[0]);
    if (dadot) memcpy(dadot, d + 27, (size_t)nr * sizeof d[0]);
    if (dc) memcpy(dc, d + 30, (size_t)nr * sizeof d[0]);
    return nr;
}

/* ---- the constrained dynamics ---------------------------------------------------------- */

static inline double dot9(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4]
         + a[5] * b[5] + a[6] * b[6] + a[7] * b[7] + a[8] * b[8];
}

/* Everything of one (X, Xd, Gamma, mode) that every direction shares. */
typedef struct {
    b7_contact kind[2];
    b7_trig t;
    double X[B7_NX], Xd[B7_NX];
    b7_fd_result fd;
    double L[81];
    int n, nrow[2], rank;
    int use_svd;                        /* rows dependent (fd.redundant): SVD; else QR of Y */
    double W[B7_MAXROWS * B7_NX];       /* SVD: columns u_k sigma_k of Y = L^{-1} A^T; QR: rows Q_k */
    double sig[B7_MAXROWS], V[B7_MAXROWS * B7_MAXROWS];
    double R[B7_MAXROWS][B7_MAXROWS];   /* QR: Y = Q R */
    double Y[B7_MAXROWS][B7_NX];
    double lam[B7_MAXROWS];             /* F stacked */
    double alpha, beta;                 /* Baumgarte gains (b7_baumgarte_apply; 0, 0: none) */
    double target[B7_MAXROWS];          /* c* of the stacked rows (with beta) */
} b7_fd_prep;

/* ct (may be NULL: no stabilisation) with alpha, beta: the Baumgarte-stabilised dynamics of
 * b7_forward_dynamics_stabilized, whose rows obey A X'' + A'X' + alpha A X' + beta (c - c*) = 0. */
static b7_status prep_init(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const double Gamma[B7_NU],
                           b7_contact left, b7_contact right, const b7_contacts *ct, double alpha, double beta,
                           b7_fd_prep *p, char *reason, size_t rn)
{
    double D[81], A[B7_MAXROWS * B7_NX], smax = 0;
    int k, i, f;
    b7_status st = b7_forward_dynamics(m, X, Xd, Gamma, left, right, &p->fd, reason, rn);
    p->alpha = p->beta = 0;
    if (st == B7_OK && ct && (alpha != 0 || beta != 0)) {
        st = b7_baumgarte_apply(m, X, Xd, ct, alpha, beta, &p->fd, reason, rn);
        p->alpha = alpha;
        p->beta = beta;
        for (f = 0, k = 0; f < 2; f++) {
            const int nr = ct->kind[f] == B7_FLAT ? 3 : ct->kind[f] == B7_NONE ? 0 : 2;
            double q_t = 0, z_t = 0;
            if (ct->kind[f] == B7_FLAT) b7_flat_target(m, X[f == 0 ? 0 : 5], &q_t, &z_t);
            for (i = 0; i < nr; i++, k++)
                p->target[k] = i == 0 ? ct->anchor_x[f] : i == 1 ? z_t : q_t;
        }
    }
    if (st != B7_OK) return st;
    p->kind[0] = left; p->kind[1] = right;
    memcpy(p->X, X, sizeof p->X);
    memcpy(p->Xd, Xd, sizeof p->Xd);
    b7_trig_eval(m, X, &p->t);
    b7_terms_from_trig(m, &p->t, NULL, D, NULL, NULL);
    if (!b7_chol9(D, p->L)) {          /* b7_forward_dynamics has just factored the same D */
        b7_reason(reason, rn, "inertia matrix D not positive definite");
        return B7_ERR_SINGULAR;
    }
    p->nrow[0] = b7_contact_rows_trig(m, &p->t, X, Xd, B7_LEFT, left, A, NULL, NULL);
    p->nrow[1] = b7_contact_rows_trig(m, &p->t, X, Xd, B7_RIGHT, right, A + B7_NX * p->nrow[0], NULL, NULL);
    p->n = p->nrow[0] + p->nrow[1];
    for (k = 0; k < p->nrow[0]; k++) p->lam[k] = p->fd.F[k];
    for (k = 0; k < p->nrow[1]; k++) p->lam[p->nrow[0] + k] = p->fd.F[3 + k];
    for (k = 0; k < p->n; k++) {
        memcpy(p->Y[k], A + B7_NX * k, sizeof p->Y[k]);
        b7_chol9_solve_L(p->L, p->Y[k]);
        memcpy(p->W + B7_NX * k, p->Y[k], sizeof p->Y[k]);
    }
    p->rank = 0;
    p->use_svd = p->fd.redundant;
    if (p->n > 0 && !p->use_svd) {
        /* independent rows: Gram-Schmidt twice (cond(Y), not cond(Y)^2, governs the error), as the
         * core's second path */
        int j, pass;
        memset(p->R, 0, sizeof p->R);
        for (k = 0; k < p->n; k++) {
            double v[B7_NX], nrm;
            memcpy(v, p->Y[k], sizeof v);
            for (pass = 0; pass < 2; pass++)
                for (j = 0; j < k; j++) {
                    const double d = dot9(p->W + B7_NX * j, v);
                    p->R[j][k] += d;
                    for (i = 0; i < B7_NX; i++) v[i] -= d * p->W[B7_NX * j + i];
                }
            nrm = sqrt(dot9(v, v));
            if (!(nrm > 0)) { p->use_svd = 1; break; }
            p->R[k][k] = nrm;
            for (i = 0; i < B7_NX; i++) p->W[B7_NX * k + i] = v[i] / nrm;
        }
        if (p->use_svd) for (k = 0; k < p->n; k++) memcpy(p->W + B7_NX * k, p->Y[k], sizeof p->Y[k]);
        else p->rank = p->n;
    }
    if (p->n > 0 && p->use_svd) {
        b7_svd_jacobi(B7_NX, p->n, p->W, p->sig, p->V);
        for (k = 0; k < p->n; k++) if (p->sig[k] > smax) smax = p->sig[k];
        for (k = 0; k < p->n; k++) {
            if (p->sig[k] > RANK_TOL * smax) p->rank++;
            else p->sig[k] = 0;        /* a dependent direction: left out of the solve */
        }
    }
    return B7_OK;
}

/* D x - A^T lam = r, A x = c (minimum-norm lam), with the prepared factors. */
static void prep_solve(const b7_fd_prep *p, const double r[B7_NX], const double *c, double x[B7_NX], double *lam)
{
    const int n = p->n;
    double z[B7_NX];
    int i, k;
    memcpy(z, r, sizeof z);
    b7_chol9_solve_L(p->L, z);
    for (i = 0; i < n; i++) lam[i] = 0;
    if (!p->use_svd && n > 0) {
        /* R lam = R^{-T} c - Q^T z */
        double w[B7_MAXROWS];
        int j;
        for (k = 0; k < n; k++) {
            double sum = c[k];
            for (j = 0; j < k; j++) sum -= p->R[j][k] * w[j];
            w[k] = sum / p->R[k][k];
        }
        for (k = 0; k < n; k++) w[k] -= dot9(p->W + B7_NX * k, z);
        for (k = n - 1; k >= 0; k--) {
            double sum = w[k];
            for (j = k + 1; j < n; j++) sum -= p->R[k][j] * lam[j];
            lam[k] = sum / p->R[k][k];
        }
    }
    for (k = 0; k < n && p->use_svd; k++) {
        const double *vk = p->V + n * k, *wk = p->W + B7_NX * k;
        double vc = 0, coef;
        if (p->sig[k] == 0) continue;
        for (i = 0; i < n; i++) vc += vk[i] * c[i];
        coef = (vc / p->sig[k] - dot9(wk, z) / p->sig[k]) / p->sig[k];
        for (i = 0; i < n; i++) lam[i] += coef * vk[i];
    }
    memcpy(x, z, sizeof z);
    for (k = 0; k < n; k++)
        for (i = 0; i < B7_NX; i++) x[i] += p->Y[k][i] * lam[k];
    b7_chol9_solve_Lt(p->L, x);
}

/* r(e) = D X'' + H + Q - A^T F (9) and a(e) = A X'' + A'X' (n) along the line, at the fixed solution. */
static void fn_residual(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double Xd[B7_NX],
                        const void *ctx, double *out)
{
    const b7_fd_prep *p = ctx;
    double D[81], H[B7_NX], Q[B7_NX], A[B7_MAXROWS * B7_NX], adot[B7_MAXROWS], c[B7_MAXROWS];
    int i, j, k, nr0;
    b7_terms_from_trig(m, t, Xd, D, H, Q);
    nr0 = b7_contact_rows_trig(m, t, X, Xd, B7_LEFT, p->kind[0], A, adot, c);
    b7_contact_rows_trig(m, t, X, Xd, B7_RIGHT, p->kind[1], A + B7_NX * nr0, adot + nr0, c + nr0);
    for (i = 0; i < B7_NX; i++) out[i] = H[i] + Q[i] + dot9(D + 9 * i, p->fd.Xdd);
    for (k = 0; k < p->n; k++) {
        const double *a = A + B7_NX * k;
        for (j = 0; j < B7_NX; j++) out[j] -= a[j] * p->lam[k];
        out[B7_NX + k] = adot[k] + dot9(a, p->fd.Xdd);
        if (p->alpha != 0 || p->beta != 0)      /* Baumgarte: + alpha c' + beta (c - c*) */
            out[B7_NX + k] += p->alpha * dot9(a, Xd) + p->beta * (c[k] - p->target[k]);
    }
}

static void unstack(const b7_fd_prep *p, const double *lam, double F[B7_MAXROWS])
{
    int i;
    memset(F, 0, B7_MAXROWS * sizeof F[0]);
    for (i = 0; i < p->nrow[0]; i++) F[i] = lam[i];
    for (i = 0; i < p->nrow[1]; i++) F[3 + i] = lam[p->nrow[0] + i];
}

/* One direction with the prepared factors (dX, dXd may be NULL: zero). */
static void prep_dir(const b7_model *m, const b7_fd_prep *p, const double *dX, const double *dXd,
                     const double *dGamma, int npoints, double dXdd[B7_NX], double dF[B7_MAXROWS])
{
    double rhs[B7_NX], c[B7_MAXROWS], d[B7_NX + B7_MAXROWS], lam[B7_MAXROWS], x[B7_NX];
    static const double zero[B7_NX] = {0};
    int i;
    if (dGamma) b7_apply_input(m, dGamma, rhs);
    else memset(rhs, 0, sizeof rhs);
    memset(c, 0, sizeof c);
    if (dX || dXd) {
        b7_line l;
        line_init(m, &p->t, p->X, p->Xd, dX ? dX : zero, dXd ? dXd : zero, &l);
        line_derivative(m, &l, npoints, fn_residual, p, B7_NX + p->n, d);
        for (i = 0; i < B7_NX; i++) rhs[i] -= d[i];
        for (i = 0; i < p->n; i++) c[i] = -d[B7_NX + i];
    }
    prep_solve(p, rhs, c, x, lam);
    if (dXdd) memcpy(dXdd, x, sizeof x);
    if (dF) unstack(p, lam, dF);
}

b7_status b7_forward_dynamics_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                  const double Gamma[B7_NU], b7_contact left, b7_contact right,
                                  const double dX[B7_NX], const double dXd[B7_NX], const double dGamma[B7_NU],
                                  double dXdd[B7_NX], double dF[B7_MAXROWS], char *reason, size_t reason_len)
{
    b7_fd_prep p;
    b7_status st = check_dir(dX, B7_NX, "dX", reason, reason_len);
    if (st == B7_OK) st = check_dir(dXd, B7_NX, "dXd", reason, reason_len);
    if (st == B7_OK) st = check_dir(dGamma, B7_NU, "dGamma", reason, reason_len);
    if (st == B7_OK) st = prep_init(m, X, Xd, Gamma, left, right, NULL, 0, 0, &p, reason, reason_len);
    if (st != B7_OK) return st;
    prep_dir(m, &p, dX, dXd, dGamma, 6, dXdd, dF);
    return B7_OK;
}

b7_status b7_forward_dynamics_jac(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                  const double Gamma[B7_NU], b7_contact left, b7_contact right,
                                  double *dXdd_dX, double *dXdd_dXd, double *dXdd_dGamma,
                                  double *dF_dX, double *dF_dXd, double *dF_dGamma,
                                  char *reason, size_t reason_len)
{
    b7_fd_prep p;
    int j, i;
    b7_status st = prep_init(m, X, Xd, Gamma, left, right, NULL, 0, 0, &p, reason, reason_len);
    if (st != B7_OK) return st;
    for (j = 0; j < 2 * B7_NX + B7_NU; j++) {
        double e[B7_NX] = {0}, xdd[B7_NX], f[B7_MAXROWS];
        const int kind = j < B7_NX ? 0 : j < 2 * B7_NX ? 1 : 2;
        const int col = kind == 0 ? j : kind == 1 ? j - B7_NX : j - 2 * B7_NX;
        const int nc = kind == 2 ? B7_NU : B7_NX;
        double *JX = kind == 0 ? dXdd_dX : kind == 1 ? dXdd_dXd : dXdd_dGamma;
        double *JF = kind == 0 ? dF_dX : kind == 1 ? dF_dXd : dF_dGamma;
        if (!JX && !JF) continue;
        e[col] = 1;
        /* a column moves X or X' alone: degree <= 2 along its line (file comment), 4 points with margin */
        prep_dir(m, &p, kind == 0 ? e : NULL, kind == 1 ? e : NULL, kind == 2 ? e : NULL, 4, xdd, f);
        if (JX) for (i = 0; i < B7_NX; i++) JX[nc * i + col] = xdd[i];
        if (JF) for (i = 0; i < B7_MAXROWS; i++) JF[nc * i + col] = f[i];
    }
    return B7_OK;
}

/* ---- kinematics ------------------------------------------------------------------------- */

/* The points of b7_leg_eval and the sole corners of b7_contact_rows_trig along the line. */
static void fn_points(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double Xd[B7_NX],
                      const void *ctx, double *out)
{
    int f;
    (void)Xd; (void)ctx;
    for (f = 0; f < 2; f++) {
        b7_leg L;
        double c[3];
        b7_leg_eval(m, t, X, NULL, f, &L);
        out[8 * f + 0] = L.knee[0]; out[8 * f + 1] = L.knee[1];
        out[8 * f + 2] = L.ankle[0]; out[8 * f + 3] = L.ankle[1];
        b7_contact_rows_trig(m, t, X, NULL, f, B7_HEEL, NULL, NULL, c);
        out[8 * f + 4] = c[0]; out[8 * f + 5] = c[1];
        b7_contact_rows_trig(m, t, X, NULL, f, B7_TOE, NULL, NULL, c);
        out[8 * f + 6] = c[0]; out[8 * f + 7] = c[1];
    }
}

b7_status b7_kinematics_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                            const double dX[B7_NX], const double dXd[B7_NX], b7_kinematics *dk,
                            char *reason, size_t reason_len)
{
    const b7_params *p = &m->p;
    b7_trig t;
    b7_line l;
    double pts[16], D[81], dD[81];
    int f, i, j;
    b7_status st = b7_check_input(B7_NONE, B7_NONE, X, Xd, reason, reason_len);
    if (st == B7_OK) st = check_dir(dX, B7_NX, "dX", reason, reason_len);
    if (st == B7_OK) st = check_dir(dXd, B7_NX, "dXd", reason, reason_len);
    if (st != B7_OK) return st;
    b7_trig_eval(m, X, &t);
    line_init(m, &t, X, Xd, dX, dXd, &l);
    line_derivative(m, &l, 6, fn_points, NULL, 16, pts);
    {
        b7_line lx = l;        /* D depends on X only */
        memset(lx.dXd, 0, sizeof lx.dXd);
        line_derivative(m, &lx, 6, fn_terms, NULL, 81, dD);   /* the first 81 values: D */
    }
    b7_terms_from_trig(m, &t, NULL, D, NULL, NULL);
    dk->hip[0] = dX[7];
    dk->hip[1] = dX[8];
    for (f = 0; f < 2; f++) {
        const int i_foot = f == 0 ? 0 : 5, i_shin = f == 0 ? 1 : 4, i_thigh = f == 0 ? 2 : 3;
        const double sf = t.s[i_foot], cf = t.c[i_foot];
        dk->knee[f][0] = pts[8 * f + 0];  dk->knee[f][1] = pts[8 * f + 1];
        dk->ankle[f][0] = pts[8 * f + 2]; dk->ankle[f][1] = pts[8 * f + 3];
        dk->heel[f][0] = pts[8 * f + 4];  dk->heel[f][1] = pts[8 * f + 5];
        dk->toe[f][0] = pts[8 * f + 6];   dk->toe[f][1] = pts[8 * f + 7];
        /* The body CoMs (b7_kinematics_eval: model_spec section 1): foot A + R(q) (sx, -sz),
         * shin A - (l1' - s1 + r1) e_down(q_shin), thigh H + s2 e_down(q_thigh), differentiated here
         * (the only geometry repeated in this file; tests/test_core_derivatives.py checks it against
         * Pinocchio's frame Jacobians and against differences of b7_kinematics_eval). */
        dk->com_foot[f][0] = dk->ankle[f][0] + (-p->sx * sf + p->sz * cf) * dX[i_foot];
        dk->com_foot[f][1] = dk->ankle[f][1] + (p->sx * cf + p->sz * sf) * dX[i_foot];
        {
            const double d = m->l1p - (p->s1 - m->r1);
            dk->com_shin[f][0] = dk->ankle[f][0] - d * t.c[i_shin] * dX[i_shin];
            dk->com_shin[f][1] = dk->ankle[f][1] - d * t.s[i_shin] * dX[i_shin];
        }
        dk->com_thigh[f][0] = dX[7] + p->s2 * t.c[i_thigh] * dX[i_thigh];
        dk->com_thigh[f][1] = dX[8] + p->s2 * t.s[i_thigh] * dX[i_thigh];
    }
    dk->com_trunk[0] = dX[7] - p->s3 * t.c[6] * dX[6];
    dk->com_trunk[1] = dX[8] - p->s3 * t.s[6] * dX[6];
    /* Rows xH, zH of D are M times the CoM Jacobian (b7_kinematics_eval); Ekin = X'^T D X' / 2. */
    dk->com[0] = dk->com[1] = dk->vcom[0] = dk->vcom[1] = 0;
    dk->Ekin = 0;
    for (j = 0; j < B7_NX; j++) {
        double Dxd = 0, dDxd = 0;
        dk->com[0] += D[63 + j] * dX[j] / m->M;
        dk->com[1] += D[72 + j] * dX[j] / m->M;
        dk->vcom[0] += (dD[63 + j] * Xd[j] + D[63 + j] * dXd[j]) / m->M;
        dk->vcom[1] += (dD[72 + j] * Xd[j] + D[72 + j] * dXd[j]) / m->M;
        for (i = 0; i < B7_NX; i++) { Dxd += D[9 * j + i] * dXd[i]; dDxd += dD[9 * j + i] * Xd[i]; }
        dk->Ekin += Xd[j] * Dxd + 0.5 * Xd[j] * dDxd;
    }
    dk->Epot = p->g * m->M * dk->com[1];
    for (i = 0; i < B7_NU; i++) {
        dk->th[i] = dk->dth[i] = 0;
        for (j = 0; j < B7_NX; j++) {
            dk->th[i] += m->B[B7_NU * j + i] * dX[j];
            dk->dth[i] += m->B[B7_NU * j + i] * dXd[j];
        }
    }
    return B7_OK;
}

/* ---- sliding feet (Coulomb friction: fd_slide of biped7_contact.c) ------------------------ */
/* Kept rows A (a sliding foot's x row dropped) and force directions At (a sliding foot's z row:
 * A_z - slip mu (A_x - rz A_q), rz the flat sole's height below the ankle, 0 for heel/toe). fd_slide
 * solves D X''s = f + At^T lam, A X''s + A'X' = 0; b7_baumgarte_apply (Model Exchange) then adds
 * v = D^-1 A^T mu with A v = -(alpha A X' + beta (c - c*)). Differentiated at the fixed solution:
 *   [D -At^T; A 0] [dX''s; dlam] = [B dGamma - dr; -da],  r = D X''s + H + Q - At^T lam,  a = A X''s + A'X'
 *   [D -A^T;  A 0] [dv;   dmu ]  = [-ds; -dg],             s = D v - A^T mu,  g = A v + alpha A X' + beta c
 * with dr, da, ds, dg (and d vslip = d(A_x X')) from one stencil along the line (every term of degree <= 4
 * in e: exact with 6 points, file comment). The outputs: F of a sliding foot's x row = -slip mu lam_z,
 * a flat one's moment lam_q - rz Fx (fd_slide), plus mu on the kept rows (b7_baumgarte_apply). The
 * non-symmetric KKT systems are solved densely (Gaussian elimination, partial pivoting); dependent kept
 * rows make them singular: an error, as fd_slide's own solve. */
typedef struct {
    const b7_contacts *ct;
    int n, foot_of[B7_MAXROWS], row_of[B7_MAXROWS];
    double Xdds[B7_NX], lam[B7_MAXROWS], v[B7_NX], mu[B7_MAXROWS], alpha, beta;
} slide_ctx;

/* rz of a flat sole along the line (sole_rz of biped7_contact.c on the line's trigonometry) */
static double rz_trig(const b7_model *m, const b7_trig *t, int f)
{
    const int iq = f == 0 ? 0 : 5;
    return 0.5 * ((-m->p.lp * t->s[iq] - m->p.hp * t->c[iq]) + (m->lp1 * t->s[iq] - m->p.hp * t->c[iq]));
}

/* the force direction of kept row k (At_k) from the foot's rows A_f */
static void slide_dir_row(const b7_model *m, const b7_contacts *ct, int f, int r, const double *Af, double rz,
                          double at[B7_NX])
{
    int i;
    memcpy(at, Af + B7_NX * r, B7_NX * sizeof at[0]);
    if (ct->slip[f] && r == 1) {
        const double cf = -ct->slip[f] * m->p.mu;
        for (i = 0; i < B7_NX; i++) at[i] += cf * (Af[i] - (ct->kind[f] == B7_FLAT ? rz * Af[2 * B7_NX + i] : 0));
    }
}

/* [r (9), a (n), s (9), g (n), A_x X' of each foot (2)] along the line */
static void fn_slide(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double Xd[B7_NX],
                     const void *vctx, double *out)
{
    const slide_ctx *p = vctx;
    double D[81], H[B7_NX], Q[B7_NX], A[2][3 * B7_NX], ad[2][3], c[2][3];
    const int n = p->n;
    int f, k, i, nf[2];
    b7_terms_from_trig(m, t, Xd, D, H, Q);
    for (f = 0; f < 2; f++)
        nf[f] = p->ct->kind[f] == B7_NONE ? 0 : b7_contact_rows_trig(m, t, X, Xd, f, p->ct->kind[f], A[f], ad[f], c[f]);
    for (i = 0; i < B7_NX; i++) {
        out[i] = H[i] + Q[i] + dot9(D + 9 * i, p->Xdds);
        out[B7_NX + n + i] = dot9(D + 9 * i, p->v);
    }
    for (k = 0; k < n; k++) {
        const int fk = p->foot_of[k], r = p->row_of[k];
        const double *a = A[fk] + B7_NX * r;
        double at[B7_NX];
        slide_dir_row(m, p->ct, fk, r, A[fk], p->ct->kind[fk] == B7_FLAT ? rz_trig(m, t, fk) : 0, at);
        for (i = 0; i < B7_NX; i++) {
            out[i] -= at[i] * p->lam[k];
            out[B7_NX + n + i] -= a[i] * p->mu[k];
        }
        out[B7_NX + k] = ad[fk][r] + dot9(a, p->Xdds);
        out[2 * B7_NX + n + k] = dot9(a, p->v) + p->alpha * dot9(a, Xd) + p->beta * c[fk][r];
    }
    for (f = 0; f < 2; f++) out[2 * B7_NX + 2 * n + f] = nf[f] ? dot9(A[f], Xd) : 0;
}

/* [D -G^T; A 0] [x; y] = [r; c] (n rows) by Gaussian elimination with partial pivoting; 0: singular */
static int kkt_solve(const double D[81], const double G[][B7_NX], const double A[][B7_NX], int n,
                     const double r[B7_NX], const double *c, double x[B7_NX], double *y)
{
    double K[B7_NX + B7_MAXROWS][B7_NX + B7_MAXROWS + 1], sol[B7_NX + B7_MAXROWS], kmax = 0;
    const int N = B7_NX + n;
    int i, j, k;
    memset(K, 0, sizeof K);
    for (i = 0; i < B7_NX; i++) {
        for (j = 0; j < B7_NX; j++) K[i][j] = D[9 * i + j];
        for (k = 0; k < n; k++) K[i][B7_NX + k] = -G[k][i];
        K[i][N] = r[i];
    }
    for (k = 0; k < n; k++) {
        for (j = 0; j < B7_NX; j++) K[B7_NX + k][j] = A[k][j];
        K[B7_NX + k][N] = c[k];
    }
    for (i = 0; i < N; i++) for (j = 0; j < N; j++) if (fabs(K[i][j]) > kmax) kmax = fabs(K[i][j]);
    for (k = 0; k < N; k++) {
        int piv = k;
        for (i = k + 1; i < N; i++) if (fabs(K[i][k]) > fabs(K[piv][k])) piv = i;
        if (!(fabs(K[piv][k]) > 1e-12 * kmax)) return 0;
        if (piv != k)
            for (j = k; j <= N; j++) { const double tmp = K[k][j]; K[k][j] = K[piv][j]; K[piv][j] = tmp; }
        for (i = k + 1; i < N; i++) {
            const double fct = K[i][k] / K[k][k];
            if (fct == 0) continue;
            for (j = k; j <= N; j++) K[i][j] -= fct * K[k][j];
        }
    }
    for (k = N - 1; k >= 0; k--) {
        double sum = K[k][N];
        for (j = k + 1; j < N; j++) sum -= K[k][j] * sol[j];
        sol[k] = sum / K[k][k];
    }
    memcpy(x, sol, B7_NX * sizeof x[0]);
    for (k = 0; k < n; k++) y[k] = sol[B7_NX + k];
    return 1;
}

/* The values (val: fd_slide's, Baumgarte-stabilised with alpha, beta) and their derivatives along
 * (dX, dXd, dGamma): dXdd, dF (layout of b7_fd_result.F) and d vslip of the sliding feet. */
static b7_status slide_outputs_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                   const double Gamma[B7_NU], const b7_contacts *ct, double alpha, double beta,
                                   const double dX[B7_NX], const double dXd[B7_NX], const double dGamma[B7_NU],
                                   b7_fd_result *val, double dXdd[B7_NX], double dF[B7_MAXROWS], double dvslip[2],
                                   char *reason, size_t rn)
{
    slide_ctx p;
    b7_fd_result fs;
    b7_trig t;
    b7_line l;
    double D[81], A[2][3 * B7_NX], Ak[B7_MAXROWS][B7_NX], Gk[B7_MAXROWS][B7_NX], rz[2] = {0, 0};
    double d[2 * B7_NX + 2 * B7_MAXROWS + 2], rhs[B7_NX], cc[B7_MAXROWS], xs[B7_NX], dl[B7_MAXROWS];
    double dv[B7_NX] = {0}, dmu[B7_MAXROWS] = {0};
    int f, k, i, r, nf[2];
    b7_status st = b7_forward_dynamics_ct(m, X, Xd, Gamma, ct, &fs, reason, rn);
    if (st != B7_OK) return st;
    *val = fs;
    if ((alpha != 0 || beta != 0) && (st = b7_baumgarte_apply(m, X, Xd, ct, alpha, beta, val, reason, rn)) != B7_OK)
        return st;
    memset(&p, 0, sizeof p);
    p.ct = ct;
    p.alpha = alpha;
    p.beta = beta;
    memcpy(p.Xdds, fs.Xdd, sizeof p.Xdds);
    for (i = 0; i < B7_NX; i++) p.v[i] = val->Xdd[i] - fs.Xdd[i];
    b7_trig_eval(m, X, &t);
    b7_terms_from_trig(m, &t, NULL, D, NULL, NULL);
    for (f = 0; f < 2; f++) {
        nf[f] = ct->kind[f] == B7_NONE ? 0 : b7_contact_rows_trig(m, &t, X, Xd, f, ct->kind[f], A[f], NULL, NULL);
        if (ct->kind[f] == B7_FLAT) rz[f] = rz_trig(m, &t, f);
        for (r = 0; r < nf[f]; r++) {
            if (ct->slip[f] && r == 0) continue;
            k = p.n++;
            p.foot_of[k] = f;
            p.row_of[k] = r;
            memcpy(Ak[k], A[f] + B7_NX * r, sizeof Ak[k]);
            slide_dir_row(m, ct, f, r, A[f], rz[f], Gk[k]);
            /* fd_slide's multiplier (its F: a sliding flat foot's moment less rz Fx), and Baumgarte's */
            p.lam[k] = fs.F[3 * f + r] + (ct->slip[f] && ct->kind[f] == B7_FLAT && r == 2 ? rz[f] * fs.F[3 * f] : 0);
            p.mu[k] = val->F[3 * f + r] - fs.F[3 * f + r];
        }
    }
    line_init(m, &t, X, Xd, dX, dXd, &l);
    line_derivative(m, &l, 6, fn_slide, &p, 2 * B7_NX + 2 * p.n + 2, d);
    b7_apply_input(m, dGamma, rhs);
    for (i = 0; i < B7_NX; i++) rhs[i] -= d[i];
    for (k = 0; k < p.n; k++) cc[k] = -d[B7_NX + k];
    if (!kkt_solve(D, (const double (*)[B7_NX])Gk, (const double (*)[B7_NX])Ak, p.n, rhs, cc, xs, dl)) {
        b7_reason(reason, rn, "the differentiated dynamics with sliding feet are singular (dependent contact rows)");
        return B7_ERR_SINGULAR;
    }
    if (alpha != 0 || beta != 0) {
        for (i = 0; i < B7_NX; i++) rhs[i] = -d[B7_NX + p.n + i];
        for (k = 0; k < p.n; k++) cc[k] = -d[2 * B7_NX + p.n + k];
        if (!kkt_solve(D, (const double (*)[B7_NX])Ak, (const double (*)[B7_NX])Ak, p.n, rhs, cc, dv, dmu)) {
            b7_reason(reason, rn, "the differentiated Baumgarte terms with sliding feet are singular (dependent contact rows)");
            return B7_ERR_SINGULAR;
        }
    }
    for (i = 0; i < B7_NX; i++) dXdd[i] = xs[i] + dv[i];
    memset(dF, 0, B7_MAXROWS * sizeof dF[0]);
    for (k = 0; k < p.n; k++) dF[3 * p.foot_of[k] + p.row_of[k]] = dl[k];
    for (f = 0; f < 2; f++) {
        dvslip[f] = 0;
        if (!ct->slip[f] || ct->kind[f] == B7_NONE) continue;
        dvslip[f] = d[2 * B7_NX + 2 * p.n + f];
        dF[3 * f] = -ct->slip[f] * m->p.mu * dF[3 * f + 1];
        if (ct->kind[f] == B7_FLAT) {
            const int iq = f == 0 ? 0 : 5;
            const double drz = (0.5 * (m->lp1 - m->p.lp) * t.c[iq] + m->p.hp * t.s[iq]) * dX[iq];
            dF[3 * f + 2] -= drz * fs.F[3 * f] + rz[f] * dF[3 * f];
        }
    }
    for (k = 0; k < p.n; k++) dF[3 * p.foot_of[k] + p.row_of[k]] += dmu[k];
    return B7_OK;
}

/* ---- every continuous output of b7_sim_outputs and the event indicators ------------------ */

b7_status b7_outputs_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const double Gamma[B7_NU],
                         const b7_contacts *ct, double alpha, double beta, const double dX[B7_NX], const double dXd[B7_NX],
                         const double dGamma[B7_NU], b7_outputs *d, double dind[B7_NCORNERS],
                         char *reason, size_t reason_len)
{
    b7_fd_prep p;
    b7_fd_result val;
    b7_trig t;
    double worst = -1;
    const int slide = (ct->slip[0] && ct->kind[0] != B7_NONE) || (ct->slip[1] && ct->kind[1] != B7_NONE);
    int f, k;
    b7_status st = check_dir(dX, B7_NX, "dX", reason, reason_len);
    if (st == B7_OK) st = check_dir(dXd, B7_NX, "dXd", reason, reason_len);
    if (st == B7_OK) st = check_dir(dGamma, B7_NU, "dGamma", reason, reason_len);
    if (st == B7_OK) st = b7_kinematics_dir(m, X, Xd, dX, dXd, &d->kin, reason, reason_len);
    if (st != B7_OK) return st;
    d->vslip[0] = d->vslip[1] = 0;      /* the outputs' vslip is 0 while sticking or free */
    if (slide) {
        double dXdd[B7_NX], dF[B7_MAXROWS], dv[2];
        st = slide_outputs_dir(m, X, Xd, Gamma, ct, alpha, beta, dX, dXd, dGamma, &val, dXdd, dF, dv, reason, reason_len);
        if (st != B7_OK) return st;
        d->fd = val;
        memcpy(d->fd.Xdd, dXdd, sizeof dXdd);
        memcpy(d->fd.F, dF, sizeof dF);
        memcpy(d->vslip, dv, sizeof dv);
        b7_trig_eval(m, X, &t);
    } else {
        st = prep_init(m, X, Xd, Gamma, ct->kind[0], ct->kind[1], ct, alpha, beta, &p, reason, reason_len);
        if (st != B7_OK) return st;
        d->fd = p.fd;                   /* the counts and flags; the values are overwritten below */
        val = p.fd;
        prep_dir(m, &p, dX, dXd, dGamma, 6, d->fd.Xdd, d->fd.F);
        t = p.t;
    }
    d->constraint_error = 0;
    for (f = 0; f < 2; f++) {
        const b7_contact kind = ct->kind[f];
        const double *F = val.F + 3 * f, *dF = d->fd.F + 3 * f;
        double A[3 * B7_NX], c[3], dc[3] = {0, 0, 0};
        const int nr = b7_contact_rows_trig(m, &t, X, NULL, f, kind, A, NULL, c);
        for (k = 0; k < nr; k++) {
            /* constraint_error = max_k |c_k - target_k|: the derivative of the largest (the first at a tie) */
            double q_t = 0, z_t = 0, target;
            if (kind == B7_FLAT) b7_flat_target(m, X[f == 0 ? 0 : 5], &q_t, &z_t);
            target = k == 0 ? ct->anchor_x[f] : k == 1 ? z_t : q_t;
            const double r = c[k] - target;
            dc[k] = dot9(A + B7_NX * k, dX);
            if (fabs(r) > worst) { worst = fabs(r); d->constraint_error = r >= 0 ? dc[k] : -dc[k]; }
        }
        /* xCoP (b7_center_of_pressure): flat x + (My - z Fx)/Fz at the ankle, the point's x for heel
         * and toe, the ankle's x without contact or without Fz > 0 */
        d->cop_defined[f] = nr > 0 && F[1] > 0;
        d->contact_ok[f] = 0;
        if (nr == 0) d->xCoP[f] = d->kin.ankle[f][0];
        else if (kind == B7_FLAT && F[1] > 0) {
            const double num = F[2] - c[1] * F[0];
            d->xCoP[f] = dc[0] + (dF[2] - dc[1] * F[0] - c[1] * dF[0]) / F[1] - num * dF[1] / (F[1] * F[1]);
        } else d->xCoP[f] = dc[0];
        /* event indicators (b7_event_indicators_F): a free corner's height, an active corner's normal
         * force; flat: N_toe = (My + rz Fx - hx Fz) / (tx - hx) (b7_corner_forces), differentiated here */
        if (dind) {
            const int iq = f == 0 ? 0 : 5;
            double N[2], dN[2];
            if (kind == B7_FLAT) {
                const double sq = t.s[iq], cq = t.c[iq], hp = m->p.hp, lp = m->p.lp, lp1 = m->lp1, dq = dX[iq];
                const double hx = -lp * cq + hp * sq, tx = lp1 * cq + hp * sq, rz = 0.5 * (lp1 - lp) * sq - hp * cq;
                const double dhx = (lp * sq + hp * cq) * dq, dtx = (-lp1 * sq + hp * cq) * dq;
                const double drz = (0.5 * (lp1 - lp) * cq + hp * sq) * dq;
                N[1] = (F[2] + rz * F[0] - hx * F[1]) / (tx - hx);
                dN[1] = (dF[2] + drz * F[0] + rz * dF[0] - dhx * F[1] - hx * dF[1] - N[1] * (dtx - dhx)) / (tx - hx);
                dN[0] = dF[1] - dN[1];
            } else {
                dN[0] = kind == B7_HEEL ? dF[1] : 0;
                dN[1] = kind == B7_TOE ? dF[1] : 0;
            }
            dind[2 * f] = (kind == B7_FLAT || kind == B7_HEEL) ? dN[0] : d->kin.heel[f][1];
            dind[2 * f + 1] = (kind == B7_FLAT || kind == B7_TOE) ? dN[1] : d->kin.toe[f][1];
        }
    }
    return B7_OK;
}
