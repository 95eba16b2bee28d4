/* sslrl-server over real LCM (udpm:// in the private network namespace
 * tests/netns-run makes): the real binary, $SSLRL_BUILD/bin/sslrl-server,
 * runs as a subprocess on untrained weights this test writes into a
 * temporary directory, and a client here talks to it.
 *
 * The server's decisions are compared bit for bit with the same lookahead
 * run in this process on the same weights file: the server path must
 * change nothing. Each test uses its own pair of ports.
 */
#include <errno.h>
#include <fcntl.h>
#include <lcm/lcm.h>
#include <math.h>
#include <setjmp.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/mlp.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "sslrl/world.h"
#include "sslrl_server_stats_t.h"
#include "sslrl_skill_reply_t.h"
#include "sslrl_skill_request_t.h"

/* The server's request validation and its histograms, tested in process
 * as well (the binary links only libsslrl and the LCM types). */
#include "../server/service.c"
#include "../server/stats.c"
#include "sslrl_dmm.h"

extern char **environ;

#define ST_OK SSLRL_SKILL_REPLY_T_STATUS_OK
#define ST_SUPERSEDED SSLRL_SKILL_REPLY_T_STATUS_SUPERSEDED
#define ST_DEADLINE SSLRL_SKILL_REPLY_T_STATUS_DEADLINE
#define ST_LATE SSLRL_SKILL_REPLY_T_STATUS_LATE
#define ST_BAD_NUMBER SSLRL_SKILL_REPLY_T_STATUS_BAD_NUMBER
#define ST_OFF_FIELD SSLRL_SKILL_REPLY_T_STATUS_OFF_FIELD
#define ST_UNKNOWN_ROBOT SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_ROBOT
#define ST_UNKNOWN_SKILL SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_SKILL
#define ST_TERMINAL SSLRL_SKILL_REPLY_T_STATUS_TERMINAL
#define ST_BAD_REQUEST SSLRL_SKILL_REPLY_T_STATUS_BAD_REQUEST

#define MAX_REPLIES 8192

/* ---- fixture: a temporary directory, a server process, a client ---------- */

typedef struct fixture {
    char dir[128];
    char weights[160];  /* dir/weights */
    char log[160];      /* the server's stderr */
    char rq_url[96], rp_url[96];
    pid_t pid;
    lcm_t *rx, *tx;
    lcm_subscription_t *sub_reply, *sub_stats;
    sslrl_skill_reply_t replies[MAX_REPLIES];
    int n_replies;
    int64_t replies_seen;
    sslrl_server_stats_t stats; /* the latest, with by_status copied */
    int64_t stats_by_status[16];
    int n_stats;
    int64_t next_seq;
    sslrl_skill *local[SSLRL_EXPERIMENT_MAX + 1];
    sslrl_world_params params;
} fixture;

static int next_port = 7710;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void sleep_ms(double ms)
{
    struct timespec ts = {(time_t)(ms / 1000), (long)(fmod(ms, 1000) * 1e6)};
    nanosleep(&ts, NULL);
}

static int sanitized(void)
{
    const char *v = getenv("SSLRL_SANITIZED");
    return v && *v && strcmp(v, "0") != 0;
}

/* Writes an untrained net for experiment e to path. */
static void make_weights(const char *path, int e, uint64_t seed, sslrl_field_preset preset)
{
    sslrl_experiment ex;
    assert_int_equal(sslrl_experiment_get(e, &ex), SSLRL_OK);
    int sizes[4] = {ex.n_features, 32, 32, 1};
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(4, sizes, 1, seed, &m), SSLRL_OK);
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    meta.experiment = e;
    sslrl_world_params_default(&meta.world, preset);
    meta.train.seed = seed;
    meta.train.gamma = 0.95;
    meta.train.epsilon = 0.1;
    meta.train.epsilon_min = 0.01;
    meta.train.lr = 1e-3;
    meta.train.epochs = 10;
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    sslrl_mlp_destroy(m);
}

static void weights_path(const fixture *f, int e, char *out, size_t n)
{
    snprintf(out, n, "%s/exp%d.sslrlw", f->weights, e);
}

/* (Re)builds the local reference skill of experiment e from its file. */
static void load_local(fixture *f, int e)
{
    char path[256], err[256] = "";
    weights_path(f, e, path, sizeof path);
    sslrl_skill_destroy(f->local[e]);
    f->local[e] = NULL;
    if (sslrl_skill_load(path, e, &f->local[e], NULL, err, sizeof err) != SSLRL_OK)
        fail_msg("%s", err);
}

static void on_reply(const lcm_recv_buf_t *rb, const char *ch, void *user)
{
    (void)ch;
    fixture *f = user;
    sslrl_skill_reply_t rp;
    if (sslrl_skill_reply_t_decode(rb->data, 0, (int)rb->data_size, &rp) < 0)
        return;
    f->replies_seen++;
    if (f->n_replies < MAX_REPLIES)
        f->replies[f->n_replies++] = rp;
}

static void on_stats(const lcm_recv_buf_t *rb, const char *ch, void *user)
{
    (void)ch;
    fixture *f = user;
    sslrl_server_stats_t s;
    if (sslrl_server_stats_t_decode(rb->data, 0, (int)rb->data_size, &s) < 0)
        return;
    f->stats = s;
    int n = s.n_status < 16 ? s.n_status : 16;
    memcpy(f->stats_by_status, s.replies_by_status, (size_t)n * sizeof(int64_t));
    f->stats.replies_by_status = f->stats_by_status;
    sslrl_server_stats_t_decode_cleanup(&s);
    f->n_stats++;
}

static int setup(void **state)
{
    static fixture fx;
    fixture *f = &fx;
    memset(f, 0, sizeof *f);
    snprintf(f->dir, sizeof f->dir, "/tmp/sslrl-test-server-XXXXXX");
    if (!mkdtemp(f->dir))
        return -1;
    snprintf(f->weights, sizeof f->weights, "%.120s/weights", f->dir);
    snprintf(f->log, sizeof f->log, "%.120s/server.log", f->dir);
    mkdir(f->weights, 0755);
    int port = next_port;
    next_port += 2;
    snprintf(f->rq_url, sizeof f->rq_url, "udpm://239.255.76.67:%d?ttl=0", port);
    snprintf(f->rp_url, sizeof f->rp_url, "udpm://239.255.76.67:%d?ttl=0", port + 1);
    f->rx = lcm_create(f->rp_url);
    f->tx = lcm_create(f->rq_url);
    if (!f->rx || !f->tx)
        return -1;
    f->sub_reply = lcm_subscribe(f->rx, "SSLRL_REPLY", on_reply, f);
    f->sub_stats = lcm_subscribe(f->rx, "SSLRL_STATS", on_stats, f);
    lcm_subscription_set_queue_capacity(f->sub_reply, 4096);
    sslrl_world_params_default(&f->params, SSLRL_FIELD_PAPER);
    f->next_seq = 1;
    *state = f;
    return 0;
}

static void stop_server(fixture *f, int sig)
{
    if (f->pid <= 0)
        return;
    kill(f->pid, sig);
    for (int i = 0; i < 2000; i++) {
        int st;
        if (waitpid(f->pid, &st, WNOHANG) == f->pid) {
            f->pid = 0;
            return;
        }
        sleep_ms(5);
    }
    kill(f->pid, SIGKILL);
    waitpid(f->pid, NULL, 0);
    f->pid = 0;
}

static int teardown(void **state)
{
    fixture *f = *state;
    stop_server(f, SIGTERM);
    for (int e = 0; e <= SSLRL_EXPERIMENT_MAX; e++)
        sslrl_skill_destroy(f->local[e]);
    lcm_destroy(f->rx);
    lcm_destroy(f->tx);
    char cmd[256];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", f->dir);
    if (system(cmd) != 0)
        fprintf(stderr, "could not remove %s\n", f->dir);
    return 0;
}

/* Starts the server with the fixture's URLs, the options `opts` and the
 * weights paths `paths` (both NULL-terminated; paths NULL: the fixture's
 * weights directory); stderr and stdout go to f->log. */
static pid_t spawn_server_args(fixture *f, const char *const *opts, const char *const *paths)
{
    const char *build = getenv("SSLRL_BUILD") ? getenv("SSLRL_BUILD") : "build";
    char bin[256];
    snprintf(bin, sizeof bin, "%s/bin/sslrl-server", build);
    const char *argv[40];
    int n = 0;
    argv[n++] = bin;
    argv[n++] = "--request-url";
    argv[n++] = f->rq_url;
    argv[n++] = "--reply-url";
    argv[n++] = f->rp_url;
    for (int i = 0; opts && opts[i] && n < 30; i++)
        argv[n++] = opts[i];
    if (!paths)
        argv[n++] = f->weights;
    for (int i = 0; paths && paths[i] && n < 38; i++)
        argv[n++] = paths[i];
    argv[n] = NULL;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 2, f->log, O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 2, 1);
    pid_t pid;
    int rc = posix_spawn(&pid, bin, &fa, NULL, (char *const *)argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0)
        fail_msg("cannot start %s: %s", bin, strerror(rc));
    return pid;
}

/* The server's log so far (static buffer). */
static const char *server_log(const fixture *f)
{
    static char buf[65536];
    buf[0] = 0;
    FILE *fp = fopen(f->log, "r");
    if (fp) {
        size_t n = fread(buf, 1, sizeof buf - 1, fp);
        buf[n] = 0;
        fclose(fp);
    }
    return buf;
}

/* ---- requests ---------------------------------------------------------------- */

static void request_from_state(const sslrl_state *s, int e, int robot, int sign,
                               sslrl_skill_request_t *rq)
{
    sslrl_dmm_robot r;
    memset(&r, 0, sizeof r);
    sslrl_dmm_begin(&r, robot, e, sign);
    sslrl_dmm_sync(&r, s);
    sslrl_state view = *s;
    if (sign < 0)
        sslrl_state_mirror(s, &view);
    sslrl_dmm_fill_request(&r, &view, 0, rq);
    rq->seq = 0; /* send_request numbers it */
}

static void start_state(const fixture *f, int e, uint64_t i, sslrl_state *s)
{
    sslrl_experiment ex;
    sslrl_experiment_get(e, &ex);
    assert_int_equal(sslrl_experiment_start(&ex, &f->params, SSLRL_TEST_SEED_BASE + i, s),
                     SSLRL_OK);
}

static int64_t send_request(fixture *f, sslrl_skill_request_t *rq)
{
    rq->seq = f->next_seq++;
    rq->timestamp_us = 1000 + rq->seq;
    assert_int_equal(sslrl_skill_request_t_publish(f->tx, "SSLRL_REQUEST", rq), 0);
    return rq->seq;
}

/* Pumps LCM for up to ms milliseconds (or until `until` returns 1). */
static void pump(fixture *f, double ms)
{
    double end = now_s() + ms / 1000;
    for (;;) {
        double left = (end - now_s()) * 1000;
        if (left <= 0)
            break;
        lcm_handle_timeout(f->rx, (int)ceil(left));
    }
}

/* Takes the reply to seq out of the buffer, waiting up to timeout_ms. */
static int wait_reply(fixture *f, int64_t seq, double timeout_ms, sslrl_skill_reply_t *out)
{
    double end = now_s() + timeout_ms / 1000;
    for (;;) {
        for (int i = 0; i < f->n_replies; i++) {
            if (f->replies[i].seq == seq) {
                *out = f->replies[i];
                f->replies[i] = f->replies[--f->n_replies];
                return 1;
            }
        }
        double left = (end - now_s()) * 1000;
        if (left <= 0)
            return 0;
        lcm_handle_timeout(f->rx, left < 1 ? 1 : (int)left);
    }
}

static sslrl_skill_reply_t rpc(fixture *f, sslrl_skill_request_t *rq)
{
    sslrl_skill_reply_t rp;
    int64_t seq = send_request(f, rq);
    if (!wait_reply(f, seq, 5000, &rp))
        fail_msg("no reply to request %lld within 5 s; server log:\n%s", (long long)seq,
                 server_log(f));
    assert_int_equal(rp.robot_id, rq->robot_id);
    assert_int_equal(rp.timestamp_us, rq->timestamp_us);
    assert_int_equal(rp.skill, rq->skill);
    return rp;
}

/* Starts the server and waits until it answers (a probe for robot -1).
 * Unless a test sets its own, the server gets a generous deadline (1 s):
 * the tests check decisions, not timing, and must pass on a loaded machine
 * and under the sanitizers. */
static void start_server(fixture *f, const char *const *extra)
{
    const char *opts[24];
    int n = 0, has_deadline = 0;
    for (int i = 0; extra && extra[i] && n < 20; i++) {
        has_deadline |= !strcmp(extra[i], "--deadline-ms");
        opts[n++] = extra[i];
    }
    if (!has_deadline) {
        opts[n++] = "--deadline-ms";
        opts[n++] = "1000";
    }
    opts[n] = NULL;
    f->pid = spawn_server_args(f, opts, NULL);
    double end = now_s() + (sanitized() ? 30 : 10);
    sslrl_skill_request_t probe;
    memset(&probe, 0, sizeof probe);
    probe.robot_id = -1;
    probe.skill = 1;
    while (now_s() < end) {
        int st;
        if (waitpid(f->pid, &st, WNOHANG) == f->pid) {
            f->pid = 0;
            fail_msg("the server exited at start; log:\n%s", server_log(f));
        }
        sslrl_skill_reply_t rp;
        int64_t seq = send_request(f, &probe);
        if (wait_reply(f, seq, 100, &rp)) {
            assert_int_equal(rp.status, ST_UNKNOWN_ROBOT);
            assert_int_equal(rp.robot_id, -1);
            f->n_replies = 0;
            return;
        }
    }
    fail_msg("the server did not answer within its start time; log:\n%s", server_log(f));
}

static void write_all_weights(fixture *f, uint64_t seed)
{
    for (int e = 1; e <= 6; e++) {
        char path[256];
        weights_path(f, e, path, sizeof path);
        make_weights(path, e, seed + (uint64_t)e, SSLRL_FIELD_PAPER);
        load_local(f, e);
    }
}

/* The reply must carry exactly the local lookahead's decision on s (OK,
 * or LATE on a machine too loaded to decide within the deadline: both
 * carry the command). */
static void expect_same_decision(fixture *f, int e, const sslrl_state *s,
                                 const sslrl_skill_reply_t *rp)
{
    sslrl_decision d;
    assert_int_equal(sslrl_skill_decide(f->local[e], s, &d), SSLRL_OK);
    if (rp->status != ST_OK && rp->status != ST_LATE)
        fail_msg("status %d, expected a command (robot %d, skill %d)", rp->status, rp->robot_id,
                 rp->skill);
    assert_int_equal(rp->action, d.action);
    assert_memory_equal(&rp->value, &d.value, sizeof d.value);
    sslrl_experiment ex;
    sslrl_experiment_get(e, &ex);
    sslrl_command c;
    assert_int_equal(sslrl_experiment_action(&ex, rp->action, &c), SSLRL_OK);
    assert_true(fabs(rp->vx - c.v * cos(c.theta)) < 1e-12);
    assert_true(fabs(rp->vy - c.v * sin(c.theta)) < 1e-12);
    assert_true(rp->omega == c.omega);
    assert_int_equal(rp->kick, c.kick);
    if (c.kick) {
        double v = f->params.kick_force * f->params.kick_duration / f->params.ball_mass;
        if (v > f->params.ball_max_speed)
            v = f->params.ball_max_speed;
        assert_true(fabs(rp->kick_speed - v) < 1e-12);
    } else {
        assert_true(rp->kick_speed == 0);
    }
    assert_true(rp->value >= 0 && rp->value <= 1.0 + 1e-12);
    assert_true(rp->compute_us >= 0 && rp->queue_us >= 0);
}

/* ---- tests ------------------------------------------------------------------ */

/* Each experiment: a few steps of a test episode through the server, each
 * decision identical to the local lookahead; the same state sent in the
 * -x frame gives the same command. */
static void test_round_trip_each_experiment(void **state)
{
    fixture *f = *state;
    write_all_weights(f, 100);
    start_server(f, NULL);
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&f->params, &w), SSLRL_OK);
    for (int e = 1; e <= 6; e++) {
        sslrl_experiment ex;
        sslrl_experiment_get(e, &ex);
        sslrl_state s;
        start_state(f, e, (uint64_t)e, &s);
        for (int step = 0; step < 4 && s.outcome == SSLRL_OUTCOME_NONE; step++) {
            sslrl_skill_request_t rq;
            request_from_state(&s, e, e, 1, &rq);
            sslrl_skill_reply_t rp = rpc(f, &rq);
            expect_same_decision(f, e, &s, &rp);

            request_from_state(&s, e, e, -1, &rq);
            sslrl_skill_reply_t mirrored = rpc(f, &rq);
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
    write_all_weights(f, 200);
    start_server(f, NULL);
    for (int round = 0; round < 5; round++) {
        sslrl_state s[6];
        int64_t seq[6];
        int exps[6];
        for (int r = 0; r < 6; r++) {
            exps[r] = 1 + (r + round) % 6;
            start_state(f, exps[r], (uint64_t)(100 + 10 * round + r), &s[r]);
            sslrl_skill_request_t rq;
            request_from_state(&s[r], exps[r], r, 1, &rq);
            seq[r] = send_request(f, &rq);
        }
        for (int r = 0; r < 6; r++) {
            sslrl_skill_reply_t rp;
            if (!wait_reply(f, seq[r], 5000, &rp))
                fail_msg("robot %d: no reply", r);
            assert_int_equal(rp.robot_id, r);
            expect_same_decision(f, exps[r], &s[r], &rp);
        }
    }
    pump(f, 50);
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
    write_all_weights(f, 300);
    const char *args[] = {"--threads", "1", NULL};
    start_server(f, args);
    int superseded = 0;
    for (int attempt = 0; attempt < 5 && !superseded; attempt++) {
        sslrl_state slow;
        slow_state(&slow);
        sslrl_skill_request_t rq;
        int64_t busy[3];
        for (int r = 0; r < 3; r++) {
            request_from_state(&slow, 3, r, 1, &rq);
            busy[r] = send_request(f, &rq);
        }
        sslrl_state s;
        start_state(f, 1, 7, &s);
        int64_t seq[5];
        for (int i = 0; i < 5; i++) {
            request_from_state(&s, 1, 9, 1, &rq);
            seq[i] = send_request(f, &rq);
        }
        sslrl_skill_reply_t rp;
        for (int r = 0; r < 3; r++) {
            assert_true(wait_reply(f, busy[r], 5000, &rp));
            assert_true(rp.status == ST_OK || rp.status == ST_LATE);
            assert_true(rp.action >= 0);
        }
        for (int i = 0; i < 5; i++) {
            if (!wait_reply(f, seq[i], 5000, &rp))
                fail_msg("request %d of robot 9 not answered", i);
            if (i == 4) {
                expect_same_decision(f, 1, &s, &rp);
            } else {
                assert_true(rp.status == ST_OK || rp.status == ST_SUPERSEDED);
                if (rp.status == ST_SUPERSEDED) {
                    superseded++;
                    assert_int_equal(rp.action, -1);
                    assert_true(rp.vx == 0 && rp.vy == 0 && rp.omega == 0 && !rp.kick);
                }
            }
        }
        pump(f, 20);
        assert_int_equal(f->n_replies, 0);
    }
    assert_true(superseded > 0);
}

/* With a deadline too short to meet, requests are answered DEADLINE. */
static void test_deadline_status(void **state)
{
    fixture *f = *state;
    write_all_weights(f, 400);
    const char *args[] = {"--deadline-ms", "0.001", NULL};
    start_server(f, args);
    sslrl_state s;
    start_state(f, 2, 3, &s);
    sslrl_skill_request_t rq;
    request_from_state(&s, 2, 1, 1, &rq);
    sslrl_skill_reply_t rp = rpc(f, &rq);
    assert_int_equal(rp.status, ST_DEADLINE);
    assert_int_equal(rp.action, -1);
    assert_true(rp.queue_us >= 0);
}

static void expect_status(fixture *f, sslrl_skill_request_t *rq, int status)
{
    sslrl_skill_reply_t rp = rpc(f, rq);
    if (rp.status != status)
        fail_msg("expected status %d, got %d (robot %d skill %d)", status, rp.status,
                 rq->robot_id, rq->skill);
    assert_int_equal(rp.action, -1);
    assert_true(rp.vx == 0 && rp.vy == 0 && rp.omega == 0 && !rp.kick && rp.kick_speed == 0);
}

static void expect_still_serving(fixture *f)
{
    sslrl_state s;
    start_state(f, 4, 11, &s);
    sslrl_skill_request_t rq;
    request_from_state(&s, 4, 2, 1, &rq);
    sslrl_skill_reply_t rp = rpc(f, &rq);
    expect_same_decision(f, 4, &s, &rp);
}

/* Every class of bad input gets its status, and the server keeps
 * answering valid requests. */
static void test_bad_input(void **state)
{
    fixture *f = *state;
    write_all_weights(f, 500);
    start_server(f, NULL);
    sslrl_state s3, s1;
    start_state(f, 3, 5, &s3);
    start_state(f, 1, 5, &s1);
    sslrl_skill_request_t base3, base1, rq;
    request_from_state(&s3, 3, 4, 1, &base3);
    request_from_state(&s1, 1, 4, 1, &base1);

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
    sslrl_skill_reply_t rp = rpc(f, &rq);
    expect_same_decision(f, 1, &s1, &rp);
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
    pump(f, 30);
    for (int i = 0; i < f->n_replies; i++)
        assert_true(f->replies[i].seq != 999999);

    /* The counters (stats channel, once a second) saw every one. */
    double end = now_s() + 4;
    while (now_s() < end && !(f->n_stats && f->stats.decode_errors >= sent_bad))
        pump(f, 100);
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
    write_all_weights(f, 600);
    start_server(f, NULL);
    sslrl_state s[6];
    sslrl_skill_request_t rq[6];
    for (int r = 0; r < 6; r++) {
        start_state(f, 1 + r, (uint64_t)(50 + r), &s[r]);
        request_from_state(&s[r], 1 + r, r, 1, &rq[r]);
    }
    const double rate = 6 * 600.0, seconds = 2.0;
    double t0 = now_s();
    int64_t first_seq = f->next_seq, sent = 0;
    f->n_replies = 0;
    f->replies_seen = 0;
    while (now_s() - t0 < seconds) {
        double due = (now_s() - t0) * rate;
        while (sent < due) {
            send_request(f, &rq[sent % 6]);
            sent++;
        }
        lcm_handle_timeout(f->rx, 0);
        while (lcm_handle_timeout(f->rx, 0) > 0) {
        }
        if (f->n_replies > MAX_REPLIES / 2)
            f->n_replies = 0; /* only the count matters here */
        sleep_ms(0.2);
    }
    /* The fresh request, for a robot the flood did not use. */
    sslrl_state fresh;
    start_state(f, 5, 77, &fresh);
    sslrl_skill_request_t frq;
    request_from_state(&fresh, 5, 12, 1, &frq);
    double t_send = now_s();
    int64_t seq = send_request(f, &frq);
    sslrl_skill_reply_t rp;
    int got = 0;
    while (!got && now_s() - t_send < 5) {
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
    double took_ms = (now_s() - t_send) * 1000;
    assert_true(got);
    expect_same_decision(f, 5, &fresh, &rp);
    /* 100 ms is generous for the plain build; the sanitizers slow every
     * decision several times. */
    double budget_ms = sanitized() ? 1000 : 100;
    if (took_ms > budget_ms)
        fail_msg("fresh request after the flood answered after %.1f ms (budget %.0f ms)", took_ms,
                 budget_ms);
    pump(f, 300);
    /* Every flood request that reached the server was answered once: the
     * server's counters agree with what we saw. */
    double end = now_s() + 3;
    int64_t base_requests = -1;
    while (now_s() < end) {
        pump(f, 100);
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
    pid_t pid = spawn_server_args(f, opts, paths);
    double end = now_s() + 20;
    while (now_s() < end) {
        int st;
        if (waitpid(pid, &st, WNOHANG) == pid)
            return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        sleep_ms(10);
    }
    kill(pid, SIGKILL);
    waitpid(pid, NULL, 0);
    fail_msg("the server did not refuse its weights; log:\n%s", server_log(f));
    return -1;
}

static void expect_log(const fixture *f, const char *what)
{
    const char *log = server_log(f);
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
    weights_path(f, 1, p1, sizeof p1);
    snprintf(bad, sizeof bad, "%s/bad.sslrlw", f->dir);
    const char *only_bad[] = {bad, NULL};

    make_weights(bad, 2, 1, SSLRL_FIELD_PAPER);
    struct stat st;
    assert_int_equal(stat(bad, &st), 0);
    corrupt_byte(bad, st.st_size / 2);
    assert_int_equal(run_to_exit(f, NULL, only_bad), 1);
    expect_log(f, "refusing to start");
    expect_log(f, "bad.sslrlw");

    make_weights(bad, 2, 1, SSLRL_FIELD_PAPER);
    truncate_file(bad, st.st_size - 9);
    assert_int_equal(run_to_exit(f, NULL, only_bad), 1);
    expect_log(f, "bad.sslrlw");

    FILE *fp = fopen(bad, "wb");
    fputs("this is not a weights file\n", fp);
    fclose(fp);
    assert_int_equal(run_to_exit(f, NULL, only_bad), 1);
    expect_log(f, "bad.sslrlw");

    /* exp1.sslrlw that holds experiment 3 */
    make_weights(p1, 3, 1, SSLRL_FIELD_PAPER);
    assert_int_equal(run_to_exit(f, NULL, NULL), 1);
    expect_log(f, "exp1.sslrlw");

    /* weights of the paper field on a Division B server */
    make_weights(p1, 1, 1, SSLRL_FIELD_PAPER);
    const char *divb[] = {"--field", "divb", NULL};
    assert_int_equal(run_to_exit(f, divb, NULL), 1);
    expect_log(f, "--field");

    /* two files for one experiment */
    make_weights(bad, 1, 2, SSLRL_FIELD_PAPER);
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
    write_all_weights(f, 700);
    int sigs[2] = {SIGTERM, SIGINT};
    for (int k = 0; k < 2; k++) {
        unlink(f->log);
        start_server(f, NULL);
        sslrl_state s;
        start_state(f, 6, 1, &s);
        sslrl_skill_request_t rq;
        request_from_state(&s, 6, 0, 1, &rq);
        sslrl_skill_reply_t rp = rpc(f, &rq);
        expect_same_decision(f, 6, &s, &rp);
        kill(f->pid, sigs[k]);
        int st = 0;
        pid_t got = 0;
        double end = now_s() + 10;
        while (now_s() < end && (got = waitpid(f->pid, &st, WNOHANG)) == 0)
            sleep_ms(5);
        assert_int_equal(got, f->pid);
        f->pid = 0;
        assert_true(WIFEXITED(st));
        assert_int_equal(WEXITSTATUS(st), 0);
        expect_log(f, "summary");
        expect_log(f, "requests");
    }
}

/* SIGHUP reloads: a bad new file keeps the old weights running; good new
 * files replace them all at once. */
static void test_sighup_reload(void **state)
{
    fixture *f = *state;
    char p1[256], p2[256];
    weights_path(f, 1, p1, sizeof p1);
    weights_path(f, 2, p2, sizeof p2);
    make_weights(p1, 1, 11, SSLRL_FIELD_PAPER);
    load_local(f, 1);
    start_server(f, NULL);

    sslrl_state s1, s2;
    start_state(f, 1, 21, &s1);
    start_state(f, 2, 21, &s2);
    sslrl_skill_request_t rq1, rq2;
    request_from_state(&s1, 1, 0, 1, &rq1);
    request_from_state(&s2, 2, 1, 1, &rq2);
    sslrl_skill_reply_t rp = rpc(f, &rq1);
    expect_same_decision(f, 1, &s1, &rp);
    double old_value = rp.value;
    expect_status(f, &rq2, ST_UNKNOWN_SKILL);

    /* A corrupt replacement and a truncated one: refused, old kept. */
    const char *breakers[2] = {"corrupt", "truncate"};
    for (int k = 0; k < 2; k++) {
        make_weights(p1, 1, 12, SSLRL_FIELD_PAPER);
        struct stat st;
        stat(p1, &st);
        if (k == 0)
            corrupt_byte(p1, st.st_size - 20);
        else
            truncate_file(p1, 40);
        int refusals = 0;
        const char *log = server_log(f);
        for (const char *p = log; (p = strstr(p, "reload refused")); p++)
            refusals++;
        kill(f->pid, SIGHUP);
        double end = now_s() + 10;
        int now_refusals = refusals;
        while (now_s() < end && now_refusals == refusals) {
            sleep_ms(20);
            now_refusals = 0;
            log = server_log(f);
            for (const char *p = log; (p = strstr(p, "reload refused")); p++)
                now_refusals++;
        }
        if (now_refusals != refusals + 1)
            fail_msg("%s: no refusal in the log:\n%s", breakers[k], server_log(f));
        rp = rpc(f, &rq1);
        expect_same_decision(f, 1, &s1, &rp); /* still the old net */
        assert_memory_equal(&rp.value, &old_value, sizeof old_value);
        expect_status(f, &rq2, ST_UNKNOWN_SKILL);
    }

    /* Good new files: both experiments switch together. */
    make_weights(p1, 1, 13, SSLRL_FIELD_PAPER);
    make_weights(p2, 2, 13, SSLRL_FIELD_PAPER);
    load_local(f, 1);
    load_local(f, 2);
    kill(f->pid, SIGHUP);
    double end = now_s() + 10;
    while (now_s() < end && !strstr(server_log(f), "reloaded 2 weights files"))
        sleep_ms(20);
    expect_log(f, "reloaded 2 weights files");
    rp = rpc(f, &rq1);
    expect_same_decision(f, 1, &s1, &rp);
    assert_true(memcmp(&rp.value, &old_value, sizeof old_value) != 0);
    rp = rpc(f, &rq2);
    expect_same_decision(f, 2, &s2, &rp);

    /* The counters saw one reload and two refusals. */
    end = now_s() + 4;
    f->n_stats = 0;
    while (now_s() < end && f->n_stats < 1)
        pump(f, 100);
    assert_true(f->n_stats > 0);
    assert_int_equal(f->stats.reloads, 1);
    assert_int_equal(f->stats.reload_failures, 2);
    assert_int_equal(f->stats.skills_loaded, 0x3);
}

/* --rt-priority: SCHED_FIFO threads decide exactly as before; without the
 * privilege the server refuses to start and says why. */
static void test_rt_priority(void **state)
{
    fixture *f = *state;
    write_all_weights(f, 1000);
    const char *args[] = {"--rt-priority", "5", NULL};
    unlink(f->log);
    pid_t pid = spawn_server_args(f, args, NULL);
    sleep_ms(300);
    int st;
    if (waitpid(pid, &st, WNOHANG) == pid) {
        assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 1);
        expect_log(f, "--rt-priority");
        print_message("SKIPPED the real-time part: %s", server_log(f));
        return;
    }
    kill(pid, SIGTERM);
    waitpid(pid, &st, 0);
    assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
    start_server(f, args);
    sslrl_state s;
    start_state(f, 3, 4, &s);
    sslrl_skill_request_t rq;
    request_from_state(&s, 3, 1, 1, &rq);
    sslrl_skill_reply_t rp = rpc(f, &rq);
    expect_same_decision(f, 3, &s, &rp);
}

/* examples/dmm_example.py, with bindings lcm-gen -p makes from the lcm/ files,
 * sends one robot's state and prints the command. */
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
    write_all_weights(f, 800);
    start_server(f, NULL);
    char cmd[1024], out[256];
    snprintf(out, sizeof out, "%s/python.out", f->dir);
    snprintf(cmd, sizeof cmd,
             "mkdir -p %s/py && lcm-gen -p --ppath %s/py lcm/*.lcm >/dev/null && "
             "PYTHONPATH=%s/py %s examples/dmm_example.py --request-url '%s' "
             "--reply-url '%s' --skill 3 --robot 5 >%s 2>&1",
             f->dir, f->dir, f->dir, py, f->rq_url, f->rp_url, out);
    int rc = system(cmd);
    char text[4096] = "";
    FILE *fp = fopen(out, "r");
    if (fp) {
        size_t n = fread(text, 1, sizeof text - 1, fp);
        text[n] = 0;
        fclose(fp);
    }
    if (rc != 0)
        fail_msg("dmm_example.py failed (%d):\n%s", rc, text);
    assert_non_null(strstr(text, "status 0 (ok)"));
    assert_non_null(strstr(text, "robot 5"));
    assert_non_null(strstr(text, "action"));
}

/* ---- in-process checks of server/service.c and server/stats.c ---------- */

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
    assert_true(sslrl_world_kick_speed(&(sslrl_world_params){.kick_force = 50, .kick_duration = 0.005,
                                                     .ball_mass = 0.046, .ball_max_speed = 6.5}) ==
                50 * 0.005 / 0.046);
    assert_true(sslrl_world_kick_speed(&(sslrl_world_params){.kick_force = 500, .kick_duration = 0.005,
                                                     .ball_mass = 0.046, .ball_max_speed = 6.5}) ==
                6.5);
    for (double a = -20; a < 20; a += 0.37) {
        double w = sslrl_wrap_angle(a);
        assert_true(w >= -M_PI && w < M_PI);
        assert_true(fabs(remainder(w - a, 2 * M_PI)) < 1e-9);
    }
}

/* The request -> state mapping, in process: exact for +1, a rotation by
 * 180 degrees for -1, and each check with its status, in order. */
static void test_request_mapping(void **state)
{
    fixture *f = *state;
    write_all_weights(f, 900);
    const char *paths[] = {f->weights};
    srv_skillset *set = NULL;
    char err[256];
    assert_int_equal(srv_skillset_load(paths, 1, &f->params.field, 1, NULL, &set, err, sizeof err),
                     SSLRL_OK);
    assert_int_equal(srv_skillset_mask(set), 0x3f);
    for (int e = 1; e <= 6; e++) {
        sslrl_state s;
        start_state(f, e, 33, &s);
        s.time = 1.25;
        s.touch_time = 0.5;
        sslrl_skill_request_t rq;
        srv_job job;
        request_from_state(&s, e, 3, 1, &rq);
        assert_int_equal(srv_request_to_job(&rq, set, 16, &job), SRV_OK);
        assert_memory_equal(&job.state, &s, sizeof s); /* every byte, padding aside */
        request_from_state(&s, e, 3, -1, &rq);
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
        request_from_state(&s, e, 3, 1, &rq);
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
    start_state(f, 5, 1, &s);
    sslrl_skill_request_t rq, base;
    srv_job job;
    request_from_state(&s, 5, 0, 1, &base);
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
        cmocka_unit_test_setup_teardown(test_request_mapping, setup, teardown),
        cmocka_unit_test_setup_teardown(test_round_trip_each_experiment, setup, teardown),
        cmocka_unit_test_setup_teardown(test_several_robots_interleaved, setup, teardown),
        cmocka_unit_test_setup_teardown(test_newest_first, setup, teardown),
        cmocka_unit_test_setup_teardown(test_deadline_status, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bad_input, setup, teardown),
        cmocka_unit_test_setup_teardown(test_flood, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bad_weights_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_signals_stop_cleanly, setup, teardown),
        cmocka_unit_test_setup_teardown(test_sighup_reload, setup, teardown),
        cmocka_unit_test_setup_teardown(test_rt_priority, setup, teardown),
        cmocka_unit_test_setup_teardown(test_python_dmm_example, setup, teardown),
    };
    return cmocka_run_group_tests_name("server", tests, NULL, NULL);
}
