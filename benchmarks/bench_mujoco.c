#define _POSIX_C_SOURCE 199309L
/* The core against MuJoCo, both in C in one process, at the same state: ns per evaluation, the best
 * of 5 repeats (interleaved, so drift of the machine's speed hits both alike).
 *
 *   bench_mujoco MODEL.xml STATE.txt [n]
 *
 * MODEL.xml is the CK biped as MJCF and STATE.txt the state, both written by
 * benchmarks/run_benchmarks.py (which builds and runs this and prints the ratios). Cases:
 *   flight:    b7_forward_dynamics(none, none) against mj_forward, and against the smaller pipeline
 *              mj_fwdPosition + mj_fwdVelocity + mj_fwdActuation + mj_fwdAcceleration (qacc_smooth),
 *              and against the least chain of MuJoCo's functions that gives qacc (mj_minimal);
 *   flat foot: b7_forward_dynamics(flat, none), exact (KKT), against mj_forward with a weld equality
 *              between the left foot and the world, which MuJoCo's soft-constraint solver handles
 *              (regularised: not the same answer, see the "soft" line of the output);
 *   two flat feet: b7_forward_dynamics(flat, flat) against mj_forward with both feet welded.
 * Before timing, the program checks that MuJoCo holds the same robot: D = T^T M T (mj_fullM) and,
 * in flight, qacc = T X'' (mj_forward, the pipeline and mj_minimal).
 * Output: one "key value" per line. */
#include "biped7.h"
#include "bench_util.h"

#include <mujoco/mujoco.h>
#include <string.h>

static double g_sink;

/* The least of MuJoCo's pipeline that gives the flight accelerations: positions, composite inertia,
 * its factorisation, velocities, the bias forces by RNE, and the solve. */
static void mj_minimal(const mjModel *m, mjData *d, double *qacc, double *work)
{
    int i;
    mj_kinematics(m, d);
    mj_comPos(m, d);
    mj_makeM(m, d);
    mj_factorM(m, d);
    mj_comVel(m, d);
    mj_rne(m, d, 0, work);
    for (i = 0; i < m->nv; i++) work[i] = d->qfrc_applied[i] - work[i];
    mj_solveM(m, d, qacc, work, 1);
}

static void set_state(const mjModel *m, mjData *d, const bench_state *s, const double *Xd)
{
    bench_map(s, s->X, d->qpos);
    bench_map(s, Xd, d->qvel);
    memcpy(d->qfrc_applied, s->f, sizeof(double) * (size_t)m->nv);
}

int main(int argc, char **argv)
{
    const long n = argc > 3 ? atol(argv[3]) : 200000;
    char err[1000] = "";
    bench_state s;
    b7_params p;
    b7_model bm;
    b7_fd_result r, r_flat;
    mjModel *m;
    mjData *d;
    double D[81], M[81], TXdd[9], emax = 0, escale = 0;
    double qacc_min[9], work[9];
    double t_b7_flight = 1e30, t_mj_flight = 1e30, t_mj_pipe = 1e30, t_mj_min = 1e30;
    double t_b7_flat = 1e30, t_mj_flat = 1e30, t_b7_flat2 = 1e30, t_mj_flat2 = 1e30;
    double t_rk_flight = 1e30, t_rk_flat2 = 1e30;
    b7_model rk;   /* the RK robot at the same state: MuJoCo has no rolling knee, so only the core's time */
    int foot, i, rep;
    const int flight_flags = mjDSBL_CONTACT | mjDSBL_EQUALITY | mjDSBL_CONSTRAINT;
    const int flat_flags = mjDSBL_CONTACT;

    if (argc < 3) {
        fprintf(stderr, "usage: %s MODEL.xml STATE.txt [n]\n", argv[0]);
        return 2;
    }
    bench_load_state(argv[2], &s);
    b7_params_default(&p);
    if (b7_model_init(&bm, B7_CK, &p, err, sizeof err) != B7_OK) {
        fprintf(stderr, "b7_model_init: %s\n", err);
        return 1;
    }
    if (b7_model_init(&rk, B7_RK, &p, err, sizeof err) != B7_OK) {
        fprintf(stderr, "b7_model_init (RK): %s\n", err);
        return 1;
    }
    m = mj_loadXML(argv[1], NULL, err, sizeof err);
    if (!m) {
        fprintf(stderr, "mj_loadXML: %s\n", err);
        return 1;
    }
    if (m->nv != 9 || m->nq != 9 || m->neq != 2) {
        fprintf(stderr, "MuJoCo model: nq %ld nv %ld neq %ld, expected 9 9 2\n", (long)m->nq, (long)m->nv,
                (long)m->neq);
        return 1;
    }
    d = mj_makeData(m);
    printf("mujoco_version %d\n", mj_version());

    /* ---- the same robot? mass matrix and flight accelerations at the state ---- */
    m->opt.disableflags = flight_flags;
    set_state(m, d, &s, s.Xd);
    mj_forward(m, d);
    mj_fullM(m, d, M);
    b7_dynamics_terms(&bm, s.X, s.Xd, D, NULL, NULL);
    printf("check_mass_matrix %.3e\n", bench_mass_error(&s, M, D));
    b7_forward_dynamics(&bm, s.X, s.Xd, s.G, B7_NONE, B7_NONE, &r, NULL, 0);
    bench_map(&s, r.Xdd, TXdd);
    for (i = 0; i < 9; i++) {
        emax = fmax(emax, fmax(fabs(d->qacc[i] - TXdd[i]), fabs(d->qacc_smooth[i] - TXdd[i])));
        escale = fmax(escale, fabs(TXdd[i]));
    }
    mj_resetData(m, d);
    set_state(m, d, &s, s.Xd);
    mj_minimal(m, d, qacc_min, work);
    for (i = 0; i < 9; i++) emax = fmax(emax, fabs(qacc_min[i] - TXdd[i]));
    printf("check_flight_qacc %.3e\n", emax / escale);

    /* ---- the welds at the flat state: relpose = the world's pose in the foot's frame, so the
     * constraint holds there (position and, Xd_flat being projected, velocity) ---- */
    m->opt.disableflags = flat_flags;
    set_state(m, d, &s, s.Xd_flat);
    mj_kinematics(m, d);
    for (i = 0; i < 2; i++) {
        double *ed = m->eq_data + mjNEQDATA * i, negx[3];
        int j;
        foot = mj_name2id(m, mjOBJ_BODY, i == 0 ? "foot_left" : "foot_right");
        if (foot < 0 || m->eq_type[i] != mjEQ_WELD || m->eq_obj1id[i] != foot) {
            fprintf(stderr, "MuJoCo model: equality %d is not a weld of foot_%s\n", i, i ? "right" : "left");
            return 1;
        }
        for (j = 0; j < 3; j++) negx[j] = -d->xpos[3 * foot + j];
        mju_mulMatTVec3(ed + 3, d->xmat + 9 * foot, negx);
        mju_negQuat(ed + 6, d->xquat + 4 * foot);
    }
    /* two flat feet: both welds hold at the state with Xd_flat2 */
    set_state(m, d, &s, s.Xd_flat2);
    mj_forward(m, d);
    {
        double viol = 0;
        for (i = 0; i < d->nefc; i++) viol = fmax(viol, fmax(fabs(d->efc_pos[i]), fabs(d->efc_vel[i])));
        printf("flat2_weld_violation %.3e\n", viol);
    }
    d->eq_active[1] = 0;   /* one flat foot: the right weld off */
    set_state(m, d, &s, s.Xd_flat);
    mj_forward(m, d);
    b7_forward_dynamics(&bm, s.X, s.Xd_flat, s.G, B7_FLAT, B7_NONE, &r_flat, NULL, 0);
    bench_map(&s, r_flat.Xdd, TXdd);
    emax = escale = 0;
    for (i = 0; i < 9; i++) {
        emax = fmax(emax, fabs(d->qacc[i] - TXdd[i]));
        escale = fmax(escale, fabs(TXdd[i]));
    }
    {
        double viol = 0;
        for (i = 0; i < d->nefc; i++) viol = fmax(viol, fmax(fabs(d->efc_pos[i]), fabs(d->efc_vel[i])));
        printf("flat_weld_violation %.3e\n", viol);
    }
    printf("flat_nefc %d\n", d->nefc);
    printf("flat_solver_niter %d\n", d->solver_niter[0]);
    printf("flat_soft_vs_exact %.3e\n", emax / escale);

    /* ---- timing ---- */
    for (rep = 0; rep < BENCH_REPEATS; rep++) {
        double X[9], t0;
        long k;
        const double x0 = s.X[7], q0 = d->qpos[0];   /* xH: a shift that changes no dynamics */
        memcpy(X, s.X, sizeof X);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            X[7] = x0 + 1e-9 * (double)(k & 1023);
            b7_forward_dynamics(&bm, X, s.Xd, s.G, B7_NONE, B7_NONE, &r, NULL, 0);
            g_sink += r.Xdd[0];
        }
        t_b7_flight = fmin(t_b7_flight, bench_now() - t0);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            X[7] = x0 + 1e-9 * (double)(k & 1023);
            b7_forward_dynamics(&bm, X, s.Xd_flat, s.G, B7_FLAT, B7_NONE, &r, NULL, 0);
            g_sink += r.Xdd[0];
        }
        t_b7_flat = fmin(t_b7_flat, bench_now() - t0);

        m->opt.disableflags = flight_flags;
        set_state(m, d, &s, s.Xd);
        t0 = bench_now();
        for (k = 0; k < n; k++) {
            d->qpos[0] = q0 + 1e-9 * (double)(k & 1023);
            mj_forward(m, d);
            g_sink += d->qacc[0];
        }
        t_mj_flight = fmin(t_mj_flight, bench_now() - t0);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            d->qpos[0] = q0 + 1e-9 * (double)(k & 1023);
            mj_fwdPosition(m, d);
            mj_fwdVelocity(m, d);
            mj_fwdActuation(m, d);
            mj_fwdAcceleration(m, d);
            g_sink += d->qacc_smooth[0];
        }
        t_mj_pipe = fmin(t_mj_pipe, bench_now() - t0);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            d->qpos[0] = q0 + 1e-9 * (double)(k & 1023);
            mj_minimal(m, d, qacc_min, work);
            g_sink += qacc_min[0];
        }
        t_mj_min = fmin(t_mj_min, bench_now() - t0);

        m->opt.disableflags = flat_flags;
        set_state(m, d, &s, s.Xd_flat);
        t0 = bench_now();
        for (k = 0; k < n; k++) {
            d->qpos[0] = q0 + 1e-9 * (double)(k & 1023);
            mj_forward(m, d);
            g_sink += d->qacc[0];
        }
        t_mj_flat = fmin(t_mj_flat, bench_now() - t0);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            X[7] = x0 + 1e-9 * (double)(k & 1023);
            b7_forward_dynamics(&bm, X, s.Xd_flat2, s.G, B7_FLAT, B7_FLAT, &r, NULL, 0);
            g_sink += r.Xdd[0];
        }
        t_b7_flat2 = fmin(t_b7_flat2, bench_now() - t0);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            X[7] = x0 + 1e-9 * (double)(k & 1023);
            b7_forward_dynamics(&rk, X, s.Xd, s.G, B7_NONE, B7_NONE, &r, NULL, 0);
            g_sink += r.Xdd[0];
        }
        t_rk_flight = fmin(t_rk_flight, bench_now() - t0);

        t0 = bench_now();
        for (k = 0; k < n; k++) {
            X[7] = x0 + 1e-9 * (double)(k & 1023);
            b7_forward_dynamics(&rk, X, s.Xd_flat2, s.G, B7_FLAT, B7_FLAT, &r, NULL, 0);
            g_sink += r.Xdd[0];
        }
        t_rk_flat2 = fmin(t_rk_flat2, bench_now() - t0);

        d->eq_active[1] = 1;
        set_state(m, d, &s, s.Xd_flat2);
        t0 = bench_now();
        for (k = 0; k < n; k++) {
            d->qpos[0] = q0 + 1e-9 * (double)(k & 1023);
            mj_forward(m, d);
            g_sink += d->qacc[0];
        }
        t_mj_flat2 = fmin(t_mj_flat2, bench_now() - t0);
        d->eq_active[1] = 0;
    }
    printf("b7_fd_flight %.1f\n", 1e9 * t_b7_flight / n);
    printf("mj_forward_flight %.1f\n", 1e9 * t_mj_flight / n);
    printf("mj_pipeline_flight %.1f\n", 1e9 * t_mj_pipe / n);
    printf("mj_minimal_flight %.1f\n", 1e9 * t_mj_min / n);
    printf("b7_fd_flat %.1f\n", 1e9 * t_b7_flat / n);
    printf("mj_forward_flat %.1f\n", 1e9 * t_mj_flat / n);
    printf("b7_fd_flat2 %.1f\n", 1e9 * t_b7_flat2 / n);
    printf("mj_forward_flat2 %.1f\n", 1e9 * t_mj_flat2 / n);
    printf("b7_rk_fd_flight %.1f\n", 1e9 * t_rk_flight / n);
    printf("b7_rk_fd_flat2 %.1f\n", 1e9 * t_rk_flat2 / n);
    if (g_sink == 12345.678) puts("");
    mj_deleteData(d);
    mj_deleteModel(m);
    return 0;
}
