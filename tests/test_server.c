/* sslrl-server over real LCM (udpm:// in the private network namespace
 * tests/netns-run makes): the real binary, $SSLRL_BUILD/bin/sslrl-server,
 * runs as a subprocess on untrained weights this test writes into a
 * temporary directory, and a client here talks to it (support_server.h).
 *
 * The server's decisions are compared bit for bit with the same lookahead
 * run in this process on the same weights file: the server path must
 * change nothing. Each test uses its own pair of ports. The in-process
 * checks of the server's parts are in test_service.c.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "support_server.h"
#include "support_weights.h"

#include "sslrl/error.h"
#include "sslrl/mlp.h"
#include "sslrl/weights.h"

/* ---- tests ------------------------------------------------------------------ */

/* Each experiment: a few steps of a test episode through the server, each
 * decision identical to the local lookahead; the same state sent in the
 * -x frame gives the same command. */
static void test_round_trip_each_experiment(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 100);
    fx_start_server(f, NULL);
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&f->params, &w), SSLRL_OK);
    for (int e = 1; e <= 6; e++) {
        sslrl_experiment ex;
        sslrl_experiment_get(e, &ex);
        sslrl_state s;
        fx_start_state(f, e, (uint64_t)e, &s);
        for (int step = 0; step < 4 && s.outcome == SSLRL_OUTCOME_NONE; step++) {
            sslrl_skill_request_t rq;
            fx_request_from_state(&s, e, e, 1, &rq);
            sslrl_skill_reply_t rp = fx_rpc(f, &rq);
            fx_expect_same_decision(f, e, &s, &rp);

            fx_request_from_state(&s, e, e, -1, &rq);
            sslrl_skill_reply_t mirrored = fx_rpc(f, &rq);
            assert_int_equal(mirrored.status, ST_OK);
            assert_int_equal(mirrored.action, rp.action);
            assert_true(fabs(mirrored.value - rp.value) < 1e-6);

            assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_OK);
            assert_int_equal(sslrl_experiment_step(&ex, w, rp.action), SSLRL_OK);
            sslrl_world_get_state(w, &s);
        }
    }
    sslrl_world_destroy(w);
}

/* Six robots ask at once, each on its own state: every one is answered
 * once, with its own seq and the decision for its own state. */
static void test_several_robots_interleaved(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 200);
    fx_start_server(f, NULL);
    for (int round = 0; round < 5; round++) {
        sslrl_state s[6];
        int64_t seq[6];
        int exps[6];
        for (int r = 0; r < 6; r++) {
            exps[r] = 1 + (r + round) % 6;
            fx_start_state(f, exps[r], (uint64_t)(100 + 10 * round + r), &s[r]);
            sslrl_skill_request_t rq;
            fx_request_from_state(&s[r], exps[r], r, 1, &rq);
            seq[r] = fx_send_request(f, &rq);
        }
        for (int r = 0; r < 6; r++) {
            sslrl_skill_reply_t rp;
            if (!fx_wait_reply(f, seq[r], 5000, &rp))
                fail_msg("robot %d: no reply", r);
            assert_int_equal(rp.robot_id, r);
            fx_expect_same_decision(f, exps[r], &s[r], &rp);
        }
    }
    fx_pump(f, 50);
    assert_int_equal(f->n_replies, 0); /* nothing answered twice */
}

/* A state where the ball lies at the kicker: every translation may touch
 * it, the slowest kind of decision. */
static void slow_state(sslrl_state *s)
{
    memset(s, 0, sizeof *s);
    s->robot[0] = 0.5;
    s->robot[1] = 0.2;
    s->robot[2] = 0.0;
    s->ball[0] = 0.5 + 0.09 + 0.0215 + 0.003;
    s->ball[1] = 0.2;
    s->keeper[0] = 3.025;
    s->keeper_home[0] = 3.025;
    s->touch_time = -1;
    s->keeper_mode = SSLRL_KEEPER_CONFINED;
}

/* Requests of one robot that queue up behind others are answered newest
 * first: the older ones SUPERSEDED, each exactly once. */
static void test_newest_first(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 300);
    const char *args[] = {"--threads", "1", NULL};
    fx_start_server(f, args);
    int superseded = 0;
    for (int attempt = 0; attempt < 5 && !superseded; attempt++) {
        sslrl_state slow;
        slow_state(&slow);
        sslrl_skill_request_t rq;
        int64_t busy[3];
        for (int r = 0; r < 3; r++) {
            fx_request_from_state(&slow, 3, r, 1, &rq);
            busy[r] = fx_send_request(f, &rq);
        }
        sslrl_state s;
        fx_start_state(f, 1, 7, &s);
        int64_t seq[5];
        for (int i = 0; i < 5; i++) {
            fx_request_from_state(&s, 1, 9, 1, &rq);
            seq[i] = fx_send_request(f, &rq);
        }
        sslrl_skill_reply_t rp;
        for (int r = 0; r < 3; r++) {
            assert_true(fx_wait_reply(f, busy[r], 5000, &rp));
            assert_true(rp.status == ST_OK || rp.status == ST_LATE);
            assert_true(rp.action >= 0);
        }
        for (int i = 0; i < 5; i++) {
            if (!fx_wait_reply(f, seq[i], 5000, &rp))
                fail_msg("request %d of robot 9 not answered", i);
            if (i == 4) {
                fx_expect_same_decision(f, 1, &s, &rp);
            } else {
                assert_true(rp.status == ST_OK || rp.status == ST_SUPERSEDED);
                if (rp.status == ST_SUPERSEDED) {
                    superseded++;
                    assert_int_equal(rp.action, -1);
                    assert_true(rp.vx == 0 && rp.vy == 0 && rp.omega == 0 && !rp.kick);
                }
            }
        }
        fx_pump(f, 20);
        assert_int_equal(f->n_replies, 0);
    }
    assert_true(superseded > 0);
}

/* With a deadline too short to meet, requests are answered DEADLINE. */
static void test_deadline_status(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 400);
    const char *args[] = {"--deadline-ms", "0.001", NULL};
    fx_start_server(f, args);
    sslrl_state s;
    fx_start_state(f, 2, 3, &s);
    sslrl_skill_request_t rq;
    fx_request_from_state(&s, 2, 1, 1, &rq);
    sslrl_skill_reply_t rp = fx_rpc(f, &rq);
    assert_int_equal(rp.status, ST_DEADLINE);
    assert_int_equal(rp.action, -1);
    assert_true(rp.queue_us >= 0);
}

static void expect_status(fixture *f, sslrl_skill_request_t *rq, int status)
{
    sslrl_skill_reply_t rp = fx_rpc(f, rq);
    if (rp.status != status)
        fail_msg("expected status %d, got %d (robot %d skill %d)", status, rp.status,
                 rq->robot_id, rq->skill);
    assert_int_equal(rp.action, -1);
    assert_true(rp.vx == 0 && rp.vy == 0 && rp.omega == 0 && !rp.kick && rp.kick_speed == 0);
    assert_true(rp.expected_cost == -1 && rp.goal_chance == -1 && rp.time_to_end == -1);
}

static void expect_still_serving(fixture *f)
{
    sslrl_state s;
    fx_start_state(f, 4, 11, &s);
    sslrl_skill_request_t rq;
    fx_request_from_state(&s, 4, 2, 1, &rq);
    sslrl_skill_reply_t rp = fx_rpc(f, &rq);
    fx_expect_same_decision(f, 4, &s, &rp);
}

/* Every class of bad input gets its status, and the server keeps
 * answering valid requests. */
static void test_bad_input(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 500);
    fx_start_server(f, NULL);
    sslrl_state s3, s1;
    fx_start_state(f, 3, 5, &s3);
    fx_start_state(f, 1, 5, &s1);
    sslrl_skill_request_t base3, base1, rq;
    fx_request_from_state(&s3, 3, 4, 1, &base3);
    fx_request_from_state(&s1, 1, 4, 1, &base1);

    /* numbers */
    rq = base3; rq.ball_x = NAN; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.robot_vx = INFINITY; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.robot_heading = -INFINITY; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.keeper_y = NAN; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.skill_time = NAN; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.touch_time = INFINITY; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.ball_vx = 1e300; expect_status(f, &rq, ST_BAD_NUMBER);
    rq = base3; rq.robot_omega = 1e6; expect_status(f, &rq, ST_BAD_NUMBER);
    expect_still_serving(f);
    /* positions */
    rq = base3; rq.ball_x = 100; expect_status(f, &rq, ST_OFF_FIELD);
    rq = base3; rq.robot_y = -50; expect_status(f, &rq, ST_OFF_FIELD);
    rq = base3; rq.keeper_x = 40; expect_status(f, &rq, ST_OFF_FIELD);
    rq = base3; rq.keeper_home_y = -1e9; expect_status(f, &rq, ST_OFF_FIELD);
    rq = base1; rq.robot_x = -3.5; expect_status(f, &rq, ST_OFF_FIELD);
    expect_still_serving(f);
    /* robots and skills */
    rq = base3; rq.robot_id = 16; expect_status(f, &rq, ST_UNKNOWN_ROBOT);
    rq = base3; rq.robot_id = -7; expect_status(f, &rq, ST_UNKNOWN_ROBOT);
    rq = base3; rq.robot_id = INT32_MAX; expect_status(f, &rq, ST_UNKNOWN_ROBOT);
    rq = base3; rq.skill = 0; expect_status(f, &rq, ST_UNKNOWN_SKILL);
    rq = base3; rq.skill = 7; expect_status(f, &rq, ST_UNKNOWN_SKILL);
    rq = base3; rq.skill = -128; expect_status(f, &rq, ST_UNKNOWN_SKILL);
    /* terminal states */
    rq = base3; rq.robot_x = 2.9; rq.robot_y = 0; expect_status(f, &rq, ST_TERMINAL);
    rq = base3; rq.skill_time = 10.0; expect_status(f, &rq, ST_TERMINAL);
    /* inconsistent requests */
    rq = base3; rq.attack_sign = 0; expect_status(f, &rq, ST_BAD_REQUEST);
    rq = base3; rq.attack_sign = 2; expect_status(f, &rq, ST_BAD_REQUEST);
    rq = base3; rq.keeper_present = 0; expect_status(f, &rq, ST_BAD_REQUEST);
    rq = base3; rq.skill_time = -1; expect_status(f, &rq, ST_BAD_REQUEST);
    rq = base3; rq.skill_time = 0.5; rq.touch_time = 0.7; expect_status(f, &rq, ST_BAD_REQUEST);
    /* skills 1-2 ignore a missing (even non-finite) keeper */
    rq = base1; rq.keeper_present = 0; rq.keeper_x = NAN;
    sslrl_skill_reply_t rp = fx_rpc(f, &rq);
    fx_expect_same_decision(f, 1, &s1, &rp);
    expect_still_serving(f);

    /* Messages that do not decode: truncated, foreign types, garbage,
     * empty. They cannot be answered; they are counted. */
    uint8_t buf[512];
    rq = base3;
    rq.seq = 999999;
    int n = sslrl_skill_request_t_encode(buf, 0, sizeof buf, &rq);
    assert_true(n > 16);
    int sent_bad = 0;
    for (int cut = 1; cut < n; cut += 13, sent_bad++)
        assert_int_equal(lcm_publish(f->tx, "SSLRL_REQUEST", buf, (unsigned)cut), 0);
    sslrl_skill_reply_t foreign;
    memset(&foreign, 0, sizeof foreign);
    assert_int_equal(sslrl_skill_reply_t_publish(f->tx, "SSLRL_REQUEST", &foreign), 0);
    sent_bad++;
    uint8_t longer[600];
    memcpy(longer, buf, (size_t)n);
    memset(longer + n, 0xAB, sizeof longer - (size_t)n);
    assert_int_equal(lcm_publish(f->tx, "SSLRL_REQUEST", longer, sizeof longer), 0);
    sent_bad++;
    uint32_t seed = 12345;
    for (int k = 0; k < 20; k++, sent_bad++) {
        for (size_t i = 0; i < sizeof buf; i++) {
            seed = seed * 1664525u + 1013904223u;
            buf[i] = (uint8_t)(seed >> 24);
        }
        assert_int_equal(lcm_publish(f->tx, "SSLRL_REQUEST", buf, 1 + (seed % 500)), 0);
    }
    assert_int_equal(lcm_publish(f->tx, "SSLRL_REQUEST", buf, 0), 0);
    sent_bad++;
    expect_still_serving(f);
    fx_pump(f, 30);
    for (int i = 0; i < f->n_replies; i++)
        assert_true(f->replies[i].seq != 999999);

    /* The counters (stats channel, once a second) saw every one. */
    double end = fx_now_s() + 4;
    /* (a report may fall between a request's count and its reply's: wait
     * for one that has both, which matters on a slow, sanitized run) */
    while (fx_now_s() < end && !(f->n_stats && f->stats.decode_errors >= sent_bad &&
                                 f->stats.requests == f->stats.replies))
        fx_pump(f, 100);
    assert_true(f->n_stats > 0);
    assert_int_equal(f->stats.decode_errors, sent_bad);
    assert_int_equal(f->stats.n_status, 11);
    assert_true(f->stats.requests == f->stats.replies);
    assert_true(f->stats.replies_by_status[ST_BAD_NUMBER] == 8);
    assert_true(f->stats.replies_by_status[ST_OFF_FIELD] == 5);
    assert_true(f->stats.replies_by_status[ST_UNKNOWN_SKILL] == 3);
    assert_true(f->stats.replies_by_status[ST_TERMINAL] == 2);
    assert_true(f->stats.replies_by_status[ST_BAD_REQUEST] == 5);
    assert_true(f->stats.skills_loaded == 0x3f);
    assert_true(f->stats.latency_max_us >= f->stats.latency_p99_us);
    assert_true(f->stats.latency_p99_us >= f->stats.latency_p50_us);
    assert_true(f->stats.latency_p50_us > 0);
}

/* A flood of valid requests at 10x the nominal rate (6 robots x 600 Hz)
 * for two seconds: afterwards a fresh request is answered OK within
 * 100 ms, and everything that was answered was answered once. */
static void test_flood(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 600);
    fx_start_server(f, NULL);
    sslrl_state s[6];
    sslrl_skill_request_t rq[6];
    for (int r = 0; r < 6; r++) {
        fx_start_state(f, 1 + r, (uint64_t)(50 + r), &s[r]);
        fx_request_from_state(&s[r], 1 + r, r, 1, &rq[r]);
    }
    const double rate = 6 * 600.0, seconds = 2.0;
    double t0 = fx_now_s();
    int64_t first_seq = f->next_seq, sent = 0;
    f->n_replies = 0;
    f->replies_seen = 0;
    while (fx_now_s() - t0 < seconds) {
        double due = (fx_now_s() - t0) * rate;
        while (sent < due) {
            fx_send_request(f, &rq[sent % 6]);
            sent++;
        }
        lcm_handle_timeout(f->rx, 0);
        while (lcm_handle_timeout(f->rx, 0) > 0) {
        }
        if (f->n_replies > MAX_REPLIES / 2)
            f->n_replies = 0; /* only the count matters here */
        fx_sleep_ms(0.2);
    }
    /* The fresh request, for a robot the flood did not use. */
    sslrl_state fresh;
    fx_start_state(f, 5, 77, &fresh);
    sslrl_skill_request_t frq;
    fx_request_from_state(&fresh, 5, 12, 1, &frq);
    double t_send = fx_now_s();
    int64_t seq = fx_send_request(f, &frq);
    sslrl_skill_reply_t rp;
    int got = 0;
    while (!got && fx_now_s() - t_send < 5) {
        for (int i = 0; i < f->n_replies; i++)
            if (f->replies[i].seq == seq) {
                rp = f->replies[i];
                got = 1;
            }
        if (!got) {
            f->n_replies = 0;
            lcm_handle_timeout(f->rx, 5);
        }
    }
    double took_ms = (fx_now_s() - t_send) * 1000;
    assert_true(got);
    fx_expect_same_decision(f, 5, &fresh, &rp);
    /* 100 ms is generous for the plain build; the sanitizers slow every
     * decision several times. */
    double budget_ms = fx_sanitized() ? 1000 : 100;
    if (took_ms > budget_ms)
        fail_msg("fresh request after the flood answered after %.1f ms (budget %.0f ms)", took_ms,
                 budget_ms);
    fx_pump(f, 300);
    /* Every flood request that reached the server was answered once: the
     * server's counters agree with what we saw. */
    double end = fx_now_s() + 3;
    int64_t base_requests = -1;
    while (fx_now_s() < end) {
        fx_pump(f, 100);
        if (f->n_stats && f->stats.replies == f->stats.requests) {
            base_requests = f->stats.requests;
            break;
        }
    }
    assert_true(base_requests > 0);
    assert_true(f->stats.replies_by_status[ST_OK] + f->stats.replies_by_status[ST_SUPERSEDED] +
                    f->stats.replies_by_status[ST_DEADLINE] + f->stats.replies_by_status[ST_LATE] +
                    f->stats.replies_by_status[ST_UNKNOWN_ROBOT] ==
                f->stats.replies);
    assert_true(f->stats.replies_by_status[ST_SUPERSEDED] > 0);
    assert_true(f->replies_seen <= sent + 1);
    assert_true(f->replies_seen >= sent / 2);
    (void)first_seq;
    print_message("flood: %lld sent, server counted %lld requests (%lld ok, %lld superseded, "
                  "%lld deadline, %lld late); fresh request answered in %.1f ms\n",
                  (long long)sent, (long long)f->stats.requests,
                  (long long)f->stats.replies_by_status[ST_OK],
                  (long long)f->stats.replies_by_status[ST_SUPERSEDED],
                  (long long)f->stats.replies_by_status[ST_DEADLINE],
                  (long long)f->stats.replies_by_status[ST_LATE], took_ms);
}

/* Runs the server to its exit on the given weights; returns the exit
 * status and leaves the log in f->log. */
static int run_to_exit(fixture *f, const char *const *opts, const char *const *paths)
{
    unlink(f->log);
    pid_t pid = fx_spawn_server_args(f, opts, paths);
    double end = fx_now_s() + 20;
    while (fx_now_s() < end) {
        int st;
        if (waitpid(pid, &st, WNOHANG) == pid)
            return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        fx_sleep_ms(10);
    }
    kill(pid, SIGKILL);
    waitpid(pid, NULL, 0);
    fail_msg("the server did not refuse its weights; log:\n%s", fx_server_log(f));
    return -1;
}

static void expect_log(const fixture *f, const char *what)
{
    const char *log = fx_server_log(f);
    if (!strstr(log, what))
        fail_msg("the server log does not say '%s':\n%s", what, log);
}

static void corrupt_byte(const char *path, long offset)
{
    FILE *fp = fopen(path, "r+b");
    assert_non_null(fp);
    fseek(fp, offset, SEEK_SET);
    int c = fgetc(fp);
    fseek(fp, offset, SEEK_SET);
    fputc(c ^ 0x5a, fp);
    fclose(fp);
}

static void truncate_file(const char *path, long keep)
{
    assert_int_equal(truncate(path, keep), 0);
}

/* Corrupt or mismatched weights are refused at start, naming the file. */
static void test_bad_weights_refused(void **state)
{
    fixture *f = *state;
    char p1[256], bad[256];
    fx_weights_path(f, 1, p1, sizeof p1);
    snprintf(bad, sizeof bad, "%s/bad.sslrlw", f->dir);
    const char *only_bad[] = {bad, NULL};

    fx_make_weights(bad, 2, 1, SSLRL_FIELD_PAPER);
    struct stat st;
    assert_int_equal(stat(bad, &st), 0);
    corrupt_byte(bad, st.st_size / 2);
    assert_int_equal(run_to_exit(f, NULL, only_bad), 1);
    expect_log(f, "refusing to start");
    expect_log(f, "bad.sslrlw");

    fx_make_weights(bad, 2, 1, SSLRL_FIELD_PAPER);
    truncate_file(bad, st.st_size - 9);
    assert_int_equal(run_to_exit(f, NULL, only_bad), 1);
    expect_log(f, "bad.sslrlw");

    FILE *fp = fopen(bad, "wb");
    fputs("this is not a weights file\n", fp);
    fclose(fp);
    assert_int_equal(run_to_exit(f, NULL, only_bad), 1);
    expect_log(f, "bad.sslrlw");

    /* exp1.sslrlw that holds experiment 3 */
    fx_make_weights(p1, 3, 1, SSLRL_FIELD_PAPER);
    assert_int_equal(run_to_exit(f, NULL, NULL), 1);
    expect_log(f, "exp1.sslrlw");

    /* weights of the paper field on a Division B server */
    fx_make_weights(p1, 1, 1, SSLRL_FIELD_PAPER);
    const char *divb[] = {"--field", "divb", NULL};
    assert_int_equal(run_to_exit(f, divb, NULL), 1);
    expect_log(f, "--field");

    /* two files for one experiment */
    fx_make_weights(bad, 1, 2, SSLRL_FIELD_PAPER);
    const char *twice[] = {f->weights, bad, NULL};
    assert_int_equal(run_to_exit(f, NULL, twice), 1);
    expect_log(f, "second weights file for experiment 1");

    /* no weights at all, a missing path, and bad options */
    const char *missing[] = {"/nonexistent/dir", NULL};
    assert_int_equal(run_to_exit(f, NULL, missing), 1);
    expect_log(f, "/nonexistent/dir");
    char empty[200];
    snprintf(empty, sizeof empty, "%s/empty", f->dir);
    mkdir(empty, 0755);
    const char *none[] = {empty, NULL};
    assert_int_equal(run_to_exit(f, NULL, none), 1);
    expect_log(f, "no *.sslrlw");
    const char *badopt[] = {"--threads", "0", NULL};
    assert_int_equal(run_to_exit(f, badopt, NULL), 2);
    const char *badfield[] = {"--field", "mars", NULL};
    assert_int_equal(run_to_exit(f, badfield, NULL), 2);
}

/* SIGTERM and SIGINT stop the server with exit status 0 and a summary. */
static void test_signals_stop_cleanly(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 700);
    int sigs[2] = {SIGTERM, SIGINT};
    for (int k = 0; k < 2; k++) {
        unlink(f->log);
        fx_start_server(f, NULL);
        sslrl_state s;
        fx_start_state(f, 6, 1, &s);
        sslrl_skill_request_t rq;
        fx_request_from_state(&s, 6, 0, 1, &rq);
        sslrl_skill_reply_t rp = fx_rpc(f, &rq);
        fx_expect_same_decision(f, 6, &s, &rp);
        kill(f->pid, sigs[k]);
        int st = 0;
        pid_t got = 0;
        double end = fx_now_s() + 10;
        while (fx_now_s() < end && (got = waitpid(f->pid, &st, WNOHANG)) == 0)
            fx_sleep_ms(5);
        assert_int_equal(got, f->pid);
        f->pid = 0;
        assert_true(WIFEXITED(st));
        assert_int_equal(WEXITSTATUS(st), 0);
        expect_log(f, "summary");
        expect_log(f, "requests");
    }
}

/* --split: with threads to spare, one robot's decisions are shared with
 * idle threads (the summary counts them) and are the library's, bit for
 * bit; so are those of three robots asking at once (fewer idle threads to
 * share with), and --split 1 never shares. */
static void test_split_decisions(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 750);
    static const char *const splits[] = {"4", "1"};
    for (int run = 0; run < 2; run++) {
        const int split = atoi(splits[run]);
        unlink(f->log);
        const char *args[] = {"--threads", "5", "--split", splits[run], NULL};
        fx_start_server(f, args);
        for (int i = 0; i < 12; i++) {
            const int e = 1 + i % 6;
            sslrl_state s;
            if (i % 4 == 3)
                slow_state(&s); /* the ball at the kicker: rollouts for every translation */
            else
                fx_start_state(f, e, (uint64_t)(40 + i), &s);
            sslrl_skill_request_t rq;
            fx_request_from_state(&s, i % 4 == 3 ? 3 : e, 0, 1, &rq);
            sslrl_skill_reply_t rp = fx_rpc(f, &rq);
            fx_expect_same_decision(f, i % 4 == 3 ? 3 : e, &s, &rp);
        }
        for (int round = 0; round < 3; round++) {
            sslrl_state s[3];
            int64_t seq[3];
            for (int r = 0; r < 3; r++) {
                fx_start_state(f, 4, (uint64_t)(60 + 3 * round + r), &s[r]);
                sslrl_skill_request_t rq;
                fx_request_from_state(&s[r], 4, r, 1, &rq);
                seq[r] = fx_send_request(f, &rq);
            }
            for (int r = 0; r < 3; r++) {
                sslrl_skill_reply_t rp;
                if (!fx_wait_reply(f, seq[r], 5000, &rp))
                    fail_msg("robot %d: no reply", r);
                fx_expect_same_decision(f, 4, &s[r], &rp);
            }
        }
        fx_stop_server(f, SIGTERM);
        const char *log = fx_server_log(f), *at = strstr(log, "  split ");
        if (!at)
            fail_msg("the summary does not count split decisions:\n%s", log);
        long n = strtol(at + strlen("  split "), NULL, 10);
        print_message("--split %d: %ld of 21 decisions shared\n", split, n);
        if (split == 1)
            assert_int_equal(n, 0);
        else
            assert_true(n >= 8);
    }
}

/* SIGHUP reloads: a bad new file keeps the old weights running; good new
 * files replace them all at once. */
static void test_sighup_reload(void **state)
{
    fixture *f = *state;
    char p1[256], p2[256];
    fx_weights_path(f, 1, p1, sizeof p1);
    fx_weights_path(f, 2, p2, sizeof p2);
    fx_make_weights(p1, 1, 11, SSLRL_FIELD_PAPER);
    fx_load_local(f, 1);
    fx_start_server(f, NULL);

    sslrl_state s1, s2;
    fx_start_state(f, 1, 21, &s1);
    fx_start_state(f, 2, 21, &s2);
    sslrl_skill_request_t rq1, rq2;
    fx_request_from_state(&s1, 1, 0, 1, &rq1);
    fx_request_from_state(&s2, 2, 1, 1, &rq2);
    sslrl_skill_reply_t rp = fx_rpc(f, &rq1);
    fx_expect_same_decision(f, 1, &s1, &rp);
    double old_value = rp.value;
    expect_status(f, &rq2, ST_UNKNOWN_SKILL);

    /* A corrupt replacement and a truncated one: refused, old kept. */
    const char *breakers[2] = {"corrupt", "truncate"};
    for (int k = 0; k < 2; k++) {
        fx_make_weights(p1, 1, 12, SSLRL_FIELD_PAPER);
        struct stat st;
        stat(p1, &st);
        if (k == 0)
            corrupt_byte(p1, st.st_size - 20);
        else
            truncate_file(p1, 40);
        int refusals = 0;
        const char *log = fx_server_log(f);
        for (const char *p = log; (p = strstr(p, "reload refused")); p++)
            refusals++;
        kill(f->pid, SIGHUP);
        double end = fx_now_s() + 10;
        int now_refusals = refusals;
        while (fx_now_s() < end && now_refusals == refusals) {
            fx_sleep_ms(20);
            now_refusals = 0;
            log = fx_server_log(f);
            for (const char *p = log; (p = strstr(p, "reload refused")); p++)
                now_refusals++;
        }
        if (now_refusals != refusals + 1)
            fail_msg("%s: no refusal in the log:\n%s", breakers[k], fx_server_log(f));
        rp = fx_rpc(f, &rq1);
        fx_expect_same_decision(f, 1, &s1, &rp); /* still the old net */
        assert_memory_equal(&rp.value, &old_value, sizeof old_value);
        expect_status(f, &rq2, ST_UNKNOWN_SKILL);
    }

    /* Good new files: both experiments switch together. */
    fx_make_weights(p1, 1, 13, SSLRL_FIELD_PAPER);
    fx_make_weights(p2, 2, 13, SSLRL_FIELD_PAPER);
    fx_load_local(f, 1);
    fx_load_local(f, 2);
    kill(f->pid, SIGHUP);
    double end = fx_now_s() + 10;
    while (fx_now_s() < end && !strstr(fx_server_log(f), "reloaded 2 weights files"))
        fx_sleep_ms(20);
    expect_log(f, "reloaded 2 weights files");
    rp = fx_rpc(f, &rq1);
    fx_expect_same_decision(f, 1, &s1, &rp);
    assert_true(memcmp(&rp.value, &old_value, sizeof old_value) != 0);
    rp = fx_rpc(f, &rq2);
    fx_expect_same_decision(f, 2, &s2, &rp);

    /* The counters saw one reload and two refusals. */
    end = fx_now_s() + 4;
    f->n_stats = 0;
    while (fx_now_s() < end && f->n_stats < 1)
        fx_pump(f, 100);
    assert_true(f->n_stats > 0);
    assert_int_equal(f->stats.reloads, 1);
    assert_int_equal(f->stats.reload_failures, 2);
    assert_int_equal(f->stats.skills_loaded, 0x3);
}

/* ---- hostile files and signal storms (issue 10) ----------------------------- */

/* Weights files with a valid checksum and impossible physics, one per
 * class; each made from a good exp1.sslrlw by changing the numbers that
 * hold `from` (default world, server fixture's training record). */
typedef struct crafted {
    const char *cls;
    double from[2], to[2];
    const char *reason; /* the part of the refusal that names field and bound */
} crafted;

static const crafted crafted_files[] = {
    {"mass", {0.046, 0}, {1e-300, 0}, "ball_mass = 1e-300 kg: outside its bounds"},
    {"size", {0.09, 0}, {1e9, 0}, "robot_radius = 1e+09 m: outside its bounds"},
    {"defense over the field", {0.8, 0}, {2.9, 0}, "field.defense_radius = 2.9 m"},
    {"tiny field", {6.05, 4.05}, {0.3, 0.3}, "field.length = 0.3 m"},
    {"substeps", {0.05, 0}, {0.0503, 0}, "decision_step = 0.0503 s: must be a whole number"},
    {"step count", {10.0, 0}, {1e300, 0}, "episode_limit = 1e+300 s"},
    {"keeper limits", {2.0, 0}, {0.0, 0}, "keeper_max_speed = 0 m/s"},
    {"discount", {0.95, 0}, {0.0, 0}, "train.gamma = 0"},
};
#define N_CRAFTED (sizeof crafted_files / sizeof crafted_files[0])

static void write_crafted(const char *path, const crafted *c)
{
    fx_make_weights(path, 1, 31, SSLRL_FIELD_PAPER);
    for (int k = 0; k < 2 && c->from[k] != 0; k++)
        if (sslrl_test_patch_weights(path, c->from[k], c->to[k]) < 1)
            fail_msg("%s: %g is not in the file", c->cls, c->from[k]);
}

/* Replaces path by a FIFO, as a careless `mkfifo exp1.sslrlw` would. */
static void write_fifo(const char *path)
{
    unlink(path);
    assert_int_equal(mkfifo(path, 0644), 0);
}

static int count_in_log(const fixture *f, const char *what)
{
    int n = 0;
    const char *log = fx_server_log(f);
    for (const char *p = log; (p = strstr(p, what)); p++)
        n++;
    return n;
}

/* Waits until the log says `what` more than `before` times. */
static void wait_log_count(const fixture *f, const char *what, int before, double timeout_s)
{
    double end = fx_now_s() + timeout_s;
    while (fx_now_s() < end && count_in_log(f, what) <= before)
        fx_sleep_ms(10);
    if (count_in_log(f, what) <= before)
        fail_msg("the server log does not say '%s' (again) within %.0f s:\n%s", what, timeout_s,
                 fx_server_log(f));
}

/* Every crafted file, and a FIFO named like a weights file, is refused at
 * start with the field and the bound (before the fix: ODE aborted, or the
 * loader hung on the FIFO for ever). */
static void test_crafted_weights_refused_at_start(void **state)
{
    fixture *f = *state;
    char p1[256];
    fx_weights_path(f, 1, p1, sizeof p1);
    for (size_t i = 0; i < N_CRAFTED; i++) {
        write_crafted(p1, &crafted_files[i]);
        int rc = run_to_exit(f, NULL, NULL);
        if (rc != 1)
            fail_msg("%s: exit %d, want 1; log:\n%s", crafted_files[i].cls, rc, fx_server_log(f));
        expect_log(f, "refusing to start");
        expect_log(f, crafted_files[i].reason);
    }
    write_fifo(p1);
    double t0 = fx_now_s();
    assert_int_equal(run_to_exit(f, NULL, NULL), 1);
    expect_log(f, "exp1.sslrlw: not a regular file");
    assert_true(fx_now_s() - t0 < 10);
    unlink(p1);
}

/* A SIGHUP with any crafted file (or a FIFO) in place keeps the server
 * serving the old weights, decision for decision (before the fix, the
 * first crafted file killed the running server). */
static void test_crafted_weights_keep_old_on_reload(void **state)
{
    fixture *f = *state;
    char p1[256];
    fx_weights_path(f, 1, p1, sizeof p1);
    fx_make_weights(p1, 1, 41, SSLRL_FIELD_PAPER);
    fx_load_local(f, 1);
    fx_start_server(f, NULL);
    sslrl_state s;
    fx_start_state(f, 1, 5, &s);
    sslrl_skill_request_t rq;
    fx_request_from_state(&s, 1, 0, 1, &rq);
    sslrl_skill_reply_t rp = fx_rpc(f, &rq);
    fx_expect_same_decision(f, 1, &s, &rp);
    const double old_value = rp.value;
    for (size_t i = 0; i <= N_CRAFTED; i++) {
        const char *cls = i < N_CRAFTED ? crafted_files[i].cls : "fifo";
        if (i < N_CRAFTED)
            write_crafted(p1, &crafted_files[i]);
        else
            write_fifo(p1);
        int before = count_in_log(f, "reload refused");
        kill(f->pid, SIGHUP);
        wait_log_count(f, "reload refused", before, 10);
        expect_log(f, i < N_CRAFTED ? crafted_files[i].reason : "not a regular file");
        int st;
        if (waitpid(f->pid, &st, WNOHANG) == f->pid) {
            f->pid = 0;
            fail_msg("%s: the server died on the reload; log:\n%s", cls, fx_server_log(f));
        }
        rp = fx_rpc(f, &rq);
        fx_expect_same_decision(f, 1, &s, &rp); /* the old net, still */
        assert_memory_equal(&rp.value, &old_value, sizeof old_value);
    }
    unlink(p1);
}

static int sigterm_blocked(pid_t pid)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *fp = fopen(path, "r");
    int blocked = 0;
    while (fp && fgets(line, sizeof line, fp))
        if (!strncmp(line, "SigBlk:", 7))
            blocked = (strtoull(line + 7, NULL, 16) >> (SIGTERM - 1)) & 1;
    if (fp)
        fclose(fp);
    return blocked;
}

static int wait_exit(pid_t pid, double timeout_s, double *took_s)
{
    double t0 = fx_now_s();
    int st = 0;
    while (fx_now_s() - t0 < timeout_s) {
        if (waitpid(pid, &st, WNOHANG) == pid) {
            *took_s = fx_now_s() - t0;
            return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        }
        fx_sleep_ms(1);
    }
    kill(pid, SIGKILL);
    waitpid(pid, NULL, 0);
    *took_s = fx_now_s() - t0;
    return -1;
}

/* SIGTERM while the server starts (before its weights are in) still ends
 * it with exit 0 and the summary: the signals are blocked from its first
 * instruction and read at once. */
static void test_sigterm_while_starting(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 900);
    for (int k = 0; k < 5; k++) {
        unlink(f->log);
        pid_t pid = fx_spawn_server_args(f, NULL, NULL);
        double end = fx_now_s() + 5;
        while (fx_now_s() < end && !sigterm_blocked(pid))
            fx_sleep_ms(0.05);
        if (k % 2)
            kill(pid, SIGHUP); /* ignored while starting */
        kill(pid, SIGTERM);
        double took;
        int rc = wait_exit(pid, 10, &took);
        if (rc != 0)
            fail_msg("SIGTERM at start: exit %d, want 0; log:\n%s", rc, fx_server_log(f));
        expect_log(f, "summary");
    }
}

/* Floods the server at `rate` requests/s of 6 robots for up to `seconds`,
 * calling `each` (may be NULL) every 10 ms until it returns nonzero.
 * Returns the requests sent. */
static int64_t flood_for(fixture *f, double rate, double seconds,
                         int (*each)(fixture *, void *), void *ctx)
{
    /* The slowest decisions there are: the robot touches the ball, facing
     * it, so every action's lookahead is a full contact rollout. */
    sslrl_state s[6];
    sslrl_skill_request_t rq[6];
    for (int r = 0; r < 6; r++) {
        fx_start_state(f, 1 + r, (uint64_t)(60 + r), &s[r]);
        double h = atan2(-s[r].ball[1], f->params.field.length / 2 - s[r].ball[0]);
        double d = f->params.robot_radius + f->params.ball_radius + 0.002;
        s[r].robot[0] = s[r].ball[0] - d * cos(h);
        s[r].robot[1] = s[r].ball[1] - d * sin(h);
        s[r].robot[2] = h;
        fx_request_from_state(&s[r], 1 + r, r, 1, &rq[r]);
    }
    double t0 = fx_now_s(), next_each = t0;
    int64_t sent = 0;
    while (fx_now_s() - t0 < seconds) {
        double due = (fx_now_s() - t0) * rate;
        while (sent < due) {
            fx_send_request(f, &rq[sent % 6]);
            sent++;
        }
        while (lcm_handle_timeout(f->rx, 0) > 0) {
        }
        f->n_replies = 0; /* only the server's behaviour matters here */
        if (each && fx_now_s() >= next_each) {
            if (each(f, ctx))
                break;
            next_each += 0.01;
        }
        fx_sleep_ms(0.2);
    }
    return sent;
}

typedef struct storm {
    double t0, hup_every, next_hup, handled_at;
    int hups, before, status;
    const char *wait_for; /* a log line, or NULL to wait for the exit */
} storm;

/* Sends SIGHUPs on schedule; stops the flood once the log shows
 * wait_for again (or, without it, once the server has exited). */
static int storm_step(fixture *f, void *ctx)
{
    storm *st = ctx;
    double t = fx_now_s();
    if (st->hup_every > 0 && t >= st->next_hup) {
        kill(f->pid, SIGHUP);
        st->hups++;
        st->next_hup += st->hup_every;
    }
    if (st->wait_for) {
        if (st->handled_at == 0 && count_in_log(f, st->wait_for) > st->before)
            st->handled_at = t;
        return 0;
    }
    int ws;
    if (waitpid(f->pid, &ws, WNOHANG) == f->pid) {
        st->status = WIFEXITED(ws) ? WEXITSTATUS(ws) : 128 + WTERMSIG(ws);
        st->handled_at = t;
        f->pid = 0;
        return 1;
    }
    return 0;
}

/* Signals under a flood that keeps the one decision thread always busy:
 * a SIGHUP is taken at once and its reload runs beside the decisions, a
 * storm of SIGHUPs leaves the server serving, and SIGTERM ends it with
 * exit 0 and the summary while the flood goes on (before the fix the
 * signals waited until no request was left, which under a flood is never). */
static void test_signal_storm_under_flood(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 950);
    const char *one[] = {"--threads", "1", NULL};
    fx_start_server(f, one);
    /* 30x the nominal rate; 5x under the sanitizers, whose decisions are
     * ten times slower */
    const double rate = 6 * 60.0 * (fx_sanitized() ? 5 : 30), budget = fx_sanitized() ? 3.0 : 1.0;

    /* one SIGHUP in a flood */
    storm st = {.hup_every = 0, .wait_for = "SIGHUP: reloading"};
    st.before = count_in_log(f, st.wait_for);
    kill(f->pid, SIGHUP);
    st.t0 = fx_now_s();
    flood_for(f, rate, 1.0, storm_step, &st);
    if (st.handled_at == 0 || st.handled_at - st.t0 > budget)
        fail_msg("SIGHUP under a flood not taken within %.1f s; log:\n%s", budget,
                 fx_server_log(f));
    double hup_ms = (st.handled_at - st.t0) * 1000;

    /* a storm: a SIGHUP every 20 ms for 1 s */
    storm hs = {.hup_every = 0.02, .wait_for = "reloaded 6 weights files"};
    hs.before = count_in_log(f, hs.wait_for);
    hs.t0 = hs.next_hup = fx_now_s();
    int64_t sent = flood_for(f, rate, 1.0, storm_step, &hs);
    wait_log_count(f, "reloaded 6 weights files", hs.before, fx_sanitized() ? 20 : 5);
    sslrl_state fresh;
    fx_start_state(f, 3, 78, &fresh);
    sslrl_skill_request_t frq;
    fx_request_from_state(&fresh, 3, 13, 1, &frq);
    /* sent again every 0.5 s, as a DMM would: under the sanitizers the LCM
     * queue the flood filled may still be full and drop it */
    sslrl_skill_reply_t rp;
    int got = fx_ask_until(f, &frq, 500, fx_sanitized() ? 60 : 5, &rp);
    if (!got) {
        fprintf(stderr, "%s", fx_server_log(f));
        fail_msg("no reply to a fresh request after the storm (log above)");
    }
    fx_expect_same_decision(f, 3, &fresh, &rp);

    /* SIGTERM in a flood, with SIGHUPs still coming */
    storm ts = {.hup_every = 0.05};
    kill(f->pid, SIGTERM);
    ts.t0 = ts.next_hup = fx_now_s();
    flood_for(f, rate, 10.0, storm_step, &ts);
    if (f->pid) {
        fx_stop_server(f, SIGKILL);
        fail_msg("SIGTERM under a flood: still running after 10 s; log:\n%s", fx_server_log(f));
    }
    if (ts.status != 0)
        fail_msg("SIGTERM under a flood: exit %d, want 0; log:\n%s", ts.status, fx_server_log(f));
    expect_log(f, "summary");
    double term_s = ts.handled_at - ts.t0;
    if (term_s > budget)
        fail_msg("SIGTERM under a flood took %.2f s to stop the server (budget %.1f s)", term_s,
                 budget);
    print_message("storm: SIGHUP taken after %.0f ms in a flood; %lld requests and %d SIGHUPs "
                  "in 1 s; SIGTERM to exit %.0f ms\n", hup_ms, (long long)sent, hs.hups,
                  term_s * 1000);
}

/* Writes an untrained net of the given hidden sizes for experiment e. */
static void make_wide_weights(const char *path, int e, int width, int hidden_layers)
{
    sslrl_experiment ex;
    assert_int_equal(sslrl_experiment_get(e, &ex), SSLRL_OK);
    int sizes[8] = {ex.n_features};
    for (int l = 1; l <= hidden_layers; l++)
        sizes[l] = width;
    sizes[hidden_layers + 1] = 1;
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(hidden_layers + 2, sizes, 1, 5, &m), SSLRL_OK);
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    meta.experiment = e;
    sslrl_world_params_default(&meta.world, SSLRL_FIELD_PAPER);
    meta.train.gamma = 0.95;
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    sslrl_mlp_destroy(m);
}

/* A reload reads and checks the files beside the decisions: requests sent
 * while a 17 MB weights file loads are answered as fast as any (before the
 * fix, intake stopped for the whole load). */
static void test_reload_keeps_intake(void **state)
{
    fixture *f = *state;
    if (getenv("SSLRL_TSAN")) { /* a timing test: its warm-ups of 1024-wide nets take minutes there */
        print_message("SKIPPED under ThreadSanitizer\n");
        skip();
    }
    char p1[256], p2[256];
    fx_weights_path(f, 1, p1, sizeof p1);
    fx_weights_path(f, 2, p2, sizeof p2);
    fx_make_weights(p1, 1, 51, SSLRL_FIELD_PAPER);
    fx_load_local(f, 1);
    make_wide_weights(p2, 2, 1024, 2); /* 2 x 1024 hidden units: 8.5 MB */
    fx_start_server(f, NULL);
    make_wide_weights(p2, 2, 1024, 3); /* the new file: 17 MB */
    struct stat st;
    assert_int_equal(stat(p2, &st), 0);
    sslrl_state s;
    fx_start_state(f, 1, 9, &s);
    sslrl_skill_request_t rq;
    fx_request_from_state(&s, 1, 0, 1, &rq);
    (void)fx_rpc(f, &rq);
    int before = count_in_log(f, "reloaded 2 weights files");
    kill(f->pid, SIGHUP);
    double t_hup = fx_now_s(), worst_ms = 0, end = fx_now_s() + (fx_sanitized() ? 60 : 20);
    int n = 0;
    while (count_in_log(f, "reloaded 2 weights files") <= before && fx_now_s() < end) {
        double t0 = fx_now_s();
        sslrl_skill_reply_t rp = fx_rpc(f, &rq);
        double ms = (fx_now_s() - t0) * 1000;
        fx_expect_same_decision(f, 1, &s, &rp);
        if (ms > worst_ms)
            worst_ms = ms;
        n++;
        fx_sleep_ms(2);
    }
    assert_true(count_in_log(f, "reloaded 2 weights files") > before);
    double load_ms = (fx_now_s() - t_hup) * 1000;
    print_message("reload of %.1f MB took ~%.0f ms; %d requests meanwhile, slowest round trip "
                  "%.1f ms\n", st.st_size / 1e6, load_ms, n, worst_ms);
    assert_true(n >= 1);
    if (!fx_sanitized() && worst_ms > 100)
        fail_msg("a request during the reload took %.1f ms (the load took %.0f ms)", worst_ms,
                 load_ms);
}

/* --rt-priority: SCHED_FIFO threads decide exactly as before; without the
 * privilege the server refuses to start and says why. */
static void test_rt_priority(void **state)
{
    fixture *f = *state;
    fx_write_all_weights(f, 1000);
    const char *args[] = {"--rt-priority", "5", NULL};
    unlink(f->log);
    pid_t pid = fx_spawn_server_args(f, args, NULL);
    fx_sleep_ms(300);
    int st;
    if (waitpid(pid, &st, WNOHANG) == pid) {
        assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 1);
        expect_log(f, "--rt-priority");
        print_message("SKIPPED the real-time part: %s", fx_server_log(f));
        return;
    }
    kill(pid, SIGTERM);
    waitpid(pid, &st, 0);
    assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
    fx_start_server(f, args);
    sslrl_state s;
    fx_start_state(f, 3, 4, &s);
    sslrl_skill_request_t rq;
    fx_request_from_state(&s, 3, 1, 1, &rq);
    sslrl_skill_reply_t rp = fx_rpc(f, &rq);
    fx_expect_same_decision(f, 3, &s, &rp);
}

/* Runs the shell command cmd with its output into the file out, and
 * that output into text; returns system()'s status. */
static int run_into(const char *cmd, const char *out, char *text, size_t n)
{
    char full[1400];
    snprintf(full, sizeof full, "%s >%s 2>&1", cmd, out);
    int rc = system(full);
    text[0] = 0;
    FILE *fp = fopen(out, "r");
    if (fp) {
        size_t got = fread(text, 1, n - 1, fp);
        text[got] = 0;
        fclose(fp);
    }
    return rc;
}

/* Runs build/bin/sslrl-latency ARGS on the fixture's URLs, its output into
 * text; returns its exit status (-1 if it did not exit). */
static int run_latency(const fixture *f, const char *args, char *text, size_t n)
{
    const char *build = getenv("SSLRL_BUILD") ? getenv("SSLRL_BUILD") : "build";
    char cmd[1024], out[256];
    snprintf(out, sizeof out, "%s/latency.out", f->dir);
    snprintf(cmd, sizeof cmd, "%s/bin/sslrl-latency --request-url '%s' --reply-url '%s' %s", build,
             f->rq_url, f->rp_url, args);
    int rc = run_into(cmd, out, text, n);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

/* LCM alone: sslrl-echo answers each request at once, OK with action 0
 * and the request's own robot, seq and clock; sslrl-latency against it
 * counts one robot's replies at 60 Hz, and its per-request overhead
 * (rtt - dec) is then the round trip itself. With --hold-us the reply
 * comes after that long and says so. Bad options are refused. */
static void test_echo_and_latency_bench(void **state)
{
    fixture *f = *state;
    const char *build = getenv("SSLRL_BUILD") ? getenv("SSLRL_BUILD") : "build";
    char cmd[512];
    snprintf(cmd, sizeof cmd, "%s/bin/sslrl-echo --rt-priority 0 2>/dev/null", build);
    int rc = system(cmd);
    assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) == 2);

    fx_write_all_weights(f, 900);
    const char *secs[] = {"--seconds", "30", NULL};
    f->pid = fx_spawn(f, "sslrl-echo", secs, NULL);
    sslrl_state s;
    fx_start_state(f, 2, 7, &s);
    sslrl_skill_request_t rq;
    fx_request_from_state(&s, 2, 4, 1, &rq);
    sslrl_skill_reply_t rp;
    if (!fx_ask_until(f, &rq, 100, 10, &rp))
        fail_msg("sslrl-echo did not answer; log:\n%s", fx_server_log(f));
    assert_int_equal(rp.status, ST_OK);
    assert_int_equal(rp.action, 0);
    assert_int_equal(rp.robot_id, 4);
    assert_int_equal(rp.skill, 2);
    assert_int_equal(rp.timestamp_us, rq.timestamp_us);
    assert_int_equal(rp.compute_us, 0);

    char text[8192], args[512];
    snprintf(args, sizeof args, "--weights %s --robots 0", f->weights);
    assert_int_equal(run_latency(f, args, text, sizeof text), 2);
    snprintf(args, sizeof args, "--weights %s --robots 1 --seconds 1 --flat-seconds 0", f->weights);
    if (run_latency(f, args, text, sizeof text) != 0)
        fail_msg("sslrl-latency failed:\n%s", text);
    const char *row = strstr(text, "\n1x 60 Hz");
    if (!row)
        fail_msg("no \"1x 60 Hz\" row:\n%s", text);
    long long replies, misses, lost;
    double per_s, rtt[4], dec[3], gap, over;
    int got = sscanf(row + 1 + 14, "%lld %lf %lf %lf %lf %lf | %lf %lf %lf | %lf %lf %lld %lld",
                     &replies, &per_s, &rtt[0], &rtt[1], &rtt[2], &rtt[3], &dec[0], &dec[1], &dec[2],
                     &gap, &over, &misses, &lost);
    if (got != 13)
        fail_msg("cannot read the row (%d fields):\n%s", got, text);
    if (replies < 50 || replies > 61 || lost != 0)
        fail_msg("one robot at 60 Hz for 1 s: %lld replies, %lld lost:\n%s", replies, lost, text);
    assert_true(dec[0] == 0 && dec[1] == 0 && dec[2] == 0);
    assert_true(rtt[0] > 0 && rtt[0] <= rtt[1] && rtt[1] <= rtt[2] && rtt[2] <= rtt[3]);
    assert_true(over == rtt[1] && gap == rtt[1]);

    /* --hold-us: the reply waits for a busy core and says how long (the
     * bench's replies, which this client saw too, set aside first) */
    fx_stop_server(f, SIGTERM);
    fx_pump(f, 50);
    f->n_replies = 0;
    const char *hold[] = {"--seconds", "30", "--hold-us", "3000", NULL};
    f->pid = fx_spawn(f, "sslrl-echo", hold, NULL);
    if (!fx_ask_until(f, &rq, 100, 10, &rp))
        fail_msg("sslrl-echo --hold-us did not answer; log:\n%s", fx_server_log(f));
    assert_int_equal(rp.status, ST_OK);
    if (rp.compute_us < 3000 || rp.compute_us >= 1000000)
        fail_msg("--hold-us 3000: compute_us %d", (int)rp.compute_us);
}

/* Runs examples/dmm_example.py with the bindings in DIR/py and ARGS against
 * the fixture's server; its output into text. Returns system()'s status. */
static int run_example(const fixture *f, const char *py, const char *args, char *text, size_t n)
{
    char cmd[1024], out[256];
    snprintf(out, sizeof out, "%s/python.out", f->dir);
    snprintf(cmd, sizeof cmd,
             "PYTHONPATH=%s/py %s examples/dmm_example.py --request-url '%s' --reply-url '%s' %s",
             f->dir, py, f->rq_url, f->rp_url, args);
    return run_into(cmd, out, text, n);
}

/* run_example(), failing the test with the example's output unless it exits 0. */
static void run_example_ok(const fixture *f, const char *py, const char *args, char *text, size_t n)
{
    int rc = run_example(f, py, args, text, n);
    if (rc != 0)
        fail_msg("dmm_example.py %s failed (%d):\n%s", args, rc, text);
}

static void expect_text(const char *text, const char *want)
{
    if (!strstr(text, want))
        fail_msg("the example did not print \"%s\":\n%s", want, text);
}

/* examples/dmm_example.py, with bindings lcm-gen -p makes from the lcm/ files,
 * sends one robot's state and prints the command and, where the weights
 * carry a calibration (even experiments here), the chance of a goal; then
 * chooses a shooter of two robots, by their values without a calibration
 * and by their chances with one. */
static void test_python_dmm_example(void **state)
{
    fixture *f = *state;
    if (access("examples/dmm_example.py", R_OK) != 0 || access("lcm/skill_request_t.lcm", R_OK))
        fail_msg("run the tests from the repository root (examples/, lcm/ not found)");
    /* The virtual environment `make venv` makes (tests/requirements.txt);
     * never the system's python3, whose `import lcm` could find anything. */
    const char *py = getenv("SSLRL_PYTHON");
    if (!py || !*py)
        py = "build/venv/bin/python";
    if (access(py, X_OK) != 0)
        fail_msg("%s is missing: `make venv` (or make test) makes it", py);
    fx_write_all_weights(f, 800);
    fx_start_server(f, NULL);
    char cmd[1024], text[4096];
    snprintf(cmd, sizeof cmd, "mkdir -p %s/py && lcm-gen -p --ppath %s/py lcm/*.lcm >/dev/null",
             f->dir, f->dir);
    if (system(cmd) != 0)
        fail_msg("lcm-gen -p failed: %s", cmd);
    run_example_ok(f, py, "--skill 3 --robot 5", text, sizeof text);
    expect_text(text, "status 0 (ok)");
    expect_text(text, "robot 5");
    expect_text(text, "action");
    expect_text(text, "no value calibration");
    run_example_ok(f, py, "--skill 4 --robot 2", text, sizeof text);
    expect_text(text, "chance of a goal");
    expect_text(text, "s to the skill's end");

    /* --choose-shooter: robot 1, at the ball facing the goal, has the kick
     * the lookahead follows into the goal (value 0, known dynamics, whatever
     * the net); robot 0, half a metre away, cannot do better than a step. */
    run_example_ok(f, py, "--skill 1 --choose-shooter", text, sizeof text);
    expect_text(text, "robot 1: value 0.0000, kick yes");
    expect_text(text, "robot 1 shoots (the lower value)");
    run_example_ok(f, py, "--skill 4 --choose-shooter", text, sizeof text);
    expect_text(text, "robot 0: value");
    expect_text(text, ", chance of a goal ");
    expect_text(text, "shoots (the higher chance of a goal)");
}
int main(void)
{
    signal(SIGPIPE, SIG_IGN);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_round_trip_each_experiment, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_several_robots_interleaved, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_newest_first, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_deadline_status, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_bad_input, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_flood, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_bad_weights_refused, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_signals_stop_cleanly, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_split_decisions, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_sighup_reload, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_crafted_weights_refused_at_start, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_crafted_weights_keep_old_on_reload, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_sigterm_while_starting, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_signal_storm_under_flood, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_reload_keeps_intake, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_rt_priority, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_echo_and_latency_bench, fx_setup, fx_teardown),
        cmocka_unit_test_setup_teardown(test_python_dmm_example, fx_setup, fx_teardown),
    };
    if (getenv("SSLRL_TEST_FILTER")) /* e.g. SSLRL_TEST_FILTER='*storm*' */
        cmocka_set_test_filter(getenv("SSLRL_TEST_FILTER"));
    return cmocka_run_group_tests_name("server", tests, NULL, NULL);
}
