/* The sslrl-server tests' shared fixture (support_server.h). */
#include "support_server.h"
#include "support_weights.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "sslrl/error.h"
#include "sslrl/mlp.h"
#include "sslrl/weights.h"
#include "sslrl_dmm.h"

extern char **environ;

static int next_port = 7710;

double fx_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

void fx_sleep_ms(double ms)
{
    struct timespec ts = {(time_t)(ms / 1000), (long)(fmod(ms, 1000) * 1e6)};
    nanosleep(&ts, NULL);
}

int fx_sanitized(void)
{
    const char *v = getenv("SSLRL_SANITIZED");
    return v && *v && strcmp(v, "0") != 0;
}

/* Writes an untrained net for experiment e to path. */
void fx_make_weights(const char *path, int e, uint64_t seed, sslrl_field_preset preset)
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
    if (e % 2 == 0) { /* even experiments carry a value calibration: two groups */
        const double t[] = {0, 0, 1, 1, 1}, v[] = {0.1, 0.8, 0.0, 0.5, 1.0},
                     cost[] = {0.2, 0.9, 1.1, 1.6, 2.1}, goal[] = {0.9, 0.2, 1.0, 0.5, 0.0},
                     steps[] = {15, 50, 10, 35, 60};
        sslrl_test_calibration(&meta.calib, 5, 1, t, v, cost, goal, steps);
    }
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    sslrl_mlp_destroy(m);
}

void fx_weights_path(const fixture *f, int e, char *out, size_t n)
{
    snprintf(out, n, "%s/exp%d.sslrlw", f->weights, e);
}

/* (Re)builds the local reference skill of experiment e from its file. */
void fx_load_local(fixture *f, int e)
{
    char path[256], err[256] = "";
    fx_weights_path(f, e, path, sizeof path);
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

int fx_setup(void **state)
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

void fx_stop_server(fixture *f, int sig)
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
        fx_sleep_ms(5);
    }
    kill(f->pid, SIGKILL);
    waitpid(f->pid, NULL, 0);
    f->pid = 0;
}

int fx_teardown(void **state)
{
    fixture *f = *state;
    fx_stop_server(f, SIGTERM);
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

/* Starts build/bin/PROGRAM with the fixture's URLs, the options `opts`
 * and then `args` (both NULL-terminated, either NULL); stderr and stdout
 * go to f->log. */
pid_t fx_spawn(fixture *f, const char *program, const char *const *opts, const char *const *args)
{
    const char *build = getenv("SSLRL_BUILD") ? getenv("SSLRL_BUILD") : "build";
    char bin[256];
    snprintf(bin, sizeof bin, "%s/bin/%s", build, program);
    const char *argv[40];
    int n = 0;
    argv[n++] = bin;
    argv[n++] = "--request-url";
    argv[n++] = f->rq_url;
    argv[n++] = "--reply-url";
    argv[n++] = f->rp_url;
    for (int i = 0; opts && opts[i] && n < 30; i++)
        argv[n++] = opts[i];
    for (int i = 0; args && args[i] && n < 38; i++)
        argv[n++] = args[i];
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

pid_t fx_spawn_server_args(fixture *f, const char *const *opts, const char *const *paths)
{
    const char *const own[] = {f->weights, NULL};
    return fx_spawn(f, "sslrl-server", opts, paths ? paths : own);
}

/* The server's log so far (static buffer). */
const char *fx_server_log(const fixture *f)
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

void fx_request_from_state(const sslrl_state *s, int e, int robot, int sign,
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
    rq->seq = 0; /* fx_send_request numbers it */
}

void fx_start_state(const fixture *f, int e, uint64_t i, sslrl_state *s)
{
    sslrl_experiment ex;
    sslrl_experiment_get(e, &ex);
    assert_int_equal(sslrl_experiment_start(&ex, &f->params, SSLRL_TEST_SEED_BASE + i, s),
                     SSLRL_OK);
}

int64_t fx_send_request(fixture *f, sslrl_skill_request_t *rq)
{
    rq->seq = f->next_seq++;
    rq->timestamp_us = 1000 + rq->seq;
    assert_int_equal(sslrl_skill_request_t_publish(f->tx, "SSLRL_REQUEST", rq), 0);
    return rq->seq;
}

/* Pumps LCM for up to ms milliseconds (or until `until` returns 1). */
void fx_pump(fixture *f, double ms)
{
    double end = fx_now_s() + ms / 1000;
    for (;;) {
        double left = (end - fx_now_s()) * 1000;
        if (left <= 0)
            break;
        lcm_handle_timeout(f->rx, (int)ceil(left));
    }
}

/* Takes the reply to seq out of the buffer, waiting up to timeout_ms. */
int fx_wait_reply(fixture *f, int64_t seq, double timeout_ms, sslrl_skill_reply_t *out)
{
    double end = fx_now_s() + timeout_ms / 1000;
    for (;;) {
        for (int i = 0; i < f->n_replies; i++) {
            if (f->replies[i].seq == seq) {
                *out = f->replies[i];
                f->replies[i] = f->replies[--f->n_replies];
                return 1;
            }
        }
        double left = (end - fx_now_s()) * 1000;
        if (left <= 0)
            return 0;
        lcm_handle_timeout(f->rx, left < 1 ? 1 : (int)left);
    }
}

int fx_ask_until(fixture *f, sslrl_skill_request_t *rq, double every_ms, double give_up_s,
                 sslrl_skill_reply_t *out)
{
    double end = fx_now_s() + give_up_s;
    int got = 0;
    while (!got && fx_now_s() < end)
        got = fx_wait_reply(f, fx_send_request(f, rq), every_ms, out);
    return got;
}

sslrl_skill_reply_t fx_rpc(fixture *f, sslrl_skill_request_t *rq)
{
    sslrl_skill_reply_t rp;
    int64_t seq = fx_send_request(f, rq);
    if (!fx_wait_reply(f, seq, 5000, &rp))
        fail_msg("no reply to request %lld within 5 s; server log:\n%s", (long long)seq,
                 fx_server_log(f));
    assert_int_equal(rp.robot_id, rq->robot_id);
    assert_int_equal(rp.timestamp_us, rq->timestamp_us);
    assert_int_equal(rp.skill, rq->skill);
    return rp;
}

/* Starts the server and waits until it answers (a probe for robot -1).
 * Unless a test sets its own, the server gets a generous deadline (1 s):
 * the tests check decisions, not timing, and must pass on a loaded machine
 * and under the sanitizers. */
void fx_start_server(fixture *f, const char *const *extra)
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
    f->pid = fx_spawn_server_args(f, opts, NULL);
    double end = fx_now_s() + (fx_sanitized() ? 30 : 10);
    sslrl_skill_request_t probe;
    memset(&probe, 0, sizeof probe);
    probe.robot_id = -1;
    probe.skill = 1;
    while (fx_now_s() < end) {
        int st;
        if (waitpid(f->pid, &st, WNOHANG) == f->pid) {
            f->pid = 0;
            fail_msg("the server exited at start; log:\n%s", fx_server_log(f));
        }
        sslrl_skill_reply_t rp;
        int64_t seq = fx_send_request(f, &probe);
        if (fx_wait_reply(f, seq, 100, &rp)) {
            assert_int_equal(rp.status, ST_UNKNOWN_ROBOT);
            assert_int_equal(rp.robot_id, -1);
            f->n_replies = 0;
            return;
        }
    }
    fail_msg("the server did not answer within its start time; log:\n%s", fx_server_log(f));
}

void fx_write_all_weights(fixture *f, uint64_t seed)
{
    for (int e = 1; e <= 6; e++) {
        char path[256];
        fx_weights_path(f, e, path, sizeof path);
        fx_make_weights(path, e, seed + (uint64_t)e, SSLRL_FIELD_PAPER);
        fx_load_local(f, e);
    }
}

/* The reply must carry exactly the local lookahead's decision on s (OK,
 * or LATE on a machine too loaded to decide within the deadline: both
 * carry the command). */
void fx_expect_same_decision(fixture *f, int e, const sslrl_state *s,
                                 const sslrl_skill_reply_t *rp)
{
    sslrl_decision d;
    assert_int_equal(sslrl_skill_decide(f->local[e], s, &d), SSLRL_OK);
    if (rp->status != ST_OK && rp->status != ST_LATE)
        fail_msg("status %d, expected a command (robot %d, skill %d)", rp->status, rp->robot_id,
                 rp->skill);
    assert_int_equal(rp->action, d.action);
    assert_memory_equal(&rp->value, &d.value, sizeof d.value);
    /* the file's calibration read at the request's time, or -1 without one */
    assert_memory_equal(&rp->expected_cost, &d.cost, sizeof d.cost);
    assert_memory_equal(&rp->goal_chance, &d.goal_chance, sizeof d.goal_chance);
    assert_memory_equal(&rp->time_to_end, &d.time_to_end, sizeof d.time_to_end);
    assert_true(e % 2 == 0 ? rp->goal_chance >= 0 && rp->goal_chance <= 1 && rp->time_to_end > 0
                           : rp->expected_cost == -1 && rp->goal_chance == -1 &&
                                 rp->time_to_end == -1);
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
