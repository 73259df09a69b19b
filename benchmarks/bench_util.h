/* Shared by the peer benchmarks (bench_mujoco.c, bench_pinocchio.cpp): a monotonic clock and the
 * reader of the state file that benchmarks/run_benchmarks.py writes, so that the core and the peer
 * are timed at the same state in the same process. Header-only, C99 and C++. */
#ifndef BENCH_UTIL_H
#define BENCH_UTIL_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define BENCH_REPEATS 5   /* best of 5: a virtual machine's timings are noisy, the minimum repeats */

static inline double bench_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The state file: whitespace-separated numbers, in this order. */
typedef struct {
    double X[9], Xd[9];    /* the flight state */
    double Xd_flat[9];     /* Xd projected onto the left foot's flat contact (A_c Xd = 0) */
    double G[6];           /* joint torques Gamma1..Gamma6 */
    int n;                 /* peer coordinates (9 for both peers here) */
    double T[81];          /* q_peer = T X, row-major n x 9 */
    double f[9];           /* peer generalised force of the torques: T^T f = B Gamma */
    double Xd_flat2[9];    /* Xd projected onto both feet's flat contacts */
} bench_state;

static inline void bench_read(FILE *fp, double *v, int n, const char *what)
{
    int i;
    for (i = 0; i < n; i++)
        if (fscanf(fp, "%lf", &v[i]) != 1) {
            fprintf(stderr, "state file: cannot read %s[%d]\n", what, i);
            exit(2);
        }
}

static inline void bench_load_state(const char *path, bench_state *s)
{
    FILE *fp = fopen(path, "r");
    double n;
    if (!fp) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    bench_read(fp, s->X, 9, "X");
    bench_read(fp, s->Xd, 9, "Xd");
    bench_read(fp, s->Xd_flat, 9, "Xd_flat");
    bench_read(fp, s->G, 6, "G");
    bench_read(fp, &n, 1, "n");
    s->n = (int)n;
    if (s->n != 9) {
        fprintf(stderr, "state file: n = %d, expected 9\n", s->n);
        exit(2);
    }
    bench_read(fp, s->T, 81, "T");
    bench_read(fp, s->f, 9, "f");
    bench_read(fp, s->Xd_flat2, 9, "Xd_flat2");
    fclose(fp);
}

/* y = T x (n x 9 times 9) */
static inline void bench_map(const bench_state *s, const double x[9], double *y)
{
    int i, j;
    for (i = 0; i < s->n; i++) {
        y[i] = 0;
        for (j = 0; j < 9; j++) y[i] += s->T[9 * i + j] * x[j];
    }
}

/* max_ij |(T^T M T)_ij - D_ij|, M dense n x n row-major (symmetric) */
static inline double bench_mass_error(const bench_state *s, const double *M, const double D[81])
{
    double err = 0;
    int a, b, i, j;
    for (a = 0; a < 9; a++)
        for (b = 0; b < 9; b++) {
            double v = 0;
            for (i = 0; i < s->n; i++)
                for (j = 0; j < s->n; j++) v += s->T[9 * i + a] * M[s->n * i + j] * s->T[9 * j + b];
            err = fmax(err, fabs(v - D[9 * a + b]));
        }
    return err;
}

#endif
