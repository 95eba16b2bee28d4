/* The parts of sslrl-server that are not networking, in process: request
 * validation and the request -> state mapping (server/service.c), the
 * counters and histograms (server/stats.c). Linked with the server's own
 * objects (build/libsslrl_server.a), with the fixture of support_server.h
 * for weights files and states.
 */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "support_server.h"

#include "service.h"
#include "sslrl/error.h"
#include "sslrl/weights.h"
#include "sslrl_dmm.h"
#include "stats.h"

static void test_histogram_quantiles(void **state)
{
    (void)state;
    static srv_hist h;
    srv_hist_clear(&h);
    assert_true(srv_hist_quantile_us(&h, 0.5) == 0);
    srv_hist_add(&h, 123456);
    assert_true(srv_hist_quantile_us(&h, 0.5) <= 123.456 &&
                srv_hist_quantile_us(&h, 0.5) > 123.456 * 0.98);
    assert_true(srv_hist_quantile_us(&h, 1) == 123.456);
    srv_hist_clear(&h);
    for (uint64_t us = 1; us <= 10000; us++)
        srv_hist_add(&h, us * 1000);
    assert_int_equal(h.count, 10000);
    double q[3] = {0.5, 0.99, 0.999}, want[3] = {5000, 9900, 9990};
    for (int i = 0; i < 3; i++) {
        double v = srv_hist_quantile_us(&h, q[i]);
        if (fabs(v - want[i]) > 0.016 * want[i])
            fail_msg("q%.3f = %.1f, want %.1f within 1.6 %%", q[i], v, want[i]);
    }
    assert_true(srv_hist_quantile_us(&h, 1) == 10000);
    /* small values are exact, huge ones saturate without overflow */
    srv_hist_clear(&h);
    srv_hist_add(&h, 7);
    assert_true(srv_hist_quantile_us(&h, 0.5) == 0.007);
    srv_hist_add(&h, UINT64_MAX / 2);
    assert_true(srv_hist_quantile_us(&h, 1) > 1e12);
}

static void test_status_names_and_counters(void **state)
{
    (void)state;
    assert_string_equal(sslrl_dmm_status_name(SRV_OK), "ok");
    assert_string_equal(sslrl_dmm_status_name(SRV_SUPERSEDED), "superseded");
    assert_string_equal(sslrl_dmm_status_name(SRV_INTERNAL), "internal");
    assert_string_equal(sslrl_dmm_status_name(99), "unknown");
    assert_int_equal(SRV_N_STATUS, SSLRL_SKILL_REPLY_T_STATUS_INTERNAL + 1);
    static srv_counters c;
    srv_counters_init(&c);
    srv_counters_reply(&c, SRV_OK, 1000);
    srv_counters_reply(&c, SRV_LATE, 20000000);
    srv_counters_reply(&c, SRV_DEADLINE, 30000000);
    sslrl_server_stats_t m;
    int64_t by[SRV_N_STATUS];
    srv_counters_message(&c, 1, 2, 0x3f, by, &m);
    assert_int_equal(m.replies, 3);
    assert_int_equal(m.deadline_misses, 2);
    assert_int_equal(m.replies_by_status[SRV_OK], 1);
    assert_int_equal(m.n_status, SRV_N_STATUS);
    assert_true(m.latency_max_us == 30000);
}

/* Weights for the SSL robot on Division B, in DIR/divb-ssl/: a directory
 * serves the subdirectory of the server's world, and a file of another
 * robot model is refused by name. */
static void test_world_directory(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 901); /* the paper's, in f->weights itself */
    char dir[300], path[340], err[512];
    snprintf(dir, sizeof dir, "%s/divb-ssl", f->weights);
    assert_int_equal(mkdir(dir, 0755), 0);
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    meta.experiment = 3;
    sslrl_world_params_init(&meta.world, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    meta.train.gamma = 1;
    sslrl_experiment ex;
    sslrl_experiment_for_world(3, &meta.world, &ex);
    int sizes[3] = {ex.n_features, 8, 1};
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(3, sizes, 1, 5, &m), SSLRL_OK);
    snprintf(path, sizeof path, "%s/exp3.sslrlw", dir);
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    sslrl_mlp_destroy(m);

    const char *paths[] = {f->weights};
    srv_world ssl, paper, divb_paper;
    assert_int_equal(srv_world_make(SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL, &ssl), SSLRL_OK);
    assert_string_equal(ssl.name, "divb-ssl");
    assert_int_equal(srv_world_make(SSLRL_FIELD_PAPER, SSLRL_ROBOT_PAPER, &paper), SSLRL_OK);
    srv_skillset *set = NULL;
    assert_int_equal(srv_skillset_load(paths, 1, &ssl, 1, NULL, &set, err, sizeof err), SSLRL_OK);
    assert_int_equal(srv_skillset_mask(set), 1 << 2); /* only exp3, from divb-ssl/ */
    assert_int_equal(srv_skillset_params(set, 3)->robot_model, SSLRL_ROBOT_SSL);
    srv_skillset_destroy(set);
    assert_int_equal(srv_skillset_load(paths, 1, &paper, 1, NULL, &set, err, sizeof err), SSLRL_OK);
    assert_int_equal(srv_skillset_mask(set), 0x3f); /* the paper's six */
    srv_skillset_destroy(set);
    /* the SSL file named directly, on a server of the paper robot: refused */
    assert_int_equal(srv_world_make(SSLRL_FIELD_DIV_B, SSLRL_ROBOT_PAPER, &divb_paper), SSLRL_OK);
    const char *direct[] = {path};
    set = NULL;
    assert_int_equal(srv_skillset_load(direct, 1, &divb_paper, 1, NULL, &set, err, sizeof err),
                     SSLRL_EMISMATCH);
    assert_null(set);
    assert_non_null(strstr(err, "robot model"));
    assert_int_equal(srv_world_make(SSLRL_FIELD_DIV_B, 7, &divb_paper), SSLRL_EINVAL);
}

/* The request -> state mapping, in process: exact for +1, a rotation by
 * 180 degrees for -1, and each check with its status, in order. */
static void test_request_mapping(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 900);
    const char *paths[] = {f->weights};
    srv_skillset *set = NULL;
    char err[256];
    srv_world world;
    assert_int_equal(srv_world_make(SSLRL_FIELD_PAPER, SSLRL_ROBOT_PAPER, &world), SSLRL_OK);
    assert_int_equal(srv_skillset_load(paths, 1, &world, 1, NULL, &set, err, sizeof err),
                     SSLRL_OK);
    assert_int_equal(srv_skillset_mask(set), 0x3f);
    for (int e = 1; e <= 6; e++) {
        sslrl_state s;
        fx_start_state(f, e, 33, &s);
        s.time = 1.25;
        s.touch_time = 0.5;
        sslrl_skill_request_t rq;
        srv_job job;
        fx_request_from_state(&s, e, 3, 1, &rq);
        assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
        assert_memory_equal(&job.state, &s, sizeof s); /* every byte, padding aside */
        fx_request_from_state(&s, e, 3, -1, &rq);
        assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
        for (int i = 0; i < 4; i++)
            assert_true(job.state.ball[i] == s.ball[i]);
        assert_true(job.state.robot[0] == s.robot[0] && job.state.robot[1] == s.robot[1]);
        assert_true(fabs(remainder(job.state.robot[2] - s.robot[2], 2 * M_PI)) < 1e-12);
        assert_true(job.state.robot_vel[2] == s.robot_vel[2]);
        if (s.keeper_mode != SSLRL_KEEPER_NONE) {
            for (int i = 0; i < 4; i++)
                assert_true(job.state.keeper[i] == s.keeper[i]);
            assert_true(job.state.keeper_home[0] == s.keeper_home[0]);
        }
        assert_int_equal(job.state.keeper_mode, s.keeper_mode);
        assert_true(job.state.time == 1.25 && job.state.touch_time == 0.5);
        /* an unknown keeper home is the keeper's position */
        fx_request_from_state(&s, e, 3, 1, &rq);
        rq.keeper_home_known = 0;
        assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
        if (s.keeper_mode != SSLRL_KEEPER_NONE)
            assert_true(job.state.keeper_home[0] == s.keeper[0] &&
                        job.state.keeper_home[1] == s.keeper[1]);
        /* any negative touch time means "not yet" */
        rq.touch_time = -7;
        assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
        assert_true(job.state.touch_time == -1);
    }
    sslrl_state s;
    fx_start_state(f, 5, 1, &s);
    sslrl_skill_request_t rq, base;
    srv_job job;
    fx_request_from_state(&s, 5, 0, 1, &base);
    /* the order of the checks: robot, skill, consistency, numbers, positions */
    rq = base; rq.robot_id = 16; rq.skill = 9; rq.ball_x = NAN;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_UNKNOWN_ROBOT);
    rq = base; rq.skill = 9; rq.ball_x = NAN;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_UNKNOWN_SKILL);
    rq = base; rq.attack_sign = 0; rq.ball_x = NAN;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_BAD_REQUEST);
    rq = base; rq.ball_x = NAN; rq.robot_x = 99;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_BAD_NUMBER);
    rq = base; rq.robot_x = 99; rq.skill_time = 11;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OFF_FIELD);
    /* a ball on the goal line is still in play; past it, off the field */
    rq = base; rq.ball_x = f->params.field.length / 2; rq.ball_y = 0.9;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
    rq.ball_x = nextafter(f->params.field.length / 2, 10);
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OFF_FIELD);
    /* the attacked goal is at -x for attack_sign -1 */
    rq = base; rq.attack_sign = -1; rq.robot_x = -2.9; rq.robot_y = 0;
    rq.ball_x = -base.ball_x; rq.ball_y = -base.ball_y;
    rq.keeper_x = -base.keeper_x; rq.keeper_home_x = -base.keeper_home_x;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_TERMINAL);
    rq.robot_x = 2.9;
    assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
    /* fewer robots configured */
    rq = base; rq.robot_id = 3;
    assert_int_equal(srv_request_to_job(&rq, set, 3, &job), SRV_UNKNOWN_ROBOT);
    srv_skillset_destroy(set);
}
int main(void)
{
    signal(SIGPIPE, SIG_IGN);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_histogram_quantiles),
        cmocka_unit_test(test_status_names_and_counters),
        cmocka_unit_test_setup_teardown(test_request_mapping, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_world_directory, fx_setup, fx_teardown),
    };
    return cmocka_run_group_tests_name("service", tests, NULL, NULL);
}
