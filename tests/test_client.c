/* The DMM client API (client/sslrl_dmm.h), in process: requests from
 * states, the skill's clock and the first touch across decisions, what a
 * reply means. (test_service.c checks that the server turns these requests
 * back into the same library states.) */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "sslrl/world.h"
#include "sslrl_dmm.h"

static sslrl_state some_state(int keeper)
{
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.ball[0] = 1.0;
    s.ball[1] = -0.5;
    s.ball[2] = 0.25;
    s.ball[3] = -0.125;
    s.robot[0] = 0.5;
    s.robot[1] = 0.75;
    s.robot[2] = 2.5;
    s.robot_vel[0] = 0.1;
    s.robot_vel[1] = -0.2;
    s.robot_vel[2] = 3.0;
    s.keeper[0] = 3.0;
    s.keeper[1] = 0.1;
    s.keeper[2] = 0.0;
    s.keeper[3] = 0.5;
    s.keeper_home[0] = 3.0;
    s.keeper_home[1] = -0.2;
    s.keeper_mode = keeper ? SSLRL_KEEPER_SMARTER : SSLRL_KEEPER_NONE;
    s.time = 7.0;       /* not read by fill_request */
    s.touch_time = 6.0; /* nor this */
    return s;
}

static void test_fill_request(void **st)
{
    (void)st;
    sslrl_dmm_robot r;
    memset(&r, 0, sizeof r);
    sslrl_dmm_begin(&r, 4, 6, -1);
    sslrl_state s = some_state(1);
    sslrl_skill_request_t rq;
    assert_int_equal(sslrl_dmm_fill_request(&r, &s, 12345, &rq), 1);
    assert_int_equal(rq.seq, 1);
    assert_int_equal(r.seq, 1);
    assert_int_equal(rq.timestamp_us, 12345);
    assert_int_equal(rq.robot_id, 4);
    assert_int_equal(rq.skill, 6);
    assert_int_equal(rq.attack_sign, -1);
    /* The DMM's own frame, copied as it is. */
    assert_true(rq.ball_x == 1.0 && rq.ball_y == -0.5 && rq.ball_vx == 0.25 && rq.ball_vy == -0.125);
    assert_true(rq.robot_x == 0.5 && rq.robot_y == 0.75 && rq.robot_heading == 2.5);
    assert_true(rq.robot_vx == 0.1 && rq.robot_vy == -0.2 && rq.robot_omega == 3.0);
    assert_true(rq.keeper_present && rq.keeper_home_known);
    assert_true(rq.keeper_x == 3.0 && rq.keeper_vy == 0.5 && rq.keeper_home_y == -0.2);
    /* The times are the robot's, not the state's. */
    assert_true(rq.skill_time == 0.0 && rq.touch_time == -1.0);
    assert_int_equal(sslrl_dmm_fill_request(&r, &s, 0, &rq), 2);

    s = some_state(0);
    sslrl_dmm_fill_request(&r, &s, 0, &rq);
    assert_false(rq.keeper_present);
    assert_true(rq.keeper_x == 0 && rq.keeper_home_known == 0);
}

static void test_clock_and_touch(void **st)
{
    (void)st;
    sslrl_dmm_robot r;
    memset(&r, 0, sizeof r);
    sslrl_dmm_begin(&r, 0, 3, 1);
    sslrl_dmm_advance(&r, 0.05, 0);
    sslrl_dmm_advance(&r, 0.05, 0);
    assert_true(fabs(r.skill_time - 0.1) < 1e-15 && r.touch_time == -1);
    sslrl_dmm_advance(&r, 0.05, 1);
    double first = r.skill_time;
    assert_true(r.touch_time == first);
    sslrl_dmm_advance(&r, 0.05, 1); /* later touches do not move it */
    assert_true(r.touch_time == first && r.skill_time > first);
    sslrl_state s = some_state(0);
    sslrl_skill_request_t rq;
    sslrl_dmm_fill_request(&r, &s, 0, &rq);
    assert_true(rq.skill_time == r.skill_time && rq.touch_time == first);

    /* A simulated DMM takes both from its state. */
    sslrl_dmm_sync(&r, &s);
    assert_true(r.skill_time == 7.0 && r.touch_time == 6.0);
    s.touch_time = -3;
    sslrl_dmm_sync(&r, &s);
    assert_true(r.touch_time == -1);

    /* A new skill starts its clock again; sequence numbers go on. */
    int64_t seq = r.seq;
    sslrl_dmm_begin(&r, 0, 4, 1);
    assert_true(r.skill_time == 0 && r.touch_time == -1 && r.skill == 4 && r.seq == seq);
}

static void test_read_reply(void **st)
{
    (void)st;
    sslrl_dmm_robot r;
    memset(&r, 0, sizeof r);
    sslrl_dmm_begin(&r, 2, 1, 1);
    sslrl_state s = some_state(0);
    sslrl_skill_request_t rq;
    sslrl_dmm_fill_request(&r, &s, 0, &rq);
    sslrl_skill_reply_t rp;
    memset(&rp, 0, sizeof rp);
    rp.robot_id = 2;
    rp.seq = rq.seq;
    static const struct { int status; sslrl_dmm_verdict v; } cases[] = {
        {SSLRL_SKILL_REPLY_T_STATUS_OK, SSLRL_DMM_COMMAND},
        {SSLRL_SKILL_REPLY_T_STATUS_LATE, SSLRL_DMM_COMMAND},
        {SSLRL_SKILL_REPLY_T_STATUS_SUPERSEDED, SSLRL_DMM_RETRY},
        {SSLRL_SKILL_REPLY_T_STATUS_DEADLINE, SSLRL_DMM_RETRY},
        {SSLRL_SKILL_REPLY_T_STATUS_BAD_NUMBER, SSLRL_DMM_REFUSED},
        {SSLRL_SKILL_REPLY_T_STATUS_OFF_FIELD, SSLRL_DMM_REFUSED},
        {SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_ROBOT, SSLRL_DMM_REFUSED},
        {SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_SKILL, SSLRL_DMM_REFUSED},
        {SSLRL_SKILL_REPLY_T_STATUS_TERMINAL, SSLRL_DMM_REFUSED},
        {SSLRL_SKILL_REPLY_T_STATUS_BAD_REQUEST, SSLRL_DMM_REFUSED},
        {SSLRL_SKILL_REPLY_T_STATUS_INTERNAL, SSLRL_DMM_REFUSED},
        {99, SSLRL_DMM_REFUSED}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        rp.status = (int8_t)cases[i].status;
        assert_int_equal(sslrl_dmm_read_reply(&r, &rp), cases[i].v);
    }
    rp.status = SSLRL_SKILL_REPLY_T_STATUS_OK;
    rp.robot_id = 3; /* another robot's */
    assert_int_equal(sslrl_dmm_read_reply(&r, &rp), SSLRL_DMM_STRAY);
    rp.robot_id = 2;
    sslrl_dmm_fill_request(&r, &s, 0, &rq); /* an older request's reply */
    assert_int_equal(sslrl_dmm_read_reply(&r, &rp), SSLRL_DMM_STRAY);
    rp.seq = rq.seq;
    assert_int_equal(sslrl_dmm_read_reply(&r, &rp), SSLRL_DMM_COMMAND);
}

static void test_status_names(void **st)
{
    (void)st;
    assert_string_equal(sslrl_dmm_status_name(SSLRL_SKILL_REPLY_T_STATUS_OK), "ok");
    assert_string_equal(sslrl_dmm_status_name(SSLRL_SKILL_REPLY_T_STATUS_OFF_FIELD), "off_field");
    assert_string_equal(sslrl_dmm_status_name(SSLRL_SKILL_REPLY_T_STATUS_INTERNAL), "internal");
    assert_string_equal(sslrl_dmm_status_name(-1), "unknown");
    assert_string_equal(sslrl_dmm_status_name(SSLRL_DMM_N_STATUS), "unknown");
    assert_int_equal(SSLRL_DMM_N_STATUS, SSLRL_SKILL_REPLY_T_STATUS_INTERNAL + 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fill_request),
        cmocka_unit_test(test_clock_and_touch),
        cmocka_unit_test(test_read_reply),
        cmocka_unit_test(test_status_names),
    };
    return cmocka_run_group_tests_name("client", tests, NULL, NULL);
}
