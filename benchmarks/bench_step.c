#define _POSIX_C_SOURCE 199309L
/* One 1 ms step of the whole FMU (fmi2DoStep at default accuracy: DOPRI5 to 1e-10, projection onto
 * the contacts, the dynamics at the new point; the other outputs are computed when read) against
 * MuJoCo's mj_step of the same robot at a 1 ms timestep, RK4 and Euler, in one process,
 * interleaved, best of 5.
 *
 *   bench_step MODEL.xml STATE.txt [steps]
 *
 * Four cases, each a run of `steps` steps from the same start, restarted (untimed) for every repeat:
 *   flight:         the benchmark's random state (contacts disabled), its random torques held: the
 *                   light feet spin up (to about 20 turns a second in 0.2 s), the FMU's step control
 *                   needs about 1.4 internal steps per 1 ms: the stress case;
 *   ballistic:      the same state without torques (a fall with joint rates up to 1 rad/s);
 *   single support: the default standing pose at rest on the left foot, the right one free, no
 *                   torques (the robot starts to fold); the FMU holds the foot flat (exact), MuJoCo
 *                   welds it where it stands (soft constraint);
 *   double support: the default standing pose at rest, zero torques, both feet held / welded.
 * The FMU is linked from its sources (fmi2_cs.c, biped7_fmu.c, the core); where its time goes is counted
 * with callgrind (benchmarks/README.md), which is reproducible where timing single stages is not. Output:
 * one "key value" per line (benchmarks/run_benchmarks.py prints the table). */
#include "fmu_model.h"
#include "bench_util.h"

#include <mujoco/mujoco.h>
#include <string.h>

static double g_sink;

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String msg, ...)
{
    (void)e; (void)c;
    if (s >= fmi2Warning) fprintf(stderr, "[%s] %s\n", n, msg);
}

static fmi2ValueReference vr_of(const char *name)
{
    const fmu_tables *t = fmu_model_tables();
    int i;
    for (i = 0; i < t->n_vars; i++) if (strcmp(t->vars[i].name, name) == 0) return t->vars[i].vr;
    fprintf(stderr, "no variable %s\n", name);
    exit(2);
}

static const char *const XN[18] = {"q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH",
                                   "dq0", "dq1", "dq2", "dq3", "dq4", "dq5", "dq6", "dxH", "dzH"};

/* an initialised FMU instance at (X, Xd) with torques G in mode (left, right), knees 1 CK, 2 RK */
static fmi2Component fmu_at(const double X[9], const double Xd[9], const double G[6], int left, int right, int knee)
{
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, MODEL_GUID, "", &cb, fmi2False, fmi2False);
    fmi2ValueReference vr;
    int i, k;
    fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
    vr = vr_of("knee"); k = knee; fmi2SetInteger(c, &vr, 1, &k);
    vr = vr_of("contact_left"); fmi2SetInteger(c, &vr, 1, &left);
    vr = vr_of("contact_right"); fmi2SetInteger(c, &vr, 1, &right);
    fmi2EnterInitializationMode(c);
    for (i = 0; i < 18; i++) { vr = vr_of(XN[i]); fmi2SetReal(c, &vr, 1, i < 9 ? &X[i] : &Xd[i - 9]); }
    for (i = 0; i < 6; i++) { char n[8]; snprintf(n, sizeof n, "Gamma%d", i + 1); vr = vr_of(n); fmi2SetReal(c, &vr, 1, &G[i]); }
    if (fmi2ExitInitializationMode(c) > fmi2Warning) { fprintf(stderr, "FMU initialisation failed\n"); exit(1); }
    return c;
}

static void mj_at(const mjModel *m, mjData *d, const bench_state *s, const double X[9], const double Xd[9], const double *f)
{
    mj_resetData(m, d);
    bench_map(s, X, d->qpos);
    bench_map(s, Xd, d->qvel);
    memcpy(d->qfrc_applied, f, sizeof(double) * (size_t)m->nv);
}

/* both welds' relpose at the current pose of the feet */
static void weld_here(mjModel *m, mjData *d)
{
    int i, j;
    mj_kinematics(m, d);
    for (i = 0; i < 2; i++) {
        const int foot = m->eq_obj1id[i];
        double *ed = m->eq_data + mjNEQDATA * i, negx[3];
        for (j = 0; j < 3; j++) negx[j] = -d->xpos[3 * foot + j];
        mju_mulMatTVec3(ed + 3, d->xmat + 9 * foot, negx);
        mju_negQuat(ed + 6, d->xquat + 4 * foot);
    }
}

int main(int argc, char **argv)
{
    const long steps = argc > 3 ? atol(argv[3]) : 200;
    char err[1000] = "";
    bench_state s;
    mjModel *m;
    mjData *d;
    int cs, rep, i;
    b7_params p;
    b7_model bm;
    double Xs[9], Xds[9] = {0}, G0[6] = {0}, f0[9] = {0};
    if (argc < 3) { fprintf(stderr, "usage: %s MODEL.xml STATE.txt [steps]\n", argv[0]); return 2; }
    bench_load_state(argv[2], &s);
    m = mj_loadXML(argv[1], NULL, err, sizeof err);
    if (!m) { fprintf(stderr, "mj_loadXML: %s\n", err); return 1; }
    d = mj_makeData(m);
    m->opt.timestep = 1e-3;
    b7_params_default(&p);
    b7_model_init(&bm, B7_CK, &p, NULL, 0);
    b7_default_state(&bm, Xs, Xds);

    for (cs = 0; cs < 4; cs++) {
        /* flight, ballistic: the random state; single, double: the standing pose at rest */
        static const char *const names[4] = {"flight", "ballistic", "single", "double"};
        static const int left[4] = {0, 0, 1, 1}, right[4] = {0, 0, 0, 1};
        const int standing = cs >= 2;
        const double *X = standing ? Xs : s.X, *Xd = standing ? Xds : s.Xd, *G = cs == 0 ? s.G : G0;
        const double *f = cs == 0 ? s.f : f0;
        const char *name = names[cs];
        fmi2Component c = fmu_at(X, Xd, G, left[cs], right[cs], 1);
        /* the RK robot from the same start (MuJoCo has no rolling knee: timed against the CK robot's step) */
        fmi2Component c_rk = fmu_at(X, Xd, G, left[cs], right[cs], 2);
        fmi2FMUstate start = NULL, start_rk = NULL;
        double t_fmu = 1e30, t_rk = 1e30, t_rk4 = 1e30, t_euler = 1e30, diff_rk4 = 0, diff_euler = 0, scale = 0;
        fmi2GetFMUstate(c, &start);
        fmi2GetFMUstate(c_rk, &start_rk);
        m->opt.disableflags = standing ? mjDSBL_CONTACT : (mjDSBL_CONTACT | mjDSBL_EQUALITY | mjDSBL_CONSTRAINT);
        if (standing) { mj_at(m, d, &s, X, Xd, f); weld_here(m, d); }
        for (rep = 0; rep < BENCH_REPEATS; rep++) {
            double t0;
            long k;
            int integ;
            fmi2SetFMUstate(c, start);
            t0 = bench_now();
            for (k = 0; k < steps; k++) fmi2DoStep(c, 1e-3 * (double)k, 1e-3, fmi2True);
            t_fmu = fmin(t_fmu, bench_now() - t0);
            fmi2SetFMUstate(c_rk, start_rk);
            t0 = bench_now();
            for (k = 0; k < steps; k++) fmi2DoStep(c_rk, 1e-3 * (double)k, 1e-3, fmi2True);
            t_rk = fmin(t_rk, bench_now() - t0);
            for (integ = 0; integ < 2; integ++) {
                m->opt.integrator = integ == 0 ? mjINT_RK4 : mjINT_EULER;
                mj_at(m, d, &s, X, Xd, f);
                d->eq_active[1] = right[cs] != 0;   /* single support: the right weld off */
                t0 = bench_now();
                for (k = 0; k < steps; k++) mj_step(m, d);
                t0 = bench_now() - t0;
                if (integ == 0) t_rk4 = fmin(t_rk4, t0); else t_euler = fmin(t_euler, t0);
                g_sink += d->qpos[0];
                if (rep == 0) {
                    /* where the runs end: the FMU's state mapped to MuJoCo's joints against qpos */
                    double Xe[9], TX[9], dmax = 0;
                    for (i = 0; i < 9; i++) { fmi2ValueReference vr = vr_of(XN[i]); fmi2GetReal(c, &vr, 1, &Xe[i]); }
                    bench_map(&s, Xe, TX);
                    for (i = 0; i < 9; i++) { dmax = fmax(dmax, fabs(TX[i] - d->qpos[i])); scale = fmax(scale, fabs(Xe[i] - X[i])); }
                    if (integ == 0) diff_rk4 = dmax; else diff_euler = dmax;
                }
            }
        }
        printf("%s_fmu_us %.3f\n", name, 1e6 * t_fmu / (double)steps);
        printf("%s_fmu_rk_us %.3f\n", name, 1e6 * t_rk / (double)steps);
        printf("%s_mj_rk4_us %.3f\n", name, 1e6 * t_rk4 / (double)steps);
        printf("%s_mj_euler_us %.3f\n", name, 1e6 * t_euler / (double)steps);
        printf("%s_end_diff_rk4 %.3e\n", name, diff_rk4);
        printf("%s_end_diff_euler %.3e\n", name, diff_euler);
        printf("%s_motion %.3e\n", name, scale);

        {
            fmi2ValueReference vs = vr_of("solver_steps");
            fmi2Integer ns = 0;
            long k;
            fmi2SetFMUstate(c, start);
            for (k = 0; k < steps; k++) fmi2DoStep(c, 1e-3 * (double)k, 1e-3, fmi2True);
            fmi2GetInteger(c, &vs, 1, &ns);
            printf("%s_internal_steps %.3f\n", name, (double)ns / (double)steps);
            fmi2SetFMUstate(c_rk, start_rk);
            for (k = 0; k < steps; k++) fmi2DoStep(c_rk, 1e-3 * (double)k, 1e-3, fmi2True);
            fmi2GetInteger(c_rk, &vs, 1, &ns);
            printf("%s_internal_steps_rk %.3f\n", name, (double)ns / (double)steps);
        }
        fmi2FreeFMUstate(c, &start);
        fmi2FreeFMUstate(c_rk, &start_rk);
        fmi2FreeInstance(c);
        fmi2FreeInstance(c_rk);
    }
    if (g_sink == 12345.678) puts("");
    mj_deleteData(d);
    mj_deleteModel(m);
    return 0;
}
