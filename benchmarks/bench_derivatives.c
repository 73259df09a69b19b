#define _POSIX_C_SOURCE 199309L
/* Cost of the exact derivatives (biped7_derivatives.c) against one forward dynamics in the same run:
 * ns per call of b7_forward_dynamics, of one directional derivative b7_forward_dynamics_dir, and of
 * the full Jacobians b7_forward_dynamics_jac (24 columns), best of 5, per knee and contact mode.
 * Build and run (not part of run_benchmarks.py):
 *     cc -std=c99 -O2 -Ifmu_src/core benchmarks/bench_derivatives.c fmu_src/core/biped7*.c -lm -o build/bench_derivatives
 *     build/bench_derivatives [n] */
#include "biped7.h"
#include "bench_util.h"   /* bench_now */

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 20000;
    const b7_contact modes[][2] = {{B7_NONE, B7_NONE}, {B7_FLAT, B7_NONE}, {B7_FLAT, B7_FLAT}, {B7_HEEL, B7_TOE}};
    const char *names[] = {"flight", "flat_none", "flat_flat", "heel_toe"};
    int knee, mi, i;
    printf("%-4s %-10s %12s %12s %12s %8s %8s\n", "knee", "mode", "fd_ns", "dir_ns", "jac_ns", "dir/fd", "jac/fd");
    for (knee = 1; knee <= 2; knee++) {
        b7_params p;
        b7_model m;
        double X[9], Xd[9], G[6] = {1, 2, 3, -1, -2, -3}, dX[9], dXd[9], dG[6] = {1, 0, 0, 0, 0, 1};
        b7_params_default(&p);
        b7_model_init(&m, (b7_knee)knee, &p, NULL, 0);
        b7_default_state(&m, X, Xd);
        for (i = 0; i < 9; i++) { Xd[i] = 0.1 * (i + 1); dX[i] = 0.3 - 0.05 * i; dXd[i] = 0.02 * i; }
        for (mi = 0; mi < 4; mi++) {
            double best[3] = {1e30, 1e30, 1e30}, sink = 0;
            int rep, which;
            for (which = 0; which < 3; which++) {
                const long cnt = which == 2 ? n / 10 : n;
                for (rep = 0; rep < 5; rep++) {
                    double t0 = bench_now(), t;
                    long k;
                    for (k = 0; k < cnt; k++) {
                        if (which == 0) {
                            b7_fd_result r;
                            b7_forward_dynamics(&m, X, Xd, G, modes[mi][0], modes[mi][1], &r, NULL, 0);
                            sink += r.Xdd[3];
                        } else if (which == 1) {
                            double dxdd[9], dF[6];
                            b7_forward_dynamics_dir(&m, X, Xd, G, modes[mi][0], modes[mi][1], dX, dXd, dG, dxdd, dF, NULL, 0);
                            sink += dxdd[3];
                        } else {
                            double J1[81], J2[81], J3[54];
                            b7_forward_dynamics_jac(&m, X, Xd, G, modes[mi][0], modes[mi][1], J1, J2, J3, NULL, NULL, NULL, NULL, 0);
                            sink += J1[3] + J2[5] + J3[7];
                        }
                    }
                    t = (bench_now() - t0) / cnt * 1e9;
                    if (t < best[which]) best[which] = t;
                }
            }
            printf("%-4s %-10s %12.0f %12.0f %12.0f %8.1f %8.1f%s\n", knee == 1 ? "CK" : "RK", names[mi], best[0], best[1],
                   best[2], best[1] / best[0], best[2] / best[0], sink == 12345.678 ? " " : "");
        }
    }
    return 0;
}
