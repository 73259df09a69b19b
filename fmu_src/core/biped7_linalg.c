/* Fixed-size dense linear algebra for the core: no allocation, no library. */
#include "biped7_internal.h"

#include <math.h>
#include <string.h>

/* Leaf blocks of the arrowhead: left leg {q0 q1 q2}, right leg {q3 q4 q5}, trunk {q6}; the base
 * {xH zH} (rows 7, 8) couples with everything. An arrowhead matrix whose dense rows come last has a
 * Cholesky factor with the same pattern (no fill-in), so only the leaf blocks and the two base rows
 * are computed. The solves, the hot loop of every constrained evaluation, are unrolled for this
 * pattern and multiply by the reciprocals of the diagonal, which the factorisation keeps in the
 * (otherwise unused) upper triangle: INV(i) = 1 / L_ii. */
#define INV(i) ((i) < 8 ? 9 * (i) + 8 : 7)   /* (i, 8) for i < 8, and (0, 7) for i = 8: above the diagonal */

/* One leaf block of n = 1 or 3 rows at o, and the two base rows' entries in its columns. */
#if defined(__GNUC__)
__attribute__((always_inline))   /* specialised at each call for its block size */
#endif
static inline int chol_leaf(const double D[81], double L[81], int o, int n)
{
    int r;
    const double l00 = D[10 * o] > 0 ? sqrt(D[10 * o]) : 0, i00 = 1 / l00;
    if (!(l00 > 0)) return 0;
    L[10 * o] = l00;
    L[INV(o)] = i00;
    if (n == 3) {
        const double l10 = D[9 * (o + 1) + o] * i00, l20 = D[9 * (o + 2) + o] * i00;
        const double d11 = D[10 * (o + 1)] - l10 * l10;
        double l11, i11, l21, d22, l22, i22;
        if (!(d11 > 0)) return 0;
        l11 = sqrt(d11);
        i11 = 1 / l11;
        l21 = (D[9 * (o + 2) + o + 1] - l20 * l10) * i11;
        d22 = D[10 * (o + 2)] - l20 * l20 - l21 * l21;
        if (!(d22 > 0)) return 0;
        l22 = sqrt(d22);
        i22 = 1 / l22;
        L[9 * (o + 1) + o] = l10; L[10 * (o + 1)] = l11;
        L[9 * (o + 2) + o] = l20; L[9 * (o + 2) + o + 1] = l21; L[10 * (o + 2)] = l22;
        L[INV(o + 1)] = i11;
        L[INV(o + 2)] = i22;
        for (r = 7; r < 9; r++) {
            const double a0 = D[9 * r + o] * i00;
            const double a1 = (D[9 * r + o + 1] - a0 * l10) * i11;
            const double a2 = (D[9 * r + o + 2] - a0 * l20 - a1 * l21) * i22;
            L[9 * r + o] = a0; L[9 * r + o + 1] = a1; L[9 * r + o + 2] = a2;
        }
    } else {
        for (r = 7; r < 9; r++) L[9 * r + o] = D[9 * r + o] * i00;
    }
    return 1;
}

int b7_chol9(const double D[81], double L[81])
{
    double s77, s78, s88;
    int k;
    /* only the pattern of D and the reciprocals are written, and only they are read: no memset */
    if (!chol_leaf(D, L, 0, 3) || !chol_leaf(D, L, 3, 3) || !chol_leaf(D, L, 6, 1)) return 0;
    /* the base block: Schur complement of the leaves, 2 x 2 */
    s77 = D[70]; s78 = D[79]; s88 = D[80];
    for (k = 0; k < 7; k++) {
        s77 -= L[63 + k] * L[63 + k];
        s78 -= L[72 + k] * L[63 + k];
        s88 -= L[72 + k] * L[72 + k];
    }
    if (!(s77 > 0)) return 0;
    L[70] = sqrt(s77);
    L[INV(7)] = 1 / L[70];
    L[79] = s78 * L[INV(7)];
    s88 -= L[79] * L[79];
    if (!(s88 > 0)) return 0;
    L[80] = sqrt(s88);
    L[INV(8)] = 1 / L[80];
    return 1;
}

/* forward substitution in a 3-row leaf block at o, accumulating into the base rows */
static inline void fwd3(const double L[81], double x[9], int o, double *s7, double *s8)
{
    const double x0 = x[o] * L[INV(o)];
    const double x1 = (x[o + 1] - L[9 * (o + 1) + o] * x0) * L[INV(o + 1)];
    const double x2 = (x[o + 2] - L[9 * (o + 2) + o] * x0 - L[9 * (o + 2) + o + 1] * x1) * L[INV(o + 2)];
    x[o] = x0; x[o + 1] = x1; x[o + 2] = x2;
    *s7 -= L[63 + o] * x0 + L[64 + o] * x1 + L[65 + o] * x2;
    *s8 -= L[72 + o] * x0 + L[73 + o] * x1 + L[74 + o] * x2;
}

void b7_chol9_solve_L(const double L[81], double x[9])
{
    double s7 = x[7], s8 = x[8];
    /* a block with a zero right-hand side stays zero (a contact row touches one leg only) */
    if (x[0] != 0 || x[1] != 0 || x[2] != 0) fwd3(L, x, 0, &s7, &s8);
    if (x[3] != 0 || x[4] != 0 || x[5] != 0) fwd3(L, x, 3, &s7, &s8);
    if (x[6] != 0) {
        x[6] *= L[INV(6)];
        s7 -= L[69] * x[6];
        s8 -= L[78] * x[6];
    }
    x[7] = s7 * L[INV(7)];
    x[8] = (s8 - L[79] * x[7]) * L[INV(8)];
}

/* back substitution in a 3-row leaf block at o, the base rows x7, x8 known */
static inline void back3(const double L[81], double x[9], int o)
{
    const double x2 = (x[o + 2] - L[65 + o] * x[7] - L[74 + o] * x[8]) * L[INV(o + 2)];
    const double x1 = (x[o + 1] - L[64 + o] * x[7] - L[73 + o] * x[8] - L[9 * (o + 2) + o + 1] * x2) * L[INV(o + 1)];
    const double x0 = (x[o] - L[63 + o] * x[7] - L[72 + o] * x[8] - L[9 * (o + 1) + o] * x1 - L[9 * (o + 2) + o] * x2)
                    * L[INV(o)];
    x[o] = x0; x[o + 1] = x1; x[o + 2] = x2;
}

void b7_chol9_solve_Lt(const double L[81], double x[9])
{
    x[8] *= L[INV(8)];
    x[7] = (x[7] - L[79] * x[8]) * L[INV(7)];
    back3(L, x, 0);
    back3(L, x, 3);
    x[6] = (x[6] - L[69] * x[7] - L[78] * x[8]) * L[INV(6)];
}

/* ---- LDL^T of the same arrowhead: no square roots, for the solve without contacts ---- */
/* D = L diag(d) L^T, L unit lower with the pattern of D: its entries below the diagonal in place,
 * 1/d_i on the diagonal. w_rk = L_rk d_k are the unscaled entries. A shorter dependency chain than
 * the Cholesky factor (no square root; each block's divisions independent of each other), which
 * flight, the hot case, solves with. */
int b7_ldl9(const double D[81], double L[81])
{
    /* The pivots' reciprocals from leading minors (d_k = det_k / det_{k-1}), so that the divisions
     * of a block are independent of each other instead of a chain: the time is the divider's
     * latency, not its arithmetic. */
    double s77 = D[70], s78 = D[79], s88 = D[80];
    int b;
    for (b = 0; b < 2; b++) {
        const int o = 3 * b;
        const double d10 = D[9 * (o + 1) + o], d20 = D[9 * (o + 2) + o], d21 = D[9 * (o + 2) + o + 1];
        const double d0 = D[10 * o], d11 = D[10 * (o + 1)], d22 = D[10 * (o + 2)];
        /* leading minors of the leg's block; t21 = d0 (D21 - l20 D10) */
        const double m2 = d0 * d11 - d10 * d10, t21 = d0 * d21 - d20 * d10;
        const double m3 = m2 * (d0 * d22 - d20 * d20) - t21 * t21;   /* d0 det3 */
        double i0, i1, i2, l10, l20, l21, w[2][3];
        int r;
        if (!(d0 > 0 && m2 > 0 && m3 > 0)) return 0;
        i0 = 1 / d0;
        i1 = d0 / m2;
        i2 = d0 * m2 / m3;
        l10 = d10 * i0;
        l20 = d20 * i0;
        l21 = t21 / m2;
        L[10 * o] = i0; L[10 * (o + 1)] = i1; L[10 * (o + 2)] = i2;
        L[9 * (o + 1) + o] = l10; L[9 * (o + 2) + o] = l20; L[9 * (o + 2) + o + 1] = l21;
        for (r = 0; r < 2; r++) {
            const double *Dr = D + 9 * (7 + r) + o;
            double *Lr = L + 9 * (7 + r) + o;
            w[r][0] = Dr[0];
            w[r][1] = Dr[1] - w[r][0] * l10;
            w[r][2] = Dr[2] - w[r][0] * l20 - w[r][1] * l21;
            Lr[0] = w[r][0] * i0; Lr[1] = w[r][1] * i1; Lr[2] = w[r][2] * i2;
        }
        /* the leaf's part of the Schur complement of the base: sum_k L_rk w_sk */
        s77 -= L[63 + o] * w[0][0] + L[64 + o] * w[0][1] + L[65 + o] * w[0][2];
        s78 -= L[72 + o] * w[0][0] + L[73 + o] * w[0][1] + L[74 + o] * w[0][2];
        s88 -= L[72 + o] * w[1][0] + L[73 + o] * w[1][1] + L[74 + o] * w[1][2];
    }
    {
        const double d6 = D[60];
        double i6;
        if (!(d6 > 0)) return 0;
        i6 = 1 / d6;
        L[60] = i6;
        L[69] = D[69] * i6;
        L[78] = D[78] * i6;
        s77 -= L[69] * D[69];
        s78 -= L[78] * D[69];
        s88 -= L[78] * D[78];
    }
    {
        const double m = s77 * s88 - s78 * s78;
        if (!(s77 > 0 && m > 0)) return 0;
        L[70] = 1 / s77;
        L[79] = s78 * L[70];
        L[80] = s77 / m;
    }
    return 1;
}

void b7_ldl9_solve(const double L[81], double x[9])
{
    int b;
    double y7 = x[7], y8 = x[8];
    /* forward, unit L */
    for (b = 0; b < 2; b++) {
        const int o = 3 * b;
        const double y0 = x[o];
        const double y1 = x[o + 1] - L[9 * (o + 1) + o] * y0;
        const double y2 = x[o + 2] - L[9 * (o + 2) + o] * y0 - L[9 * (o + 2) + o + 1] * y1;
        x[o + 1] = y1; x[o + 2] = y2;
        y7 -= L[63 + o] * y0 + L[64 + o] * y1 + L[65 + o] * y2;
        y8 -= L[72 + o] * y0 + L[73 + o] * y1 + L[74 + o] * y2;
    }
    y7 -= L[69] * x[6];
    y8 -= L[78] * x[6] + L[79] * y7;
    /* diag(d)^-1, then backward, unit L^T */
    x[8] = y8 * L[80];
    x[7] = y7 * L[70] - L[79] * x[8];
    x[6] = x[6] * L[60] - L[69] * x[7] - L[78] * x[8];
    for (b = 0; b < 2; b++) {
        const int o = 3 * b;
        const double z2 = x[o + 2] * L[10 * (o + 2)] - L[65 + o] * x[7] - L[74 + o] * x[8];
        const double z1 = x[o + 1] * L[10 * (o + 1)] - L[64 + o] * x[7] - L[73 + o] * x[8] - L[9 * (o + 2) + o + 1] * z2;
        const double z0 = x[o] * L[10 * o] - L[63 + o] * x[7] - L[72 + o] * x[8] - L[9 * (o + 1) + o] * z1
                        - L[9 * (o + 2) + o] * z2;
        x[o] = z0; x[o + 1] = z1; x[o + 2] = z2;
    }
}

void b7_svd_jacobi(int rows, int cols, double *W, double *sigma, double *V)
{
    int sweep, p, q, i;
    memset(V, 0, (size_t)cols * cols * sizeof V[0]);
    for (i = 0; i < cols; i++) V[i * cols + i] = 1;
    for (sweep = 0; sweep < 60; sweep++) {
        int rotated = 0;
        for (p = 0; p < cols - 1; p++) {
            for (q = p + 1; q < cols; q++) {
                double *wp = W + rows * p, *wq = W + rows * q;
                double alpha = 0, beta = 0, gamma = 0, zeta, t, cs, sn;
                for (i = 0; i < rows; i++) {
                    alpha += wp[i] * wp[i];
                    beta += wq[i] * wq[i];
                    gamma += wp[i] * wq[i];
                }
                if (gamma == 0 || fabs(gamma) <= 1e-17 * sqrt(alpha * beta)) continue;
                rotated = 1;
                zeta = (beta - alpha) / (2 * gamma);
                t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1 + zeta * zeta));
                cs = 1 / sqrt(1 + t * t);
                sn = cs * t;
                for (i = 0; i < rows; i++) {
                    const double a = wp[i], b = wq[i];
                    wp[i] = cs * a - sn * b;
                    wq[i] = sn * a + cs * b;
                }
                for (i = 0; i < cols; i++) {
                    double *vp = V + cols * p, *vq = V + cols * q;
                    const double a = vp[i], b = vq[i];
                    vp[i] = cs * a - sn * b;
                    vq[i] = sn * a + cs * b;
                }
            }
        }
        if (!rotated) break;
    }
    for (p = 0; p < cols; p++) {
        double s = 0;
        for (i = 0; i < rows; i++) s += W[rows * p + i] * W[rows * p + i];
        sigma[p] = sqrt(s);
    }
}
