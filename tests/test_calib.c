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

#include "sslrl/error.h"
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
    assert_true(s.bias_se < 1e-9); /* the same bias in every episode */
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
    /* each episode 0.5 off the bias: sqrt(50 / 49 x 50 x 0.25) / 50 */
    assert_true(fabs(s.bias_se - sqrt(50.0 / 49.0 * 12.5) / 50.0) < 1e-12);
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
    assert_int_equal(calib_write_csv(&c, NULL, f), 0);
    fclose(f);
    assert_string_equal(buf, "episode,step,predicted,realised\n3,0,0.250000,0.010000\n3,1,0.125000,0.000000\n");
    /* with the calibrated costs of the same decisions, a fifth column */
    calib k;
    calib_init(&k, 1.0);
    double w[2] = {0.5, 0.0625};
    assert_int_equal(calib_add_episode(&k, 3, w, 2, SSLRL_OUTCOME_GOAL), 0);
    memset(buf, 0, sizeof buf);
    f = fmemopen(buf, sizeof buf - 1, "w");
    assert_non_null(f);
    assert_int_equal(calib_write_csv(&c, &k, f), 0);
    fclose(f);
    assert_string_equal(buf, "episode,step,predicted,realised,calibrated\n"
                             "3,0,0.250000,0.010000,0.500000\n3,1,0.125000,0.000000,0.062500\n");
    /* of other decisions: refused */
    assert_int_equal(calib_add_episode(&k, 4, w, 1, SSLRL_OUTCOME_GOAL), 0);
    f = fmemopen(buf, sizeof buf - 1, "w");
    assert_int_equal(calib_write_csv(&c, &k, f), -1);
    fclose(f);
    calib_free(&k);
    calib_free(&c);
}

/* The fit: the starts their own group at time 0, the rest in equal runs
 * by step; within each, knots at bin means whose cost never falls
 * (a violation pooled), their goal rates and steps left those of their
 * decisions; the map passes the library's check and reads back the
 * realised cost of a bin at its mean value. */
static void test_fit(void **state)
{
    (void)state;
    calib c;
    calib_init(&c, 1.0);
    sslrl_value_calibration m;
    assert_int_equal(calib_fit(&c, 2, 4, 0.05, 1, 0, &m), -1); /* nothing yet */
    /* 200 episodes of 10 decisions, one value each: 0.2 always scores,
     * 0.6 scores in one episode of four, 0.7 (one episode in ten) always
     * scores: a violation of the order, to be pooled with 0.6 */
    for (int e = 0; e < 200; e++) {
        double v = e % 10 == 9 ? 0.7 : e % 2 ? 0.6 : 0.2;
        sslrl_outcome o = v != 0.6 || e % 8 == 1 ? SSLRL_OUTCOME_GOAL : SSLRL_OUTCOME_OUT;
        double vs[10];
        for (int t = 0; t < 10; t++)
            vs[t] = v;
        assert_int_equal(calib_add_episode(&c, e, vs, 10, o), 0);
    }
    assert_int_equal(calib_fit(&c, 3, 8, 0.05, 200, 975000000ull, &m), 0);
    char why[128];
    assert_int_equal(sslrl_value_calibration_check(&m, why, sizeof why), SSLRL_OK);
    assert_int_equal(m.episodes, 200);
    assert_true(m.first_seed == 975000000ull);
    /* three groups: from 0 (the starts), from step 1, from step 6, each
     * from half a step before its first step */
    assert_true(m.time[0] == 0);
    int groups = 1;
    for (int k = 1; k < m.n; k++)
        groups += m.time[k] != m.time[k - 1];
    assert_int_equal(groups, 3);
    assert_true(m.n <= 3 * 8);
    for (int k = 0; k < m.n; k++) {
        if (k > 0 && m.time[k] == m.time[k - 1])
            assert_true(m.cost[k] >= m.cost[k - 1]);
        /* two knots a group: up to 0.2, and 0.6 pooled with 0.7 (up to 0.7) */
        assert_true(m.value[k] == 0.2 || m.value[k] == 0.7);
    }
    /* at the starts: value 0.2 always scores in 10 decisions */
    sslrl_value_estimate at = sslrl_value_calibration_apply(&m, 0.2, 0);
    assert_true(fabs(at.goal - 1) < 1e-9 && fabs(at.cost - 0.09) < 1e-9 && fabs(at.steps - 10) < 1e-6);
    assert_int_equal(m.n, 6);
    assert_true(fabs(m.time[2] - 0.5 * 0.05) < 1e-12);
    assert_true(fabs(m.time[4] - 5.5 * 0.05) < 1e-12);
    /* the pool of 0.6 (80 episodes) and 0.7 (20, all goals) */
    int goals6 = 0;
    for (int e = 0; e < 200; e++)
        goals6 += e % 10 != 9 && e % 2 && e % 8 == 1;
    const double pooled = (goals6 + 20.0) / 100.0;
    sslrl_value_estimate hi = sslrl_value_calibration_apply(&m, 0.9, 0);
    assert_true(fabs(hi.goal - pooled) < 1e-12);
    assert_true(fabs(hi.cost - (0.09 + (1 - pooled))) < 1e-12);
    /* later, 3 decisions before the end (step 7): fewer steps left */
    sslrl_value_estimate late = sslrl_value_calibration_apply(&m, 0.2, 7 * 0.05);
    assert_true(late.steps < 5 && late.steps >= 1);
    /* a state's time is a sum of substeps: step 1 may come a rounding
     * short of 0.05 s, and must still read step 1's group, not the starts' */
    const double t1 = nextafter(0.05, 0);
    sslrl_value_estimate one = sslrl_value_calibration_apply(&m, 0.2, t1);
    assert_true(fabs(one.steps - 7) < 1e-9); /* steps 1-5: 9 .. 5 left */
    /* on the episodes it was fitted on, the map gives every decision its
     * bin's means, also where the cost jumps inside a bin (the last of
     * four: 10 failures after 15 goals), so the mean prediction is the
     * mean realised cost (an interpolation between the bins' mean values
     * would predict less there) */
    calib j;
    calib_init(&j, 1.0);
    for (int e = 0; e < 100; e++) {
        double vs[1] = {0.3 + 0.001 * e};
        assert_int_equal(calib_add_episode(&j, e, vs, 1, e < 90 ? SSLRL_OUTCOME_GOAL : SSLRL_OUTCOME_OUT), 0);
    }
    sslrl_value_calibration s;
    assert_int_equal(calib_fit(&j, 1, 4, 0.05, 100, 0, &s), 0);
    assert_int_equal(s.n, 4); /* three bins of goals, then the mixed one */
    double pred = 0, real = 0;
    for (size_t i = 0; i < j.n; i++) {
        pred += sslrl_value_calibration_apply(&s, j.pred[i], 0).cost;
        real += j.real[i];
    }
    assert_true(fabs(pred - real) < 1e-12);
    calib_free(&j);
    /* a bin's knot is its largest value itself (no mean that could drift
     * past it) */
    calib_free(&c);
    calib_init(&c, 1.0);
    for (int e = 0; e < 1000; e++) {
        double vs[1] = {e < 500 ? 0.03 : 0.3};
        assert_int_equal(calib_add_episode(&c, e, vs, 1, e % 3 ? SSLRL_OUTCOME_GOAL : SSLRL_OUTCOME_OUT), 0);
    }
    assert_int_equal(calib_fit(&c, 1, 4, 0.05, 1000, 0, &m), 0);
    assert_int_equal(sslrl_value_calibration_check(&m, why, sizeof why), SSLRL_OK);
    for (int k = 0; k < m.n; k++)
        assert_true(m.value[k] == 0.03 || m.value[k] == 0.3);
    /* too many knots for a file */
    assert_int_equal(calib_fit(&c, 8, 9, 0.05, 200, 0, &m), -1);
    calib_free(&c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_realised_cost_to_go),
        cmocka_unit_test(test_summary_of_known_values),
        cmocka_unit_test(test_flat_values),
        cmocka_unit_test(test_csv),
        cmocka_unit_test(test_fit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
