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

b7_status b7_gait_point(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                        int corner_rates, double out[B7_GAIT_NV], double *jac, char *reason, size_t reason_len)
{
    double X[B7_NX] = {0}, Xd[B7_NX] = {0}, Xdd[B7_NX] = {0};
    double A[27], adot[3], c[3], D[81], H[9], Q[9], K[81], rhs[9], sol[9];
    double Ah[2][18], ch[2][3];
    int perm[9], i, j, k, u;
    static const b7_contact corner_kind[2] = {B7_HEEL, B7_TOE};
    for (i = 0; i < 6; i++)
        if (!isfinite(p[i]) || !isfinite(dp[i]) || !isfinite(ddp[i])) {
            b7_reason(reason, reason_len, "gait point: q%d, its rate or acceleration is not finite "
                      "(%s, %s, %s)", i + 1, shortest_num(p[i]).s, shortest_num(dp[i]).s, shortest_num(ddp[i]).s);
            return B7_ERR_INPUT;
        }
    for (i = 0; i < 6; i++) { X[i + 1] = p[i]; Xd[i + 1] = dp[i]; Xdd[i + 1] = ddp[i]; }
    /* c: the ankle with the hip at 0; hip = (0, hp) - c */
    b7_contact_rows(m, B7_LEFT, B7_FLAT, X, Xd, A, adot, c);
    X[7] = -c[0];
    X[8] = m->p.hp - c[1];
    hip_from_rows(A, Xd, NULL);
    /* A_cL' X' holds only the angle rates (the hip rates enter no row's drift): adot above is exact */
    hip_from_rows(A, Xdd, adot);
    b7_dynamics_terms(m, X, Xd, D, H, Q);
    for (i = 0; i < 9; i++) {
        for (j = 0; j < 6; j++) K[9 * i + j] = m->B[6 * i + j];
        for (j = 0; j < 3; j++) K[9 * i + 6 + j] = A[9 * j + i];
    }
    if (!lu9(K, perm)) {
        b7_reason(reason, reason_len, "gait point: the stance-flat system [B | A_cL^T] is singular");
        return B7_ERR_SINGULAR;
    }
    matvec9(D, Xdd, rhs);
    for (i = 0; i < 9; i++) rhs[i] += H[i] + Q[i];
    lu9_solve(K, perm, rhs, sol);
    memcpy(out, X, sizeof X);
    memcpy(out + 9, Xd, sizeof Xd);
    memcpy(out + 18, Xdd, sizeof Xdd);
    memcpy(out + 27, sol, sizeof sol);
    for (k = 0; k < 2; k++) {
        b7_contact_rows(m, B7_RIGHT, corner_kind[k], X, Xd, Ah[k], NULL, ch[k]);
        out[36 + 2 * k] = ch[k][0];
        out[37 + 2 * k] = ch[k][1];
        for (i = 0; i < 2; i++) {
            double s = 0;
            for (j = 0; j < 9; j++) s += Ah[k][9 * i + j] * Xd[j];
            out[40 + 2 * k + i] = s;
        }
    }
    if (!jac) return B7_OK;
    memset(jac, 0, (size_t)NV * NI * sizeof jac[0]);
    for (u = 0; u < NI; u++) {
        const int kind = u / 6, idx = u % 6 + 1;      /* 0: p, 1: p', 2: p'' */
        double dX[B7_NX] = {0}, dXd[B7_NX] = {0}, dXdd[B7_NX] = {0}, dA[27] = {0}, dadot[3] = {0};
        double dD[81], dH[9], dQ[9], drhs[9], dsol[9], t9[9];
        b7_status st;
        if (kind == 0) {
            dX[idx] = 1;
            dX[7] = -A[idx];
            dX[8] = -A[9 + idx];
            b7_contact_rows_dir(m, B7_LEFT, B7_FLAT, X, Xd, dX, NULL, dA, dadot, NULL);
            /* Xd_hip = -A_ang Xd_ang: moves with A */
            for (i = 0; i < 2; i++) {
                double s = 0;
                for (j = 0; j < 7; j++) s += dA[9 * i + j] * Xd[j];
                dXd[7 + i] = -s;
            }
            for (i = 0; i < 2; i++) {
                double s = dadot[i];
                for (j = 0; j < 7; j++) s += dA[9 * i + j] * Xdd[j];
                dXdd[7 + i] = -s;
            }
        } else if (kind == 1) {
            dXd[idx] = 1;
            dXd[7] = -A[idx];
            dXd[8] = -A[9 + idx];
            b7_contact_rows_dir(m, B7_LEFT, B7_FLAT, X, Xd, dX, dXd, NULL, dadot, NULL);
            dXdd[7] = -dadot[0];
            dXdd[8] = -dadot[1];
        } else {
            dXdd[idx] = 1;
            dXdd[7] = -A[idx];
            dXdd[8] = -A[9 + idx];
        }
        matvec9(D, dXdd, drhs);
        if (kind < 2) {
            /* Along a line that moves X alone or X' alone every term is of degree <= 2 (the header of
             * biped7_derivatives.c), where 2 stencil points are exact: a direction of p moves both, so
             * its derivative is the sum of the two lines' (the directional derivative is linear). */
            static const double zero[B7_NX] = {0};
            st = b7_dynamics_terms_dir(m, X, Xd, dX, kind == 0 ? zero : dXd, 2, dD, dH, dQ, reason, reason_len);
            if (st != B7_OK) return st;
            if (kind == 0) {
                double dD2[81], dH2[9], dQ2[9];
                st = b7_dynamics_terms_dir(m, X, Xd, zero, dXd, 2, dD2, dH2, dQ2, reason, reason_len);
                if (st != B7_OK) return st;
                for (i = 0; i < 81; i++) dD[i] += dD2[i];
                for (i = 0; i < 9; i++) { dH[i] += dH2[i]; dQ[i] += dQ2[i]; }
            }
            matvec9(dD, Xdd, t9);
            for (i = 0; i < 9; i++) drhs[i] += t9[i] + dH[i] + dQ[i];
            /* - dA^T F */
            for (i = 0; i < 9; i++)
                for (j = 0; j < 3; j++) drhs[i] -= dA[9 * j + i] * sol[6 + j];
        }
        lu9_solve(K, perm, drhs, dsol);
        for (i = 0; i < 9; i++) {
            jac[NI * i + u] = dX[i];
            jac[NI * (9 + i) + u] = dXd[i];
            jac[NI * (18 + i) + u] = dXdd[i];
            jac[NI * (27 + i) + u] = dsol[i];
        }
        for (k = 0; k < 2; k++) {
            double dAh[18] = {0};
            for (i = 0; i < 2; i++) {
                double s = 0;
                for (j = 0; j < 9; j++) s += Ah[k][9 * i + j] * dX[j];
                jac[NI * (36 + 2 * k + i) + u] = s;
            }
            if (!corner_rates || kind == 2) continue;
            if (kind == 0) b7_contact_rows_dir(m, B7_RIGHT, corner_kind[k], X, Xd, dX, NULL, dAh, NULL, NULL);
            for (i = 0; i < 2; i++) {
                double s = 0;
                for (j = 0; j < 9; j++) s += dAh[9 * i + j] * Xd[j] + Ah[k][9 * i + j] * dXd[j];
                jac[NI * (40 + 2 * k + i) + u] = s;
            }
        }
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
 *     of l with unit steps, exact to round-off (27 evaluations of the values, no Jacobian);
 *   - the columns of p are forward differences (step h) of nu^T J, J the exact Jacobian of
 *     b7_gait_point: they give the (p, p), (p', p) and (p'', p) blocks; (p, p) is symmetrised.
 */
static double dot_nv(const double *w, const double *v)
{
    double s = 0;
    int k;
    for (k = 0; k < 36; k++) s += w[k] * v[k];        /* X, X', X'', Gamma, F */
    for (k = 36; k < 40; k++) s += w[k] * v[k];       /* corner positions (velocities excluded) */
    return s;
}

b7_status b7_gait_hessian(const b7_model *m, int n, const double *P, const double *dP, const double *ddP,
                          const double *nu, double h, double *H, char *reason, size_t reason_len)
{
    double v[NV], J[NV * NI], g0[NI], col[6][NI], Hvv[6][6], lp[6], lm[6];
    int i, k, a, b;
    for (i = 0; i < n; i++) {
        const double *w = nu + (size_t)NV * i, *pi = P + 6 * i, *dpi = dP + 6 * i, *ddpi = ddP + 6 * i;
        double *Hi = H + (size_t)NI * NI * i;
        double p[6], dp[6], l0;
        b7_status st = b7_gait_point(m, pi, dpi, ddpi, 0, v, J, reason, reason_len);
        if (st != B7_OK) return st;
        l0 = dot_nv(w, v);
        for (a = 0; a < NI; a++) {
            double s = 0;
            for (k = 0; k < 40; k++) s += w[k] * J[NI * k + a];
            g0[a] = s;
        }
        for (k = 0; k < 6; k++) {
            memcpy(p, pi, sizeof p);
            p[k] += h;
            st = b7_gait_point(m, p, dpi, ddpi, 0, v, J, reason, reason_len);
            if (st != B7_OK) return st;
            for (a = 0; a < NI; a++) {
                double s = 0;
                int r;
                for (r = 0; r < 40; r++) s += w[r] * J[NI * r + a];
                col[k][a] = (s - g0[a]) / h;
            }
        }
        /* (p', p'): l is a quadratic in p' -> second differences with unit steps are exact */
        for (a = 0; a < 6; a++) {
            memcpy(dp, dpi, sizeof dp);
            dp[a] += 1;
            st = b7_gait_point(m, pi, dp, ddpi, 0, v, NULL, reason, reason_len);
            if (st != B7_OK) return st;
            lp[a] = dot_nv(w, v);
            dp[a] -= 2;
            st = b7_gait_point(m, pi, dp, ddpi, 0, v, NULL, reason, reason_len);
            if (st != B7_OK) return st;
            lm[a] = dot_nv(w, v);
            Hvv[a][a] = lp[a] - 2 * l0 + lm[a];
        }
        for (a = 0; a < 6; a++)
            for (b = a + 1; b < 6; b++) {
                memcpy(dp, dpi, sizeof dp);
                dp[a] += 1;
                dp[b] += 1;
                st = b7_gait_point(m, pi, dp, ddpi, 0, v, NULL, reason, reason_len);
                if (st != B7_OK) return st;
                Hvv[a][b] = Hvv[b][a] = dot_nv(w, v) - lp[a] - lp[b] + l0;
            }
        memset(Hi, 0, (size_t)NI * NI * sizeof Hi[0]);
        for (a = 0; a < 6; a++) {
            for (b = 0; b < 6; b++) {
                Hi[NI * a + b] = 0.5 * (col[b][a] + col[a][b]);          /* (p, p) */
                Hi[NI * (6 + a) + 6 + b] = Hvv[a][b];                    /* (p', p') */
            }
            for (b = 6; b < NI; b++) Hi[NI * b + a] = Hi[NI * a + b] = col[a][b];   /* (p' | p'', p) */
        }
    }
    return B7_OK;
}

/*
 * b7_gait_touchdown_terms: what the touchdown rows (impact, lift-off, landing order) need at the
 * pre-impact configuration X, in one call: D(X) (81) and its exact derivatives along q1..q6 (6 x 81;
 * a line that moves X alone: 2 stencil points are exact), and the rows A (3 x 9, zero-padded) of the
 * contacts (right flat, right heel, right toe, left heel, left toe) with their derivatives along
 * q1..q6 (5 x 6 x 27).
 */
void b7_gait_touchdown_terms(const b7_model *m, const double X[B7_NX], double *D, double *dD, double *A,
                             double *dA)
{
    static const double zero[B7_NX] = {0};
    static const int foot[5] = {B7_RIGHT, B7_RIGHT, B7_RIGHT, B7_LEFT, B7_LEFT};
    static const b7_contact kind[5] = {B7_FLAT, B7_HEEL, B7_TOE, B7_HEEL, B7_TOE};
    double H[9], Q[9], ad[3], c[3];
    int j, k;
    b7_dynamics_terms(m, X, zero, D, H, Q);
    memset(A, 0, 5 * 27 * sizeof A[0]);
    memset(dA, 0, 5 * 6 * 27 * sizeof dA[0]);
    for (k = 0; k < 5; k++) b7_contact_rows(m, foot[k], kind[k], X, zero, A + 27 * k, ad, c);
    for (j = 0; j < 6; j++) {
        double e[B7_NX] = {0};
        e[j + 1] = 1;
        b7_dynamics_terms_dir(m, X, zero, e, zero, 2, dD + 81 * j, NULL, NULL, NULL, 0);
        for (k = 0; k < 5; k++)
            b7_contact_rows_dir(m, foot[k], kind[k], X, zero, e, NULL, dA + 27 * (6 * k + j), NULL, NULL);
    }
}
