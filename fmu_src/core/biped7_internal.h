/* Internal interfaces shared by the core's files (not part of the public API). */
#ifndef BIPED7_INTERNAL_H
#define BIPED7_INTERNAL_H

#include "biped7.h"
#include "num_format.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

/* sin and cos of q0..q6 and of the rolling angles gamma1, gamma2 (index 0: left, 1: right) */
typedef struct { double s[7], c[7], g[2], sg[2], cg[2]; } b7_trig;

/* One leg: ankle and RK knee point, d ankle/d(shin, thigh) and the ankle's velocity-product
 * acceleration (ax, az). */
typedef struct {
    int i_shin, i_thigh, i_foot;
    double ankle[2], knee[2];
    double u_shin, u_thigh, v_shin, v_thigh;
    double ax, az;
} b7_leg;

void b7_trig_eval(const b7_model *m, const double X[B7_NX], b7_trig *t);
void b7_terms_from_trig(const b7_model *m, const b7_trig *t, const double *Xd, double *D, double *H, double *Q);
void b7_apply_input(const b7_model *m, const double G[B7_NU], double f[B7_NX]);   /* f = B G */
void b7_leg_eval(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double *Xd, int foot, b7_leg *L);
/* The contact kinds are valid and X (and Xd, if not NULL) finite; the reason names the culprit. */
b7_status b7_check_input(b7_contact left, b7_contact right, const double X[B7_NX], const double *Xd,
                         char *reason, size_t n);
/* b7_forward_dynamics without the checks of its inputs (valid kinds, finite X, Xd, Gamma: the
 * caller's guarantee); the outputs are checked as there. */
b7_status b7_forward_dynamics_trusted(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                      const double Gamma[B7_NU], b7_contact left, b7_contact right,
                                      b7_fd_result *out, char *reason, size_t n);
/* contact_auto's rule for a start (b7_sim_init) and for a restored state (b7_sim_check_restored), one
 * source: no sole corner more than ground_tol below the ground. Returns the first corner (2 foot + c)
 * that is, its depth (m, > 0) in *depth, or -1. */
int b7_corner_below_ground(const b7_model *m, const double X[B7_NX], double ground_tol, double *depth);
/* b7_forward_dynamics_ct without the input checks (the integrator's stages, as b7_forward_dynamics_trusted) */
b7_status b7_forward_dynamics_ct_trusted(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                         const double Gamma[B7_NU], const b7_contacts *ct, b7_fd_result *out,
                                         char *reason, size_t n);
int b7_contact_rows_trig(const b7_model *m, const b7_trig *t, const double X[B7_NX], const double *Xd,
                         int foot, b7_contact kind, double *A, double *adot, double *c);

/* The pose a flat foot is held at (the targets of A_c flat's z and angle rows): the foot angle at the
 * multiple k pi of pi nearest its angle q, the ankle at z = hp cos(k pi) = +-hp, so that heel and toe
 * are on the ground. k = 0 (the paper's flat foot: angle 0, ankle at z = hp) unless the foot has
 * turned by more than pi/2. Departs from the paper (target angle 0 always): a foot wound by full
 * turns is held where it is, not unwound through the body, and one upside down (k odd: the sole
 * faces up, the ankle is below the ground) rests on the same two corners, the only parts of the
 * robot that touch the ground. A held foot stays within nanometres of its target, so k never
 * changes while it is held (issue 15: a heel -> flat roll-over of an upside-down foot was
 * projected onto angle 0, a half turn through the body, +29 J of kinetic energy). */
static inline void b7_flat_target(const b7_model *m, double q, double *q_target, double *z_target)
{
    const double pi = 3.14159265358979323846, k = nearbyint(q / pi);
    if (k == 0) { *q_target = 0; *z_target = m->p.hp; return; }
    *q_target = k * pi;
    *z_target = fmod(k, 2.0) != 0 ? -m->p.hp : m->p.hp;
}

static inline void b7_reason(char *buf, size_t n, const char *fmt, ...)
{
    va_list ap;
    if (!buf || n == 0) return;
    va_start(ap, fmt);
    vsnprintf(buf, n, fmt, ap);
    va_end(ap);
}

/* ---- small dense linear algebra (biped7_linalg.c) ---- */
/* Cholesky D = L L^T of the 9x9 inertia matrix, using its arrowhead profile (legs and trunk couple
 * only through xH, zH), so L has the pattern of D: no fill-in. L row-major, lower; only its pattern
 * is written, plus the reciprocals of its diagonal in the upper triangle (for the solves): read L
 * only through the two solves. Returns 0 if D is not positive definite. */
int b7_chol9(const double D[81], double L[81]);
void b7_chol9_solve_L(const double L[81], double x[9]);   /* x <- L^{-1} x */
void b7_chol9_solve_Lt(const double L[81], double x[9]);  /* x <- L^{-T} x */
/* LDL^T of the same arrowhead D (unit L in the pattern, 1/d_i on its diagonal), and the solve of
 * D x = r with it (x <- D^{-1} x): no square roots, for the forward dynamics without contacts.
 * Returns 0 if D is not positive definite. */
int b7_ldl9(const double D[81], double L[81]);
void b7_ldl9_solve(const double L[81], double x[9]);
/* One-sided Jacobi SVD of the rows x cols matrix W (column-major: column k at W + rows*k, cols <= 12):
 * on return column k of W is u_k sigma_k, sigma[k] its norm, V (cols x cols, column-major) the right
 * singular vectors. */
void b7_svd_jacobi(int rows, int cols, double *W, double *sigma, double *V);

#endif
