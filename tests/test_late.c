/* A robot that carries out its commands late (tools/late.h), as
 * `sslrl-eval --latency-ms` plays it: a command acts exactly the latency
 * after it was sent, a kick fires when its command starts to act, the
 * lead is the state the latency on, and bad latencies are refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/world.h"

#include "../tools/late.h"

static sslrl_world_params params(void)
{
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    return p;
}

/* The robot at rest at the centre facing +x, the ball far off, at rest. */
static sslrl_state at_rest(const sslrl_world_params *p)
{
    sslrl_experiment e;
    sslrl_experiment_for_world(1, p, &e);
    sslrl_state s;
    assert_int_equal(sslrl_experiment_start(&e, p, SSLRL_TEST_SEED_BASE, &s), SSLRL_OK);
    memset(s.robot, 0, sizeof s.robot);
    memset(s.robot_vel, 0, sizeof s.robot_vel);
    s.ball[0] = 2.0;
    s.ball[1] = 2.0;
    s.ball[2] = s.ball[3] = 0;
    sslrl_state_assume_rolling(&s);
    return s;
}

/* One plain step of world p (decision step dt) under c from s. */
static sslrl_state plain(sslrl_world_params p, double dt, const sslrl_state *s, const sslrl_command *c)
{
    p.decision_step = dt;
    sslrl_world *w;
    assert_int_equal(sslrl_world_create(&p, &w), SSLRL_OK);
    assert_int_equal(sslrl_world_set_state(w, s), SSLRL_OK);
    assert_int_equal(sslrl_world_step(w, c), SSLRL_OK);
    sslrl_state out;
    sslrl_world_get_state(w, &out);
    sslrl_world_destroy(w);
    return out;
}

/* A late robot of world p that late_open() must accept. */
static void open_late(late_robot *l, const sslrl_world_params *p, double latency_s)
{
    char why[160];
    assert_int_equal(late_open(l, p, latency_s, why, sizeof why), 0);
}

static void test_refused(void **st)
{
    (void)st;
    sslrl_world_params p = params();
    late_robot l;
    char why[160];
    assert_int_equal(late_open(&l, &p, 0.007, why, sizeof why), -1);
    assert_non_null(strstr(why, "whole number"));
    assert_int_equal(late_open(&l, &p, (LATE_MAX_STEPS + 0.1) * p.decision_step, why, sizeof why), -1);
    assert_int_equal(late_open(&l, &p, -0.005, why, sizeof why), -1);
    assert_int_equal(late_open(&l, &p, 0.0, why, sizeof why), 0); /* no latency: plain steps */
    assert_null(l.part[0]);
    late_close(&l);
}

/* A latency of one decision step: the first step runs what was in flight
 * (nothing: the robot stays), the second is the plain step of the first
 * command; the lead is that step. */
static void test_one_step_late(void **st)
{
    (void)st;
    sslrl_world_params p = params();
    late_robot l;
    open_late(&l, &p, p.decision_step);
    assert_int_equal(l.q, 1);
    const sslrl_state s0 = at_rest(&p);
    const sslrl_command c = {0.3, 1.5, 2.0, 0}, c2 = {-1.0, 0.5, 0.0, 0};
    sslrl_state s = s0, led;
    assert_int_equal(late_step(&l, &s, &c), SSLRL_OK);
    assert_memory_equal(s.robot, s0.robot, sizeof s.robot);
    assert_true(s.robot_vel[0] == 0 && s.robot_vel[1] == 0 && s.robot_vel[2] == 0);
    late_lead(&l, &s, &led);
    const sslrl_state want = plain(p, p.decision_step, &s, &c);
    assert_memory_equal(led.robot, want.robot, sizeof led.robot);
    assert_int_equal(late_step(&l, &s, &c2), SSLRL_OK);
    assert_memory_equal(s.robot, want.robot, sizeof s.robot);
    assert_memory_equal(s.robot_vel, want.robot_vel, sizeof s.robot_vel);
    late_close(&l);
}

/* 15 ms late from rest: the step moves the robot as 35 ms of the command
 * would, less than the plain step. */
static void test_part_of_a_step(void **st)
{
    (void)st;
    sslrl_world_params p = params();
    late_robot l;
    open_late(&l, &p, 0.015);
    assert_int_equal(l.q, 0);
    assert_non_null(l.part[0]);
    const sslrl_state s0 = at_rest(&p);
    const sslrl_command c = {0.0, 2.0, 0.0, 0};
    sslrl_state s = s0;
    assert_int_equal(late_step(&l, &s, &c), SSLRL_OK);
    const sslrl_state rest = plain(p, p.decision_step - 0.015, &s0, &c);
    const sslrl_state whole = plain(p, p.decision_step, &s0, &c);
    assert_memory_equal(s.robot, rest.robot, sizeof s.robot);
    assert_true(s.robot[0] > 0.001 && s.robot[0] < whole.robot[0] - 0.001);
    late_close(&l);
}

/* A kick sent one step before the ball is kicked: the step it is sent in
 * leaves the ball where it was, the next fires it and follows the ball to
 * its outcome. */
static void test_kick_in_flight(void **st)
{
    (void)st;
    sslrl_world_params p = params();
    late_robot l;
    open_late(&l, &p, p.decision_step);
    sslrl_state s = at_rest(&p);
    s.robot[0] = 2.0; /* 2.5 m from the goal at +x, facing it */
    s.ball[0] = s.robot[0] + sslrl_world_front_distance(&p) + 0.002;
    s.ball[1] = 0;
    sslrl_state_assume_rolling(&s);
    assert_true(sslrl_world_ball_at_kicker(&p, s.robot, s.ball));
    const sslrl_command kick = {0, 0, 0, 1}, still = {0, 0, 0, 0};
    assert_int_equal(late_step(&l, &s, &kick), SSLRL_OK);
    assert_int_equal(s.kicked, 0);
    assert_int_equal(s.outcome, SSLRL_OUTCOME_NONE);
    assert_int_equal(late_step(&l, &s, &still), SSLRL_OK);
    assert_int_equal(s.kicked, 1);
    assert_int_equal(s.outcome, SSLRL_OUTCOME_GOAL);
    late_close(&l);
}

/* A latency of a step and a part (65 ms): a turning command acts from
 * 65 ms to 115 ms in its own field direction (that of the heading it
 * started at: the next step's first part goes on in it), and the lead
 * from a step's start is the state 65 ms on. Equal to plain steps of the
 * same commands to rounding. */
static void test_step_and_a_part(void **st)
{
    (void)st;
    sslrl_world_params p = params();
    late_robot l;
    open_late(&l, &p, 0.065);
    assert_int_equal(l.q, 1);
    const sslrl_state s0 = at_rest(&p);
    const sslrl_command c = {0.4, 1.5, 3.0, 0}, still = {0, 0, 0, 0};
    /* plain: at rest to 65 ms, c for 50 ms, then still */
    const sslrl_state P = plain(p, p.decision_step, &s0, &c);
    const sslrl_state P35 = plain(p, 0.035, &P, &still), P50 = plain(p, p.decision_step, &P, &still);
    sslrl_state s = s0, led;
    assert_int_equal(late_step(&l, &s, &c), SSLRL_OK);     /* 0-50 ms: at rest */
    assert_memory_equal(s.robot, s0.robot, sizeof s.robot);
    assert_int_equal(late_step(&l, &s, &still), SSLRL_OK); /* 50-100: c from 65 */
    late_lead(&l, &s, &led);                               /* 100 -> 165 ms */
    for (int k = 0; k < 3; k++)
        assert_true(fabs(led.robot[k] - P50.robot[k]) < 1e-9);
    assert_int_equal(late_step(&l, &s, &still), SSLRL_OK); /* 100-150: c to 115 */
    for (int k = 0; k < 3; k++) {
        assert_true(fabs(s.robot[k] - P35.robot[k]) < 1e-9);
        assert_true(fabs(s.robot_vel[k] - P35.robot_vel[k]) < 1e-9);
    }
    assert_true(fabs(P.robot[2] - s0.robot[2]) > 0.03); /* it did turn, so the frame mattered */
    late_close(&l);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_refused),
        cmocka_unit_test(test_one_step_late),
        cmocka_unit_test(test_part_of_a_step),
        cmocka_unit_test(test_kick_in_flight),
        cmocka_unit_test(test_step_and_a_part),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
