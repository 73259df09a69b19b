/*
 * A C driver of the Biped7 FMU's sources (linked directly, no FMU unpacking): every FMI 2.0 CS call,
 * every mode, mode switches, FMU state get/set/serialise/deserialise, reset, bad input, plus
 * fuzzing, random call sequences, two threads and a long run. Built by tests/test_hardening_c.py
 * with AddressSanitizer + UndefinedBehaviorSanitizer (float-cast-overflow included) and run under
 * valgrind memcheck; it checks results itself and exits non-zero on any failed check.
 *
 *   drive_fmu scenario                   every mode, switch, state, reset and bad input
 *   drive_fmu fuzz SEED SECONDS          deserialisation fuzzing: random, mutated and checksum-fixed blobs
 *   drive_fmu random SEED SECONDS        random FMI call sequences on up to three instances
 *   drive_fmu events SEED SECONDS        random contact_auto runs: no event adds energy (each event isolated)
 *   drive_fmu threads                    two instances in two threads == the same runs one after the other
 *   drive_fmu long SIM_SECONDS           1 kHz double support under PD control: RSS flat, state finite
 *   drive_fmu bench N [flat|flight]      N doSteps of 1 ms (flat/flat, none/none or both): us per step
 *
 * Time is bounded by work and CPU time, never by wall time (a loaded machine must not fail a run): a
 * doStep of a restored state may do at most the work the core's bound allows (B7_MAX_STEPS_PER_CALL
 * internal steps plus one per event, at most 7 evaluations each), any single call at most CALL_CPU_LIMIT
 * s of CPU time (a wide margin: the slowest legitimate call takes ~1 s under the sanitizers), and the
 * fuzz and random runs last SECONDS of CPU time. An alarm with a wall budget of several times that is only
 * the last resort against a call that hangs. The fuzzer also checks that event_count never decreases and
 * is never negative, and that last_event_time is not after the time, across every doStep.
 * Build: cc -std=c99 -I fmu_src -I fmu_src/core -I fmu_src/fmi -I <guid dir> -I <fmi headers>
 *        tests/c/drive_fmu.c fmu_src/core/[all .c] fmu_src/fmi/fmi2_common.c fmu_src/fmi/fmi2_cs.c fmu_src/fmi/fmi2_me.c fmu_src/biped7_fmu.c -lm -lpthread
 */
#define _POSIX_C_SOURCE 200809L
#include "fmu_model.h"

#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* s of CPU time: no single FMI call may take longer; times BIPED7_DRIVE_SLOWDOWN (an instrumented run,
 * valgrind: ~50) */
static double call_limit_scale = 1.0;
#define CALL_CPU_LIMIT (60.0 * call_limit_scale)

static int n_fail;
#define CHECK(cond, ...)                                                              \
    do {                                                                              \
        if (!(cond)) {                                                                \
            n_fail++;                                                                 \
            fprintf(stderr, "CHECK failed (%s:%d): ", __FILE__, __LINE__);            \
            fprintf(stderr, __VA_ARGS__);                                             \
            fputc('\n', stderr);                                                      \
        }                                                                             \
    } while (0)

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* CPU time of this process (s): what the budgets and the per-call limit count, whatever the load */
static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* ---- instances with a log book ---------------------------------------------------------- */
typedef struct { int errors, warnings; char last[2048]; int verbose; } logbook;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    logbook *b = (logbook *)env;
    (void)category;
    if (!b) return;
    if (status >= fmi2Error) b->errors++;
    if (status == fmi2Warning) b->warnings++;
    snprintf(b->last, sizeof b->last, "%s", message);
    if (b->verbose) fprintf(stderr, "[%s %d] %s\n", name, (int)status, message);
}

typedef struct { fmi2CallbackFunctions cb; logbook log; fmi2Component c; } inst_t;

/* every allocation of the FMU goes through these callbacks: counted (atomically: threads share them) */
static long n_alloc;
static void *alloc_(size_t n, size_t s) { __sync_fetch_and_add(&n_alloc, 1); return calloc(n, s); }

static int make(inst_t *I, const char *name)
{
    memset(I, 0, sizeof *I);
    I->log.verbose = getenv("DRIVE_VERBOSE") != NULL;
    I->cb.logger = logger;
    I->cb.allocateMemory = alloc_;
    I->cb.freeMemory = free;
    I->cb.componentEnvironment = &I->log;
    I->c = fmi2Instantiate(name, fmi2CoSimulation, MODEL_GUID, "", &I->cb, fmi2False, fmi2False);
    return I->c != NULL;
}

static void drop(inst_t *I) { if (I->c) fmi2FreeInstance(I->c); I->c = NULL; }

static const fmu_var *var(const char *name)
{
    const fmu_tables *t = fmu_model_tables();
    int i;
    for (i = 0; i < t->n_vars; i++) if (strcmp(t->vars[i].name, name) == 0) return &t->vars[i];
    fprintf(stderr, "no variable %s\n", name);
    exit(2);
}

static fmi2Status set_r(inst_t *I, const char *n, double v) { fmi2ValueReference r = var(n)->vr; return fmi2SetReal(I->c, &r, 1, &v); }
static fmi2Status set_i(inst_t *I, const char *n, int v) { fmi2ValueReference r = var(n)->vr; return fmi2SetInteger(I->c, &r, 1, &v); }
static fmi2Status set_b(inst_t *I, const char *n, int v) { fmi2ValueReference r = var(n)->vr; fmi2Boolean b = v != 0; return fmi2SetBoolean(I->c, &r, 1, &b); }
static double get_r(inst_t *I, const char *n)
{
    fmi2ValueReference r = var(n)->vr;
    double v = NAN;
    if (fmi2GetReal(I->c, &r, 1, &v) > fmi2Warning) return NAN;
    return v;
}

static const char *const GAMMA[6] = {"Gamma1", "Gamma2", "Gamma3", "Gamma4", "Gamma5", "Gamma6"};
static const char *const XN[18] = {"q0", "q1", "q2", "q3", "q4", "q5", "q6", "xH", "zH",
                                   "dq0", "dq1", "dq2", "dq3", "dq4", "dq5", "dq6", "dxH", "dzH"};

/* Every variable read (Real, Integer, Boolean); a Real returned with fmi2OK/Warning must be finite.
 * Returns the worst status; values appended to out (if not NULL, room for n_vars doubles). */
static fmi2Status read_all(inst_t *I, double *out)
{
    const fmu_tables *t = fmu_model_tables();
    fmi2Status worst = fmi2OK;
    int i;
    for (i = 0; i < t->n_vars; i++) {
        const fmu_var *v = &t->vars[i];
        fmi2Status st;
        double x = 0;
        if (v->type == FMU_REAL) {
            st = fmi2GetReal(I->c, &v->vr, 1, &x);
            if (st <= fmi2Warning) CHECK(isfinite(x), "%s = %g returned with status %d", v->name, x, (int)st);
        } else if (v->type == FMU_BOOLEAN) {
            fmi2Boolean b = 0;
            st = fmi2GetBoolean(I->c, &v->vr, 1, &b);
            x = b;
        } else {
            fmi2Integer k = 0;
            st = fmi2GetInteger(I->c, &v->vr, 1, &k);
            x = k;
        }
        if (out) out[i] = x;
        if (st > worst) worst = st;
        if (st > fmi2Warning) break;   /* the instance is in the error state now: stop reading */
    }
    return worst;
}

static double foot_angle(int kind) { return kind == B7_HEEL ? 0.25 : kind == B7_TOE ? -0.25 : 0.0; }

/* setup, parameters, start pose for the contacts, initialisation */
static fmi2Status start(inst_t *I, int knee, int left, int right)
{
    fmi2Status s = fmi2SetupExperiment(I->c, fmi2False, 0, 0.0, fmi2False, 0);
    if (s <= fmi2Warning) s = set_i(I, "knee", knee);
    if (s <= fmi2Warning) s = set_i(I, "contact_left", left);
    if (s <= fmi2Warning) s = set_i(I, "contact_right", right);
    if (s <= fmi2Warning) s = fmi2EnterInitializationMode(I->c);
    if (s <= fmi2Warning) s = set_r(I, "q0", foot_angle(left));
    if (s <= fmi2Warning) s = set_r(I, "q5", foot_angle(right));
    if (s <= fmi2Warning) s = fmi2ExitInitializationMode(I->c);
    return s;
}

static fmi2Status steps(inst_t *I, int n, double h, int torques)
{
    int k, j;
    for (k = 0; k < n; k++) {
        const double t = fmu_model_time(&((fmu_instance *)I->c)->data);
        fmi2Status s;
        if (torques)
            for (j = 0; j < 6; j++) set_r(I, GAMMA[j], 2.0 * sin(7.0 * t + j) * (j % 2 ? 1 : -1));
        s = fmi2DoStep(I->c, t, h, fmi2True);
        if (s > fmi2Warning) return s;
    }
    return fmi2OK;
}

static double t_of(inst_t *I) { return fmu_model_time(&((fmu_instance *)I->c)->data); }

/* ---- scenario -------------------------------------------------------------------------- */
static void expect_error(inst_t *I, fmi2Status s, const char *word, const char *what)
{
    CHECK(s == fmi2Error, "%s: status %d, expected fmi2Error", what, (int)s);
    CHECK(!word || strstr(I->log.last, word), "%s: message \"%s\" lacks \"%s\"", what, I->log.last, word);
    fmi2Reset(I->c);
}

static void serialize_roundtrip(inst_t *A, inst_t *B, const char *what)
{
    fmi2FMUstate st = NULL, st2 = NULL;
    size_t size = 0;
    fmi2Byte *buf;
    double va[512], vb[512];
    CHECK(fmi2GetFMUstate(A->c, &st) == fmi2OK, "%s: get state", what);
    CHECK(fmi2SerializedFMUstateSize(A->c, st, &size) == fmi2OK && size > 0, "%s: size", what);
    buf = (fmi2Byte *)malloc(size);
    CHECK(fmi2SerializeFMUstate(A->c, st, buf, size) == fmi2OK, "%s: serialize", what);
    CHECK(fmi2SerializeFMUstate(A->c, st, buf, size - 1) == fmi2Error, "%s: short buffer accepted", what);
    fmi2Reset(A->c);
    CHECK(fmi2SetFMUstate(A->c, st) == fmi2OK, "%s: set state back", what);
    CHECK(fmi2DeSerializeFMUstate(B->c, buf, size, &st2) == fmi2OK, "%s: deserialize: %s", what, B->log.last);
    CHECK(fmi2SetFMUstate(B->c, st2) == fmi2OK, "%s: set deserialized state: %s", what, B->log.last);
    if (fmu_model_tables()->n_vars <= 512 && t_of(A) == t_of(B)) {
        const int nv = fmu_model_tables()->n_vars;
        if (((fmu_instance *)A->c)->state == FMU_ST_STEP_COMPLETE) {
            steps(A, 3, 1e-3, 1);
            steps(B, 3, 1e-3, 1);
        }
        read_all(A, va);
        read_all(B, vb);
        CHECK(memcmp(va, vb, (size_t)nv * sizeof va[0]) == 0, "%s: deserialized instance differs", what);
    }
    fmi2FreeFMUstate(A->c, &st);
    fmi2FreeFMUstate(B->c, &st2);
    CHECK(st == NULL && st2 == NULL, "%s: free state", what);
    free(buf);
}

/* Model Exchange: every mode, both knees, with and without contact_auto, driven by explicit Euler
 * with the FMU's events: the calls of fmi2_me.c and their model hooks under the sanitizers. */
static void me_scenario(void)
{
    int knee, left, right, aut, n_runs = 0, n_events = 0;
    for (knee = 1; knee <= 2; knee++)
        for (aut = 0; aut <= 1; aut++)
            for (left = 0; left <= 3; left++)
                for (right = 0; right <= 3; right++) {
                    inst_t A;
                    double x[18], dx[18], z[B7_NIND], z0[B7_NIND], nan18[18];
                    fmi2EventInfo ev;
                    fmi2Boolean enter = 0, term = 0;
                    fmi2FMUstate st = NULL, st2 = NULL;
                    fmi2Byte *buf;
                    size_t size = 0;
                    int k, i, it, ok = 1;
                    char what[96];
                    snprintf(what, sizeof what, "ME knee %d auto %d mode (%d, %d)", knee, aut, left, right);
                    memset(&A, 0, sizeof A);
                    A.cb.logger = logger;
                    A.cb.allocateMemory = alloc_;
                    A.cb.freeMemory = free;
                    A.cb.componentEnvironment = &A.log;
                    A.c = fmi2Instantiate("me", fmi2ModelExchange, MODEL_GUID, "", &A.cb, fmi2False, fmi2False);
                    CHECK(A.c != NULL, "%s: instantiate", what);
                    if (!A.c) continue;
                    set_b(&A, "contact_auto", aut);
                    if (start(&A, knee, left, right) > fmi2Warning) { drop(&A); continue; }
                    for (it = 0; it < 10; it++) {
                        CHECK(fmi2NewDiscreteStates(A.c, &ev) <= fmi2Warning, "%s: initial event iteration: %s", what, A.log.last);
                        if (!ev.newDiscreteStatesNeeded) break;
                    }
                    CHECK(fmi2EnterContinuousTimeMode(A.c) == fmi2OK, "%s: continuous-time mode", what);
                    CHECK(fmi2GetEventIndicators(A.c, z0, B7_NIND) == fmi2OK, "%s: indicators", what);
                    for (k = 0; k < 200 && ok; k++) {
                        const double t = 1e-4 * k;
                        for (i = 0; i < 6; i++) set_r(&A, GAMMA[i], 2.0 * sin(7.0 * t + i) * (i % 2 ? 1 : -1));
                        ok = fmi2GetContinuousStates(A.c, x, 18) == fmi2OK && fmi2GetDerivatives(A.c, dx, 18) <= fmi2Warning;
                        if (!ok) break;   /* a singular mode: reported, not a crash */
                        for (i = 0; i < 18; i++) x[i] += 1e-4 * dx[i];
                        ok = fmi2SetTime(A.c, t + 1e-4) == fmi2OK && fmi2SetContinuousStates(A.c, x, 18) == fmi2OK &&
                             fmi2GetEventIndicators(A.c, z, B7_NIND) <= fmi2Warning &&
                             fmi2CompletedIntegratorStep(A.c, fmi2True, &enter, &term) <= fmi2Warning;
                        if (!ok) break;
                        for (i = 0; i < B7_NIND; i++)
                            if ((z[i] > 0) != (z0[i] > 0)) enter = 1;
                        if (enter) {
                            n_events++;
                            ok = fmi2EnterEventMode(A.c) == fmi2OK;
                            for (it = 0; ok && it < 10; it++) {
                                ok = fmi2NewDiscreteStates(A.c, &ev) <= fmi2Warning;
                                if (!ev.newDiscreteStatesNeeded) break;
                            }
                            ok = ok && fmi2EnterContinuousTimeMode(A.c) == fmi2OK;
                            ok = ok && fmi2GetEventIndicators(A.c, z, B7_NIND) <= fmi2Warning;
                        }
                        memcpy(z0, z, sizeof z0);
                    }
                    if (!ok) { drop(&A); continue; }
                    n_runs++;
                    read_all(&A, NULL);
                    for (i = 0; i < 18; i++) nan18[i] = x[i];
                    nan18[k % 18] = NAN;
                    CHECK(fmi2SetContinuousStates(A.c, nan18, 18) == fmi2Error && strstr(A.log.last, XN[k % 18]),
                          "%s: NaN state: %s", what, A.log.last);
                    fmi2Reset(A.c);
                    set_b(&A, "contact_auto", aut);
                    CHECK(start(&A, knee, left, right) <= fmi2Warning, "%s: restart", what);
                    CHECK(fmi2GetFMUstate(A.c, &st) == fmi2OK, "%s: get state", what);
                    CHECK(fmi2SerializedFMUstateSize(A.c, st, &size) == fmi2OK, "%s: size", what);
                    buf = (fmi2Byte *)malloc(size);
                    CHECK(fmi2SerializeFMUstate(A.c, st, buf, size) == fmi2OK, "%s: serialize", what);
                    CHECK(fmi2DeSerializeFMUstate(A.c, buf, size, &st2) == fmi2OK, "%s: deserialize: %s", what, A.log.last);
                    CHECK(fmi2SetFMUstate(A.c, st2) == fmi2OK, "%s: set state: %s", what, A.log.last);
                    CHECK(fmi2DoStep(A.c, 0, 1e-3, fmi2True) == fmi2Error, "%s: doStep on ME accepted", what);
                    fmi2Reset(A.c);
                    fmi2FreeFMUstate(A.c, &st);
                    fmi2FreeFMUstate(A.c, &st2);
                    free(buf);
                    drop(&A);
                }
    printf("me scenario: %d of 64 runs integrated (explicit Euler, 20 ms), %d event instants\n", n_runs, n_events);
    CHECK(n_runs >= 40, "only %d ME runs could be integrated", n_runs);
}

static void scenario(void)
{
    inst_t A, B;
    int knee, left, right, k, n_modes = 0, n_singular = 0;
    double v[512];
    CHECK(make(&A, "A") && make(&B, "B"), "instantiate");
    /* every mode, both knees: steps with torques, outputs, state round trip, terminate, reset */
    for (knee = 1; knee <= 2; knee++)
        for (left = 0; left <= 3; left++)
            for (right = 0; right <= 3; right++) {
                char what[64];
                fmi2Status s;
                snprintf(what, sizeof what, "knee %d mode (%d, %d)", knee, left, right);
                fmi2Reset(A.c);
                fmi2Reset(B.c);
                s = start(&A, knee, left, right);
                CHECK(s <= fmi2Warning, "%s: start: %s", what, A.log.last);
                CHECK(start(&B, knee, left, right) <= fmi2Warning, "%s: start B", what);
                s = steps(&A, 15, 1e-3, 1);
                /* a foot may lose its footing under these torques: a singular mode is reported, not a crash */
                if (s > fmi2Warning) { fmi2Reset(A.c); n_singular++; continue; }
                n_modes++;
                steps(&B, 15, 1e-3, 1);
                read_all(&A, v);
                serialize_roundtrip(&A, &B, what);
                CHECK(fmi2Terminate(A.c) == fmi2OK, "%s: terminate", what);
                read_all(&A, NULL);
                CHECK(fmi2DoStep(A.c, t_of(&A), 1e-3, fmi2True) == fmi2Error, "%s: step after terminate", what);
            }
    printf("scenario: %d of 32 modes stepped, state round trip and terminate; %d lost their footing (reported)\n",
           n_modes, n_singular);
    CHECK(n_modes >= 24, "only %d modes could be stepped", n_modes);
    /* mode switches from double support */
    fmi2Reset(A.c);
    CHECK(start(&A, 2, 1, 1) == fmi2OK, "start flat/flat");
    steps(&A, 5, 1e-3, 0);
    CHECK(set_i(&A, "contact_right", 0) == fmi2OK, "lift the right foot");
    CHECK(set_i(&A, "contact_right", 1) == fmi2OK, "right foot down again (still on the ground): %s", A.log.last);
    CHECK(set_i(&A, "contact_left", 2) == fmi2OK, "left flat -> heel");
    CHECK(set_i(&A, "contact_left", 3) == fmi2OK, "heel -> toe of a flat foot: %s", A.log.last);
    steps(&A, 5, 1e-3, 0);
    CHECK(set_i(&A, "contact_left", 1) == fmi2Error && strstr(A.log.last, "contact_left = flat"), "toe -> flat with the heel up: %s",
          A.log.last);
    fmi2Reset(A.c);
    CHECK(start(&A, 1, 1, 0) == fmi2OK, "start flat/none");
    set_r(&A, "Gamma4", 3.0);
    steps(&A, 100, 1e-3, 0);
    CHECK(set_i(&A, "contact_right", 1) == fmi2Error && strstr(A.log.last, "the ground"), "flat while off the ground: %s", A.log.last);
    fmi2Reset(A.c);
    /* get and set the state across a mode switch: continues bit-identically */
    {
        fmi2FMUstate st = NULL;
        double x1[18], x2[18];
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        steps(&A, 10, 1e-3, 1);
        fmi2GetFMUstate(A.c, &st);
        for (k = 0; k < 2; k++) {
            int j;
            set_i(&A, "contact_right", 0);
            steps(&A, 20, 1e-3, 1);
            for (j = 0; j < 18; j++) (k ? x2 : x1)[j] = get_r(&A, XN[j]);
            fmi2SetFMUstate(A.c, st);
        }
        CHECK(memcmp(x1, x2, sizeof x1) == 0, "state restored across a mode switch differs");
        fmi2FreeFMUstate(A.c, &st);
    }
    /* bad input: each an fmi2Error with a reason, never a crash */
    {
        fmi2ValueReference bad = 999999, vr = var("Gamma1")->vr, vk = var("knee")->vr;
        double nanv = NAN, x = 0;
        int i7 = 7;
        fmi2Boolean b = 0;
        fmi2String str = NULL;
        fmi2FMUstate st = NULL;
        fmi2Byte junk[64] = {0};
        fmi2Reset(A.c);
        expect_error(&A, fmi2DoStep(A.c, 0, 1e-3, fmi2True), "not allowed", "doStep before init");
        expect_error(&A, fmi2GetReal(A.c, &vr, 1, &x), "not allowed", "get in instantiated");
        expect_error(&A, fmi2SetReal(A.c, &bad, 1, &x), "unknown value reference", "unknown vr");
        expect_error(&A, fmi2SetReal(A.c, &vr, 1, &nanv), "Gamma1", "NaN torque");
        expect_error(&A, fmi2SetInteger(A.c, &vk, 1, &i7), "knee", "knee 7");
        expect_error(&A, fmi2SetReal(A.c, &vk, 1, &x), "Integer", "wrong type");
        expect_error(&A, fmi2SetReal(A.c, NULL, 3, &x), "NULL", "NULL vr");
        expect_error(&A, fmi2SetString(A.c, &vr, 1, &str), "String", "string");
        expect_error(&A, fmi2GetBoolean(A.c, &vr, 1, &b), NULL, "bool of a real (instantiated)");
        expect_error(&A, fmi2GetFMUstate(A.c, NULL), "NULL", "NULL FMUstate");
        expect_error(&A, fmi2DeSerializeFMUstate(A.c, junk, sizeof junk, &st), "bytes", "short blob");
        expect_error(&A, fmi2DeSerializeFMUstate(A.c, NULL, 10, &st), "NULL", "NULL blob");
        expect_error(&A, fmi2ExitInitializationMode(A.c), "not allowed", "exit before enter");
        expect_error(&A, fmi2GetDirectionalDerivative(A.c, NULL, 0, NULL, 0, NULL, NULL), "not allowed in state instantiated",
                     "directional derivative before initialisation");
        CHECK(fmi2DoStep(NULL, 0, 1e-3, fmi2True) == fmi2Error, "NULL component");
        CHECK(fmi2Instantiate("X", fmi2CoSimulation, "{wrong}", "", &A.cb, 0, 0) == NULL, "wrong GUID instantiated");
        CHECK(fmi2Instantiate("X", (fmi2Type)7, MODEL_GUID, "", &A.cb, 0, 0) == NULL, "unknown fmuType instantiated");
        CHECK(fmi2Instantiate(NULL, fmi2CoSimulation, MODEL_GUID, "", &A.cb, 0, 0) == NULL, "NULL name instantiated");
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        expect_error(&A, fmi2DoStep(A.c, t_of(&A), 0.0, fmi2True), "communicationStepSize", "h = 0");
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        expect_error(&A, fmi2DoStep(A.c, t_of(&A), NAN, fmi2True), "communicationStepSize", "h = NaN");
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        expect_error(&A, fmi2DoStep(A.c, t_of(&A) + 1, 1e-3, fmi2True), "currentCommunicationPoint", "wrong point");
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        expect_error(&A, set_r(&A, "m0", 2.0), "fixed parameter", "fixed parameter after init");
        /* the defects of issue 10, as regressions */
        fmi2SetupExperiment(A.c, 0, 0, 0, 0, 0);
        fmi2EnterInitializationMode(A.c);
        set_r(&A, "xH", 1e308);
        expect_error(&A, fmi2ExitInitializationMode(A.c), "xH", "xH = 1e308");
        fmi2SetupExperiment(A.c, 0, 0, 0, 0, 0);
        expect_error(&A, set_r(&A, "hp", 1e308), "hp = 1e+308: above its maximum", "hp = 1e308 (its declared max)");
        fmi2SetupExperiment(A.c, 0, 0, 0, 0, 0);
        set_r(&A, "I0", 0); set_r(&A, "sx", 0); set_r(&A, "sz", 0);
        fmi2EnterInitializationMode(A.c);
        expect_error(&A, fmi2ExitInitializationMode(A.c), "parameter I0", "I0 = sx = sz = 0");
        fmi2SetupExperiment(A.c, 0, 0, 0, 0, 0);
        fmi2EnterInitializationMode(A.c);
        set_r(&A, "zH", 10.0);
        expect_error(&A, fmi2ExitInitializationMode(A.c), "far off the contacts", "zH = 10");
        /* outputs after terminate follow the inputs set before it */
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        steps(&A, 3, 1e-3, 0);
        x = get_r(&A, "FzL");
        set_r(&A, "Gamma1", 20.0);
        fmi2Terminate(A.c);
        CHECK(get_r(&A, "FzL") != x, "FzL after terminate is stale (%g)", x);
        /* error state: getters still work on the kept values */
        fmi2Reset(A.c);
        CHECK(start(&A, 2, 1, 1) == fmi2OK, "start");
        set_r(&A, "Gamma1", 5.0);
        set_r(&A, "Gamma2", NAN);
        CHECK(((fmu_instance *)A.c)->state == FMU_ST_ERROR, "error state");
        read_all(&A, NULL);
        CHECK(fmi2DoStep(A.c, t_of(&A), 1e-3, fmi2True) == fmi2Error, "step in the error state");
        fmi2Reset(A.c);
    }
    drop(&A);
    drop(&B);
}

/* ---- fuzzing the deserialisation ----------------------------------------------------------- */
static uint64_t rng_state;
static uint64_t rnd(void)
{
    /* splitmix64: reproducible from the seed on every platform */
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static double urand(void) { return (rnd() >> 11) * (1.0 / 9007199254740992.0); }

static uint64_t fnv1a(const unsigned char *b, size_t n)
{
    uint64_t h = 14695981039346656037ull;
    size_t i;
    for (i = 0; i < n; i++) { h ^= b[i]; h *= 1099511628211ull; }
    return h;
}

static double worst_call;
static char worst_what[160] = "";
static long worst_steps, worst_evals;

static int get_int(inst_t *I, const char *n)
{
    fmi2ValueReference r = var(n)->vr;
    fmi2Integer v = -1;
    if (fmi2GetInteger(I->c, &r, 1, &v) > fmi2Warning) return -1;
    return v;
}

/* One doStep of a restored state: its CPU time, and (if it succeeded) the work it did checked against
 * the core's bound; event_count and last_event_time checked before and after (monotone, >= 0, <= t). */
static double checked_step(inst_t *I, double h)
{
    const b7_sim *sim = &((fmu_instance *)I->c)->data.sim;
    const long steps0 = sim->n_steps + sim->n_rejected, evals0 = sim->n_eval;
    const int n0 = get_int(I, "event_count");
    const double t0 = cpu_now();
    const fmi2Status s = fmi2DoStep(I->c, t_of(I), h, fmi2True);
    const double dt = cpu_now() - t0;
    CHECK(n0 >= 0, "event_count = %d before a step (negative)", n0);
    if (s <= fmi2Warning) {
        const long steps = sim->n_steps + sim->n_rejected - steps0, evals = sim->n_eval - evals0;
        const int n1 = get_int(I, "event_count");
        /* every internal step (accepted, rejected or ended by an event) is one of the loop's at most
         * B7_MAX_STEPS_PER_CALL iterations, an event ends one, and each costs at most 7 evaluations */
        CHECK(steps >= 0 && steps <= B7_MAX_STEPS_PER_CALL + B7_MAX_EVENTS_PER_CALL,
              "doStep on a restored state took %ld internal steps (bound %ld)", steps,
              B7_MAX_STEPS_PER_CALL + B7_MAX_EVENTS_PER_CALL);
        CHECK(evals >= 0 && evals <= 7 * (steps + 1), "doStep on a restored state made %ld evaluations in %ld steps",
              evals, steps);
        if (steps > worst_steps) worst_steps = steps;
        if (evals > worst_evals) worst_evals = evals;
        CHECK(n1 >= n0, "event_count decreased over a step: %d -> %d", n0, n1);
        CHECK(get_r(I, "last_event_time") <= t_of(I), "last_event_time %g after the time %g", get_r(I, "last_event_time"),
              t_of(I));
    }
    return dt;
}

/* contact_auto, both feet free and flat 5 cm above the ground (knee 1 CK, 2 RK) */
static fmi2Status start_drop(inst_t *I, int knee)
{
    fmi2Status s = fmi2SetupExperiment(I->c, fmi2False, 0, 0.0, fmi2False, 0);
    double zH = 0;
    if (s <= fmi2Warning) s = set_b(I, "contact_auto", 1);
    if (s <= fmi2Warning) s = set_i(I, "knee", knee);
    if (s <= fmi2Warning) s = set_i(I, "contact_left", 0);
    if (s <= fmi2Warning) s = set_i(I, "contact_right", 0);
    if (s <= fmi2Warning) s = fmi2EnterInitializationMode(I->c);
    if (s <= fmi2Warning) zH = get_r(I, "zH");
    if (s <= fmi2Warning) s = set_r(I, "zH", zH + 0.05);
    if (s <= fmi2Warning) s = fmi2ExitInitializationMode(I->c);
    return s;
}

#define N_GENUINE 11
/* the genuine blobs to mutate: several machine states and modes, and contact_auto before and after its
 * first landing (its event counter, last event time, indicators and report flags in play) */
static size_t genuine_blobs(unsigned char **blobs, int max)
{
    inst_t A;
    int k = 0, modes[6][3] = {{2, 1, 1}, {1, 1, 0}, {2, 2, 3}, {1, 0, 0}, {2, 3, 1}, {1, 1, 2}};
    size_t size = 0;
    make(&A, "gen");
    for (k = 0; k < max && k < N_GENUINE; k++) {
        fmi2FMUstate st = NULL;
        fmi2Reset(A.c);
        if (k == 6) fmi2SetupExperiment(A.c, 0, 0, 0, 0, 0);                 /* instantiated */
        else if (k == 7) { fmi2SetupExperiment(A.c, 0, 0, 0, 0, 0); fmi2EnterInitializationMode(A.c); }
        else if (k == 8) { CHECK(start_drop(&A, 1) <= fmi2Warning, "drop start: %s", A.log.last); steps(&A, 20, 1e-3, 0); }
        else if (k == 9) {
            CHECK(start_drop(&A, 2) <= fmi2Warning, "drop start: %s", A.log.last);
            steps(&A, 130, 1e-3, 0);
            CHECK(get_int(&A, "event_count") >= 1, "the drop did not land: %s", A.log.last);
        } else if (k == 10) {
            CHECK(start_drop(&A, 1) <= fmi2Warning, "drop start: %s", A.log.last);
            steps(&A, 140, 1e-3, 1);
        }
        else { start(&A, modes[k][0], modes[k][1], modes[k][2]); steps(&A, 10, 1e-3, 1); }
        fmi2GetFMUstate(A.c, &st);
        fmi2SerializedFMUstateSize(A.c, st, &size);
        blobs[k] = (unsigned char *)malloc(size);
        fmi2SerializeFMUstate(A.c, st, (fmi2Byte *)blobs[k], size);
        fmi2FreeFMUstate(A.c, &st);
    }
    drop(&A);
    return size;
}

static void fuzz(uint64_t seed, double seconds)
{
    static const double special[] = {NAN, INFINITY, -INFINITY, 0.0, -0.0, 1.0, -1.0, 1e308, -1e308, 5e-324,
                                     1e-300, 1e10, -1e10, 1e6, 100.0, 1e-3, 2.0, 3.0, 1e-14, 0.5};
    unsigned char *blobs[N_GENUINE], *b;
    const size_t size = genuine_blobs(blobs, N_GENUINE);
    const size_t body = size - 8;
    long n = 0, accepted = 0, stepped = 0, skipped = 0, flips = 0;
    const double t_end = cpu_now() + seconds;
    inst_t I;
    rng_state = seed;
    b = (unsigned char *)malloc(size + 16);
    make(&I, "fuzz");
    while (cpu_now() < t_end) {
        const int kind = (int)(rnd() % 10);
        const unsigned char *g = blobs[rnd() % N_GENUINE];
        size_t len = size, i;
        int fix = 1, m, nm;
        fmi2FMUstate st = NULL;
        fmi2Status s;
        memcpy(b, g, size);
        if (kind == 0) {            /* random bytes */
            for (i = 0; i < size; i++) b[i] = (unsigned char)rnd();
            fix = rnd() % 2;
        } else if (kind == 1) {     /* truncated or padded */
            len = (size_t)(rnd() % (size + 16));
            for (i = size; i < len; i++) b[i] = (unsigned char)rnd();
            fix = 0;
        } else if (kind == 2) {     /* one bit flipped, checksum not fixed: must be refused */
            i = (size_t)(rnd() % size);
            b[i] ^= (unsigned char)(1u << (rnd() % 8));
            fix = 0;
            flips++;
        } else {                    /* body mutants with the checksum recomputed */
            nm = 1 + (int)(rnd() % (kind < 6 ? 2 : 8));
            for (m = 0; m < nm; m++) {
                const size_t pos = 32 + (size_t)(rnd() % (body - 40));
                if (rnd() % 2) {
                    const double d = rnd() % 3 ? special[rnd() % (sizeof special / sizeof special[0])]
                                               : (urand() - 0.5) * pow(10.0, (double)(rnd() % 40) - 20);
                    memcpy(b + (pos & ~(size_t)7), &d, 8);
                } else if (rnd() % 2) {
                    const int32_t k = (int32_t)(rnd() % 2 ? (int64_t)(rnd() % 8) - 2 : (int32_t)rnd());
                    memcpy(b + (pos & ~(size_t)3), &k, 4);
                } else {
                    b[pos] = (unsigned char)rnd();
                }
            }
        }
        if (fix && len == size) {
            const uint64_t h = fnv1a(b, body);
            memcpy(b + body, &h, 8);
        }
        n++;
        s = fmi2DeSerializeFMUstate(I.c, (fmi2Byte *)b, len, &st);
        if (kind == 2) CHECK(s == fmi2Error, "a blob with a flipped bit was accepted");
        if (s == fmi2OK) {
            accepted++;
            s = fmi2SetFMUstate(I.c, st);
            CHECK(s == fmi2OK, "deserialized state refused by fmi2SetFMUstate: %s", I.log.last);
            if (s == fmi2OK) {
                read_all(&I, NULL);
                if (((fmu_instance *)I.c)->state == FMU_ST_STEP_COMPLETE) {
                    /* every restored state is stepped: the work of one doStep is bounded by the step
                     * loop (B7_MAX_STEPS_PER_CALL internal steps, issue 10 items 2 and 5) */
                    double gmax = 0, dt;
                    int j;
                    for (j = 0; j < 6; j++) gmax = fmax(gmax, fabs(get_r(&I, GAMMA[j])));
                    {
                        const double ms = get_r(&I, "solver_max_step"), tol = get_r(&I, "solver_tolerance");
                        dt = checked_step(&I, 1e-3);
                        if (dt > worst_call) {
                            worst_call = dt;
                            snprintf(worst_what, sizeof worst_what, "solver_max_step %g, solver_tolerance %g, |Gamma| %g",
                                     ms, tol, gmax);
                        }
                        CHECK(dt < CALL_CPU_LIMIT, "doStep on a restored state took %.1f s of CPU time", dt);
                        stepped++;
                        read_all(&I, NULL);
                    }
                }
            }
            fmi2FreeFMUstate(I.c, &st);
        }
        if (((fmu_instance *)I.c)->state == FMU_ST_ERROR || rnd() % 16 == 0) fmi2Reset(I.c);
    }
    printf("fuzz: seed %llu, %ld blobs (%ld bit flips), %ld accepted, %ld stepped, %ld not stepped "
           "(none: every doStep is bounded), most work in one doStep %ld internal steps, %ld evaluations, "
           "slowest doStep %.3f s of CPU time (%s)\n",
           (unsigned long long)seed, n, flips, accepted, stepped, skipped, worst_steps, worst_evals, worst_call, worst_what);
    drop(&I);
    for (n = 0; n < N_GENUINE; n++) free(blobs[n]);
    free(b);
}

/* ---- random call sequences ------------------------------------------------------------------- */
static double random_value(const fmu_var *v)
{
    static const double special[] = {NAN, INFINITY, -1.0, 0.0, 1e308, -5.0, 1e-20, 0.5, 2.0, 7.0};
    const uint64_t r = rnd() % 8;
    double start = 0;
    if (v->type != FMU_REAL) return (double)((int64_t)(rnd() % 6) - 1);
    if (r == 0) return special[rnd() % (sizeof special / sizeof special[0])];
    /* near the start values: a fresh instance's (the table's start expressions) */
    {
        fmu_model_data d;
        fmu_model_start_values(&d);
        start = *(const double *)((const char *)&d + v->offset);
        if (!isfinite(start)) start = 0;
    }
    if (strncmp(v->name, "Gamma", 5) == 0) return (urand() - 0.5) * 40;
    return start * (1 + (urand() - 0.5) * (r < 4 ? 0.02 : 0.5)) + (urand() - 0.5) * (r < 6 ? 0.01 : 0.2);
}

static void random_calls(uint64_t seed, double seconds)
{
    inst_t I[3];
    fmi2FMUstate saved[3] = {NULL, NULL, NULL};
    const fmu_tables *t = fmu_model_tables();
    const double t_end = cpu_now() + seconds;
    long calls = 0, errors = 0;
    int k;
    rng_state = seed;
    for (k = 0; k < 3; k++) make(&I[k], k == 0 ? "r0" : k == 1 ? "r1" : "r2");
    while (cpu_now() < t_end) {
        inst_t *X = &I[rnd() % 3];
        const int op = (int)(rnd() % 20);
        const double t0 = cpu_now();
        fmi2Status s = fmi2OK;
        const int st_i = (int)(X - I);
        if (!X->c) { make(X, "again"); continue; }
        /* out of the error state half the time, so that sequences get deep */
        if (((fmu_instance *)X->c)->state == FMU_ST_ERROR && rnd() % 2) { fmi2Reset(X->c); continue; }
        switch (op) {
        case 0: s = fmi2SetupExperiment(X->c, rnd() % 2, pow(10.0, -(double)(rnd() % 16)), (urand() - 0.5) * 10, rnd() % 2, 5 + urand() * 100); break;
        case 1: s = fmi2EnterInitializationMode(X->c); break;
        case 2: s = fmi2ExitInitializationMode(X->c); break;
        case 3: case 4: case 5: {
            const double hs[] = {1e-3, 1e-3, 1e-4, 5e-3, 0.02, 0.0, -1e-3, NAN, 1e-15, 3.3e-4};
            const double h = hs[rnd() % 10];
            const double tt = rnd() % 8 ? t_of(X) : t_of(X) + 1;
            const fmu_instance *xi = (const fmu_instance *)X->c;
            const long n0 = xi->data.sim.event_count;
            const int can_read = xi->state == FMU_ST_STEP_COMPLETE;
            s = fmi2DoStep(X->c, tt, h, fmi2True);
            if (can_read) {
                /* event_count: never negative, never decreasing over a step (an error keeps the state) */
                CHECK(n0 >= 0 && xi->data.sim.event_count >= n0 && xi->data.event_count >= 0,
                      "event_count %ld -> %ld (FMI Integer %d) over a doStep with status %d", n0,
                      xi->data.sim.event_count, xi->data.event_count, (int)s);
            }
            break;
        }
        case 6: case 7: case 8: {
            const fmu_var *v = &t->vars[rnd() % (unsigned)t->n_vars];
            const double val = random_value(v);
            if (v->type == FMU_REAL) s = fmi2SetReal(X->c, &v->vr, 1, &val);
            else if (v->type == FMU_BOOLEAN) { fmi2Boolean b = val != 0; s = fmi2SetBoolean(X->c, &v->vr, 1, &b); }
            else { fmi2Integer i = (fmi2Integer)val; s = fmi2SetInteger(X->c, &v->vr, 1, &i); }
            break;
        }
        case 9: case 10: s = read_all(X, NULL); break;
        case 11: s = fmi2Terminate(X->c); break;
        case 12: s = fmi2Reset(X->c); break;
        case 13: if (saved[st_i]) fmi2FreeFMUstate(X->c, &saved[st_i]); s = fmi2GetFMUstate(X->c, &saved[st_i]); break;
        case 14: if (saved[st_i]) s = fmi2SetFMUstate(X->c, saved[st_i]); break;
        case 15: {
            fmi2FMUstate st = NULL, st2 = NULL;
            size_t size = 0;
            s = fmi2GetFMUstate(X->c, &st);
            if (s == fmi2OK && fmi2SerializedFMUstateSize(X->c, st, &size) == fmi2OK) {
                fmi2Byte *buf = (fmi2Byte *)malloc(size);
                if (fmi2SerializeFMUstate(X->c, st, buf, size) == fmi2OK) {
                    inst_t *Y = &I[rnd() % 3];
                    if (Y->c && fmi2DeSerializeFMUstate(Y->c, buf, size, &st2) == fmi2OK) {
                        fmi2SetFMUstate(Y->c, st2);
                        fmi2FreeFMUstate(Y->c, &st2);
                    }
                }
                free(buf);
            }
            if (st) fmi2FreeFMUstate(X->c, &st);
            break;
        }
        case 16: { int c2 = (int)(rnd() % 5); s = set_i(X, rnd() % 2 ? "contact_left" : "contact_right", c2 == 4 ? 9 : c2); break; }
        case 17: s = fmi2SetDebugLogging(X->c, rnd() % 2, 0, NULL); break;
        case 18: { fmi2Real r; s = fmi2GetRealStatus(X->c, fmi2LastSuccessfulTime, &r); break; }
        case 19:
            if (rnd() % 4 == 0) {
                if (saved[st_i]) fmi2FreeFMUstate(X->c, &saved[st_i]);
                drop(X);
            }
            break;
        }
        calls++;
        if (s == fmi2Error) errors++;
        {
            const double dt = cpu_now() - t0;
            if (dt > worst_call) worst_call = dt;
            CHECK(dt < CALL_CPU_LIMIT, "call %d took %.1f s of CPU time", op, dt);
        }
    }
    for (k = 0; k < 3; k++) {
        if (I[k].c && saved[k]) fmi2FreeFMUstate(I[k].c, &saved[k]);
        drop(&I[k]);
    }
    printf("random: seed %llu, %ld calls, %ld errors, slowest call %.3f s of CPU time\n", (unsigned long long)seed, calls,
           errors, worst_call);
}

/* ---- no event adds energy ---------------------------------------------------------------------- */
/* Random contact_auto runs (either knee, both feet free 1..8 cm up and moving, torques |Gamma| <= 5 N.m
 * changed at random, communication steps log-uniform in [1e-5, 0.03] s). Every doStep that makes
 * events is redone from its saved FMU state, halving, until each event instant sits in a step of at
 * most EV_ISOLATE s; over that step the energy of the state just before and just after (computed
 * here, by the core's kinematics, from the 18 state variables read from the FMU, not from the event
 * log) may grow only by the torques' work in it (bounded by sum |Gamma_i| max |dth_i| dt) and the
 * README's 1e-6 relative: Ekin (plus gravity's work bound) and Ekin + Epot. event_count and
 * last_event_time never decrease. Returns the events checked. */
#define EV_ISOLATE 1e-8
static const char *const TH6[6] = {"th1", "th2", "th3", "th4", "th5", "th6"};
static const char *const DTH6[6] = {"dth1", "dth2", "dth3", "dth4", "dth5", "dth6"};

typedef struct { double t, Ekin, Epot, dth[6]; int count; double last; } ev_snap;

static void snap(inst_t *I, const b7_model *m, ev_snap *o)
{
    double X[9], Xd[9];
    b7_kinematics k;
    fmi2ValueReference r = var("event_count")->vr;
    fmi2Integer cnt = 0;
    int j;
    for (j = 0; j < 9; j++) { X[j] = get_r(I, XN[j]); Xd[j] = get_r(I, XN[9 + j]); }
    b7_kinematics_eval(m, X, Xd, &k);
    o->t = t_of(I);
    o->Ekin = k.Ekin;
    o->Epot = k.Epot;
    for (j = 0; j < 6; j++) o->dth[j] = k.dth[j];
    fmi2GetInteger(I->c, &r, 1, &cnt);
    o->count = cnt;
    o->last = get_r(I, "last_event_time");
}

/* the step [a, a + h] (a's state in *st) holds an event instant: check the energy across each one */
static int check_events_in(inst_t *I, const b7_model *m, const double G[6], fmi2FMUstate *st, double h, int *n_checked,
                           const char *run)
{
    ev_snap a, b;
    double t_end;
    int n_here = 0;
    CHECK(fmi2SetFMUstate(I->c, *st) == fmi2OK, "%s: restore", run);
    snap(I, m, &a);
    t_end = a.t + h;
    while (a.t < t_end) {
        if (++n_here > 40) return fmi2DoStep(I->c, a.t, t_end - a.t, fmi2True) <= fmi2Warning;   /* a burst: enough of it */
        double hh = t_end - a.t;
        /* the first event of [a.t, t_end]: halve until it sits in a step of <= EV_ISOLATE */
        for (;;) {
            if (fmi2DoStep(I->c, a.t, hh, fmi2True) > fmi2Warning) return 0;
            snap(I, m, &b);
            CHECK(b.count >= a.count && b.last >= a.last, "%s: event_count %d -> %d, last_event_time %.17g -> %.17g",
                  run, a.count, b.count, a.last, b.last);
            if (b.count == a.count) break;              /* no event in [a.t, a.t + hh] */
            if (hh <= EV_ISOLATE) {
                double work = 0, grav, tol;
                int j;
                for (j = 0; j < 6; j++) work += fabs(G[j]) * fmax(fabs(a.dth[j]), fabs(b.dth[j])) * hh;
                grav = m->M * m->p.g * 20.0 * hh;      /* |vz_CoM| < 20 m/s in these runs */
                tol = 1e-6 * (a.Ekin + 1.0) + work;
                CHECK(b.Ekin <= a.Ekin + tol + grav, "%s: an event at t = %.15g adds kinetic energy: %.9g J -> %.9g J (torque work "
                      "bound %.3g J)", run, b.t, a.Ekin, b.Ekin, work);
                CHECK(b.Ekin + b.Epot <= a.Ekin + a.Epot + tol, "%s: an event at t = %.15g adds energy: Ekin + Epot %.9g J -> "
                      "%.9g J (torque work bound %.3g J)", run, b.t, a.Ekin + a.Epot, b.Ekin + b.Epot, work);
                (*n_checked)++;
                break;
            }
            CHECK(fmi2SetFMUstate(I->c, *st) == fmi2OK, "%s: restore", run);
            hh *= 0.5;
        }
        a = b;
        fmi2FreeFMUstate(I->c, st);
        CHECK(fmi2GetFMUstate(I->c, st) == fmi2OK, "%s: save", run);
        if (t_end - a.t < 1e-12 * (1 + fabs(t_end))) break;
    }
    return 1;
}

static void event_energy(uint64_t seed, double seconds)
{
    const double t_stop = now() + seconds;
    long runs = 0, steps_done = 0;
    int n_checked = 0;
    rng_state = seed;
    while (now() < t_stop) {
        inst_t I;
        b7_params p;
        b7_model m;
        char why[B7_REASON_LEN], run[96];
        double G[6];
        const int knee = 1 + (int)(rnd() % 2);
        int j, k;
        fmi2FMUstate st = NULL;
        make(&I, "energy");
        b7_params_default(&p);
        b7_model_init(&m, (b7_knee)knee, &p, why, sizeof why);
        snprintf(run, sizeof run, "run %ld (seed %llu, knee %d)", runs, (unsigned long long)seed, knee);
        fmi2SetupExperiment(I.c, fmi2False, 0, 0.0, fmi2False, 0);
        set_i(&I, "knee", knee);
        set_b(&I, "contact_auto", 1);
        set_i(&I, "contact_left", 0);
        set_i(&I, "contact_right", 0);
        fmi2EnterInitializationMode(I.c);
        {   /* one run in three with the feet at any angle (upside down included), dropped from higher */
            const int wild = rnd() % 3 == 0;
            set_r(&I, "zH", get_r(&I, "zH") + 0.01 + 0.07 * urand() + (wild ? 0.15 : 0));
            for (j = 0; j < 7; j++) {
                char qn[4] = {'q', (char)('0' + j), 0, 0}, dn[5] = {'d', 'q', (char)('0' + j), 0, 0};
                if (wild && (j == 0 || j == 5)) set_r(&I, qn, (urand() - 0.5) * 7.0);
                else if (j != 1 && j != 2) set_r(&I, qn, get_r(&I, qn) + 0.1 * (urand() - 0.5) * 2);
                set_r(&I, dn, (urand() - 0.5) * 1.5);
            }
        }
        set_r(&I, "dxH", (urand() - 0.5) * 1.0);
        if (fmi2ExitInitializationMode(I.c) > fmi2Warning) { drop(&I); runs++; continue; }
        for (j = 0; j < 6; j++) G[j] = 0;
        for (k = 0; k < 400 && t_of(&I) < 1.0 && now() < t_stop; k++) {
            const double h = pow(10.0, -5 + 3.5 * urand());
            ev_snap a, b;
            if (rnd() % 3 == 0) {
                j = (int)(rnd() % 6);
                G[j] = (urand() - 0.5) * 10;
                set_r(&I, GAMMA[j], G[j]);
            }
            snap(&I, &m, &a);
            if (getenv("DRIVE_EVENTS_VERBOSE")) fprintf(stderr, "%s t = %g h = %g count %d wall %.3f\n", run, a.t, h, a.count, now());
            CHECK(fmi2GetFMUstate(I.c, &st) == fmi2OK, "%s: save", run);
            if (fmi2DoStep(I.c, a.t, h, fmi2True) > fmi2Warning) {   /* a cascade: not this check's business */
                if (getenv("DRIVE_EVENTS_VERBOSE")) fprintf(stderr, "%s stops at t = %g: %s\n", run, t_of(&I), I.log.last);
                break;
            }
            steps_done++;
            snap(&I, &m, &b);
            CHECK(b.count >= a.count, "%s: event_count %d -> %d", run, a.count, b.count);
            if (b.count > a.count && !check_events_in(&I, &m, G, &st, h, &n_checked, run)) break;
        }
        if (st) fmi2FreeFMUstate(I.c, &st);
        drop(&I);
        runs++;
    }
    CHECK(n_checked > 0, "no event was checked");
    printf("events: seed %llu, %ld runs, %ld steps, %d event instants checked for energy\n", (unsigned long long)seed, runs,
           steps_done, n_checked);
}

/* ---- two threads --------------------------------------------------------------------------- */
typedef struct { int knee, left, right, n; double out[512]; fmi2Status status; } job_t;

static void *run_job(void *arg)
{
    job_t *j = (job_t *)arg;
    inst_t I;
    make(&I, "thread");
    j->status = start(&I, j->knee, j->left, j->right);
    if (j->status <= fmi2Warning) j->status = steps(&I, j->n, 1e-3, 1);
    if (j->status <= fmi2Warning) {
        set_i(&I, "contact_right", 0);
        j->status = steps(&I, j->n, 1e-3, 1);
    }
    read_all(&I, j->out);
    drop(&I);
    return NULL;
}

static void threads(void)
{
    job_t a = {2, 1, 1, 500, {0}, fmi2OK}, b = {1, 1, 2, 500, {0}, fmi2OK}, a1 = a, b1 = b;
    pthread_t ta, tb;
    const size_t nv = (size_t)fmu_model_tables()->n_vars;
    run_job(&a1);
    run_job(&b1);
    pthread_create(&ta, NULL, run_job, &a);
    pthread_create(&tb, NULL, run_job, &b);
    pthread_join(ta, NULL);
    pthread_join(tb, NULL);
    CHECK(a.status <= fmi2Warning && b.status <= fmi2Warning, "threaded runs failed");
    CHECK(memcmp(a.out, a1.out, nv * sizeof(double)) == 0, "thread A differs from the sequential run");
    CHECK(memcmp(b.out, b1.out, nv * sizeof(double)) == 0, "thread B differs from the sequential run");
    printf("threads: two instances in two threads bit-identical to sequential (%zu variables each)\n", nv);
}

/* ---- a long run -------------------------------------------------------------------------------- */
/* Resident anonymous memory (resident - shared of statm), where a leak shows: the file-backed code
 * pages are left out, since the kernel maps them in 64 kB windows (fault-around) when a code path
 * first runs, which made the check depend on where the linker put the code. */
static long rss_kb(void)
{
    long pages = 0, res = 0, shared = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld %ld", &pages, &res, &shared) != 3) res = -1;
    fclose(f);
    return res < 0 ? -1 : (res - shared) * (sysconf(_SC_PAGESIZE) / 1024);
}

static void long_run(double sim_seconds)
{
    static const char *const TH[6] = {"th1", "th2", "th3", "th4", "th5", "th6"};
    static const char *const DTH[6] = {"dth1", "dth2", "dth3", "dth4", "dth5", "dth6"};
    inst_t I;
    double th0[6], x[18], wall;
    long k, n = (long)(sim_seconds * 1000 + 0.5), rss_a = 0, rss_m = 0, rss_b, alloc_a = 0;
    int j;
    make(&I, "long");
    CHECK(start(&I, 2, 1, 1) == fmi2OK, "start");
    for (j = 0; j < 6; j++) th0[j] = get_r(&I, TH[j]);
    wall = now();
    for (k = 0; k < n; k++) {
        /* PD on the actuator coordinates around the start pose, with a slow sway of the hips */
        const double sway = 0.05 * sin(3.141592653589793 * k * 1e-3);
        fmi2ValueReference vr[12];
        double y[12], g[6];
        for (j = 0; j < 6; j++) { vr[j] = var(TH[j])->vr; vr[6 + j] = var(DTH[j])->vr; }
        if (fmi2GetReal(I.c, vr, 12, y) > fmi2Warning) break;
        for (j = 0; j < 6; j++) {
            const double ref = th0[j] + ((j == 2 || j == 3) ? sway : 0);
            g[j] = -400 * (y[j] - ref) - 20 * y[6 + j];
            vr[j] = var(GAMMA[j])->vr;
        }
        fmi2SetReal(I.c, vr, 6, g);
        if (fmi2DoStep(I.c, k * 1e-3, 1e-3, fmi2True) > fmi2Warning) break;
        if (k == n / 10) { rss_a = rss_kb(); alloc_a = n_alloc; }
        if (k == n / 2) rss_m = rss_kb();
    }
    wall = now() - wall;
    rss_b = rss_kb();
    CHECK(k == n, "long run stopped at step %ld: %s", k, I.log.last);
    for (j = 0; j < 18; j++) { x[j] = get_r(&I, XN[j]); CHECK(isfinite(x[j]), "%s not finite", XN[j]); }
    /* flat: no allocation in the loop, and no growth in the second half (pages of code used for the first
     * time late, e.g. libm for an angle beyond pi/4, are a one-off, not a trend) */
    CHECK(n_alloc == alloc_a, "%ld allocations during the run", n_alloc - alloc_a);
    CHECK(rss_b - rss_m <= 64 && rss_b - rss_a <= 512, "RSS %ld kB at 10%%, %ld kB at 50%%, %ld kB at the end", rss_a, rss_m, rss_b);
    CHECK(fabs(x[8] - 0.856) < 0.2 && get_r(&I, "constraint_error") < 1e-9, "the robot did not stay standing: zH = %g", x[8]);
    printf("long: %.0f s simulated at 1 kHz in %.2f s wall (%.2f us per step incl. I/O), RSS %ld kB (10%%) -> %ld kB "
           "(50%%) -> %ld kB, %ld allocations in the loop, zH = %.6f, constraint_error %.2g\n",
           sim_seconds, wall, 1e6 * wall / (double)n, rss_a, rss_m, rss_b, n_alloc - alloc_a, x[8], get_r(&I, "constraint_error"));
    drop(&I);
}

/* ---- one 1 ms doStep, timed (benchmarks/) -------------------------------------------------------- */
/* us per fmi2DoStep of 1 ms at default accuracy (only the doStep calls are timed), standing under the
 * PD control of long_run (flat/flat) or in free flight from the default pose with joint rates (none/none) */
static void bench(long n, const char *only)
{
    static const int modes[2][2] = {{1, 1}, {0, 0}};
    static const char *const TH[6] = {"th1", "th2", "th3", "th4", "th5", "th6"};
    static const char *const DTH[6] = {"dth1", "dth2", "dth3", "dth4", "dth5", "dth6"};
    int m, j;
    for (m = 0; m < 2; m++) {
        inst_t I;
        double best = 1e9, th0[6];
        if (only && strcmp(only, m == 0 ? "flat" : "flight") != 0) continue;
        fmi2Integer steps_done = 0;
        fmi2ValueReference vr[12], vg[6], vs = var("solver_steps")->vr;
        int rep;
        long k;
        for (j = 0; j < 6; j++) { vr[j] = var(TH[j])->vr; vr[6 + j] = var(DTH[j])->vr; vg[j] = var(GAMMA[j])->vr; }
        make(&I, "bench");
        for (rep = 0; rep < 5; rep++) {
            double spent = 0;
            fmi2Reset(I.c);
            fmi2SetupExperiment(I.c, 0, 0, 0, 0, 0);
            set_i(&I, "knee", 1);
            set_i(&I, "contact_left", modes[m][0]);
            set_i(&I, "contact_right", modes[m][1]);
            fmi2EnterInitializationMode(I.c);
            if (m == 1) { set_r(&I, "dq1", 1.0); set_r(&I, "dq3", -1.0); set_r(&I, "dq6", 0.5); set_r(&I, "g", 0.0); }
            fmi2ExitInitializationMode(I.c);
            for (j = 0; j < 6; j++) th0[j] = get_r(&I, TH[j]);
            for (k = 0; k < n; k++) {
                double y[12], g[6], t0;
                if (m == 0) {
                    fmi2GetReal(I.c, vr, 12, y);
                    for (j = 0; j < 6; j++) g[j] = -400 * (y[j] - th0[j]) - 20 * y[6 + j];
                    fmi2SetReal(I.c, vg, 6, g);
                }
                t0 = now();
                if (fmi2DoStep(I.c, k * 1e-3, 1e-3, fmi2True) > fmi2Warning) { CHECK(0, "bench step failed: %s", I.log.last); break; }
                spent += now() - t0;
            }
            spent /= (double)n;
            if (spent < best) best = spent;
        }
        fmi2GetInteger(I.c, &vs, 1, &steps_done);
        printf("doStep %s: %.3f us per 1 ms step (CK, default accuracy, %ld steps, %.2f internal steps each, best of 5)\n",
               m == 0 ? "flat/flat" : "none/none", 1e6 * best, n, (double)steps_done / (double)n);
        drop(&I);
    }
}

static void on_alarm(int sig)
{
    (void)sig;
    fprintf(stderr, "watchdog: the run exceeded its time budget (a call hangs)\n");
    _exit(3);
}

int main(int argc, char **argv)
{
    const char *mode = argc > 1 ? argv[1] : "scenario";
    const uint64_t seed = argc > 2 ? strtoull(argv[2], NULL, 10) : 1;
    const double seconds = argc > 3 ? atof(argv[3]) : 5;
    if (getenv("BIPED7_DRIVE_SLOWDOWN") && atof(getenv("BIPED7_DRIVE_SLOWDOWN")) >= 1)
        call_limit_scale = atof(getenv("BIPED7_DRIVE_SLOWDOWN"));
    signal(SIGALRM, on_alarm);
    if (strcmp(mode, "scenario") == 0) { alarm(600); scenario(); me_scenario(); }
    /* the budgets are CPU seconds; the wall alarm only catches a hang, with room for a loaded machine */
    else if (strcmp(mode, "fuzz") == 0) { alarm((unsigned)(10 * seconds + 4 * CALL_CPU_LIMIT + 300)); fuzz(seed, seconds); }
    else if (strcmp(mode, "random") == 0) { alarm((unsigned)(10 * seconds + 4 * CALL_CPU_LIMIT + 300)); random_calls(seed, seconds); }
    else if (strcmp(mode, "events") == 0) { alarm((unsigned)(10 * seconds + 4 * CALL_CPU_LIMIT + 300)); event_energy(seed, seconds); }
    else if (strcmp(mode, "threads") == 0) { alarm(300); threads(); }
    else if (strcmp(mode, "long") == 0) { long_run(argc > 2 ? atof(argv[2]) : 600); }
    else if (strcmp(mode, "bench") == 0) { bench(argc > 2 ? atol(argv[2]) : 20000, argc > 3 ? argv[3] : NULL); }
    else { fprintf(stderr, "usage: drive_fmu scenario|fuzz SEED S|random SEED S|events SEED S|threads|long SIM_S|bench N\n"); return 2; }
    if (n_fail) fprintf(stderr, "%d checks failed\n", n_fail);
    else printf("%s: all checks passed\n", mode);
    return n_fail ? 1 : 0;
}
