/* The hand-written shooter (tools/shooter.h) played in the project's own
 * SSL model, as `sslrl-eval --shooter` plays it: its commands in the
 * world's terms, a kick followed to its outcome, and an ordinary shot that
 * scores. */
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

#include "../tools/shooter.h"

/* The field-frame velocity becomes a direction relative to the heading. */
static void test_command_of(void **st)
{
    (void)st;
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.robot[2] = M_PI / 2; /* facing +y */
    shooter_command sc = {1.0, 0.0, 0.5, 1};
    sslrl_command c;
    shooter_command_of(&s, &sc, &c);
    assert_true(fabs(c.theta + M_PI / 2) < 1e-12); /* +x is to the robot's right */
    assert_true(fabs(c.v - 1.0) < 1e-12);
    assert_true(c.omega == 0.5 && c.kick == 1);
    sc = (shooter_command){0, 0, 0, 0};
    shooter_command_of(&s, &sc, &c);
    assert_true(c.v == 0 && c.theta == 0);
}

/* Behind the ball on the line to the goal, at rest: the shooter creeps in,
 * kicks, and the kick's step ends with the goal; no step before it is
 * terminal. */
static void test_scores_lined_up(void **st)
{
    (void)st;
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_experiment e;
    sslrl_experiment_for_world(1, &p, &e);
    sslrl_state s;
    assert_int_equal(sslrl_experiment_start(&e, &p, 7, &s), SSLRL_OK);
    s.ball[0] = 2.5;
    s.ball[1] = 0.2;
    s.ball[2] = s.ball[3] = 0;
    s.ball_roll[0] = s.ball_roll[1] = 0;
    double aim = atan2(0 - s.ball[1], p.field.length / 2 - s.ball[0]);
    s.robot[0] = s.ball[0] - 0.4 * cos(aim);
    s.robot[1] = s.ball[1] - 0.4 * sin(aim);
    s.robot[2] = aim;
    s.robot_vel[0] = s.robot_vel[1] = s.robot_vel[2] = 0;
    sslrl_world *w;
    assert_int_equal(sslrl_world_create(&p, &w), SSLRL_OK);
    sslrl_world_set_state(w, &s);
    int steps = 0;
    while (s.outcome == SSLRL_OUTCOME_NONE && steps < 100) {
        int was_kicked = s.kicked;
        assert_int_equal(shooter_step(&e, &p, w, &s), SSLRL_OK);
        steps++;
        if (s.kicked && !was_kicked)
            assert_int_not_equal(s.outcome, SSLRL_OUTCOME_NONE); /* followed to its end */
    }
    assert_int_equal(s.outcome, SSLRL_OUTCOME_GOAL);
    assert_true(s.kicked);
    assert_true(steps > 2 && steps < 40);
    sslrl_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_command_of),
        cmocka_unit_test(test_scores_lined_up),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
