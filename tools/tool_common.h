/* Small helpers shared by the sslrl command-line tools (header-only: each
 * tool is one C file). */
#ifndef SSLRL_TOOL_COMMON_H
#define SSLRL_TOOL_COMMON_H

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sslrl/experiment.h"

/* Parses a whole decimal number into *out within [lo, hi]; prints why not. */
static inline int tool_int(const char *opt, const char *arg, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = arg ? strtol(arg, &end, 10) : 0;
    if (!arg || errno || *end || end == arg || v < lo || v > hi) {
        fprintf(stderr, "%s: expected a whole number in [%ld, %ld], got '%s'\n", opt, lo, hi,
                arg ? arg : "");
        return -1;
    }
    *out = v;
    return 0;
}

static inline int tool_u64(const char *opt, const char *arg, uint64_t *out)
{
    char *end;
    errno = 0;
    unsigned long long v = arg ? strtoull(arg, &end, 10) : 0;
    if (!arg || errno || *end || end == arg || arg[0] == '-') {
        fprintf(stderr, "%s: expected a non-negative whole number, got '%s'\n", opt, arg ? arg : "");
        return -1;
    }
    *out = v;
    return 0;
}

static inline int tool_double(const char *opt, const char *arg, double lo, double hi, double *out)
{
    char *end;
    errno = 0;
    double v = arg ? strtod(arg, &end) : 0;
    if (!arg || errno || *end || end == arg || !(v >= lo && v <= hi)) {
        fprintf(stderr, "%s: expected a number in [%g, %g], got '%s'\n", opt, lo, hi, arg ? arg : "");
        return -1;
    }
    *out = v;
    return 0;
}

/* 95 % Wilson score interval of k successes in n trials. */
static inline void tool_wilson(int k, int n, double *lo, double *hi)
{
    if (n <= 0) {
        *lo = 0;
        *hi = 1;
        return;
    }
    const double z = 1.959963984540054;
    double p = (double)k / n, z2 = z * z / n;
    double c = (p + z2 / 2) / (1 + z2);
    double h = z * sqrt(p * (1 - p) / n + z2 / (4.0 * n)) / (1 + z2);
    *lo = c - h < 0 ? 0 : c - h;
    *hi = c + h > 1 ? 1 : c + h;
}

/* Resizes the array whose pointer is at pp (a `T **`) to `bytes`: 0, or
 * -1 with the old array kept where realloc fails. Growing parallel arrays
 * one after another leaves the grown ones valid, so a failure midway
 * loses nothing. */
static inline int tool_resize(void *pp, size_t bytes)
{
    void *old, *p;
    memcpy(&old, pp, sizeof old);
    if (!(p = realloc(old, bytes)))
        return -1;
    memcpy(pp, &p, sizeof p);
    return 0;
}

static inline double tool_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The i-th training episode's seed of a training run: a hash of (seed, i)
 * folded below 900 000 000, so that training never meets the learning-curve
 * seeds [900 000 000, SSLRL_TEST_SEED_BASE) nor the test seeds. */
static inline uint64_t tool_train_seed(uint64_t seed, uint64_t i)
{
    uint64_t z = seed * 0x9E3779B97F4A7C15ull + i + 0x632BE59BD9B4E019ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return (z ^ (z >> 31)) % 900000000ull;
}
#define TOOL_CURVE_SEED_BASE 900000000ull
/* Validation episodes (hyperparameter choice): past the learning-curve seeds. */
#define TOOL_VALIDATION_SEED_BASE 950000000ull
/* Value-calibration episodes (sslrl-eval --fit-calibration): past the
 * validation seeds, before the test seeds. */
#define TOOL_CALIBRATION_SEED_BASE 975000000ull

#endif
