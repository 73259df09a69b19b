/*
 * The paper's equations: parameters, geometry, D, H, Q, B, the contact Jacobians and the points.
 * Entry names follow the seed (1-based: D12 is row 1, column 2); model_spec.md (shared/model) is
 * the corrected reference. Both knees use the RK formulas: CK is RK with r1 = r2 = 0 (its D, H, Q
 * and A_c are exactly the RK ones at r = 0, model_spec section 2), so every entry is written once.
 * Where the printed seed is wrong, a comment says so ("seed:").
 */
#include "biped7.h"
#include "biped7_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void b7_params_default(b7_params *p)
{
    p->m0 = 0.8;  p->I0 = 0.004; p->sx = 0.04; p->sz = 0.04; p->hp = 0.06; p->lp = 0.06; p->Lp = 0.20;
    p->m1 = 3.0;  p->I1 = 0.05;  p->l1 = 0.40; p->s1 = 0.20;
    p->m2 = 6.0;  p->I2 = 0.10;  p->l2 = 0.40; p->s2 = 0.18;
    p->m3 = 20.0; p->I3 = 0.8;   p->s3 = 0.30;
    p->r1 = 0.04; p->r2 = 0.04;
    p->g = 9.81;  p->mu = 0.8;
}

const char *b7_contact_name(b7_contact k)
{
    switch (k) {
    case B7_NONE: return "none";
    case B7_FLAT: return "flat";
    case B7_HEEL: return "heel";
    case B7_TOE: return "toe";
    }
    return "invalid";
}

void b7_struct_sizes(size_t sizes[9])
{
    sizes[0] = sizeof(b7_params);     sizes[1] = sizeof(b7_model);     sizes[2] = sizeof(b7_kinematics);
    sizes[3] = sizeof(b7_fd_result);  sizes[4] = sizeof(b7_id_result); sizes[5] = sizeof(b7_contacts);
    sizes[6] = sizeof(b7_sim_options); sizes[7] = sizeof(b7_sim);      sizes[8] = sizeof(b7_outputs);
}

const char *b7_knee_name(b7_knee k) { return k == B7_CK ? "CK" : k == B7_RK ? "RK" : "invalid"; }

#define B7_FAIL(name, value, why) \
    do { b7_reason(reason, n, "parameter %s = %s: %s", name, shortest_num(value).s, why); return B7_ERR_PARAM; } while (0)

/* The physical range of every parameter: B7_MASS_MIN .. B7_J0_MIN in biped7.h (also the variable table's
 * min/max, so that modelDescription.xml declares what is accepted). */
b7_status b7_params_check(b7_knee knee, const b7_params *p, char *reason, size_t n)
{
    /* Table order is INTERFACE.md's; kind: 'm' a mass, 'l' a length > 0 (hp, Lp, l1, l2, s1, s2, s3),
     * 'i' an inertia >= 0, 'o' a length >= 0 (lp, r1, r2), 'f' an offset of any sign (sx, sz: the foot's
     * CoM may lie behind or above the ankle), 'g' gravity >= 0, 'u' friction >= 0. */
    static const struct { char kind; double lo, hi; const char *what, *unit; } K[] = {
        {'m', B7_MASS_MIN, B7_MASS_MAX, "a mass", "kg"},
        {'l', B7_LEN_MIN, B7_LEN_MAX, "a length", "m"},
        {'i', 0, B7_INERTIA_MAX, "an inertia", "kg m^2"},
        {'o', 0, B7_LEN_MAX, "a length", "m"},
        {'f', -B7_LEN_MAX, B7_LEN_MAX, "an offset", "m"},
        {'g', 0, B7_G_MAX, "gravity", "m/s^2"},
        {'u', 0, B7_MU_MAX, "a friction coefficient", ""},
    };
    struct { const char *name; double v; char kind; } t[] = {
        {"m0", p->m0, 'm'}, {"I0", p->I0, 'i'}, {"sx", p->sx, 'f'}, {"sz", p->sz, 'f'},
        {"hp", p->hp, 'l'}, {"lp", p->lp, 'o'}, {"Lp", p->Lp, 'l'},
        {"m1", p->m1, 'm'}, {"I1", p->I1, 'i'}, {"l1", p->l1, 'l'}, {"s1", p->s1, 'l'},
        {"m2", p->m2, 'm'}, {"I2", p->I2, 'i'}, {"l2", p->l2, 'l'}, {"s2", p->s2, 'l'},
        {"m3", p->m3, 'm'}, {"I3", p->I3, 'i'}, {"s3", p->s3, 'l'},
        {"r1", p->r1, 'o'}, {"r2", p->r2, 'o'}, {"g", p->g, 'g'}, {"mu", p->mu, 'u'},
    };
    char why[160];
    size_t i, k;
    if (knee != B7_CK && knee != B7_RK) {
        b7_reason(reason, n, "parameter knee = %d: must be CK (1) or RK (2)", (int)knee);
        return B7_ERR_PARAM;
    }
    /* each parameter on its own first, so that the culprit is named, not a quantity derived from it */
    for (i = 0; i < sizeof t / sizeof t[0]; i++) {
        const double v = t[i].v;
        for (k = 0; K[k].kind != t[i].kind; k++) {}
        if (!isfinite(v)) B7_FAIL(t[i].name, v, "not a finite number");
        if ((K[k].kind == 'm' || K[k].kind == 'l') && !(v > 0)) {
            b7_reason(why, sizeof why, "must be > 0 (%s)", K[k].what);
            B7_FAIL(t[i].name, v, why);
        }
        if (K[k].lo == 0 && v < 0) B7_FAIL(t[i].name, v, "must be >= 0");
        if (v < K[k].lo || v > K[k].hi) {
            b7_reason(why, sizeof why, "outside the physical range of %s, [%g, %g] %s", K[k].what, K[k].lo, K[k].hi,
                      K[k].unit);
            B7_FAIL(t[i].name, v, why);
        }
    }
    /* then the relations between them */
    if (p->lp > p->Lp) B7_FAIL("lp", p->lp, "the heel must lie on the sole: 0 <= lp <= Lp");
    if (p->r1 >= p->l1) B7_FAIL("r1", p->r1, "must be < l1");
    if (p->r2 >= p->l2) B7_FAIL("r2", p->r2, "must be < l2");
    if (knee == B7_RK && !(p->r1 + p->r2 > 0)) B7_FAIL("r1", p->r1, "RK needs r1 + r2 > 0");
    if (!(p->I0 + p->m0 * (p->sx * p->sx + p->sz * p->sz) >= B7_J0_MIN)) {
        b7_reason(reason, n, "parameter I0 = %s: the foot's inertia about the ankle, I0 + m0 (sx^2 + sz^2) = %s kg m^2 "
                  "(sx = %s, sz = %s), must be >= %s: a foot with none cannot be turned by a finite torque",
                  shortest_num(p->I0).s, shortest_num(p->I0 + p->m0 * (p->sx * p->sx + p->sz * p->sz)).s,
                  shortest_num(p->sx).s, shortest_num(p->sz).s, shortest_num(B7_J0_MIN).s);
        return B7_ERR_PARAM;
    }
    return B7_OK;
}

b7_status b7_model_init(b7_model *m, b7_knee knee, const b7_params *p, char *reason, size_t n)
{
    b7_status st = b7_params_check(knee, p, reason, n);
    if (st != B7_OK) return st;
    memset(m, 0, sizeof *m);
    m->knee = knee;
    m->p = *p;
    m->M = 2 * p->m0 + 2 * p->m1 + 2 * p->m2 + p->m3;
    m->J0 = p->I0 + p->m0 * (p->sx * p->sx + p->sz * p->sz);
    m->J3 = p->I3 + p->m3 * p->s3 * p->s3;
    m->lp1 = p->Lp - p->lp;
    if (knee == B7_RK) {
        m->r1 = p->r1; m->r2 = p->r2;
        m->rho = p->r1 + p->r2;
        m->w1 = p->r1 / m->rho; m->w2 = p->r2 / m->rho;
        m->c = p->r1 / m->rho;          /* the motor turns the bar, which turns at gamma */
    } else {
        m->r1 = m->r2 = m->rho = 0;
        m->w1 = 1; m->w2 = 0;           /* gamma = q_shin: multiplied by r = 0 everywhere */
        m->c = 1;
    }
    m->l1p = p->l1 - m->r1;
    m->l2p = p->l2 - m->r2;
    m->mk = p->m0 + p->m1;
    m->b1 = p->m0 * m->l1p + p->m1 * (p->s1 - m->r1);
    m->b2 = m->mk * m->l2p + p->m2 * p->s2;
    m->K1 = p->I1 + p->m0 * (m->l1p * m->l1p + m->r1 * m->r1)
          + p->m1 * ((p->s1 - m->r1) * (p->s1 - m->r1) + m->r1 * m->r1);
    m->K2 = p->I2 + m->mk * (m->l2p * m->l2p + m->r2 * m->r2) + p->m2 * p->s2 * p->s2;
    b7_input_matrix(m, m->B);
    if (reason && n) reason[0] = '\0';
    return B7_OK;
}

void b7_default_state(const b7_model *m, double X[B7_NX], double Xd[B7_NX])
{
    memset(X, 0, B7_NX * sizeof X[0]);
    memset(Xd, 0, B7_NX * sizeof Xd[0]);
    X[1] = X[2] = 0.1;
    X[3] = X[4] = -0.1;
    /* Straight legs: both knee designs put the ankle l1 + l2 from the hip along the leg. */
    X[8] = m->p.hp + (m->p.l1 + m->p.l2) * cos(0.1);
}

/* ---- trigonometry, computed once per evaluation ------------------------------------------ */

/* sin and cos of one angle. For |x| <= pi/4 (most joint angles of a walk) the fdlibm kernels
 * __kernel_sin and __kernel_cos (Sun Microsystems, 1993; minimax polynomials of degree 13 and 14,
 * error < 1 ulp), inline and without argument reduction: about twice as fast as a call of libm's
 * sincos, and within 1 ulp of it (tested against libm over [-pi/4, pi/4]). Beyond, libm. */
static inline void sin_cos(double x, double *s, double *c)
{
    static const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                        S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                        S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    static const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                        C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                        C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    if (fabs(x) <= 0.785398163397448279) {
        const double z = x * x, v = z * x;
        const double rs = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
        const double rc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
        const double hz = 0.5 * z, w = 1.0 - hz;
        *s = x + v * (S1 + z * rs);
        *c = w + (((1.0 - w) - hz) + z * rc);
    } else {
        *s = sin(x);   /* the pair becomes one sincos call */
        *c = cos(x);
    }
}

void b7_trig_eval(const b7_model *m, const double X[B7_NX], b7_trig *t)
{
    double x[7];
    int i;
    for (i = 0; i < 7; i++) x[i] = X[i];   /* X may alias t: read it once */
    for (i = 0; i < 7; i++) sin_cos(x[i], &t->s[i], &t->c[i]);
    /* gamma1 = (r1 q1 + r2 q2)/rho, gamma2 = (r1 q4 + r2 q3)/rho: the angle of C2 -> C1 */
    t->g[0] = m->w1 * X[1] + m->w2 * X[2];
    t->g[1] = m->w1 * X[4] + m->w2 * X[3];
    if (m->w2 == 0) {
        /* CK: gamma = q_shin (w1 = 1), already at hand (it multiplies r = 0 everywhere) */
        t->sg[0] = t->s[1]; t->cg[0] = t->c[1];
        t->sg[1] = t->s[4]; t->cg[1] = t->c[4];
    } else {
        sin_cos(t->g[0], &t->sg[0], &t->cg[0]);
        sin_cos(t->g[1], &t->sg[1], &t->cg[1]);
    }
}

/* sin(a - b), cos(a - b) from the cached values */
#define SD(sa, ca, sb, cb) ((sa) * (cb) - (ca) * (sb))
#define CD(sa, ca, sb, cb) ((ca) * (cb) + (sa) * (sb))

void b7_dynamics_terms(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                       double D[B7_NX * B7_NX], double H[B7_NX], double Q[B7_NX])
{
    b7_trig t;
    b7_trig_eval(m, X, &t);
    b7_terms_from_trig(m, &t, Xd, D, H, Q);
}

/* Exactness of the derivatives (biped7_derivatives.c) rests on this property: b7_terms_from_trig,
 * b7_leg_eval and b7_contact_rows_trig are polynomials in the trig values (s, c, sg, cg), in X
 * (xH, zH, foot angles) and in Xd, of degree <= 2 (D, Q), 4 (H), 1 (A_c, c), 3 (A_c' X'), with
 * model constants as coefficients; they read t->g not at all and call no sin/cos. Keep it so (or
 * raise the stencil of biped7_derivatives.c): tests/test_core_derivatives.py checks the degree. */
void b7_terms_from_trig(const b7_model *m, const b7_trig *t, const double *Xd,
                        double *D, double *H, double *Q)
{
    const b7_params *p = &m->p;
    const double *s = t->s, *c = t->c;
    const double sg1 = t->sg[0], cg1 = t->cg[0], sg2 = t->sg[1], cg2 = t->cg[1];
    const double m0 = p->m0, sx = p->sx, sz = p->sz, m3 = p->m3, s3 = p->s3, g = p->g;
    const double l1p = m->l1p, l2p = m->l2p, r1 = m->r1, r2 = m->r2, rho = m->rho;
    const double mk = m->mk, b1 = m->b1, b2 = m->b2;

    /* model_spec section 3: S0(a) = sx sin(a - q0) + sz cos(a - q0), C0(a) = dS0/da; S5, C5 for q5.
     * Expanded once: S0(a) = sin a P0 + cos a N0, C0(a) = cos a P0 - sin a N0 with
     * P0 = sx cos q0 + sz sin q0 and N0 = sz cos q0 - sx sin q0 (the foot CoM's offset turned by q0). */
    const double P0 = sx * c[0] + sz * s[0], N0 = sz * c[0] - sx * s[0];
    const double P5 = sx * c[5] + sz * s[5], N5 = sz * c[5] - sx * s[5];
#define S0(sa, ca) ((sa) * P0 + (ca) * N0)
#define C0(sa, ca) ((ca) * P0 - (sa) * N0)
#define S5(sa, ca) ((sa) * P5 + (ca) * N5)
#define C5(sa, ca) ((ca) * P5 - (sa) * N5)

    /* angle differences that occur (RK names: alpha2 = gamma1 - q2, alpha3 = q1 - gamma1,
     * alpha4 = q4 - gamma2, alpha5 = gamma2 - q3) */
    const double c12 = CD(s[1], c[1], s[2], c[2]), s12 = SD(s[1], c[1], s[2], c[2]);
    const double c34 = CD(s[3], c[3], s[4], c[4]), s43 = SD(s[4], c[4], s[3], c[3]);
    const double ca2 = CD(sg1, cg1, s[2], c[2]), sa2 = SD(sg1, cg1, s[2], c[2]);
    const double ca3 = CD(s[1], c[1], sg1, cg1), sg1q1 = SD(sg1, cg1, s[1], c[1]);
    const double ca4 = CD(s[4], c[4], sg2, cg2), sg2q4 = SD(sg2, cg2, s[4], c[4]);
    const double ca5 = CD(sg2, cg2, s[3], c[3]), sa5 = SD(sg2, cg2, s[3], c[3]);

    if (D) {
        /* the zeros of D, where the legs and the trunk do not couple (the rest is written below) */
#define DZ(i, j) (D[9 * (i) + (j)] = D[9 * (j) + (i)] = 0)
        DZ(0, 3); DZ(0, 4); DZ(0, 5); DZ(0, 6); DZ(1, 3); DZ(1, 4); DZ(1, 5); DZ(1, 6);
        DZ(2, 3); DZ(2, 4); DZ(2, 5); DZ(2, 6); DZ(3, 6); DZ(4, 6); DZ(5, 6);
        DZ(7, 8);   /* D89 = 0: written here so that no entry is left unset */
#undef DZ
#define DS(i, j, v) do { const double v_ = (v); D[9 * ((i) - 1) + (j) - 1] = v_; D[9 * ((j) - 1) + (i) - 1] = v_; } while (0)
        DS(1, 1, m->J0);
        /* seed: D12 (CK) reads right only with a double negative: m0 l1 (sx sin th1 + sz cos th1) */
        DS(1, 2, m0 * (l1p * S0(s[1], c[1]) + r1 * S0(sg1, cg1)));
        DS(1, 3, m0 * (l2p * S0(s[2], c[2]) + r2 * S0(sg1, cg1)));
        DS(1, 8, m0 * N0);
        DS(1, 9, m0 * P0);
        DS(2, 2, m->K1 + 2 * r1 * b1 * ca3);
        /* seed: D23RK prints m0 (l1 + s1) r2 where (m0 l1 + m1 s1) r2 is meant */
        DS(2, 3, b1 * l2p * c12 + mk * r1 * l2p * ca2 + b1 * r2 * ca3 + mk * r1 * r2);
        DS(2, 8, b1 * c[1] + mk * r1 * cg1);
        DS(2, 9, b1 * s[1] + mk * r1 * sg1);
        /* seed: D33RK and D44RK lack the factor (m0 + m1) on the -l2' term */
        DS(3, 3, m->K2 + 2 * mk * r2 * l2p * ca2);
        DS(3, 8, b2 * c[2] + mk * r2 * cg1);
        DS(3, 9, b2 * s[2] + mk * r2 * sg1);
        DS(4, 4, m->K2 + 2 * mk * r2 * l2p * ca5);
        DS(4, 5, b1 * l2p * c34 + mk * r1 * l2p * ca5 + b1 * r2 * ca4 + mk * r1 * r2);
        /* seed: D46 (CK) has q0 where q5 (the right foot) is meant */
        DS(4, 6, m0 * (l2p * S5(s[3], c[3]) + r2 * S5(sg2, cg2)));
        DS(4, 8, b2 * c[3] + mk * r2 * cg2);
        DS(4, 9, b2 * s[3] + mk * r2 * sg2);
        DS(5, 5, m->K1 + 2 * r1 * b1 * ca4);
        DS(5, 6, m0 * (l1p * S5(s[4], c[4]) + r1 * S5(sg2, cg2)));
        DS(5, 8, b1 * c[4] + mk * r1 * cg2);
        DS(5, 9, b1 * s[4] + mk * r1 * sg2);
        DS(6, 6, m->J0);
        /* seed: D68 (CK) reads right only with a double negative: m0 (sz cos q5 - sx sin q5) */
        DS(6, 8, m0 * N5);
        DS(6, 9, m0 * P5);
        DS(7, 7, m->J3);
        DS(7, 8, -m3 * s3 * c[6]);
        DS(7, 9, -m3 * s3 * s[6]);
        DS(8, 8, m->M);
        DS(9, 9, m->M);
#undef DS
    }

    if (H) {
        double dq[7], rdg1, rdg2;
        int i;
        for (i = 0; i < 7; i++) dq[i] = Xd[i] * Xd[i];            /* squared rates q_i'^2 */
        {
            const double dg1 = m->w1 * Xd[1] + m->w2 * Xd[2];      /* gamma1' */
            const double dg2 = m->w1 * Xd[4] + m->w2 * Xd[3];      /* gamma2' */
            rdg1 = rho * dg1 * dg1;                                /* rho gamma1'^2 (CK: 0) */
            rdg2 = rho * dg2 * dg2;
        }
        H[0] = m0 * (l1p * dq[1] * C0(s[1], c[1]) + l2p * dq[2] * C0(s[2], c[2]) + rdg1 * C0(sg1, cg1));
        /* seed: H2 (CK) prints "+" before the q2'^2 term; it is "-" of H3's (dD23/dq2 = -dD23/dq1).
         * The printed H3RK is this row (labels shifted by one), with (m0 l1' + m1 s1) on its
         * l2' q2'^2 sin th2 term. */
        H[1] = -m0 * dq[0] * (l1p * C0(s[1], c[1]) + r1 * C0(sg1, cg1))
             + l2p * dq[2] * (b1 * s12 + mk * r1 * sa2) - b1 * (rdg1 - r1 * dq[1]) * sg1q1;
        /* the printed H4RK is this row */
        H[2] = -m0 * dq[0] * (l2p * C0(s[2], c[2]) + r2 * C0(sg1, cg1))
             - b1 * dq[1] * (l2p * s12 - r2 * sg1q1) - mk * l2p * (rdg1 - r2 * dq[2]) * sa2;
        /* the printed H5RK is this row */
        H[3] = -m0 * dq[5] * (l2p * C5(s[3], c[3]) + r2 * C5(sg2, cg2))
             - b1 * dq[4] * (l2p * s43 - r2 * sg2q4) - mk * l2p * (rdg2 - r2 * dq[3]) * sa5;
        /* seed: H5 (CK) prints "+" before the q3'^2 term, as H2; the RK q4 row is not printed */
        H[4] = -m0 * dq[5] * (l1p * C5(s[4], c[4]) + r1 * C5(sg2, cg2))
             + l2p * dq[3] * (b1 * s43 + mk * r1 * sa5) - b1 * (rdg2 - r1 * dq[4]) * sg2q4;
        /* seed: printed as "H2RK", and with alpha5 where alpha6 = gamma2 - q5 is meant */
        H[5] = m0 * (l2p * dq[3] * C5(s[3], c[3]) + l1p * dq[4] * C5(s[4], c[4]) + rdg2 * C5(sg2, cg2));
        H[6] = 0;
        H[7] = -m0 * dq[0] * P0 - b1 * (dq[1] * s[1] + dq[4] * s[4])
             - b2 * (dq[2] * s[2] + dq[3] * s[3]) - mk * (rdg1 * sg1 + rdg2 * sg2)
             - m0 * dq[5] * P5 + m3 * s3 * dq[6] * s[6];
        H[8] = m0 * dq[0] * N0 + b1 * (dq[1] * c[1] + dq[4] * c[4])
             + b2 * (dq[2] * c[2] + dq[3] * c[3]) + mk * (rdg1 * cg1 + rdg2 * cg2)
             + m0 * dq[5] * N5 - m3 * s3 * dq[6] * c[6];
    }

    if (Q) {
        Q[0] = m0 * g * P0;
        Q[1] = g * (b1 * s[1] + mk * r1 * sg1);
        Q[2] = g * (b2 * s[2] + mk * r2 * sg1);
        Q[3] = g * (b2 * s[3] + mk * r2 * sg2);
        Q[4] = g * (b1 * s[4] + mk * r1 * sg2);
        Q[5] = m0 * g * P5;
        Q[6] = -m3 * s3 * g * s[6];     /* seed: Q7 lost its minus sign */
        Q[7] = 0;
        Q[8] = m->M * g;
    }
#undef S0
#undef C0
#undef S5
#undef C5
}

void b7_input_matrix(const b7_model *m, double B[B7_NX * B7_NU])
{
    /* B = (d th/dX)^T (model_spec section 7); the seed prints it transposed, with 10 columns in the
     * order [q0 q5 q1 q2 q3 q4 q6 xH zH] and every -1 without its sign. */
    const double c = m->c;
    memset(B, 0, B7_NX * B7_NU * sizeof B[0]);
#define BS(row, col, v) (B[B7_NU * ((row) - 1) + (col) - 1] = (v))
    BS(1, 1, -1);
    BS(2, 1, 1);  BS(2, 2, -c);
    BS(3, 2, c);  BS(3, 3, -1);
    BS(4, 4, -1); BS(4, 5, c);
    BS(5, 5, -c); BS(5, 6, 1);
    BS(6, 6, -1);
    BS(7, 3, 1);  BS(7, 4, 1);
#undef BS
}

/* B Gamma without the zeros of B (b7_input_matrix): the same sums, in the same order. */
void b7_apply_input(const b7_model *m, const double G[B7_NU], double f[B7_NX])
{
    const double c = m->c;
    f[0] = -G[0];
    f[1] = G[0] + -c * G[1];
    f[2] = c * G[1] + -G[2];
    f[3] = -G[3] + c * G[4];
    f[4] = -c * G[4] + G[5];
    f[5] = -G[5];
    f[6] = G[2] + G[3];
    f[7] = f[8] = 0;
}

/* ---- legs: the ankle and its derivatives (model_spec sections 1, 8, 9) --------------------- */

void b7_leg_eval(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double *Xd,
                 int foot, b7_leg *L)
{
    /* left: shin q1, thigh q2, foot q0, gamma1; right: shin q4, thigh q3, foot q5, gamma2 */
    const int is = foot == B7_LEFT ? 1 : 4, it = foot == B7_LEFT ? 2 : 3;
    const double ss = t->s[is], cs = t->c[is], st = t->s[it], ct = t->c[it];
    const double sg = t->sg[foot], cg = t->cg[foot];
    L->i_shin = is; L->i_thigh = it; L->i_foot = foot == B7_LEFT ? 0 : 5;
    /* RK: C2 = H + l2' e_down(q_thigh), C1 = C2 + rho e_down(gamma), A = C1 + l1' e_down(q_shin) */
    L->ankle[0] = X[7] + m->l2p * st + m->rho * sg + m->l1p * ss;
    L->ankle[1] = X[8] - m->l2p * ct - m->rho * cg - m->l1p * cs;
    L->knee[0] = X[7] + m->l2p * st + m->r2 * sg;
    L->knee[1] = X[8] - m->l2p * ct - m->r2 * cg;
    /* uL1, uL2, vL1, vL2 (right: uR4, uR3, vR4, vR3): d ankle / d q_shin, d q_thigh */
    L->u_shin = m->l1p * cs + m->r1 * cg;
    L->u_thigh = m->l2p * ct + m->r2 * cg;
    L->v_shin = m->l1p * ss + m->r1 * sg;
    L->v_thigh = m->l2p * st + m->r2 * sg;
    if (Xd) {
        const double dg = m->w1 * Xd[is] + m->w2 * Xd[it];
        const double ws = Xd[is] * Xd[is], wt = Xd[it] * Xd[it], rg = m->rho * dg * dg;
        L->ax = -(m->l1p * ws * ss + m->l2p * wt * st + rg * sg);     /* axL, axR */
        L->az = m->l1p * ws * cs + m->l2p * wt * ct + rg * cg;        /* azL, azR */
    } else {
        L->ax = L->az = 0;
    }
}

/* Sole points relative to the ankle in the foot frame: heel (-lp, -hp), toe (lp1, -hp). */
static void sole_offset(const b7_model *m, b7_contact kind, double *ox, double *oz)
{
    *ox = kind == B7_HEEL ? -m->p.lp : m->lp1;
    *oz = -m->p.hp;
}

int b7_contact_rows_trig(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double *Xd,
                         int foot, b7_contact kind, double *A, double *adot, double *cval)
{
    b7_leg L;
    int nr = kind == B7_FLAT ? 3 : (kind == B7_HEEL || kind == B7_TOE) ? 2 : 0;
    if (nr == 0) return 0;
    b7_leg_eval(m, t, X, Xd, foot, &L);
    if (A) {
        memset(A, 0, (size_t)nr * B7_NX * sizeof A[0]);
        /* x row: [.., u_shin, u_thigh, .., 1 (xH), 0]; z row: [.., v_shin, v_thigh, .., 0, 1 (zH)] */
        A[L.i_shin] = L.u_shin;       A[L.i_thigh] = L.u_thigh;       A[7] = 1;
        A[9 + L.i_shin] = L.v_shin;   A[9 + L.i_thigh] = L.v_thigh;   A[9 + 8] = 1;
    }
    if (kind == B7_FLAT) {
        /* A_cL flat / A_cR flat: ankle x, ankle z, foot angle (the seed omits A_cR flat) */
        if (A) A[18 + L.i_foot] = 1;
        if (adot) { adot[0] = L.ax; adot[1] = L.az; adot[2] = 0; }
        if (cval) { cval[0] = L.ankle[0]; cval[1] = L.ankle[1]; cval[2] = X[L.i_foot]; }
    } else {
        /* A_c heel / toe: point P = A + R(q_foot) (ox, oz). The seed's printed rows have one cell
         * too many or too few where a lost minus sign became a cell separator; and its A_cR heel and
         * toe "for the CK robot" are the RK ones. */
        const double sf = t->s[L.i_foot], cf = t->c[L.i_foot];
        double ox, oz, px, pz;
        sole_offset(m, kind, &ox, &oz);
        px = ox * cf - oz * sf;                 /* R(q) (ox, oz) */
        pz = ox * sf + oz * cf;
        if (A) { A[L.i_foot] = -pz; A[9 + L.i_foot] = px; }
        if (adot) {
            const double w = Xd ? Xd[L.i_foot] * Xd[L.i_foot] : 0;
            adot[0] = L.ax - w * px;
            adot[1] = L.az - w * pz;
        }
        if (cval) { cval[0] = L.ankle[0] + px; cval[1] = L.ankle[1] + pz; }
    }
    return nr;
}

int b7_contact_rows(const b7_model *m, int foot, b7_contact kind, const double X[B7_NX],
                    const double Xd[B7_NX], double *A, double *adot, double *c)
{
    b7_trig t;
    static const double zero[B7_NX] = {0};
    if (foot != B7_LEFT && foot != B7_RIGHT) return 0;
    b7_trig_eval(m, X, &t);
    return b7_contact_rows_trig(m, &t, X, Xd ? Xd : zero, foot, kind, A, adot, c);
}

/* ---- points, centre of mass, energy ---------------------------------------------------- */

void b7_kinematics_eval(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], b7_kinematics *k)
{
    const b7_params *p = &m->p;
    b7_trig t;
    double D[81];
    const double *B = m->B;
    int f, i, j;
    b7_trig_eval(m, X, &t);
    k->hip[0] = X[7];
    k->hip[1] = X[8];
    for (f = 0; f < 2; f++) {
        b7_leg L;
        double ox, oz;
        const double sf = t.s[f == 0 ? 0 : 5], cf = t.c[f == 0 ? 0 : 5];
        b7_leg_eval(m, &t, X, NULL, f, &L);
        k->knee[f][0] = L.knee[0];
        k->knee[f][1] = L.knee[1];
        k->ankle[f][0] = L.ankle[0];
        k->ankle[f][1] = L.ankle[1];
        sole_offset(m, B7_HEEL, &ox, &oz);
        k->heel[f][0] = L.ankle[0] + ox * cf - oz * sf;
        k->heel[f][1] = L.ankle[1] + ox * sf + oz * cf;
        sole_offset(m, B7_TOE, &ox, &oz);
        k->toe[f][0] = L.ankle[0] + ox * cf - oz * sf;
        k->toe[f][1] = L.ankle[1] + ox * sf + oz * cf;
        /* foot CoM = A + R(q) (sx, -sz) */
        k->com_foot[f][0] = L.ankle[0] + p->sx * cf + p->sz * sf;
        k->com_foot[f][1] = L.ankle[1] + p->sx * sf - p->sz * cf;
        /* shin CoM = C1 + (s1 - r1) e_down(q_shin) = A - (l1' - s1 + r1) e_down(q_shin) */
        {
            const double d = m->l1p - (p->s1 - m->r1);
            k->com_shin[f][0] = L.ankle[0] - d * t.s[L.i_shin];
            k->com_shin[f][1] = L.ankle[1] + d * t.c[L.i_shin];
        }
        k->com_thigh[f][0] = X[7] + p->s2 * t.s[L.i_thigh];
        k->com_thigh[f][1] = X[8] - p->s2 * t.c[L.i_thigh];
    }
    k->com_trunk[0] = X[7] - p->s3 * t.s[6];
    k->com_trunk[1] = X[8] + p->s3 * t.c[6];
    for (i = 0; i < 2; i++) {
        k->com[i] = (p->m0 * (k->com_foot[0][i] + k->com_foot[1][i])
                   + p->m1 * (k->com_shin[0][i] + k->com_shin[1][i])
                   + p->m2 * (k->com_thigh[0][i] + k->com_thigh[1][i]) + p->m3 * k->com_trunk[i]) / m->M;
    }
    b7_terms_from_trig(m, &t, NULL, D, NULL, NULL);
    /* Row xH (zH) of D is sum_b m_b d(x_b)/dX (d(z_b)/dX): M times the CoM Jacobian. */
    k->vcom[0] = k->vcom[1] = 0;
    k->Ekin = 0;
    for (j = 0; j < B7_NX; j++) {
        double Dx = 0;
        k->vcom[0] += D[63 + j] * Xd[j] / m->M;
        k->vcom[1] += D[72 + j] * Xd[j] / m->M;
        for (i = 0; i < B7_NX; i++) Dx += D[9 * j + i] * Xd[i];
        k->Ekin += 0.5 * Xd[j] * Dx;
    }
    k->Epot = p->g * m->M * k->com[1];
    /* th = B^T X exactly (the actuator coordinates are linear in X), th' = B^T X' */
    for (i = 0; i < B7_NU; i++) {
        k->th[i] = k->dth[i] = 0;
        for (j = 0; j < B7_NX; j++) {
            k->th[i] += B[B7_NU * j + i] * X[j];
            k->dth[i] += B[B7_NU * j + i] * Xd[j];
        }
    }
}
