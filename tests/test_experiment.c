/* The six experiments: action sets, state variables, targets, starts, costs. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <string.h>
#include <unistd.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"

static sslrl_world_params P;

static int setup(void **st)
{
    (void)st;
    sslrl_world_params_default(&P, SSLRL_FIELD_PAPER);
    return 0;
}

static int in_set(const double *set, int n, double x)
{
    for (int i = 0; i < n; i++)
        if (fabs(set[i] - x) < 1e-12)
            return 1;
    return 0;
}

static void test_action_counts_and_values(void **st)
{
    (void)st;
    const int counts[7] = {0, 657, 981, 1953, 1953, 1953, 1953};
    const double om12[9] = {-2 * M_PI, -M_PI, -M_PI / 2, -M_PI / 4, 0, M_PI / 4, M_PI / 2, M_PI, 2 * M_PI};
    const double om36[9] = {-M_PI, -M_PI / 2, -M_PI / 4, -M_PI / 8, 0, M_PI / 8, M_PI / 4, M_PI / 2, M_PI};
    for (int id = 1; id <= 6; id++) {
        sslrl_experiment e;
        assert_int_equal(sslrl_experiment_get(id, &e), SSLRL_OK);
        assert_int_equal(e.n_actions, counts[id]);
        assert_int_equal(e.n_vars, (id == 2 || id == 5 || id == 6) ? 7 : 3);
        assert_int_equal(e.n_features, e.n_vars + 2);
        const double *om = id <= 2 ? om12 : om36;
        const double sp[3] = {0.5, 1.0, 2.0};
        int ns = id == 1 ? 2 : 3, nd = id <= 2 ? 36 : 72;
        int kicks = 0, seen_omega[9] = {0};
        static int seen[72][3][9];
        memset(seen, 0, sizeof seen);
        for (int a = 0; a < e.n_actions; a++) {
            sslrl_command c;
            assert_int_equal(sslrl_experiment_action(&e, a, &c), SSLRL_OK);
            assert_true(in_set(om, 9, c.omega));
            int oi = 0;
            while (fabs(om[oi] - c.omega) > 1e-12)
                oi++;
            if (c.kick) {
                kicks++;
                assert_true(c.v == 0 && c.theta == 0);
                assert_true(sslrl_experiment_is_kick(&e, a));
                seen_omega[oi]++;
                continue;
            }
            assert_false(sslrl_experiment_is_kick(&e, a));
            assert_true(in_set(sp, ns, c.v));
            double k = c.theta / (2 * M_PI) * nd;
            int di = (int)lround(k);
            assert_true(fabs(k - di) < 1e-9 && di >= 0 && di < nd);
            int si = c.v == 0.5 ? 0 : c.v == 1.0 ? 1 : 2;
            seen[di][si][oi]++;
        }
        assert_int_equal(kicks, 9);
        for (int i = 0; i < 9; i++)
            assert_int_equal(seen_omega[i], 1);
        for (int d = 0; d < nd; d++)
            for (int s = 0; s < ns; s++)
                for (int o = 0; o < 9; o++)
                    assert_int_equal(seen[d][s][o], 1); /* every combination once */
    }
    sslrl_experiment e;
    assert_int_equal(sslrl_experiment_get(0, &e), SSLRL_EINVAL);
    assert_int_equal(sslrl_experiment_get(7, &e), SSLRL_EINVAL);
    sslrl_experiment_get(1, &e);
    sslrl_command c;
    assert_int_equal(sslrl_experiment_action(&e, -1, &c), SSLRL_EINVAL);
    assert_int_equal(sslrl_experiment_action(&e, 657, &c), SSLRL_EINVAL);
}

static sslrl_state st0(void)
{
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.touch_time = -1;
    return s;
}

static void test_features_hand_computed(void **st)
{
    (void)st;
    sslrl_experiment e;
    sslrl_experiment_get(1, &e);
    double x[7];
    double gx = P.field.length / 2;
    /* Robot behind the ball on the ball-goal line, facing the goal. */
    sslrl_state s = st0();
    s.ball[0] = 1.0;
    s.robot[0] = 0.0;
    sslrl_experiment_state_vars(&e, &P, &s, x);
    assert_true(fabs(x[0] - 1.0) < 1e-12 && fabs(x[1]) < 1e-12 && fabs(x[2]) < 1e-12);
    /* Robot 1 m to the right of the ball, facing it (heading +90 deg). */
    s.robot[0] = 1.0;
    s.robot[1] = -1.0;
    s.robot[2] = M_PI / 2;
    sslrl_experiment_state_vars(&e, &P, &s, x);
    assert_true(fabs(x[0] - 1.0) < 1e-12);
    assert_true(fabs(x[1] - M_PI / 2) < 1e-12);
    assert_true(fabs(x[2] - M_PI / 2) < 1e-12);
    /* Wrapping: target direction -45 deg, heading 170 deg: alpha = 215 deg -> -145 deg. */
    s.ball[0] = gx - 1.0;
    s.ball[1] = 1.0;
    s.robot[0] = s.ball[0] - 0.5;
    s.robot[1] = s.ball[1];
    s.robot[2] = 170 * M_PI / 180;
    sslrl_experiment_state_vars(&e, &P, &s, x);
    assert_true(fabs(x[0] - 0.5) < 1e-12);
    assert_true(fabs(x[1] - (-145 * M_PI / 180)) < 1e-12);
    assert_true(fabs(x[2] - (45 * M_PI / 180)) < 1e-12);
    /* Robot between ball and goal: beta = -pi (wrapped into [-pi, pi)). */
    s = st0();
    s.ball[0] = 0.0;
    s.robot[0] = 0.5;
    sslrl_experiment_state_vars(&e, &P, &s, x);
    assert_true(fabs(x[2] + M_PI) < 1e-12);
    /* Moving ball: velocities in the ball-target frame. */
    sslrl_experiment_get(2, &e);
    s = st0();
    s.ball[0] = gx;
    s.ball[1] = -1.0; /* target straight up the y axis from here */
    s.ball[2] = 1.0;
    s.robot[0] = gx - 0.5;
    s.robot[1] = -1.0;
    s.robot_vel[1] = 2.0;
    s.ball[0] = gx - 1e-9;
    sslrl_experiment_state_vars(&e, &P, &s, x);
    assert_true(fabs(x[3]) < 1e-6 && fabs(x[4] + 1.0) < 1e-6);
    assert_true(fabs(x[5] - 2.0) < 1e-6 && fabs(x[6]) < 1e-6);
    /* The net's inputs: the robot's place in the ball-target frame, the
     * heading error as cosine and sine, D, then the velocities. */
    double in[9];
    sslrl_experiment_features(&e, &P, &s, in);
    assert_true(fabs(in[0]) < 1e-6 && fabs(in[1] - 0.5) < 1e-6); /* 0.5 m left of the aim line */
    assert_true(fabs(in[2] - cos(x[1])) < 1e-15 && fabs(in[3] - sin(x[1])) < 1e-15);
    assert_true(in[4] == x[0]);
    assert_true(in[5] == x[3] && in[6] == x[4] && in[7] == x[5] && in[8] == x[6]);
}

/* A lead speed: the moving ball's inputs are those of the same state with
 * the ball where the robot, at that speed, meets it on its rolling path
 * (five fixed-point steps from time 0, replayed here); a ball at rest and a
 * lead of 0 change nothing; a slow lead puts the ball at its rest point;
 * the setter refuses what a file must not carry. */
static void test_features_lead(void **st)
{
    (void)st;
    sslrl_experiment e, plain;
    sslrl_experiment_get(2, &e);
    plain = e;
    sslrl_state s = st0();
    s.ball[0] = 1.0;
    s.ball[1] = 0.5;
    s.ball[2] = 0.6;
    s.ball[3] = -0.8; /* 1 m/s */
    s.robot[0] = -0.5;
    s.robot[2] = 0.3;
    const double front = sslrl_world_front_distance(&P), a = P.ball_decel;
    for (int k = 0; k < 3; k++) {
        const double u = k == 0 ? 1.0 : k == 1 ? 2.5 : SSLRL_LEAD_SPEED_MIN;
        assert_int_equal(sslrl_experiment_set_lead(&e, u), SSLRL_OK);
        double d = 0;
        for (int i = 0; i < 5; i++) {
            double dx = s.ball[0] + 0.6 * d - s.robot[0], dy = s.ball[1] - 0.8 * d - s.robot[1];
            double t = (sqrt(dx * dx + dy * dy) - front) / u;
            if (t > 1.0 / a)
                t = 1.0 / a;
            d = t - 0.5 * a * t * t;
        }
        if (k == 2) /* far slower than the ball: it has stopped when the robot gets there */
            assert_true(fabs(d - 1.0 / (2 * a)) < 1e-12);
        sslrl_state moved = s;
        moved.ball[0] += 0.6 * d;
        moved.ball[1] -= 0.8 * d;
        double led[9], want[9];
        sslrl_experiment_features(&e, &P, &s, led);
        sslrl_experiment_features(&plain, &P, &moved, want);
        for (int i = 0; i < 9; i++)
            assert_true(fabs(led[i] - want[i]) < 1e-12);
        sslrl_experiment_features(&plain, &P, &s, want);
        assert_true(fabs(led[4] - want[4]) > 0.05); /* D changed */
    }
    double at_rest[9], want[9];
    s.ball[2] = s.ball[3] = 0;
    sslrl_experiment_features(&e, &P, &s, at_rest);
    sslrl_experiment_features(&plain, &P, &s, want);
    assert_memory_equal(at_rest, want, sizeof want);
    /* the setter: 0 or [min, max] m/s, moving-ball experiments only */
    assert_int_equal(sslrl_experiment_set_lead(&e, 0), SSLRL_OK);
    assert_true(e.lead_speed == 0);
    const double bad[] = {-1, 0.01, SSLRL_LEAD_SPEED_MAX * 1.01, NAN, INFINITY};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(sslrl_experiment_set_lead(&e, bad[i]), SSLRL_EINVAL);
        assert_true(e.lead_speed == 0);
    }
    assert_int_equal(sslrl_experiment_set_lead(NULL, 1), SSLRL_EINVAL);
    sslrl_experiment still;
    sslrl_experiment_get(3, &still);
    assert_int_equal(sslrl_experiment_set_lead(&still, 1), SSLRL_EINVAL);
    assert_int_equal(sslrl_experiment_set_lead(&still, 0), SSLRL_OK);
}

static void test_target_rule(void **st)
{
    (void)st;
    sslrl_experiment e;
    double t[2], gx = P.field.length / 2, gw = P.field.goal_width / 2;
    sslrl_state s = st0();
    s.ball[0] = 1.0;
    sslrl_experiment_get(1, &e);
    sslrl_experiment_target(&e, &P, &s, t);
    assert_true(t[0] == gx && t[1] == 0);
    /* Keeper near the left post: aim into the right (negative y) gap. */
    sslrl_experiment_get(3, &e);
    s.keeper_mode = SSLRL_KEEPER_CONFINED;
    s.keeper[0] = gx;
    s.keeper[1] = 0.2;
    sslrl_experiment_target(&e, &P, &s, t);
    assert_true(t[0] == gx && t[1] < 0 && t[1] > -gw);
    /* Keeper near the right post: the left gap. */
    s.keeper[1] = -0.2;
    sslrl_experiment_target(&e, &P, &s, t);
    assert_true(t[1] > 0 && t[1] < gw);
    /* The aim line from the ball misses the keeper's disc. */
    double ang = atan2(t[1] - s.ball[1], t[0] - s.ball[0]);
    double kang = atan2(s.keeper[1] - s.ball[1], s.keeper[0] - s.ball[0]);
    double kd = hypot(s.keeper[0] - s.ball[0], s.keeper[1] - s.ball[1]);
    assert_true(kd * sin(fabs(ang - kang)) > P.robot_radius + P.ball_radius);
    /* A keeper right in front of the ball covers everything: the centre. */
    s.keeper[0] = s.ball[0] + 0.12;
    s.keeper[1] = 0;
    sslrl_experiment_target(&e, &P, &s, t);
    assert_true(t[0] == gx && t[1] == 0);
}

static void test_starts(void **st)
{
    (void)st;
    const sslrl_field *f = &P.field;
    for (int id = 1; id <= 6; id++) {
        sslrl_experiment e;
        sslrl_experiment_get(id, &e);
        double min_sp = 9, max_sp = 0, sum_x = 0;
        for (uint64_t seed = 0; seed < 500; seed++) {
            sslrl_state s, s2;
            assert_int_equal(sslrl_experiment_start(&e, &P, seed, &s), SSLRL_OK);
            assert_int_equal(sslrl_experiment_start(&e, &P, seed, &s2), SSLRL_OK);
            assert_memory_equal(&s, &s2, sizeof s);
            assert_true(s.ball[0] >= 0 && s.ball[0] <= f->length / 2 - 0.1);
            assert_true(fabs(s.ball[1]) <= f->width / 2 - 0.1);
            assert_false(sslrl_field_in_defense(f, s.ball[0], s.ball[1]));
            double d = hypot(s.ball[0] - s.robot[0], s.ball[1] - s.robot[1]);
            assert_true(d >= 0.3 - 1e-12 && d <= 2.0 + 1e-12);
            assert_true(fabs(s.robot[0]) <= f->length / 2 && fabs(s.robot[1]) <= f->width / 2);
            assert_false(sslrl_field_in_defense(f, s.robot[0], s.robot[1]));
            assert_true(s.robot[2] >= -M_PI && s.robot[2] < M_PI);
            double sp = hypot(s.ball[2], s.ball[3]);
            if (e.moving_ball) {
                assert_true(sp >= 0.5 - 1e-12 && sp <= 1.5 + 1e-12);
            } else {
                assert_true(sp == 0);
            }
            if (sp < min_sp) min_sp = sp;
            if (sp > max_sp) max_sp = sp;
            sum_x += s.ball[0];
            assert_int_equal(s.keeper_mode, e.keeper_mode);
            if (e.keeper_mode == SSLRL_KEEPER_CONFINED)
                assert_true(s.keeper[0] == f->length / 2 && fabs(s.keeper[1]) <= f->goal_width / 2);
            assert_int_equal(s.outcome, SSLRL_OUTCOME_NONE);
            assert_true(s.touch_time == -1 && s.time == 0 && s.kicked == 0);
        }
        if (e.moving_ball)
            assert_true(min_sp < 0.6 && max_sp > 1.4);
        /* Uniform over [0, 2.925] less the defense area: mean near 1.4. */
        assert_true(sum_x / 500 > 1.2 && sum_x / 500 < 1.6);
    }
    sslrl_experiment e;
    sslrl_experiment_get(1, &e);
    sslrl_state a, b;
    sslrl_experiment_start(&e, &P, 1, &a);
    sslrl_experiment_start(&e, &P, 2, &b);
    assert_true(memcmp(&a, &b, sizeof a) != 0);
    assert_int_equal(sslrl_experiment_start(NULL, &P, 1, &a), SSLRL_EINVAL);
}

/* Fields that leave no room for an episode are refused at once (before
 * the fix, the start's rejection sampling looped for ever on them); the
 * smallest field with the largest defense area the bounds allow still
 * gives starts. */
static void test_degenerate_fields(void **st)
{
    (void)st;
    sslrl_experiment e;
    sslrl_experiment_get(3, &e);
    sslrl_state s, before;
    memset(&s, 0x5A, sizeof s);
    before = s;
    alarm(20);
    sslrl_world_params p = P;
    p.field.defense_radius = 4.0; /* covers the attacking half */
    assert_int_equal(sslrl_experiment_start(&e, &p, 1, &s), SSLRL_EINVAL);
    p = P;
    p.field.length = 0.3; /* a tiny field */
    p.field.width = 0.3;
    assert_int_equal(sslrl_experiment_start(&e, &p, 1, &s), SSLRL_EINVAL);
    sslrl_world_params_default(&p, SSLRL_FIELD_DIV_B);
    p.field.defense_depth = 4.4; /* a rectangle to the halfway line */
    assert_int_equal(sslrl_experiment_start(&e, &p, 1, &s), SSLRL_EINVAL);
    assert_memory_equal(&s, &before, sizeof s);
    /* the tightest field that passes */
    sslrl_world_params_default(&p, SSLRL_FIELD_DIV_B);
    p.field.length = 2.0;
    p.field.width = 1.5;
    p.field.goal_width = 0.5;
    p.field.defense_depth = 0.5;
    p.field.defense_width = 1.4;
    assert_int_equal(sslrl_world_params_check(&p), SSLRL_OK);
    for (uint64_t seed = 0; seed < 200; seed++) {
        assert_int_equal(sslrl_experiment_start(&e, &p, seed, &s), SSLRL_OK);
        assert_false(sslrl_field_in_defense(&p.field, s.ball[0], s.ball[1]));
        assert_false(sslrl_field_in_defense(&p.field, s.robot[0], s.robot[1]));
    }
    alarm(0);
    assert_string_equal(sslrl_strerror(SSLRL_ENOSTART),
                        "no room on the field to place an episode's start");
}

static void test_costs(void **st)
{
    (void)st;
    assert_true(sslrl_experiment_cost(SSLRL_OUTCOME_GOAL) == 0.0);
    assert_true(sslrl_experiment_cost(SSLRL_OUTCOME_NONE) == 0.01);
    for (int o = SSLRL_OUTCOME_WIDE; o < SSLRL_OUTCOME_COUNT; o++) {
        assert_true(sslrl_experiment_cost((sslrl_outcome)o) == 1.0);
        assert_true(sslrl_outcome_is_failure((sslrl_outcome)o));
    }
    assert_false(sslrl_outcome_is_failure(SSLRL_OUTCOME_GOAL));
    assert_false(sslrl_outcome_is_failure(SSLRL_OUTCOME_NONE));
    assert_string_equal(sslrl_outcome_name(SSLRL_OUTCOME_DEFENSE), "defense");
    assert_string_equal(sslrl_outcome_name((sslrl_outcome)42), "unknown");
}

static void test_kick_step_is_terminal(void **st)
{
    (void)st;
    sslrl_experiment e;
    sslrl_experiment_get(4, &e);
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&P, &w), SSLRL_OK);
    for (uint64_t seed = 0; seed < 20; seed++) {
        sslrl_state s;
        sslrl_experiment_start(&e, &P, seed, &s);
        double h = (double)seed * 0.3;
        double d = P.robot_radius + P.ball_radius + 0.003;
        s.robot[0] = s.ball[0] - d * cos(h);
        s.robot[1] = s.ball[1] - d * sin(h);
        s.robot[2] = h;
        sslrl_world_set_state(w, &s);
        assert_int_equal(sslrl_experiment_step(&e, w, e.n_actions - 1), SSLRL_OK);
        sslrl_world_get_state(w, &s);
        assert_int_not_equal(s.outcome, SSLRL_OUTCOME_NONE);
        assert_int_equal(s.kicked, 1);
    }
    assert_int_equal(sslrl_experiment_step(&e, w, e.n_actions), SSLRL_EINVAL);
    sslrl_world_destroy(w);
}

static void test_scripted_baseline_scores(void **st)
{
    (void)st;
    /* The hand-written baseline scores in most stationary, keeper-less
     * episodes: a check that goals are reachable in this world at all. */
    sslrl_experiment e;
    sslrl_experiment_get(1, &e);
    sslrl_world *w = NULL;
    sslrl_world_create(&P, &w);
    int goals = 0;
    for (uint64_t seed = 0; seed < 50; seed++) {
        sslrl_state s;
        sslrl_experiment_start(&e, &P, SSLRL_TEST_SEED_BASE + seed, &s);
        sslrl_world_set_state(w, &s);
        while (!s.outcome) {
            sslrl_experiment_step(&e, w, sslrl_experiment_scripted_action(&e, &P, &s));
            sslrl_world_get_state(w, &s);
        }
        goals += s.outcome == SSLRL_OUTCOME_GOAL;
    }
    assert_true(goals >= 30);
    sslrl_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_action_counts_and_values),
        cmocka_unit_test(test_features_hand_computed),
        cmocka_unit_test(test_features_lead),
        cmocka_unit_test(test_target_rule),
        cmocka_unit_test(test_starts),
        cmocka_unit_test(test_degenerate_fields),
        cmocka_unit_test(test_costs),
        cmocka_unit_test(test_kick_step_is_terminal),
        cmocka_unit_test(test_scripted_baseline_scores),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
