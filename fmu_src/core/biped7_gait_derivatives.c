/*
 * The gait optimiser's point function and its exact Jacobian (issue 16, items 1-2).
 *
 * A gait is designed in the six independent coordinates p = (q1..q6) of the stance-flat mode
 * (left foot flat with its ankle at (0, hp), q0 = 0, the hip from the stance leg: hip = ankle - leg).
 * b7_gait_point maps (p, p', p'') to everything the optimiser constrains at one phase:
 *     X, X', X'' (the hip's rows from A_cL X' = 0 and A_cL X'' + A_cL' X' = 0 of the left flat foot),
 *     Gamma, F  from  D X'' + H + Q = B Gamma + A_cL^T F  (square: 6 torques + 3 multipliers, unique),
 *     the right (swing) heel and toe positions and velocities,
 * and, when jac is not NULL, the Jacobian of all of these with respect to (p, p', p'').
 *
 * The derivatives are those of the model's own terms, not of a second copy of the equations: the
 * directional derivatives of D, H, Q (b7_dynamics_terms_dir) and of the contact rows A, A' X', c
 * (b7_contact_rows_dir), exact to round-off (the stencil on polynomial terms of
 * biped7_derivatives.c), combined by the chain rule and the differentiated square system
 *     K dsol = dD X'' + D dX'' + dH + dQ - dA_cL^T F,   K = [B | A_cL^T],  sol = (Gamma, F).
 * A direction of p moves X (the hip by -A_cL dp: the rows' hip entries are the identity) and, through
 * A_cL(X), the hip rates and accelerations; a direction of p' moves X' (and X'' through A_cL' X');
 * a direction of p'' moves X'' only (linear). tests/test_gait_derivatives.py checks every column
 * against central finite differences of this function's values.
 *
 * Reentrant, no allocation, no globals.
 */
#include "biped7_internal.h"

#include <math.h>
#include <string.h>

#define NV B7_GAIT_NV
#define NI 18

/* LU with partial pivoting of a 9x9 matrix (row-major, in place); perm: row order. 0 if singular. */
static int lu9(double K[81], int perm[9])
{
    int i, j, k;
    for (i = 0; i < 9; i++) perm[i] = i;
    for (k = 0; k < 9; k++) {
        int piv = k;
        double best = fabs(K[9 * k + k]);
        for (i = k + 1; i < 9; i++)
            if (fabs(K[9 * i + k]) > best) { best = fabs(K[9 * i + k]); piv = i; }
        if (!(best > 1e-300)) return 0;
        if (piv != k) {
            for (j = 0; j < 9; j++) { double t = K[9 * k + j]; K[9 * k + j] = K[9 * piv + j]; K[9 * piv + j] = t; }
            { int t = perm[k]; perm[k] = perm[piv]; perm[piv] = t; }
        }
        for (i = k + 1; i < 9; i++) {
            const double f = K[9 * i + k] / K[9 * k + k];
            K[9 * i + k] = f;
            for (j = k + 1; j < 9; j++) K[9 * i + j] -= f * K[9 * k + j];
        }
    }
    return 1;
}

static void lu9_solve(const double LU[81], const int perm[9], const double b[9], double x[9])
{
    int i, j;
    double y[9];
    for (i = 0; i < 9; i++) {
        double s = b[perm[i]];
        for (j = 0; j < i; j++) s -= LU[9 * i + j] * y[j];
        y[i] = s;
    }
    for (i = 8; i >= 0; i--) {
        double s = y[i];
        for (j = i + 1; j < 9; j++) s -= LU[9 * i + j] * x[j];
        x[i] = s / LU[9 * i + i];
    }
}

static void matvec9(const double *M, const double *x, double *y)
{
    int i, j;
    for (i = 0; i < 9; i++) {
        double s = 0;
        for (j = 0; j < 9; j++) s += M[9 * i + j] * x[j];
        y[i] = s;
    }
}

/* hip rows of A_cL v = 0: v_hip = -(A_cL v without the hip)_{x, z} (the rows' hip entries are 1) */
static void hip_from_rows(const double *A, double v[B7_NX], const double *extra)
{
    int r, j;
    for (r = 0; r < 2; r++) {
        double s = extra ? extra[r] : 0;
        for (j = 0; j < 7; j++) s += A[9 * r + j] * v[j];
        v[7 + r] = -s;
    }
}

/*
 * The line of a direction of p (q_idx, the hip following the stance rows) in the trigonometry:
 * tau(e) = tau0 + e dtau with ds_idx = c_idx, dc_idx = -s_idx and, through the rolling knee's angle
 * gamma of that leg, dg = w1 or w2, dsg = cg dg, dcg = -sg dg (the chain rule of b7_trig_eval, as the
 * line of biped7_derivatives.c; the hip does not enter the trigonometry). Every term is of degree
 * <= 2 along it (biped7_model.c, above b7_terms_from_trig), so the central difference of the two
 * points e = +-h is its exact derivative (to round-off), for any h: the trigonometry is computed once
 * per gait point, not once per direction (it cost more than the terms).
 */
static void trig_line(const b7_model *m, const b7_trig *t0, int idx, double e, b7_trig *t)
{
    *t = *t0;
    t->s[idx] += e * t0->c[idx];
    t->c[idx] -= e * t0->s[idx];
    if (idx >= 1 && idx <= 4) {
        /* gamma1 = w1 q1 + w2 q2, gamma2 = w1 q4 + w2 q3 */
        const int f = idx <= 2 ? 0 : 1;
        const double dg = (idx == 1 || idx == 4) ? m->w1 : m->w2;
        t->g[f] += e * dg;
        t->sg[f] += e * t0->cg[f] * dg;
        t->cg[f] -= e * t0->sg[f] * dg;
    }
}

#define LINE_H 0.25      /* the X line's step (any step is exact for a quadratic; order one for round-off) */

/* Everything of one gait point that its directions share. */
typedef struct {
    double X[B7_NX], Xd[B7_NX], Xdd[B7_NX];
    double A[27], adot[3], D[81], H[9], Q[9], K[81], sol[9];
    double Ah[2][18], ch[2][3];
    int perm[9];
    b7_trig t0;
} gait_base;

static const b7_contact corner_kind[2] = {B7_HEEL, B7_TOE};

static b7_status gait_base_eval(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                                gait_base *b, char *reason, size_t reason_len)
{
    double rhs[9];
    int i, j, k;
    for (i = 0; i < 6; i++)
        if (!isfinite(p[i]) || !isfinite(dp[i]) || !isfinite(ddp[i])) {
            b7_reason(reason, reason_len, "gait point: q%d, its rate or acceleration is not finite "
                      "(%s, %s, %s)", i + 1, shortest_num(p[i]).s, shortest_num(dp[i]).s, shortest_num(ddp[i]).s);
            return B7_ERR_INPUT;
        }
    memset(b->X, 0, sizeof b->X);
    memset(b->Xd, 0, sizeof b->Xd);
    memset(b->Xdd, 0, sizeof b->Xdd);
    for (i = 0; i < 6; i++) { b->X[i + 1] = p[i]; b->Xd[i + 1] = dp[i]; b->Xdd[i + 1] = ddp[i]; }
    b7_trig_eval(m, b->X, &b->t0);
    /* c: the ankle with the hip at 0; hip = (0, hp) - c */
    {
        double c[3];
        b7_contact_rows_trig(m, &b->t0, b->X, b->Xd, B7_LEFT, B7_FLAT, b->A, b->adot, c);
        b->X[7] = -c[0];
        b->X[8] = m->p.hp - c[1];
    }
    hip_from_rows(b->A, b->Xd, NULL);
    /* A_cL' X' holds only the angle rates (the hip rates enter no row's drift): adot above is exact */
    hip_from_rows(b->A, b->Xdd, b->adot);
    b7_terms_from_trig(m, &b->t0, b->Xd, b->D, b->H, b->Q);
    for (i = 0; i < 9; i++) {
        for (j = 0; j < 6; j++) b->K[9 * i + j] = m->B[6 * i + j];
        for (j = 0; j < 3; j++) b->K[9 * i + 6 + j] = b->A[9 * j + i];
    }
    if (!lu9(b->K, b->perm)) {
        b7_reason(reason, reason_len, "gait point: the stance-flat system [B | A_cL^T] is singular");
        return B7_ERR_SINGULAR;
    }
    matvec9(b->D, b->Xdd, rhs);
    for (i = 0; i < 9; i++) rhs[i] += b->H[i] + b->Q[i];
    lu9_solve(b->K, b->perm, rhs, b->sol);
    for (k = 0; k < 2; k++) b7_contact_rows_trig(m, &b->t0, b->X, b->Xd, B7_RIGHT, corner_kind[k], b->Ah[k], NULL, b->ch[k]);
    return B7_OK;
}

/* K^T y = w with the factors of lu9 (P K = L U: U^T s = w, L^T v = s, y = P^T v) */
static void lu9_solve_transposed(const double LU[81], const int perm[9], const double w[9], double y[9])
{
    int i, j;
    double s[9], v[9];
    for (i = 0; i < 9; i++) {
        double a = w[i];
        for (j = 0; j < i; j++) a -= LU[9 * j + i] * s[j];
        s[i] = a / LU[9 * i + i];
    }
    for (i = 8; i >= 0; i--) {
        double a = s[i];
        for (j = i + 1; j < 9; j++) a -= LU[9 * j + i] * v[j];
        v[i] = a;
    }
    for (i = 0; i < 9; i++) y[perm[i]] = v[i];
}

/*
 * Direction u of (p, p', p'') (0..5: q1..q6; 6..11: their rates; 12..17: accelerations) at a point:
 * the changes of X, X', X'' and the right-hand side drhs of K dsol = drhs (dsol = (dGamma, dF)):
 *     drhs = dD X'' + D dX'' + dH + dQ - dA_cL^T F.
 * dAh (corner_rates and u < 6): the derivative of the swing corners' rows.
 */
static void gait_dir(const b7_model *m, const gait_base *b, int u, int corner_rates, double dX[B7_NX],
                     double dXd[B7_NX], double dXdd[B7_NX], double drhs[9], double dAh[2][18])
{
    const int kind = u / 6, idx = u % 6 + 1;      /* 0: p, 1: p', 2: p'' */
    const double *A = b->A, *X = b->X, *Xd = b->Xd, *Xdd = b->Xdd, *D = b->D, *F = b->sol + 6;
    int i, j, k;
    memset(dX, 0, B7_NX * sizeof dX[0]);
    memset(dXd, 0, B7_NX * sizeof dXd[0]);
    memset(dXdd, 0, B7_NX * sizeof dXdd[0]);
    if (kind == 0) {
        /* the line moving X alone (Xd fixed): D, H, Q, the stance rows and drift, the swing corners'
         * rows at e = +-h; the hip rates' change (through A_cL) enters no term (H and the drifts hold
         * the angle rates only) */
        double Dp[81], Dm[81], Hp[9], Hm[9], Qp[9], Qm[9], Ap[27], Am[27], ap[3], am[3];
        double Xp[B7_NX], Xm[B7_NX], Ahp[18], Ahm[18], cc[3], dA[27], dadot[3], t9[9];
        b7_trig tp, tm;
        const double h = LINE_H, inv = 1 / (2 * LINE_H);
        dX[idx] = 1;
        dX[7] = -A[idx];
        dX[8] = -A[9 + idx];
        for (i = 0; i < B7_NX; i++) { Xp[i] = X[i] + h * dX[i]; Xm[i] = X[i] - h * dX[i]; }
        trig_line(m, &b->t0, idx, h, &tp);
        trig_line(m, &b->t0, idx, -h, &tm);
        b7_terms_from_trig(m, &tp, Xd, Dp, Hp, Qp);
        b7_terms_from_trig(m, &tm, Xd, Dm, Hm, Qm);
        b7_contact_rows_trig(m, &tp, Xp, Xd, B7_LEFT, B7_FLAT, Ap, ap, cc);
        b7_contact_rows_trig(m, &tm, Xm, Xd, B7_LEFT, B7_FLAT, Am, am, cc);
        for (i = 0; i < 27; i++) dA[i] = (Ap[i] - Am[i]) * inv;
        for (i = 0; i < 3; i++) dadot[i] = (ap[i] - am[i]) * inv;
        if (corner_rates)
            for (k = 0; k < 2; k++) {
                b7_contact_rows_trig(m, &tp, Xp, Xd, B7_RIGHT, corner_kind[k], Ahp, NULL, cc);
                b7_contact_rows_trig(m, &tm, Xm, Xd, B7_RIGHT, corner_kind[k], Ahm, NULL, cc);
                for (i = 0; i < 18; i++) dAh[k][i] = (Ahp[i] - Ahm[i]) * inv;
            }
        /* Xd_hip = -A_ang Xd_ang and Xdd_hip = -(A_ang Xdd_ang + A' X'): move with A */
        for (i = 0; i < 2; i++) {
            double s = 0, a = dadot[i];
            for (j = 0; j < 7; j++) { s += dA[9 * i + j] * Xd[j]; a += dA[9 * i + j] * Xdd[j]; }
            dXd[7 + i] = -s;
            dXdd[7 + i] = -a;
        }
        /* dD X'' (dD from the two points) + D dX'' (dX'' only on the hip) + dH + dQ - dA^T F */
        for (i = 0; i < 9; i++) {
            double s = 0;
            for (j = 0; j < 9; j++) s += (Dp[9 * i + j] - Dm[9 * i + j]) * Xdd[j];
            t9[i] = s * inv;
        }
        for (i = 0; i < 9; i++)
            drhs[i] = t9[i] + D[9 * i + 7] * dXdd[7] + D[9 * i + 8] * dXdd[8] + (Hp[i] - Hm[i]) * inv
                    + (Qp[i] - Qm[i]) * inv - dA[i] * F[0] - dA[9 + i] * F[1] - dA[18 + i] * F[2];
    } else if (kind == 1) {
        /* H and the drift are quadratic in X' at a fixed X: (f(X' + dX') - f(X' - dX'))/2 is exact */
        double Xdp[B7_NX], Xdm[B7_NX], Hp[9], Hm[9], ap[3], am[3];
        dXd[idx] = 1;
        dXd[7] = -A[idx];
        dXd[8] = -A[9 + idx];
        for (i = 0; i < B7_NX; i++) { Xdp[i] = Xd[i] + dXd[i]; Xdm[i] = Xd[i] - dXd[i]; }
        b7_terms_from_trig(m, &b->t0, Xdp, NULL, Hp, NULL);
        b7_terms_from_trig(m, &b->t0, Xdm, NULL, Hm, NULL);
        b7_contact_rows_trig(m, &b->t0, X, Xdp, B7_LEFT, B7_FLAT, NULL, ap, NULL);
        b7_contact_rows_trig(m, &b->t0, X, Xdm, B7_LEFT, B7_FLAT, NULL, am, NULL);
        dXdd[7] = -0.5 * (ap[0] - am[0]);
        dXdd[8] = -0.5 * (ap[1] - am[1]);
        for (i = 0; i < 9; i++) drhs[i] = D[9 * i + 7] * dXdd[7] + D[9 * i + 8] * dXdd[8] + 0.5 * (Hp[i] - Hm[i]);
    } else {
        dXdd[idx] = 1;
        dXdd[7] = -A[idx];
        dXdd[8] = -A[9 + idx];
        for (i = 0; i < 9; i++) drhs[i] = D[9 * i + idx] + D[9 * i + 7] * dXdd[7] + D[9 * i + 8] * dXdd[8];
    }
}

b7_status b7_gait_point(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                        int corner_rates, double out[B7_GAIT_NV], double *jac, char *reason, size_t reason_len)
{
    gait_base b;
    int i, j, k, u;
    b7_status st = gait_base_eval(m, p, dp, ddp, &b, reason, reason_len);
    if (st != B7_OK) return st;
    memcpy(out, b.X, sizeof b.X);
    memcpy(out + 9, b.Xd, sizeof b.Xd);
    memcpy(out + 18, b.Xdd, sizeof b.Xdd);
    memcpy(out + 27, b.sol, sizeof b.sol);
    for (k = 0; k < 2; k++) {
        out[36 + 2 * k] = b.ch[k][0];
        out[37 + 2 * k] = b.ch[k][1];
        for (i = 0; i < 2; i++) {
            double s = 0;
            for (j = 0; j < 9; j++) s += b.Ah[k][9 * i + j] * b.Xd[j];
            out[40 + 2 * k + i] = s;
        }
    }
    if (!jac) return B7_OK;
    memset(jac, 0, (size_t)NV * NI * sizeof jac[0]);
    for (u = 0; u < NI; u++) {
        const int kind = u / 6;
        double dX[B7_NX], dXd[B7_NX], dXdd[B7_NX], drhs[9], dsol[9], dAh[2][18];
        gait_dir(m, &b, u, corner_rates, dX, dXd, dXdd, drhs, dAh);
        lu9_solve(b.K, b.perm, drhs, dsol);
        for (i = 0; i < 9; i++) {
            jac[NI * i + u] = dX[i];
            jac[NI * (9 + i) + u] = dXd[i];
            jac[NI * (18 + i) + u] = dXdd[i];
            jac[NI * (27 + i) + u] = dsol[i];
        }
        for (k = 0; k < 2; k++) {
            for (i = 0; i < 2; i++) {
                double s = 0;
                for (j = 0; j < 9; j++) s += b.Ah[k][9 * i + j] * dX[j];
                jac[NI * (36 + 2 * k + i) + u] = s;
            }
            if (!corner_rates || kind == 2) continue;
            for (i = 0; i < 2; i++) {
                double s = 0;
                for (j = 0; j < 9; j++) s += (kind == 0 ? dAh[k][9 * i + j] * b.Xd[j] : 0) + b.Ah[k][9 * i + j] * dXd[j];
                jac[NI * (40 + 2 * k + i) + u] = s;
            }
        }
    }
    return B7_OK;
}

/*
 * g = w^T J at a point (corner velocities excluded), without J: the solution's part w_sol . dsol is
 * y . drhs with K^T y = w_sol (one transposed solve instead of one solve per direction). b: the
 * point's shared terms (for the caller), y: the adjoint.
 */
static b7_status gait_grad(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                           const double *w, double g[NI], gait_base *b, double y[9], char *reason, size_t reason_len)
{
    int i, j, k, u;
    b7_status st = gait_base_eval(m, p, dp, ddp, b, reason, reason_len);
    if (st != B7_OK) return st;
    lu9_solve_transposed(b->K, b->perm, w + 27, y);
    for (u = 0; u < NI; u++) {
        double dX[B7_NX], dXd[B7_NX], dXdd[B7_NX], drhs[9], s = 0;
        gait_dir(m, b, u, 0, dX, dXd, dXdd, drhs, NULL);
        for (i = 0; i < 9; i++) s += w[i] * dX[i] + w[9 + i] * dXd[i] + w[18 + i] * dXdd[i] + y[i] * drhs[i];
        for (k = 0; k < 2; k++)
            for (i = 0; i < 2; i++) {
                double c = 0;
                for (j = 0; j < 9; j++) c += b->Ah[k][9 * i + j] * dX[j];
                s += w[36 + 2 * k + i] * c;
            }
        g[u] = s;
    }
    return B7_OK;
}

/*
 * b7_gait_points: b7_gait_point at n points (P, dP, ddP: n x 6 row-major; out n x B7_GAIT_NV; jac
 * n x B7_GAIT_NV x 18 or NULL), in one call: the optimiser evaluates ~50 points per iterate, and one
 * foreign call per point cost as much as the arithmetic. corner_rates: 0 none, 1 every point, 2 the
 * last point only (the touchdown rows need the swing corners' velocity derivatives there alone).
 * On an error the point's index is in the reason.
 */
b7_status b7_gait_points(const b7_model *m, int n, const double *P, const double *dP, const double *ddP,
                         int corner_rates, double *out, double *jac, char *reason, size_t reason_len)
{
    int i;
    for (i = 0; i < n; i++) {
        const int cr = corner_rates == 1 || (corner_rates == 2 && i == n - 1);
        b7_status st = b7_gait_point(m, P + 6 * i, dP + 6 * i, ddP + 6 * i, cr, out + (size_t)NV * i,
                                     jac ? jac + (size_t)NV * NI * i : NULL, reason, reason_len);
        if (st != B7_OK) return st;
    }
    return B7_OK;
}

/*
 * b7_gait_hessian: at each of n points the Hessian (18 x 18, symmetric, row-major) of the point's
 * Lagrangian l(u) = nu . V(u) in u = (p, p', p''), nu (n x B7_GAIT_NV) the weights of its values (the
 * optimiser's constraint multipliers times the rows' coefficients, plus the cost's gradient), with the
 * corner velocities excluded (as corner_rates 0). The structure of V does most of the work:
 *   - V is linear in p'' with a slope that depends on p alone: the (p'', p'') and (p'', p') blocks are
 *     zero;
 *   - V is exactly quadratic in p' at fixed (p, p'') (X' is linear in p', the drift A_cL' X' and H are
 *     quadratic in X', Gamma and F linear in D X'' + H): the (p', p') block is the second difference
 *     with unit steps, exact to round-off, of its quadratic part y . H(X') - wt_hip . A_cL' X'
 *     (y: K^T y = nu's weights of (Gamma, F), the adjoint of the point's square system; wt = nu's
 *     weights of X'' + D^T y: X''s hip rows hold the drift), at the point's fixed trigonometry;
 *   - the columns of p are forward differences (step h) of g = nu^T J, J the exact Jacobian of
 *     b7_gait_point (g computed through the adjoint, without J): they give the (p, p), (p', p) and
 *     (p'', p) blocks; (p, p) is symmetrised.
 */
static double gait_quadratic_part(const b7_model *m, const gait_base *b, const double y[9], const double wt[2],
                                  const double dXd_ang[7])
{
    double Xd[B7_NX] = {0}, H[9], ad[3], s = 0;
    int i;
    for (i = 0; i < 7; i++) Xd[i] = b->Xd[i] + dXd_ang[i];
    b7_terms_from_trig(m, &b->t0, Xd, NULL, H, NULL);
    b7_contact_rows_trig(m, &b->t0, b->X, Xd, B7_LEFT, B7_FLAT, NULL, ad, NULL);
    for (i = 0; i < 9; i++) s += y[i] * H[i];
    return s - wt[0] * ad[0] - wt[1] * ad[1];
}

b7_status b7_gait_hessian(const b7_model *m, int n, const double *P, const double *dP, const double *ddP,
                          const double *nu, double h, double *H, char *reason, size_t reason_len)
{
    double g0[NI], g1[NI], col[6][NI], Hvv[6][6], lp[6], lm[6], y[9], y1[9], wt[2];
    gait_base b, b1;
    int i, k, a, c;
    for (i = 0; i < n; i++) {
        const double *w = nu + (size_t)NV * i, *pi = P + 6 * i, *dpi = dP + 6 * i, *ddpi = ddP + 6 * i;
        double *Hi = H + (size_t)NI * NI * i;
        double p[6], dv[7], l0;
        b7_status st = gait_grad(m, pi, dpi, ddpi, w, g0, &b, y, reason, reason_len);
        if (st != B7_OK) return st;
        for (k = 0; k < 6; k++) {
            memcpy(p, pi, sizeof p);
            p[k] += h;
            st = gait_grad(m, p, dpi, ddpi, w, g1, &b1, y1, reason, reason_len);
            if (st != B7_OK) return st;
            for (a = 0; a < NI; a++) col[k][a] = (g1[a] - g0[a]) / h;
        }
        /* (p', p'): the quadratic part's second differences with unit steps (exact) */
        for (a = 0; a < 2; a++) {
            double s = w[18 + 7 + a];
            for (k = 0; k < 9; k++) s += b.D[9 * k + 7 + a] * y[k];
            wt[a] = s;
        }
        memset(dv, 0, sizeof dv);
        l0 = gait_quadratic_part(m, &b, y, wt, dv);
        for (a = 0; a < 6; a++) {
            dv[a + 1] = 1;
            lp[a] = gait_quadratic_part(m, &b, y, wt, dv);
            dv[a + 1] = -1;
            lm[a] = gait_quadratic_part(m, &b, y, wt, dv);
            dv[a + 1] = 0;
            Hvv[a][a] = lp[a] - 2 * l0 + lm[a];
        }
        for (a = 0; a < 6; a++)
            for (c = a + 1; c < 6; c++) {
                dv[a + 1] = dv[c + 1] = 1;
                Hvv[a][c] = Hvv[c][a] = gait_quadratic_part(m, &b, y, wt, dv) - lp[a] - lp[c] + l0;
                dv[a + 1] = dv[c + 1] = 0;
            }
        memset(Hi, 0, (size_t)NI * NI * sizeof Hi[0]);
        for (a = 0; a < 6; a++) {
            for (c = 0; c < 6; c++) {
                Hi[NI * a + c] = 0.5 * (col[c][a] + col[a][c]);          /* (p, p) */
                Hi[NI * (6 + a) + 6 + c] = Hvv[a][c];                    /* (p', p') */
            }
            for (c = 6; c < NI; c++) Hi[NI * c + a] = Hi[NI * a + c] = col[a][c];   /* (p' | p'', p) */
        }
    }
    return B7_OK;
}

/* ---- the touchdown rows ----------------------------------------------------------------------- */

#define TD_MAX 12       /* 9 velocities + at most 3 impulses */

/* LU with partial pivoting of an n x n matrix (row-major, n <= TD_MAX, in place). 0 if singular. */
static int lu_n(double *K, int n, int *perm)
{
    int i, j, k;
    for (i = 0; i < n; i++) perm[i] = i;
    for (k = 0; k < n; k++) {
        int piv = k;
        double best = fabs(K[n * k + k]);
        for (i = k + 1; i < n; i++)
            if (fabs(K[n * i + k]) > best) { best = fabs(K[n * i + k]); piv = i; }
        if (!(best > 1e-300)) return 0;
        if (piv != k) {
            for (j = 0; j < n; j++) { double t = K[n * k + j]; K[n * k + j] = K[n * piv + j]; K[n * piv + j] = t; }
            { int t = perm[k]; perm[k] = perm[piv]; perm[piv] = t; }
        }
        for (i = k + 1; i < n; i++) {
            const double f = K[n * i + k] / K[n * k + k];
            K[n * i + k] = f;
            for (j = k + 1; j < n; j++) K[n * i + j] -= f * K[n * k + j];
        }
    }
    return 1;
}

static void lu_n_solve(const double *LU, int n, const int *perm, const double *b, double *x)
{
    int i, j;
    double y[TD_MAX];
    for (i = 0; i < n; i++) {
        double s = b[perm[i]];
        for (j = 0; j < i; j++) s -= LU[n * i + j] * y[j];
        y[i] = s;
    }
    for (i = n - 1; i >= 0; i--) {
        double s = y[i];
        for (j = i + 1; j < n; j++) s -= LU[n * i + j] * x[j];
        x[i] = s / LU[n * i + i];
    }
}

/* The terms of the impacts at the pre-impact configuration X: D and the contact rows (right flat,
 * right heel, right toe, left heel, left toe) with their derivatives along q1..q6 (the trigonometry
 * once, two-point stencils along each angle's line: exact, as in b7_gait_point). */
typedef struct {
    double D[81], dD[6][81];
    double A[5][27], dA[5][6][27];
    double c_flat[3];
} td_terms;

static const int td_foot[5] = {B7_RIGHT, B7_RIGHT, B7_RIGHT, B7_LEFT, B7_LEFT};
static const b7_contact td_kind[5] = {B7_FLAT, B7_HEEL, B7_TOE, B7_HEEL, B7_TOE};

static void td_terms_eval(const b7_model *m, const double X[B7_NX], td_terms *t)
{
    static const double zero[B7_NX] = {0};
    b7_trig t0, tp, tm;
    double H[9], Q[9], ad[3], c[3], Dp[81], Dm[81], Ap[27], Am[27], Xp[B7_NX], Xm[B7_NX];
    const double h = LINE_H, inv = 1 / (2 * LINE_H);
    int j, k, i;
    b7_trig_eval(m, X, &t0);
    b7_terms_from_trig(m, &t0, zero, t->D, H, Q);
    memset(t->A, 0, sizeof t->A);
    memset(t->dA, 0, sizeof t->dA);
    for (k = 0; k < 5; k++) b7_contact_rows_trig(m, &t0, X, zero, td_foot[k], td_kind[k], t->A[k], ad, k == 0 ? t->c_flat : c);
    for (j = 0; j < 6; j++) {
        memcpy(Xp, X, sizeof Xp);
        memcpy(Xm, X, sizeof Xm);
        Xp[j + 1] += h;
        Xm[j + 1] -= h;
        trig_line(m, &t0, j + 1, h, &tp);
        trig_line(m, &t0, j + 1, -h, &tm);
        b7_terms_from_trig(m, &tp, zero, Dp, NULL, NULL);
        b7_terms_from_trig(m, &tm, zero, Dm, NULL, NULL);
        for (i = 0; i < 81; i++) t->dD[j][i] = (Dp[i] - Dm[i]) * inv;
        for (k = 0; k < 5; k++) {
            const int nr = td_kind[k] == B7_FLAT ? 3 : 2;
            memset(Ap, 0, sizeof Ap);
            memset(Am, 0, sizeof Am);
            b7_contact_rows_trig(m, &tp, Xp, zero, td_foot[k], td_kind[k], Ap, ad, c);
            b7_contact_rows_trig(m, &tm, Xm, zero, td_foot[k], td_kind[k], Am, ad, c);
            for (i = 0; i < 9 * nr; i++) t->dA[k][j][i] = (Ap[i] - Am[i]) * inv;
        }
    }
}

/*
 * The plastic impact onto contact k of td_terms (the other foot released): [D, -A^T; A, 0] [Xp; lam] =
 * [D Xm; 0] (b7_impact's system), and the derivatives of (Xp, lam) along q1..q6 (dq: (9 + r) x 6) and
 * with respect to Xm (dm: (9 + r) x 9), from the same matrix with the exact dD and dA:
 *     K d(Xp, lam) = (-dD (Xp - Xm) + dA^T lam, -dA Xp)   and   K d(Xp, lam)/dXm = (D, 0).
 */
static int td_impact(const td_terms *t, int k, const double Xm[B7_NX], double *sol, double *dq, double *dm)
{
    const int r = td_kind[k] == B7_FLAT ? 3 : 2, n = 9 + r;
    double K[TD_MAX * TD_MAX], rhs[TD_MAX], col[TD_MAX], x[TD_MAX];
    int perm[TD_MAX], i, j, a;
    memset(K, 0, sizeof K);
    for (i = 0; i < 9; i++) {
        for (j = 0; j < 9; j++) K[n * i + j] = t->D[9 * i + j];
        for (a = 0; a < r; a++) K[n * i + 9 + a] = -t->A[k][9 * a + i];
    }
    for (a = 0; a < r; a++)
        for (j = 0; j < 9; j++) K[n * (9 + a) + j] = t->A[k][9 * a + j];
    if (!lu_n(K, n, perm)) return 0;
    for (i = 0; i < 9; i++) {
        double s = 0;
        for (j = 0; j < 9; j++) s += t->D[9 * i + j] * Xm[j];
        rhs[i] = s;
    }
    for (a = 0; a < r; a++) rhs[9 + a] = 0;
    lu_n_solve(K, n, perm, rhs, sol);
    for (j = 0; j < 6; j++) {
        const double *dD = t->dD[j], *dA = t->dA[k][j];
        for (i = 0; i < 9; i++) {
            double s = 0;
            for (a = 0; a < 9; a++) s -= dD[9 * i + a] * (sol[a] - Xm[a]);
            for (a = 0; a < r; a++) s += dA[9 * a + i] * sol[9 + a];
            col[i] = s;
        }
        for (a = 0; a < r; a++) {
            double s = 0;
            for (i = 0; i < 9; i++) s -= dA[9 * a + i] * sol[i];
            col[9 + a] = s;
        }
        lu_n_solve(K, n, perm, col, x);
        for (i = 0; i < n; i++) dq[6 * i + j] = x[i];
    }
    for (j = 0; j < 9; j++) {
        for (i = 0; i < 9; i++) col[i] = t->D[9 * i + j];
        for (a = 0; a < r; a++) col[9 + a] = 0;
        lu_n_solve(K, n, perm, col, x);
        for (i = 0; i < n; i++) dm[9 * i + j] = x[i];
    }
    return 1;
}

/*
 * b7_gait_touchdown: the touchdown rows of a gait at its end point (p, p', p'': the stance-flat
 * mode's q1..q6, their rates and accelerations just before the right foot lands), unscaled, and
 * their Jacobian (18 x 18, row-major, may be NULL) with respect to (p, p', p''):
 *   0-3  the right heel's and toe's -vz, -vz, vx, vx (landing velocity, scuff);
 *   4-5  the heel and toe shares of the impulse of the impact onto the right foot flat, the left
 *        released ((Pz - toe), toe = (My - hp Px + lp Pz)/Lp);
 *   6-7  the left heel's and toe's z velocity after that impact (lift-off);
 *   8-9  the normal impulse of the impact onto the right heel alone, the right toe alone (landing
 *        order);
 *   10-11 the right ankle's x and z - hp;
 *   12-17 the post-impact rates relabelled (legs swapped) on q1..q6.
 * The derivatives are exact: the end point's Jacobian (b7_gait_point) chained through the impacts'
 * differentiated KKT systems (td_impact).
 */
b7_status b7_gait_touchdown(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                            double rows[18], double *jac, char *reason, size_t reason_len)
{
    static const int swap6[6] = {4, 3, 2, 1, 0, 6};     /* relabelled q1..q6 <- X indices */
    double V[NV], J[NV * NI], dXp_u[9][NI], sol[TD_MAX], dq[TD_MAX * 6], dm[TD_MAX * 9];
    td_terms t;
    const b7_params *pp = &m->p;
    const double toe_row[3] = {-pp->hp / pp->Lp, pp->lp / pp->Lp, 1.0 / pp->Lp};
    const double *X = V, *Xd = V + 9;
    double lam[3], dlam_u[3][NI];
    int i, j, u, k, c;
    b7_status st = b7_gait_point(m, p, dp, ddp, 1, V, J, reason, reason_len);
    if (st != B7_OK) return st;
    td_terms_eval(m, X, &t);
    /* landing velocity, scuff */
    rows[0] = -V[41]; rows[1] = -V[43]; rows[2] = V[40]; rows[3] = V[42];
    if (jac)
        for (u = 0; u < NI; u++) {
            jac[NI * 0 + u] = -J[NI * 41 + u];
            jac[NI * 1 + u] = -J[NI * 43 + u];
            jac[NI * 2 + u] = J[NI * 40 + u];
            jac[NI * 3 + u] = J[NI * 42 + u];
        }
    /* the impact onto the right foot flat */
    if (!td_impact(&t, 0, Xd, sol, dq, dm)) {
        b7_reason(reason, reason_len, "gait touchdown: the impact system of the right foot flat is singular");
        return B7_ERR_SINGULAR;
    }
    for (i = 0; i < 3; i++) lam[i] = sol[9 + i];
    for (i = 0; i < 12; i++)
        for (u = 0; u < NI; u++) {
            double s = 0;
            for (j = 0; j < 6; j++) s += dq[6 * i + j] * J[NI * (j + 1) + u];
            for (j = 0; j < 9; j++) s += dm[9 * i + j] * J[NI * (9 + j) + u];
            if (i < 9) dXp_u[i][u] = s; else dlam_u[i - 9][u] = s;
        }
    {
        const double toe = toe_row[0] * lam[0] + toe_row[1] * lam[1] + toe_row[2] * lam[2];
        rows[4] = lam[1] - toe;
        rows[5] = toe;
        if (jac)
            for (u = 0; u < NI; u++) {
                const double dt = toe_row[0] * dlam_u[0][u] + toe_row[1] * dlam_u[1][u] + toe_row[2] * dlam_u[2][u];
                jac[NI * 4 + u] = dlam_u[1][u] - dt;
                jac[NI * 5 + u] = dt;
            }
    }
    /* lift-off: the left heel's and toe's z velocity after the impact, A(X) Xp */
    for (c = 0; c < 2; c++) {
        const double *A1 = t.A[3 + c] + 9;
        double v = 0;
        for (i = 0; i < 9; i++) v += A1[i] * sol[i];
        rows[6 + c] = v;
        if (jac)
            for (u = 0; u < NI; u++) {
                double s = 0;
                for (i = 0; i < 9; i++) s += A1[i] * dXp_u[i][u];
                for (j = 0; j < 6; j++) {
                    const double *dA1 = t.dA[3 + c][j] + 9;
                    double a = 0;
                    for (i = 0; i < 9; i++) a += dA1[i] * sol[i];
                    s += a * J[NI * (j + 1) + u];
                }
                jac[NI * (6 + c) + u] = s;
            }
    }
    /* relabelled post-impact rates */
    for (k = 0; k < 6; k++) {
        rows[12 + k] = sol[swap6[k]];
        if (jac) for (u = 0; u < NI; u++) jac[NI * (12 + k) + u] = dXp_u[swap6[k]][u];
    }
    /* landing order: the right heel alone, the right toe alone (normal impulse: the z row's) */
    for (c = 0; c < 2; c++) {
        double s1[TD_MAX], dq1[TD_MAX * 6], dm1[TD_MAX * 9];
        if (!td_impact(&t, 1 + c, Xd, s1, dq1, dm1)) {
            b7_reason(reason, reason_len, "gait touchdown: the impact system of the right %s is singular",
                      c == 0 ? "heel" : "toe");
            return B7_ERR_SINGULAR;
        }
        rows[8 + c] = s1[10];
        if (jac)
            for (u = 0; u < NI; u++) {
                double s = 0;
                for (j = 0; j < 6; j++) s += dq1[6 * 10 + j] * J[NI * (j + 1) + u];
                for (j = 0; j < 9; j++) s += dm1[9 * 10 + j] * J[NI * (9 + j) + u];
                jac[NI * (8 + c) + u] = s;
            }
    }
    /* the right ankle */
    rows[10] = t.c_flat[0];
    rows[11] = t.c_flat[1] - pp->hp;
    if (jac)
        for (k = 0; k < 2; k++)
            for (u = 0; u < NI; u++) {
                double s = 0;
                for (i = 0; i < 9; i++) s += t.A[0][9 * k + i] * J[NI * i + u];
                jac[NI * (10 + k) + u] = s;
            }
    return B7_OK;
}

/*
 * b7_gait_touchdown_hessian: the Hessian (18 x 18, symmetric, row-major) in (p, p', p'') of w . rows
 * (b7_gait_touchdown's rows, w their weights). Every row is linear in the pre-impact rates at a fixed
 * configuration (corner velocities A X', the impact X'+ = X' + D^-1 A^T lam with lam linear in X', the
 * lift-off rows A X'+) and X' is linear in p' at fixed p, and no row depends on p'': the (p', p'),
 * (p'', .) blocks are zero; the p columns are forward differences (step h) of w^T J, (p, p)
 * symmetrised.
 */
b7_status b7_gait_touchdown_hessian(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                                    const double w[18], double h, double *H, char *reason, size_t reason_len)
{
    double rows[18], J0[18 * NI], J1[18 * NI], g0[NI], col[6][NI], q[6];
    int a, b, k, r;
    b7_status st = b7_gait_touchdown(m, p, dp, ddp, rows, J0, reason, reason_len);
    if (st != B7_OK) return st;
    for (a = 0; a < NI; a++) {
        double s = 0;
        for (r = 0; r < 18; r++) s += w[r] * J0[NI * r + a];
        g0[a] = s;
    }
    for (k = 0; k < 6; k++) {
        memcpy(q, p, sizeof q);
        q[k] += h;
        st = b7_gait_touchdown(m, q, dp, ddp, rows, J1, reason, reason_len);
        if (st != B7_OK) return st;
        for (a = 0; a < NI; a++) {
            double s = 0;
            for (r = 0; r < 18; r++) s += w[r] * J1[NI * r + a];
            col[k][a] = (s - g0[a]) / h;
        }
    }
    memset(H, 0, (size_t)NI * NI * sizeof H[0]);
    for (a = 0; a < 6; a++) {
        for (b = 0; b < 6; b++) H[NI * a + b] = 0.5 * (col[a][b] + col[b][a]);
        for (b = 6; b < NI; b++) H[NI * b + a] = H[NI * a + b] = col[a][b];
    }
    return B7_OK;
}
