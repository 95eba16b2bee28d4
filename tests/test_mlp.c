/* Tests of the MLP: the mathematics (layout, forward, backprop against a
 * numerical gradient, batched against one-sample), training, determinism,
 * copies and every invalid argument. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/mlp.h"
#include "sslrl/rng.h"
#include "mlp_internal.h" /* the forward kernels, compared bit for bit */

static sslrl_mlp *make(int n_sizes, const int *sizes, int max_batch, uint64_t seed)
{
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(n_sizes, sizes, max_batch, seed, &m), SSLRL_OK);
    assert_non_null(m);
    return m;
}

/* Non-trivial normalisation: offsets and scales differ per input. */
static void set_norm(sslrl_mlp *m)
{
    int n = sslrl_mlp_size(m, 0);
    double off[SSLRL_MLP_MAX_WIDTH], sc[SSLRL_MLP_MAX_WIDTH];
    for (int i = 0; i < n; i++) {
        off[i] = 0.3 * i - 0.5;
        sc[i] = (i % 2 ? -1.0 : 1.0) * (0.4 + 0.35 * i);
    }
    assert_int_equal(sslrl_mlp_set_normalisation(m, off, sc), SSLRL_OK);
}

/* Random biases, so that the tests see them (create sets them to 0). */
static void randomise_biases(sslrl_mlp *m, uint64_t seed)
{
    sslrl_rng r;
    sslrl_rng_seed(&r, seed);
    double *p = sslrl_mlp_params(m);
    size_t k = 0;
    for (int l = 1; l < sslrl_mlp_n_layers(m); l++) {
        k += (size_t)sslrl_mlp_size(m, l) * (size_t)sslrl_mlp_size(m, l - 1);
        for (int i = 0; i < sslrl_mlp_size(m, l); i++)
            p[k++] = sslrl_rng_range(&r, -0.5, 0.5);
    }
    assert_int_equal(k, sslrl_mlp_n_params(m));
}

static double *random_data(int n, int d, double lo, double hi, uint64_t seed)
{
    double *x = malloc((size_t)n * (size_t)d * sizeof *x);
    assert_non_null(x);
    sslrl_rng r;
    sslrl_rng_seed(&r, seed);
    for (int i = 0; i < n * d; i++)
        x[i] = sslrl_rng_range(&r, lo, hi);
    return x;
}

/* ---- creation and accessors ---------------------------------------------------- */

static void test_create_invalid(void **state)
{
    (void)state;
    sslrl_mlp *sentinel = (sslrl_mlp *)&state, *m = sentinel;
    const int ok[] = {3, 8, 1};
    assert_int_equal(sslrl_mlp_create(3, ok, 4, 1, NULL), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, NULL, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(1, ok + 2, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(0, ok, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(-3, ok, 4, 1, &m), SSLRL_EINVAL);
    const int nine[] = {3, 4, 4, 4, 4, 4, 4, 4, 1};
    assert_int_equal(sslrl_mlp_create(9, nine, 4, 1, &m), SSLRL_EINVAL);
    const int zero_w[] = {3, 0, 1}, neg_w[] = {3, -8, 1}, wide[] = {3, SSLRL_MLP_MAX_WIDTH + 1, 1};
    const int zero_in[] = {0, 8, 1}, out2[] = {3, 8, 2}, out0[] = {3, 8, 0};
    assert_int_equal(sslrl_mlp_create(3, zero_w, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, neg_w, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, wide, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, zero_in, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, out2, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, out0, 4, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, ok, 0, 1, &m), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_create(3, ok, -1, 1, &m), SSLRL_EINVAL);
    assert_ptr_equal(m, sentinel); /* untouched on failure */

    /* the limits themselves are valid */
    const int eight[] = {SSLRL_MLP_MAX_WIDTH, 2, 2, 2, 2, 2, 2, 1};
    m = make(8, eight, 1, 1);
    sslrl_mlp_destroy(m);
    const int two[] = {1, 1};
    m = make(2, two, 1, 1);
    sslrl_mlp_destroy(m);
    sslrl_mlp_destroy(NULL);
}

static void test_accessors(void **state)
{
    (void)state;
    const int sizes[] = {3, 8, 6, 1};
    sslrl_mlp *m = make(4, sizes, 17, 5);
    assert_int_equal(sslrl_mlp_n_layers(m), 4);
    for (int l = 0; l < 4; l++)
        assert_int_equal(sslrl_mlp_size(m, l), sizes[l]);
    assert_int_equal(sslrl_mlp_size(m, -1), 0);
    assert_int_equal(sslrl_mlp_size(m, 4), 0);
    assert_int_equal(sslrl_mlp_max_batch(m), 17);
    assert_int_equal(sslrl_mlp_n_params(m), 8 * 3 + 8 + 6 * 8 + 6 + 1 * 6 + 1);
    assert_ptr_equal(sslrl_mlp_params(m), sslrl_mlp_params_const(m));
    double off[3] = {9, 9, 9}, sc[3] = {9, 9, 9};
    sslrl_mlp_get_normalisation(m, off, sc);
    for (int i = 0; i < 3; i++) {
        assert_true(off[i] == 0.0);
        assert_true(sc[i] == 1.0);
    }
    sslrl_mlp_get_normalisation(m, NULL, sc);
    sslrl_mlp_get_normalisation(NULL, off, sc);
    assert_int_equal(sslrl_mlp_n_layers(NULL), 0);
    assert_int_equal(sslrl_mlp_size(NULL, 0), 0);
    assert_int_equal(sslrl_mlp_max_batch(NULL), 0);
    assert_int_equal(sslrl_mlp_n_params(NULL), 0);
    assert_null(sslrl_mlp_params(NULL));
    assert_null(sslrl_mlp_params_const(NULL));
    sslrl_mlp_destroy(m);
}

static void test_init(void **state)
{
    (void)state;
    const int sizes[] = {7, 16, 9, 1};
    sslrl_mlp *a = make(4, sizes, 3, 42), *b = make(4, sizes, 50, 42), *c = make(4, sizes, 3, 43);
    size_t np = sslrl_mlp_n_params(a);
    /* same seed, bit-identical whatever max_batch; another seed differs */
    assert_memory_equal(sslrl_mlp_params(a), sslrl_mlp_params(b), np * sizeof(double));
    assert_memory_not_equal(sslrl_mlp_params(a), sslrl_mlp_params(c), np * sizeof(double));
    /* weights in +-1/sqrt(fan_in) and spread over it, biases 0 */
    const double *p = sslrl_mlp_params_const(a);
    size_t k = 0;
    for (int l = 1; l < 4; l++) {
        double r = 1.0 / sqrt((double)sizes[l - 1]), lo = 0, hi = 0;
        for (int i = 0; i < sizes[l] * sizes[l - 1]; i++, k++) {
            assert_true(fabs(p[k]) <= r);
            lo = fmin(lo, p[k]);
            hi = fmax(hi, p[k]);
        }
        if (sizes[l] * sizes[l - 1] >= 9) {
            assert_true(lo < -0.3 * r);
            assert_true(hi > 0.3 * r);
        }
        for (int i = 0; i < sizes[l]; i++, k++)
            assert_true(p[k] == 0.0);
    }
    assert_int_equal(k, np);
    sslrl_mlp_destroy(a);
    sslrl_mlp_destroy(b);
    sslrl_mlp_destroy(c);
}

static void test_normalisation_invalid(void **state)
{
    (void)state;
    const int sizes[] = {3, 4, 1};
    sslrl_mlp *m = make(3, sizes, 2, 1);
    double off[3] = {1, 2, 3}, sc[3] = {0.5, 2, -4};
    assert_int_equal(sslrl_mlp_set_normalisation(m, off, sc), SSLRL_OK);
    double o2[3] = {7, 7, 7}, s2[3] = {0.5, 0.0, 1};
    assert_int_equal(sslrl_mlp_set_normalisation(m, o2, s2), SSLRL_EINVAL); /* zero scale */
    s2[1] = NAN;
    assert_int_equal(sslrl_mlp_set_normalisation(m, o2, s2), SSLRL_EINVAL);
    s2[1] = INFINITY;
    assert_int_equal(sslrl_mlp_set_normalisation(m, o2, s2), SSLRL_EINVAL);
    s2[1] = 1.0;
    o2[2] = NAN;
    assert_int_equal(sslrl_mlp_set_normalisation(m, o2, s2), SSLRL_EINVAL);
    o2[2] = -INFINITY;
    assert_int_equal(sslrl_mlp_set_normalisation(m, o2, s2), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_set_normalisation(NULL, off, sc), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_set_normalisation(m, NULL, sc), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_set_normalisation(m, off, NULL), SSLRL_EINVAL);
    /* a refused call changes nothing */
    double go[3], gs[3];
    sslrl_mlp_get_normalisation(m, go, gs);
    assert_memory_equal(go, off, sizeof off);
    assert_memory_equal(gs, sc, sizeof sc);
    sslrl_mlp_destroy(m);
}

/* ---- forward ------------------------------------------------------------------ */

static double sigmoid(double z) { return 1.0 / (1.0 + exp(-z)); }

/* A 2-2-1 net computed by hand: checks the parameter layout (W row-major,
 * then b, layer by layer), the normalisation and the activations. */
static void test_forward_by_hand(void **state)
{
    (void)state;
    const int sizes[] = {2, 2, 1};
    sslrl_mlp *m = make(3, sizes, 4, 1);
    assert_int_equal(sslrl_mlp_n_params(m), 9);
    const double prm[9] = {0.5, -1.0, 0.25, 2.0, /* W1 rows */ 0.1, -0.2, /* b1 */
                           1.5, -0.7, /* W2 */ 0.3 /* b2 */};
    memcpy(sslrl_mlp_params(m), prm, sizeof prm);
    const double off[2] = {1.0, -2.0}, sc[2] = {0.5, 3.0};
    assert_int_equal(sslrl_mlp_set_normalisation(m, off, sc), SSLRL_OK);
    const double x[2] = {3.0, -1.5};
    double xn0 = (3.0 - 1.0) * 0.5, xn1 = (-1.5 + 2.0) * 3.0;
    double h0 = tanh(0.5 * xn0 - 1.0 * xn1 + 0.1), h1 = tanh(0.25 * xn0 + 2.0 * xn1 - 0.2);
    double want = sigmoid(1.5 * h0 - 0.7 * h1 + 0.3);
    double y = -1, yb[2] = {-1, -1};
    assert_int_equal(sslrl_mlp_forward(m, x, &y), SSLRL_OK);
    assert_true(fabs(y - want) < 1e-15);
    const double X[4] = {3.0, -1.5, 3.0, -1.5};
    assert_int_equal(sslrl_mlp_forward_batch(m, X, 2, yb), SSLRL_OK);
    assert_true(fabs(yb[0] - want) < 1e-15);
    assert_true(yb[0] == yb[1]);
    sslrl_mlp_destroy(m);
}

static void check_batch_equals_single(int n_sizes, const int *sizes, int max_batch, uint64_t seed)
{
    sslrl_mlp *m = make(n_sizes, sizes, max_batch, seed);
    set_norm(m);
    randomise_biases(m, seed + 1);
    const int d = sizes[0];
    /* wide inputs: saturates some units (exercises the tails of tanh) */
    double *X = random_data(max_batch, d, -6.0, 6.0, seed + 2);
    X[0] = 1e6; /* far into saturation */
    if (max_batch * d > 1)
        X[1] = -700.0;
    double *y = malloc((size_t)max_batch * sizeof *y);
    assert_non_null(y);
    const int ns[] = {1, 7, max_batch};
    for (int k = 0; k < 3; k++) {
        int n = ns[k];
        if (n > max_batch)
            continue;
        for (int i = 0; i < n; i++)
            y[i] = -1.0;
        assert_int_equal(sslrl_mlp_forward_batch(m, X, n, y), SSLRL_OK);
        double worst = 0.0;
        for (int i = 0; i < n; i++) {
            double y1;
            assert_int_equal(sslrl_mlp_forward(m, X + (size_t)i * d, &y1), SSLRL_OK);
            assert_true(y1 >= 0.0 && y1 <= 1.0);
            worst = fmax(worst, fabs(y[i] - y1));
        }
        if (worst >= 1e-12)
            fail_msg("batched forward differs from one-sample forward by %g (n = %d)", worst, n);
    }
    free(X);
    free(y);
    sslrl_mlp_destroy(m);
}

/* The AVX2 forward (samples across lanes) sums in Eigen's order: the same
 * bits as the Eigen forward at every batch size from 2 (one sample goes to
 * Eigen). On a CPU without AVX2 both are Eigen and only the choice of
 * kernel is checked. */
static void simd_equals_eigen(int n_sizes, const int *sizes, uint64_t seed)
{
    const int max_batch = 203;
    sslrl_mlp *m = make(n_sizes, sizes, max_batch, seed);
    assert_true(sslrl__mlp_simd_ok(m));
    assert_int_equal(m->kernel, sslrl__mlp_best_kernel()); /* what forward_batch runs */
    set_norm(m);
    randomise_biases(m, seed + 1);
    double *X = random_data(max_batch, sizes[0], -3.0, 3.0, seed + 2);
    double ref[203], got[203];
    const int ns[] = {2, 3, 7, 8, 9, 17, 64, 65, 129, max_batch};
    for (size_t t = 0; t < sizeof ns / sizeof ns[0]; t++) {
        assert_int_equal(sslrl_mlp_eigen_forward(m, X, ns[t], ref), SSLRL_OK);
        memset(got, 0, sizeof got);
        assert_int_equal(sslrl_mlp_forward_batch(m, X, ns[t], got), SSLRL_OK);
        if (m->kernel == SSLRL__MLP_KERNEL_AVX2) /* else both were Eigen */
            for (int i = 0; i < ns[t]; i++)
                if (memcmp(&got[i], &ref[i], sizeof ref[i]) != 0)
                    fail_msg("AVX2 forward, net of %d layers (%d inputs), n = %d: sample %d is "
                             "%a, Eigen %a", n_sizes, sizes[0], ns[t], i, got[i], ref[i]);
    }
    free(X);
    sslrl_mlp_destroy(m);
}

static void test_simd_equals_eigen(void **state)
{
    (void)state;
#if defined(__AVX__)
    skip(); /* an -mavx build's Eigen sums in other orders: it keeps the Eigen forward */
#endif
    /* the experiments' nets (5, 7, 9 and 10 inputs), odd widths, a deep
     * one, and the widest the SIMD forward takes */
    const int s5[] = {5, 32, 32, 1}, s7[] = {7, 32, 32, 1}, s9[] = {9, 32, 32, 1},
              s10[] = {10, 32, 32, 1}, odd[] = {3, 17, 21, 1}, deep[] = {6, 24, 33, 20, 1},
              wide[] = {11, 64, 64, 1}, one[] = {19, 1};
    simd_equals_eigen(4, s5, 11);
    simd_equals_eigen(4, s7, 12);
    simd_equals_eigen(4, s9, 13);
    simd_equals_eigen(4, s10, 14);
    simd_equals_eigen(4, odd, 15);
    simd_equals_eigen(5, deep, 16);
    simd_equals_eigen(4, wide, 17);
    simd_equals_eigen(2, one, 18);
    /* shapes where Eigen sums otherwise keep the Eigen forward */
    const int tiny[] = {3, 8, 6, 1}, wider[] = {5, 65, 1}, split[] = {9, 30, 1};
    sslrl_mlp *m = make(4, tiny, 4, 1);
    assert_int_equal(m->kernel, SSLRL__MLP_KERNEL_EIGEN);
    sslrl_mlp_destroy(m);
    m = make(3, split, 4, 1);
    assert_int_equal(m->kernel, SSLRL__MLP_KERNEL_EIGEN);
    sslrl_mlp_destroy(m);
    m = make(3, wider, 4, 1);
    assert_int_equal(m->kernel, SSLRL__MLP_KERNEL_EIGEN);
    assert_int_equal(sslrl__mlp_simd_forward(m, (const double[5]){0}, 1, (double[1]){0}, 99),
                     SSLRL_EINVAL);
    sslrl_mlp_destroy(m);
}

static void test_batch_equals_single(void **state)
{
    (void)state;
    const int a[] = {7, 32, 32, 1}, b[] = {3, 8, 6, 1}, c[] = {1, 1}, d[] = {5, 70, 3, 1};
    check_batch_equals_single(4, a, 1953, 11);
    check_batch_equals_single(4, b, 657, 12);
    check_batch_equals_single(4, b, 7, 13);
    check_batch_equals_single(2, c, 9, 14);
    check_batch_equals_single(4, d, 130, 15);
}

/* Non-finite inputs are not checked by the forward passes: they must come
 * out as non-finite outputs, never as a plausible number. */
static void test_forward_nan_propagates(void **state)
{
    (void)state;
    const int sizes[] = {3, 8, 1};
    sslrl_mlp *m = make(3, sizes, 8, 3);
    double X[9] = {0.1, 0.2, 0.3, NAN, 0.0, 0.0, 0.5, 0.5, 0.5}, y[3], y1;
    assert_int_equal(sslrl_mlp_forward_batch(m, X, 3, y), SSLRL_OK);
    assert_true(isfinite(y[0]));
    assert_true(isnan(y[1]));
    assert_true(isfinite(y[2]));
    assert_int_equal(sslrl_mlp_forward(m, X + 3, &y1), SSLRL_OK);
    assert_true(isnan(y1));
    sslrl_mlp_destroy(m);
}

static void test_forward_invalid(void **state)
{
    (void)state;
    const int sizes[] = {3, 4, 1};
    sslrl_mlp *m = make(3, sizes, 5, 1);
    double X[18] = {0}, y[6] = {0};
    assert_int_equal(sslrl_mlp_forward(NULL, X, y), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward(m, NULL, y), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward(m, X, NULL), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward_batch(NULL, X, 1, y), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward_batch(m, NULL, 1, y), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward_batch(m, X, 1, NULL), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward_batch(m, X, 0, y), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward_batch(m, X, -2, y), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_forward_batch(m, X, 6, y), SSLRL_EINVAL); /* > max_batch */
    assert_int_equal(sslrl_mlp_forward_batch(m, X, 5, y), SSLRL_OK);
    sslrl_mlp_destroy(m);
}

/* The caller's buffers may have any alignment: results stay bit-identical
 * (the shim copies them into its own aligned memory). */
static void test_caller_alignment(void **state)
{
    (void)state;
    const int n = 45, sizes[] = {9, 16, 8, 1};
    sslrl_mlp *m = make(4, sizes, n, 31);
    set_norm(m);
    randomise_biases(m, 32);
    double *X = random_data(n, 9, -2.0, 2.0, 33), *t = random_data(n, 1, 0.0, 1.0, 34);
    double *Xs = malloc(((size_t)n * 9 + 3) * sizeof *Xs), *ts = malloc((n + 3) * sizeof *ts);
    double *y = malloc((n + 3) * sizeof *y), *ys = malloc((n + 3) * sizeof *ys);
    size_t np = sslrl_mlp_n_params(m);
    double *g = malloc((np + 3) * sizeof *g), *gs = malloc((np + 3) * sizeof *gs);
    assert_true(Xs && ts && y && ys && g && gs);
    double l, ls;
    assert_int_equal(sslrl_mlp_forward_batch(m, X, n, y), SSLRL_OK);
    assert_int_equal(sslrl_mlp_gradient(m, X, t, n, g, &l), SSLRL_OK);
    for (int shift = 1; shift <= 3; shift++) {
        memcpy(Xs + shift, X, (size_t)n * 9 * sizeof *X);
        memcpy(ts + shift, t, (size_t)n * sizeof *t);
        assert_int_equal(sslrl_mlp_forward_batch(m, Xs + shift, n, ys + shift), SSLRL_OK);
        assert_memory_equal(ys + shift, y, (size_t)n * sizeof *y);
        assert_int_equal(sslrl_mlp_gradient(m, Xs + shift, ts + shift, n, gs + shift, &ls),
                         SSLRL_OK);
        assert_memory_equal(gs + shift, g, np * sizeof *g);
        assert_memory_equal(&ls, &l, sizeof l);
    }
    free(X);
    free(t);
    free(Xs);
    free(ts);
    free(y);
    free(ys);
    free(g);
    free(gs);
    sslrl_mlp_destroy(m);
}

/* ---- gradient ------------------------------------------------------------------ */

/* The loss computed with the one-sample forward: independent of the
 * batched code that computes the gradient. */
static double loss_single(sslrl_mlp *m, const double *X, const double *t, int n)
{
    int d = sslrl_mlp_size(m, 0);
    double s = 0.0;
    for (int i = 0; i < n; i++) {
        double y;
        assert_int_equal(sslrl_mlp_forward(m, X + (size_t)i * d, &y), SSLRL_OK);
        s += (y - t[i]) * (y - t[i]);
    }
    return 0.5 * s / n;
}

static void check_gradient(int n_sizes, const int *sizes, int max_batch, int n, uint64_t seed)
{
    sslrl_mlp *m = make(n_sizes, sizes, max_batch, seed);
    set_norm(m);
    randomise_biases(m, seed + 1);
    /* larger weights than the initial ones: units away from the linear part */
    double *p = sslrl_mlp_params(m);
    size_t np = sslrl_mlp_n_params(m);
    for (size_t i = 0; i < np; i++)
        p[i] *= 2.0;
    double *X = random_data(n, sizes[0], -2.0, 3.0, seed + 2);
    double *t = random_data(n, 1, 0.0, 1.0, seed + 3);
    double *g = calloc(np, sizeof *g), *scratch = calloc(np, sizeof *g);
    assert_non_null(g);
    assert_non_null(scratch);
    double loss = -1.0;
    assert_int_equal(sslrl_mlp_gradient(m, X, t, n, g, &loss), SSLRL_OK);
    assert_true(fabs(loss - loss_single(m, X, t, n)) < 1e-14);

    double num2 = 0.0, diff2 = 0.0, worst = 0.0;
    for (size_t i = 0; i < np; i++) {
        const double h = 1e-5 * fmax(1.0, fabs(p[i])), keep = p[i];
        p[i] = keep + h;
        double lp = loss_single(m, X, t, n);
        p[i] = keep - h;
        double lm = loss_single(m, X, t, n);
        p[i] = keep;
        double gn = (lp - lm) / (2.0 * h);
        num2 += gn * gn;
        diff2 += (g[i] - gn) * (g[i] - gn);
        /* per component: relative, with an absolute floor for ~0 entries */
        double rel = fabs(g[i] - gn) / fmax(fmax(fabs(g[i]), fabs(gn)), 1e-4);
        worst = fmax(worst, rel);
    }
    double rel_norm = sqrt(diff2 / num2);
    if (!(rel_norm < 1e-6) || !(worst < 1e-6))
        fail_msg("gradient vs central difference: relative error %g (worst component %g)",
                 rel_norm, worst);
    /* the gradient call did not change the net */
    double loss2;
    assert_int_equal(sslrl_mlp_gradient(m, X, t, n, scratch, &loss2), SSLRL_OK);
    assert_true(loss2 == loss);
    assert_memory_equal(scratch, g, np * sizeof *g);
    assert_int_equal(sslrl_mlp_gradient(m, X, t, n, scratch, NULL), SSLRL_OK);
    free(X);
    free(t);
    free(g);
    free(scratch);
    sslrl_mlp_destroy(m);
}

static void test_gradient_3_8_6_1(void **state)
{
    (void)state;
    const int sizes[] = {3, 8, 6, 1};
    check_gradient(4, sizes, 64, 40, 101);  /* n <= max_batch */
    check_gradient(4, sizes, 4, 40, 102);   /* n > max_batch: the growing buffer */
}

static void test_gradient_7_16_1(void **state)
{
    (void)state;
    const int sizes[] = {7, 16, 1};
    check_gradient(3, sizes, 1, 33, 201);
    const int deep[] = {7, 5, 4, 3, 1};
    check_gradient(5, deep, 100, 17, 202);
}

static void test_gradient_invalid(void **state)
{
    (void)state;
    const int sizes[] = {3, 4, 1};
    sslrl_mlp *m = make(3, sizes, 5, 1);
    double X[6] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6}, t[2] = {0.2, 0.8}, g[21], l;
    assert_int_equal(sslrl_mlp_gradient(NULL, X, t, 2, g, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_gradient(m, NULL, t, 2, g, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_gradient(m, X, NULL, 2, g, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_gradient(m, X, t, 2, NULL, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_gradient(m, X, t, 0, g, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_gradient(m, X, t, -1, g, &l), SSLRL_EINVAL);
    X[4] = NAN;
    assert_int_equal(sslrl_mlp_gradient(m, X, t, 2, g, &l), SSLRL_EINVAL);
    X[4] = 0.5;
    t[1] = INFINITY;
    assert_int_equal(sslrl_mlp_gradient(m, X, t, 2, g, &l), SSLRL_EINVAL);
    t[1] = 0.8;
    assert_int_equal(sslrl_mlp_gradient(m, X, t, 2, g, &l), SSLRL_OK);
    sslrl_mlp_destroy(m);
}

/* ---- training ------------------------------------------------------------------ */

/* 200 samples of a smooth target in (0.1, 0.9) of three inputs. */
static void regression_data(double **X, double **t, int n)
{
    *X = random_data(n, 3, -1.0, 1.0, 777);
    *t = malloc((size_t)n * sizeof **t);
    assert_non_null(*t);
    for (int i = 0; i < n; i++) {
        const double *x = *X + 3 * i;
        (*t)[i] = 0.1 + 0.8 * sigmoid(2.0 * x[0] - 1.5 * x[1] + 2.0 * x[2] * x[2] - 0.5);
    }
}

static void test_train_reduces_loss(void **state)
{
    (void)state;
    const int n = 200, sizes[] = {3, 12, 1};
    double *X, *t;
    regression_data(&X, &t, n);
    sslrl_mlp *m = make(3, sizes, 1, 9);
    double g[61], before, after = -1.0;
    assert_int_equal(sslrl_mlp_n_params(m), 61);
    assert_int_equal(sslrl_mlp_gradient(m, X, t, n, g, &before), SSLRL_OK);
    sslrl_mlp_train_opts o;
    sslrl_mlp_train_opts_default(&o);
    assert_int_equal(o.epochs, 200);
    assert_true(o.lr == 1e-3 && o.beta1 == 0.9 && o.beta2 == 0.999 && o.l2 == 0.0);
    o.epochs = 1500;
    o.lr = 0.01;
    assert_int_equal(sslrl_mlp_train(m, X, t, n, &o, &after), SSLRL_OK);
    /* the reported loss is the one at the final parameters */
    double check;
    assert_int_equal(sslrl_mlp_gradient(m, X, t, n, g, &check), SSLRL_OK);
    assert_true(check == after);
    if (!(after < before / 50.0))
        fail_msg("training reduced the loss only from %g to %g", before, after);
    free(X);
    free(t);
    sslrl_mlp_destroy(m);
}

static void test_train_deterministic(void **state)
{
    (void)state;
    const int n = 200, sizes[] = {3, 10, 6, 1};
    double *X, *t;
    regression_data(&X, &t, n);
    sslrl_mlp *a = make(4, sizes, 8, 21), *b = make(4, sizes, 300, 21);
    sslrl_mlp_train_opts o;
    sslrl_mlp_train_opts_default(&o);
    o.epochs = 100;
    o.lr = 0.005;
    o.l2 = 1e-4;
    double la, lb;
    /* one call of 100 steps == two calls of 50: the Adam state persists */
    assert_int_equal(sslrl_mlp_train(a, X, t, n, &o, &la), SSLRL_OK);
    o.epochs = 50;
    assert_int_equal(sslrl_mlp_train(b, X, t, n, &o, NULL), SSLRL_OK);
    assert_int_equal(sslrl_mlp_train(b, X, t, n, &o, &lb), SSLRL_OK);
    size_t np = sslrl_mlp_n_params(a);
    assert_memory_equal(sslrl_mlp_params(a), sslrl_mlp_params(b), np * sizeof(double));
    assert_memory_equal(&la, &lb, sizeof la);
    /* epochs = 0 only reports the loss */
    double l0;
    o.epochs = 0;
    assert_int_equal(sslrl_mlp_train(a, X, t, n, &o, &l0), SSLRL_OK);
    assert_true(l0 == la);
    assert_memory_equal(sslrl_mlp_params(a), sslrl_mlp_params(b), np * sizeof(double));
    free(X);
    free(t);
    sslrl_mlp_destroy(a);
    sslrl_mlp_destroy(b);
}

/* With targets equal to the net's own outputs the data gradient is zero, so
 * one step moves only what the weight decay touches: every W towards 0,
 * no bias. */
static void test_train_l2_on_weights_only(void **state)
{
    (void)state;
    const int n = 20, sizes[] = {3, 5, 1};
    sslrl_mlp *m = make(3, sizes, n, 4);
    double *X = random_data(n, 3, -1.0, 1.0, 5), t[20];
    assert_int_equal(sslrl_mlp_forward_batch(m, X, n, t), SSLRL_OK);
    /* the batched outputs are the exact training forward: zero residuals */
    size_t np = sslrl_mlp_n_params(m);
    double before[26];
    assert_int_equal(np, 26);
    memcpy(before, sslrl_mlp_params(m), sizeof before);
    sslrl_mlp_train_opts o;
    sslrl_mlp_train_opts_default(&o);
    o.epochs = 1;
    o.l2 = 0.1;
    o.lr = 1e-3;
    assert_int_equal(sslrl_mlp_train(m, X, t, n, &o, NULL), SSLRL_OK);
    const double *p = sslrl_mlp_params_const(m);
    size_t k = 0;
    for (int l = 1; l < 3; l++) {
        for (int i = 0; i < sizes[l] * sizes[l - 1]; i++, k++) {
            assert_true(fabs(p[k]) < fabs(before[k]));
            assert_true(fabs(fabs(before[k]) - fabs(p[k]) - o.lr) < 1e-6); /* Adam: ~lr */
        }
        for (int i = 0; i < sizes[l]; i++, k++)
            assert_true(p[k] == 0.0);
    }
    free(X);
    sslrl_mlp_destroy(m);
}

static void test_train_invalid(void **state)
{
    (void)state;
    const int sizes[] = {3, 4, 1};
    sslrl_mlp *m = make(3, sizes, 5, 1);
    double X[6] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6}, t[2] = {0.2, 0.8}, l;
    double before[21];
    memcpy(before, sslrl_mlp_params(m), sizeof before);
    sslrl_mlp_train_opts o, bad;
    sslrl_mlp_train_opts_default(&o);
    o.epochs = 3;
    assert_int_equal(sslrl_mlp_train(NULL, X, t, 2, &o, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_train(m, NULL, t, 2, &o, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_train(m, X, NULL, 2, &o, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, NULL, &l), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_train(m, X, t, 0, &o, &l), SSLRL_EINVAL);
    bad = o, bad.epochs = -1;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    bad = o, bad.lr = 0.0;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    bad = o, bad.lr = NAN;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    bad = o, bad.beta1 = 1.0;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    bad = o, bad.beta2 = -0.1;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    bad = o, bad.l2 = -1e-3;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    bad = o, bad.l2 = INFINITY;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &bad, &l), SSLRL_EINVAL);
    t[0] = NAN;
    assert_int_equal(sslrl_mlp_train(m, X, t, 2, &o, &l), SSLRL_EINVAL);
    assert_memory_equal(before, sslrl_mlp_params(m), sizeof before);
    sslrl_mlp_train_opts_default(NULL);
    sslrl_mlp_destroy(m);
}

/* ---- copies ---------------------------------------------------------------------- */

static void test_clone(void **state)
{
    (void)state;
    const int n = 50, sizes[] = {3, 7, 5, 1};
    double *X, *t;
    regression_data(&X, &t, n);
    sslrl_mlp *a = make(4, sizes, n, 8);
    set_norm(a);
    sslrl_mlp_train_opts o;
    sslrl_mlp_train_opts_default(&o);
    o.epochs = 10;
    assert_int_equal(sslrl_mlp_train(a, X, t, n, &o, NULL), SSLRL_OK);
    sslrl_mlp *c = NULL;
    assert_int_equal(sslrl_mlp_clone(a, &c), SSLRL_OK);
    assert_int_equal(sslrl_mlp_max_batch(c), n);
    size_t np = sslrl_mlp_n_params(a);
    assert_memory_equal(sslrl_mlp_params(a), sslrl_mlp_params(c), np * sizeof(double));
    double ya[50], yc[50];
    assert_int_equal(sslrl_mlp_forward_batch(a, X, n, ya), SSLRL_OK);
    assert_int_equal(sslrl_mlp_forward_batch(c, X, n, yc), SSLRL_OK);
    assert_memory_equal(ya, yc, sizeof ya);
    /* the optimiser state came along: both continue identically */
    assert_int_equal(sslrl_mlp_train(a, X, t, n, &o, NULL), SSLRL_OK);
    assert_int_equal(sslrl_mlp_train(c, X, t, n, &o, NULL), SSLRL_OK);
    assert_memory_equal(sslrl_mlp_params(a), sslrl_mlp_params(c), np * sizeof(double));
    /* and they are independent */
    sslrl_mlp_params(c)[0] += 1.0;
    assert_true(sslrl_mlp_params(a)[0] != sslrl_mlp_params(c)[0]);
    /* a clone of an untrained net trains like the original */
    sslrl_mlp *u = make(4, sizes, 3, 8), *uc = NULL;
    assert_int_equal(sslrl_mlp_clone(u, &uc), SSLRL_OK);
    assert_int_equal(sslrl_mlp_train(u, X, t, n, &o, NULL), SSLRL_OK);
    assert_int_equal(sslrl_mlp_train(uc, X, t, n, &o, NULL), SSLRL_OK);
    assert_memory_equal(sslrl_mlp_params(u), sslrl_mlp_params(uc), np * sizeof(double));

    sslrl_mlp *sentinel = (sslrl_mlp *)&state, *out = sentinel;
    assert_int_equal(sslrl_mlp_clone(NULL, &out), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_clone(a, NULL), SSLRL_EINVAL);
    assert_ptr_equal(out, sentinel);
    free(X);
    free(t);
    sslrl_mlp_destroy(a);
    sslrl_mlp_destroy(c);
    sslrl_mlp_destroy(u);
    sslrl_mlp_destroy(uc);
}

static void test_copy_params(void **state)
{
    (void)state;
    const int s1[] = {3, 8, 1}, s2[] = {3, 9, 1}, s3[] = {7, 8, 1}, s4[] = {3, 8, 4, 1};
    sslrl_mlp *src = make(3, s1, 4, 1), *dst = make(3, s1, 10, 2);
    sslrl_mlp *w = make(3, s2, 4, 1), *in = make(3, s3, 4, 1), *deep = make(4, s4, 4, 1);
    set_norm(src);
    randomise_biases(src, 3);
    double dst_before[41];
    memcpy(dst_before, sslrl_mlp_params(dst), sizeof dst_before);
    assert_int_equal(sslrl_mlp_copy_params(w, src), SSLRL_EMISMATCH);
    assert_int_equal(sslrl_mlp_copy_params(in, src), SSLRL_EMISMATCH);
    assert_int_equal(sslrl_mlp_copy_params(deep, src), SSLRL_EMISMATCH);
    assert_int_equal(sslrl_mlp_copy_params(src, deep), SSLRL_EMISMATCH);
    assert_int_equal(sslrl_mlp_copy_params(NULL, src), SSLRL_EINVAL);
    assert_int_equal(sslrl_mlp_copy_params(dst, NULL), SSLRL_EINVAL);
    assert_memory_equal(dst_before, sslrl_mlp_params(dst), sizeof dst_before);
    assert_int_equal(sslrl_mlp_copy_params(dst, src), SSLRL_OK);
    assert_int_equal(sslrl_mlp_copy_params(dst, dst), SSLRL_OK);
    assert_int_equal(sslrl_mlp_max_batch(dst), 10);
    assert_memory_equal(sslrl_mlp_params(dst), sslrl_mlp_params(src), sizeof dst_before);
    double o1[3], c1[3], o2[3], c2[3];
    sslrl_mlp_get_normalisation(src, o1, c1);
    sslrl_mlp_get_normalisation(dst, o2, c2);
    assert_memory_equal(o1, o2, sizeof o1);
    assert_memory_equal(c1, c2, sizeof c1);
    const double x[3] = {0.3, -1.0, 2.0};
    double ys, yd;
    assert_int_equal(sslrl_mlp_forward(src, x, &ys), SSLRL_OK);
    assert_int_equal(sslrl_mlp_forward(dst, x, &yd), SSLRL_OK);
    assert_true(ys == yd);
    sslrl_mlp_destroy(src);
    sslrl_mlp_destroy(dst);
    sslrl_mlp_destroy(w);
    sslrl_mlp_destroy(in);
    sslrl_mlp_destroy(deep);
}

/* ---- threads --------------------------------------------------------------------- */

typedef struct {
    uint64_t seed;
    double params[8 * 3 + 8 + 8 + 1];
    double y[64];
    int rc;
} job;

static void *run_job(void *arg)
{
    job *j = arg;
    const int n = 64, sizes[] = {3, 8, 1};
    double X[64 * 3], t[64];
    sslrl_rng r;
    sslrl_rng_seed(&r, 99);
    for (int i = 0; i < n; i++) {
        for (int k = 0; k < 3; k++)
            X[3 * i + k] = sslrl_rng_range(&r, -1, 1);
        t[i] = 0.5 + 0.3 * sin(3 * X[3 * i]);
    }
    sslrl_mlp *m = NULL;
    sslrl_mlp_train_opts o;
    sslrl_mlp_train_opts_default(&o);
    o.epochs = 300;
    j->rc = sslrl_mlp_create(3, sizes, n, j->seed, &m);
    if (j->rc == SSLRL_OK)
        j->rc = sslrl_mlp_train(m, X, t, n, &o, NULL);
    if (j->rc == SSLRL_OK)
        j->rc = sslrl_mlp_forward_batch(m, X, n, j->y);
    if (j->rc == SSLRL_OK)
        memcpy(j->params, sslrl_mlp_params(m), sizeof j->params);
    sslrl_mlp_destroy(m);
    return NULL;
}

/* Nets in several threads at once give what they give alone. */
static void test_threads(void **state)
{
    (void)state;
    job ref[2] = {{.seed = 1}, {.seed = 2}}, par[4];
    run_job(&ref[0]);
    run_job(&ref[1]);
    pthread_t th[4];
    for (int i = 0; i < 4; i++) {
        memset(&par[i], 0, sizeof par[i]);
        par[i].seed = (uint64_t)(1 + i % 2);
        assert_int_equal(pthread_create(&th[i], NULL, run_job, &par[i]), 0);
    }
    for (int i = 0; i < 4; i++)
        assert_int_equal(pthread_join(th[i], NULL), 0);
    for (int i = 0; i < 4; i++) {
        assert_int_equal(par[i].rc, SSLRL_OK);
        assert_memory_equal(par[i].params, ref[i % 2].params, sizeof par[i].params);
        assert_memory_equal(par[i].y, ref[i % 2].y, sizeof par[i].y);
    }
    assert_memory_not_equal(ref[0].params, ref[1].params, sizeof ref[0].params);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_create_invalid),
        cmocka_unit_test(test_accessors),
        cmocka_unit_test(test_init),
        cmocka_unit_test(test_normalisation_invalid),
        cmocka_unit_test(test_forward_by_hand),
        cmocka_unit_test(test_batch_equals_single),
        cmocka_unit_test(test_simd_equals_eigen),
        cmocka_unit_test(test_forward_nan_propagates),
        cmocka_unit_test(test_forward_invalid),
        cmocka_unit_test(test_caller_alignment),
        cmocka_unit_test(test_gradient_3_8_6_1),
        cmocka_unit_test(test_gradient_7_16_1),
        cmocka_unit_test(test_gradient_invalid),
        cmocka_unit_test(test_train_reduces_loss),
        cmocka_unit_test(test_train_deterministic),
        cmocka_unit_test(test_train_l2_on_weights_only),
        cmocka_unit_test(test_train_invalid),
        cmocka_unit_test(test_clone),
        cmocka_unit_test(test_copy_params),
        cmocka_unit_test(test_threads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
