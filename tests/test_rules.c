/* The library calls a DMM, the server and the tools share instead of
 * copying: a weights file as a ready skill (sslrl_skill_load), the field and
 * terminal rules of a state from outside (sslrl_state_check), the state
 * seen from the other goal (sslrl_state_mirror), the kick speed. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "support_weights.h"
#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "sslrl/world.h"

static sslrl_world_params P;

static int setup(void **st)
{
    (void)st;
    sslrl_world_params_default(&P, SSLRL_FIELD_PAPER);
    return 0;
}

/* A live state of experiment 3: ball and robot in the attacking half. */
static sslrl_state live(void)
{
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.ball[0] = 1.0;
    s.ball[1] = 0.2;
    s.robot[0] = 0.6;
    s.robot[1] = -0.1;
    s.robot[2] = 0.3;
    s.keeper[0] = P.field.length / 2;
    s.keeper_home[0] = P.field.length / 2;
    s.keeper_mode = SSLRL_KEEPER_CONFINED;
    s.time = 1.0;
    s.touch_time = -1;
    return s;
}

static sslrl_outcome check(const sslrl_state *s)
{
    sslrl_outcome o = (sslrl_outcome)-1;
    assert_int_equal(sslrl_state_check(&P, s, &o), SSLRL_OK);
    return o;
}

static void test_state_check_rules(void **st)
{
    (void)st;
    const double L = P.field.length / 2, W = P.field.width / 2;
    sslrl_state s = live();
    assert_int_equal(check(&s), SSLRL_OUTCOME_NONE);

    /* On the lines is inside; just past them is out. */
    s.ball[0] = L;
    assert_int_equal(check(&s), SSLRL_OUTCOME_NONE);
    s.ball[0] = nextafter(L, 10);
    s.ball[1] = 0;
    assert_int_equal(check(&s), SSLRL_OUTCOME_GOAL);
    s.ball[1] = P.field.goal_width / 2 + 0.01;
    assert_int_equal(check(&s), SSLRL_OUTCOME_WIDE);
    s = live();
    s.ball[0] = -L - 0.01;
    assert_int_equal(check(&s), SSLRL_OUTCOME_OUT);
    s = live();
    s.ball[1] = W + 0.01;
    assert_int_equal(check(&s), SSLRL_OUTCOME_OUT);
    s = live();
    s.kicked = 1;
    assert_int_equal(check(&s), SSLRL_OUTCOME_SHORT); /* kicked and at rest */
    s.ball[2] = 0.1;
    assert_int_equal(check(&s), SSLRL_OUTCOME_NONE);

    s = live();
    s.robot[1] = -W - 0.01;
    assert_int_equal(check(&s), SSLRL_OUTCOME_ROBOT_OUT);
    s = live();
    s.robot[0] = L - 0.1;
    s.robot[1] = 0;
    assert_int_equal(check(&s), SSLRL_OUTCOME_DEFENSE);
    s = live();
    s.time = P.episode_limit;
    assert_int_equal(check(&s), SSLRL_OUTCOME_TIMEOUT);

    /* The ball's rules come first. */
    s.ball[0] = -L - 0.01;
    assert_int_equal(check(&s), SSLRL_OUTCOME_OUT);
}

static void test_state_check_refuses_impossible_states(void **st)
{
    (void)st;
    sslrl_outcome o = SSLRL_OUTCOME_GOAL;
    sslrl_state s = live();
    assert_int_equal(sslrl_state_check(NULL, &s, &o), SSLRL_EINVAL);
    assert_int_equal(sslrl_state_check(&P, NULL, &o), SSLRL_EINVAL);
    assert_int_equal(sslrl_state_check(&P, &s, NULL), SSLRL_EINVAL);
    s.robot_vel[1] = NAN;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_EINVAL);
    s = live();
    s.keeper_mode = 7;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_EINVAL);
    s = live();
    s.time = -0.1;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_EINVAL);
    s = live();
    s.touch_time = s.time + 0.1;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_EINVAL);
    /* A keeper may stand behind its goal line, not beyond the walls. */
    s = live();
    s.keeper[0] = P.field.length / 2 + P.field.boundary;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_OK);
    s.keeper[0] += 0.01;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_EINVAL);
    s = live();
    s.keeper_home[1] = P.field.width;
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_EINVAL);
    s.keeper_mode = SSLRL_KEEPER_NONE; /* no keeper: its fields do not count */
    assert_int_equal(sslrl_state_check(&P, &s, &o), SSLRL_OK);
    assert_int_equal(o, SSLRL_OUTCOME_NONE);
}

/* The rules agree with what a step decides. */
static void test_state_check_agrees_with_step(void **st)
{
    (void)st;
    sslrl_experiment e;
    assert_int_equal(sslrl_experiment_get(3, &e), SSLRL_OK);
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&P, &w), SSLRL_OK);
    int checked = 0;
    for (uint64_t seed = 0; seed < 40; seed++) {
        sslrl_state s;
        assert_int_equal(sslrl_experiment_start(&e, &P, seed, &s), SSLRL_OK);
        assert_int_equal(check(&s), SSLRL_OUTCOME_NONE);
        assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_OK);
        for (int step = 0; step < 200 && s.outcome == SSLRL_OUTCOME_NONE; step++) {
            sslrl_command c = {0.0, 1.0, 0.0, 0}; /* straight ahead, out of play at last */
            assert_int_equal(sslrl_world_step(w, &c), SSLRL_OK);
            sslrl_world_get_state(w, &s);
        }
        if (s.outcome == SSLRL_OUTCOME_ROBOT_OUT || s.outcome == SSLRL_OUTCOME_DEFENSE ||
            s.outcome == SSLRL_OUTCOME_TIMEOUT) {
            sslrl_state q = s;
            q.outcome = SSLRL_OUTCOME_NONE;
            assert_int_equal(check(&q), s.outcome);
            checked++;
        }
    }
    assert_true(checked > 10);
    sslrl_world_destroy(w);
}

static void test_mirror(void **st)
{
    (void)st;
    sslrl_state s = live();
    s.ball[2] = 0.5;
    s.ball[3] = -0.25;
    s.robot_vel[0] = 0.1;
    s.robot_vel[1] = 0.2;
    s.robot_vel[2] = 1.5;
    s.keeper[2] = 0.3;
    s.touch_time = 0.5;
    s.kicked = 1;
    sslrl_state m;
    sslrl_state_mirror(&s, &m);
    for (int i = 0; i < 4; i++) {
        assert_true(m.ball[i] == -s.ball[i]);
        assert_true(m.keeper[i] == -s.keeper[i]);
    }
    assert_true(m.robot[0] == -s.robot[0] && m.robot[1] == -s.robot[1]);
    assert_true(fabs(sslrl_wrap_angle(m.robot[2] - s.robot[2] - M_PI)) < 1e-12);
    assert_true(m.robot[2] >= -M_PI && m.robot[2] < M_PI);
    assert_true(m.robot_vel[0] == -0.1 && m.robot_vel[1] == -0.2 && m.robot_vel[2] == 1.5);
    assert_true(m.keeper_home[0] == -s.keeper_home[0]);
    assert_true(m.time == s.time && m.touch_time == s.touch_time && m.kicked == 1 &&
                m.keeper_mode == s.keeper_mode);
    for (double a = -20; a < 20; a += 0.37) {
        double w = sslrl_wrap_angle(a);
        assert_true(w >= -M_PI && w < M_PI);
        assert_true(fabs(remainder(w - a, 2 * M_PI)) < 1e-9);
    }
    /* Twice is the state itself (the heading up to rounding), in place too. */
    sslrl_state_mirror(&m, &m);
    assert_true(m.ball[0] == s.ball[0] && m.robot[1] == s.robot[1]);
    assert_true(fabs(m.robot[2] - s.robot[2]) < 1e-12);
    /* The geometry is symmetric: what the ball's distance to the robot is. */
    assert_true(hypot(m.ball[0] - m.robot[0], m.ball[1] - m.robot[1]) ==
                hypot(s.ball[0] - s.robot[0], s.ball[1] - s.robot[1]));
}

static void test_kick_speed(void **st)
{
    (void)st;
    assert_true(sslrl_world_kick_speed(&P) == P.kick_force * P.kick_duration / P.ball_mass);
    assert_true(sslrl_world_kick_speed(&P) < P.ball_max_speed);
    sslrl_world_params q = P;
    q.kick_force = 500;
    assert_true(sslrl_world_kick_speed(&q) == q.ball_max_speed);
    sslrl_world_params_init(&q, SSLRL_FIELD_PAPER, SSLRL_ROBOT_SSL);
    assert_true(sslrl_world_kick_speed(&q) == q.kick_speed);
    /* What a kick in the world gives a ball at rest at the kicker. */
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&P, &w), SSLRL_OK);
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.touch_time = -1;
    s.robot[0] = -1.0;
    s.ball[0] = -1.0 + P.robot_radius + P.ball_radius + 0.001;
    assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_OK);
    const sslrl_command kick = {0, 0, 0, 1};
    assert_int_equal(sslrl_world_step(w, &kick), SSLRL_OK);
    sslrl_world_get_state(w, &s);
    double v = hypot(s.ball[2], s.ball[3]);
    /* the step ends after 50 ms of rolling deceleration */
    assert_true(fabs(v + P.ball_decel * (P.decision_step - P.kick_duration) -
                     sslrl_world_kick_speed(&P)) < 0.05);
    sslrl_world_destroy(w);
}

/* ---- sslrl_skill_load ------------------------------------------------------- */

static char dir[64];

static void write_weights(const char *path, int e, double gamma, sslrl_field_preset preset)
{
    sslrl_experiment ex;
    assert_int_equal(sslrl_experiment_get(e, &ex), SSLRL_OK);
    int sizes[4] = {ex.n_features, 8, 8, 1};
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(4, sizes, 1, 7, &m), SSLRL_OK);
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    meta.experiment = e;
    sslrl_world_params_default(&meta.world, preset);
    meta.train.gamma = gamma;
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    sslrl_mlp_destroy(m);
}

static void test_skill_load(void **st)
{
    (void)st;
    snprintf(dir, sizeof dir, "/tmp/sslrl-rules.XXXXXX");
    assert_non_null(mkdtemp(dir));
    char path[128], err[512];
    snprintf(path, sizeof path, "%s/exp3.sslrlw", dir);
    write_weights(path, 3, 0.9, SSLRL_FIELD_DIV_B);

    sslrl_skill *k = NULL;
    sslrl_weights_meta meta;
    assert_int_equal(sslrl_skill_load(path, 0, &k, &meta, err, sizeof err), SSLRL_OK);
    assert_string_equal(err, "");
    assert_int_equal(meta.experiment, 3);
    assert_int_equal(sslrl_skill_experiment(k)->id, 3);
    /* The file's world, not the default one. */
    const sslrl_world_params *kp = sslrl_world_params_of(sslrl_skill_world(k));
    assert_true(kp->field.length == meta.world.field.length && kp->field.length == 9.0);

    /* The same decision as a skill built by hand with the file's gamma. */
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_weights_load(path, 3, 1, &m, NULL, NULL, 0), SSLRL_OK);
    sslrl_experiment e;
    sslrl_experiment_get(3, &e);
    sslrl_skill *ref = NULL;
    assert_int_equal(sslrl_skill_create(&e, &meta.world, m, 0.9, &ref), SSLRL_OK);
    sslrl_mlp_destroy(m);
    sslrl_state s;
    assert_int_equal(sslrl_experiment_start(&e, &meta.world, 5, &s), SSLRL_OK);
    sslrl_decision a, b;
    assert_int_equal(sslrl_skill_decide(k, &s, &a), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide(ref, &s, &b), SSLRL_OK);
    assert_int_equal(a.action, b.action);
    assert_memory_equal(&a.value, &b.value, sizeof a.value);
    sslrl_skill_destroy(ref);
    sslrl_skill_destroy(k);
    k = NULL;

    /* Refusals say which file and why, and leave *out alone. */
    assert_int_equal(sslrl_skill_load(path, 4, &k, NULL, err, sizeof err), SSLRL_EMISMATCH);
    assert_non_null(strstr(err, path));
    assert_null(k);
    /* gamma 0: saving refuses it, so the file is patched (checksum fixed) */
    write_weights(path, 3, 0.9, SSLRL_FIELD_PAPER);
    assert_int_equal(sslrl_test_patch_weights(path, 0.9, 0.0), 1);
    assert_int_equal(sslrl_skill_load(path, 3, &k, NULL, err, sizeof err), SSLRL_EFORMAT);
    assert_non_null(strstr(err, "gamma"));
    assert_null(k);
    char missing[160];
    snprintf(missing, sizeof missing, "%s/none.sslrlw", dir);
    assert_int_equal(sslrl_skill_load(missing, 0, &k, NULL, err, sizeof err), SSLRL_EIO);
    assert_non_null(strstr(err, missing));
    assert_int_equal(sslrl_skill_load(path, 0, NULL, NULL, err, sizeof err), SSLRL_EINVAL);
    unlink(path);
    rmdir(dir);
}

/* What vision sees: the ball's spin set to its velocity (a rolling ball),
 * nothing else touched; and on the SSL model a sliding ball then moves
 * differently from the one taken as rolling. */
static void test_assume_rolling(void **st)
{
    (void)st;
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.touch_time = -1;
    s.robot[0] = -2.0;
    s.ball[2] = 3.0; /* just kicked: sliding, no spin yet */
    s.ball[3] = -1.0;
    sslrl_state seen = s;
    sslrl_state_assume_rolling(&seen);
    assert_true(seen.ball_roll[0] == 3.0 && seen.ball_roll[1] == -1.0);
    seen.ball_roll[0] = s.ball_roll[0];
    seen.ball_roll[1] = s.ball_roll[1];
    assert_memory_equal(&seen, &s, sizeof s);
    sslrl_state_assume_rolling(&seen);
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&p, &w), SSLRL_OK);
    const sslrl_command still = {0, 0, 0, 0};
    sslrl_state a, b;
    assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_OK);
    sslrl_world_step(w, &still);
    sslrl_world_get_state(w, &a);
    assert_int_equal(sslrl_world_set_state(w, &seen), SSLRL_OK);
    sslrl_world_step(w, &still);
    sslrl_world_get_state(w, &b);
    assert_true(hypot(a.ball[2], a.ball[3]) < hypot(b.ball[2], b.ball[3])); /* sliding slows faster */
    sslrl_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_state_check_rules),
        cmocka_unit_test(test_state_check_refuses_impossible_states),
        cmocka_unit_test(test_state_check_agrees_with_step),
        cmocka_unit_test(test_mirror),
        cmocka_unit_test(test_assume_rolling),
        cmocka_unit_test(test_kick_speed),
        cmocka_unit_test(test_skill_load),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
