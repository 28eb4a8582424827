/* The FFTW floor of one lattice step: one real 2D forward (r2c) and one inverse (c2r) transform
 * of L x L doubles (floats when compiled with -DSINGLE, against -lfftw3f), planned with FFTW_MEASURE, single-threaded.
 * A step that projects the three force fields mode by mode needs three such round trips.
 * Optional and outside cargo: built and run by scripts/bench-fftw, which needs Debian's
 * libfftw3-dev.
 *
 * Output: one JSON object per line, {"l": L, "precision": "f64" or "f32", "ns_per_site": median,
 * "samples": n}, the median
 * over samples of the time of one round trip (with the rescale an inverse needs), over L^2. */
#include <fftw3.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#ifdef SINGLE
#define REAL float
#define FFTW(name) fftwf_##name
#define PRECISION "f32"
#else
#define REAL double
#define FFTW(name) fftw_##name
#define PRECISION "f64"
#endif

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    const int samples = 15;
    for (int a = 1; a < argc; a++) {
        int l = atoi(argv[a]);
        size_t n = (size_t)l * l, h = (size_t)l * (l / 2 + 1);
        REAL *real = FFTW(alloc_real)(n);
        FFTW(complex) *spec = FFTW(alloc_complex)(h);
        FFTW(plan) fwd = FFTW(plan_dft_r2c_2d)(l, l, real, spec, FFTW_MEASURE);
        FFTW(plan) inv = FFTW(plan_dft_c2r_2d)(l, l, spec, real, FFTW_MEASURE);
        for (size_t s = 0; s < n; s++) real[s] = (REAL)((double)((s * 7919) % 1013) / 1013.0 - 0.5);
        /* Repeat each sample until it lasts at least 50 ms, so timer resolution does not matter. */
        int reps = 1;
        for (;;) {
            double t0 = now();
            for (int r = 0; r < reps; r++) {
                FFTW(execute)(fwd);
                FFTW(execute)(inv);
            }
            if (now() - t0 > 0.05) break;
            reps *= 2;
        }
        double times[samples];
        for (int k = 0; k < samples; k++) {
            double t0 = now();
            for (int r = 0; r < reps; r++) {
                FFTW(execute)(fwd);
                FFTW(execute)(inv);
                /* c2r is unnormalised: rescale so repeated round trips stay finite. */
                for (size_t s = 0; s < n; s++) real[s] *= (REAL)(1.0 / (double)n);
            }
            times[k] = (now() - t0) / reps / (double)n * 1e9;
        }
        qsort(times, samples, sizeof times[0], cmp);
        printf("{\"l\": %d, \"precision\": \"" PRECISION "\", \"ns_per_site\": %.3f, \"samples\": %d}\n", l, times[samples / 2], samples);
        fflush(stdout);
        FFTW(destroy_plan)(fwd);
        FFTW(destroy_plan)(inv);
        FFTW(free)(real);
        FFTW(free)(spec);
    }
    return 0;
}
