#define _POSIX_C_SOURCE 199309L
/* Times the core's hot paths in C (no Python in the loop): ns per evaluation, the best of 5 runs
 * (a virtual machine's timings are noisy; the minimum is the repeatable one).
 * Built and run by benchmarks/run_benchmarks.py, which prints the ratios against Pinocchio. */
#include "biped7.h"
#include "bench_util.h"   /* bench_now */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 200000;
    const b7_contact modes[][2] = {{B7_NONE, B7_NONE}, {B7_FLAT, B7_NONE}, {B7_FLAT, B7_FLAT}, {B7_HEEL, B7_TOE}};
    const char *names[] = {"fd_flight", "fd_flat_none", "fd_flat_flat", "fd_heel_toe"};
    int knee, mi;
    for (knee = 1; knee <= 2; knee++) {
        b7_params p;
        b7_model m;
        double X[9], Xd[9], G[6] = {1, 2, 3, -1, -2, -3}, D[81], H[9], Q[9], sink = 0;
        long i;
        b7_params_default(&p);
        b7_model_init(&m, (b7_knee)knee, &p, NULL, 0);
        b7_default_state(&m, X, Xd);
        for (i = 0; i < 9; i++) Xd[i] = 0.1 * (i + 1);
        {
            double best = 1e30;
            int rep;
            for (rep = 0; rep < 5; rep++) {
                double t0 = bench_now();
                for (i = 0; i < n; i++) {
                    X[6] = 1e-9 * (double)(i & 1023);
                    b7_dynamics_terms(&m, X, Xd, D, H, Q);
                    sink += D[10] + H[3];
                }
                best = fmin(best, bench_now() - t0);
            }
            printf("%s terms %.1f\n", b7_knee_name((b7_knee)knee), 1e9 * best / n);
        }
        for (mi = 0; mi < 4; mi++) {
            b7_fd_result r;
            double best = 1e30;
            int rep;
            for (rep = 0; rep < 5; rep++) {
                double t0 = bench_now();
                for (i = 0; i < n; i++) {
                    X[6] = 1e-9 * (double)(i & 1023);
                    b7_forward_dynamics(&m, X, Xd, G, modes[mi][0], modes[mi][1], &r, NULL, 0);
                    sink += r.Xdd[0];
                }
                best = fmin(best, bench_now() - t0);
            }
            printf("%s %s %.1f\n", b7_knee_name((b7_knee)knee), names[mi], 1e9 * best / n);
        }
        if (sink == 12345.678) puts("");
    }
    return 0;
}
