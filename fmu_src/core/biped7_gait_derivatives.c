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
            st = b7_dynamics_terms_dir(m, X, Xd, dX, dXd, 6, dD, dH, dQ, reason, reason_len);
            if (st != B7_OK) return st;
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
