/* The calibration figures of sslrl-eval (tools/calib.c): realised
 * cost-to-go, bias, expected calibration error and rank correlation. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "../tools/calib.h"

/* A goal after 3 decisions costs 0.02, 0.01, 0 from its decisions on; a
 * failure after 2 with gamma 0.5 costs 0.01 + 0.5 and 1. */
static void test_realised_cost_to_go(void **state)
{
    (void)state;
    calib c;
    calib_init(&c, 1.0);
    double v[3] = {0.5, 0.4, 0.3};
    assert_int_equal(calib_add_episode(&c, 7, v, 3, SSLRL_OUTCOME_GOAL), 0);
    assert_int_equal(c.n, 3);
    assert_true(fabs(c.real[0] - 0.02) < 1e-12 && fabs(c.real[1] - 0.01) < 1e-12 && c.real[2] == 0.0);
    assert_int_equal(c.episode[2], 7);
    assert_int_equal(c.step[2], 2);
    calib_free(&c);
    calib_init(&c, 0.5);
    assert_int_equal(calib_add_episode(&c, 0, v, 2, SSLRL_OUTCOME_KEEPER), 0);
    assert_true(fabs(c.real[0] - 0.51) < 1e-12 && c.real[1] == 1.0);
    assert_int_equal(calib_add_episode(&c, 1, v, 0, SSLRL_OUTCOME_GOAL), 0); /* nothing to add */
    assert_int_equal(c.n, 2);
    calib_free(&c);
}

/* Values equal to what happens: no bias, no calibration error, perfect
 * ranks. Values off by a constant: that bias and that error, ranks intact.
 * Values in reverse order: Spearman -1. */
static void test_summary_of_known_values(void **state)
{
    (void)state;
    calib c;
    calib_summary s;
    calib_init(&c, 1.0);
    assert_int_equal(calib_summarise(&c, &s), -1); /* nothing yet */
    for (int len = 1; len <= 40; len++) {
        double v[40];
        sslrl_outcome o = len % 3 ? SSLRL_OUTCOME_GOAL : SSLRL_OUTCOME_WIDE;
        for (int t = 0; t < len; t++)
            v[t] = 0.01 * (len - 1 - t) + (o == SSLRL_OUTCOME_GOAL ? 0.0 : 1.0) + 0.05;
        assert_int_equal(calib_add_episode(&c, len, v, len, o), 0);
    }
    assert_int_equal(calib_summarise(&c, &s), 0);
    assert_int_equal(s.n, 40 * 41 / 2);
    assert_int_equal(s.n_start, 40);
    assert_true(fabs(s.bias - 0.05) < 1e-9);
    assert_true(fabs(s.ece - 0.05) < 1e-9);
    assert_true(fabs(s.start_bias - 0.05) < 1e-9);
    assert_true(s.spearman > 0.999);
    assert_true(s.start_spearman > 0.999);
    assert_true(fabs(s.start_sd_pred - s.start_sd_real) < 1e-9 && s.start_sd_real > 0.1);
    long total = 0;
    for (int b = 0; b < CALIB_BINS; b++) {
        total += s.bin_n[b];
        assert_true(b == 0 || s.bin_pred[b] >= s.bin_pred[b - 1]);
    }
    assert_int_equal(total, s.n);
    for (size_t i = 0; i < c.n; i++)
        c.pred[i] = -c.real[i];
    assert_int_equal(calib_summarise(&c, &s), 0);
    assert_true(s.spearman < -0.999);
    calib_free(&c);
}

/* A flat value (every prediction the same) has rank correlation 0, and
 * its ECE is the gap between it and the mean outcome in every bin. */
static void test_flat_values(void **state)
{
    (void)state;
    calib c;
    calib_summary s;
    calib_init(&c, 1.0);
    double v[1] = {0.3};
    for (int i = 0; i < 50; i++)
        assert_int_equal(calib_add_episode(&c, i, v, 1, i % 2 ? SSLRL_OUTCOME_GOAL : SSLRL_OUTCOME_OUT), 0);
    assert_int_equal(calib_summarise(&c, &s), 0);
    assert_true(fabs(s.bias - (0.3 - 0.5)) < 1e-12);
    assert_true(s.spearman == 0.0);
    assert_true(s.start_sd_pred < 1e-12 && s.start_sd_real > 0.4);
    assert_true(s.ece >= 0.2 - 1e-12); /* at least |bias| */
    calib_free(&c);
}

static void test_csv(void **state)
{
    (void)state;
    calib c;
    calib_init(&c, 1.0);
    double v[2] = {0.25, 0.125};
    assert_int_equal(calib_add_episode(&c, 3, v, 2, SSLRL_OUTCOME_GOAL), 0);
    char buf[256] = {0};
    FILE *f = fmemopen(buf, sizeof buf - 1, "w");
    assert_non_null(f);
    assert_int_equal(calib_write_csv(&c, f), 0);
    fclose(f);
    assert_string_equal(buf, "episode,step,predicted,realised\n3,0,0.250000,0.010000\n3,1,0.125000,0.000000\n");
    calib_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_realised_cost_to_go),
        cmocka_unit_test(test_summary_of_known_values),
        cmocka_unit_test(test_flat_values),
        cmocka_unit_test(test_csv),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
