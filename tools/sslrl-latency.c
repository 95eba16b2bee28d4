/* sslrl-latency: plays real episodes of the six experiments through
 * sslrl-server over LCM, as a team's decision-making module (DMM) would.
 *
 * Two modes:
 *   --mode bench (default)  the latency harness: for each robot count of
 *                           --robots, --seconds of episodes at --rate Hz per
 *                           robot, then flat out; prints round-trip
 *                           p50 / p99 / p99.9 / max and deadline misses.
 *   --mode dmm              the simulated DMM of `make demo`: test episodes
 *                           SSLRL_TEST_SEED_BASE + i, i < --episodes, of
 *                           every experiment, stepped with the action the
 *                           server replied; prints goals, success rates and
 *                           latency. --verify also runs the lookahead locally
 *                           and counts decisions that differ from the server.
 *
 * The episodes are simulated with the library exactly as sslrl-eval does:
 * sslrl_experiment_start(e, params, seed, &s), then sslrl_experiment_step()
 * with the replied action until s.outcome != 0, on the world parameters
 * recorded in the weights files.
 */
#include <errno.h>
#include <getopt.h>
#include <lcm/lcm.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "sslrl/world.h"
#include "sslrl_skill_reply_t.h"
#include "sslrl_skill_request_t.h"
#include "../server/request.h"

#define MAX_ROBOTS 16
#define N_STATUS 11
#define REPLY_TIMEOUT_NS 500000000ull /* resend a request unanswered this long */

typedef struct options {
    int mode_dmm;
    const char *request_url, *reply_url, *request_channel, *reply_channel;
    const char *weights_dir;
    int robots[MAX_ROBOTS];
    int n_robot_settings;
    double rate;
    double seconds;
    double flat_seconds;
    int burst;
    int episodes;
    int skills[SSLRL_EXPERIMENT_MAX];
    int n_skills;
    double deadline_ms;
    int verify;
    int attack_sign;
    uint64_t seed_base;
    const char *csv;
    const char *episodes_csv;
    int kicker;
    int echo;
    int rt_priority;
} options;

/* Everything known about one experiment: its definition, the world
 * parameters of its weights, and (for --verify) a local skill. */
typedef struct skill_info {
    int loaded;
    sslrl_experiment e;
    sslrl_world_params p;
    sslrl_skill *local;
} skill_info;

enum { R_IDLE, R_READY, R_WAITING };

typedef struct robot {
    int id;
    int phase;            /* R_* */
    int exp;              /* experiment of the current episode */
    int64_t episode;      /* its index (seed = seed_base + episode) */
    int job;              /* dmm mode: index into the result table */
    sslrl_world *world[SSLRL_EXPERIMENT_MAX + 1];
    sslrl_state s;
    int steps;
    int64_t seq;          /* of the request in flight */
    uint64_t sent_ns;
    uint64_t next_tick_ns;
    int cycle;            /* bench: episodes played, to rotate experiments */
} robot;

typedef struct samples {
    double *v;
    size_t n, cap;
} samples;

typedef struct result {
    int exp;
    int outcome;          /* 0 while not finished, -1 if refused by the server */
    int steps;
} result;

typedef struct run {
    const options *o;
    skill_info skills[SSLRL_EXPERIMENT_MAX + 1];
    lcm_t *rx, *tx;
    robot robots[MAX_ROBOTS];
    int n_robots;
    uint64_t period_ns;   /* 0 = flat out */
    int64_t next_seq;
    /* per run counters */
    samples rtt, compute;
    int64_t sent, replies, by_status[N_STATUS], resent, lost, stray, misses, skipped_ticks;
    int64_t refused, episodes_done, verify_checked, verify_differ;
    /* dmm mode */
    result *results;
    int n_jobs, next_job, jobs_done;
    /* bench mode */
    int64_t bench_episode_counter;
    int stop_sending;
    FILE *csv;
} run;

static volatile sig_atomic_t interrupted;
static void on_sigint(int sig)
{
    (void)sig;
    interrupted = 1;
}

static uint64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static void samples_add(samples *s, double v)
{
    if (s->n == s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 4096;
        double *nv = realloc(s->v, cap * sizeof *nv);
        if (!nv)
            return; /* keep what we have */
        s->v = nv;
        s->cap = cap;
    }
    s->v[s->n++] = v;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* Nearest-rank quantile of sorted values. */
static double quantile(const samples *s, double q)
{
    if (!s->n)
        return 0;
    size_t rank = (size_t)ceil(q * (double)s->n);
    if (rank < 1)
        rank = 1;
    if (rank > s->n)
        rank = s->n;
    return s->v[rank - 1];
}

static void wilson(int k, int n, double *lo, double *hi)
{
    if (n == 0) {
        *lo = 0;
        *hi = 1;
        return;
    }
    const double z = 1.959963984540054;
    double p = (double)k / n, z2 = z * z / n;
    double c = (p + z2 / 2) / (1 + z2);
    double h = z * sqrt(p * (1 - p) / n + z * z / (4.0 * n * n)) / (1 + z2);
    *lo = c - h < 0 ? 0 : c - h;
    *hi = c + h > 1 ? 1 : c + h;
}

/* ---- episodes ----------------------------------------------------------------- */

static void fill_request(const run *rn, const robot *r, sslrl_skill_request_t *rq)
{
    srv_request_from_state(&r->s, r->exp, r->id, rn->o->attack_sign, rq);
    rq->seq = r->seq;
    rq->timestamp_us = (int64_t)(mono_ns() / 1000u);
}

static void send_request(run *rn, robot *r, uint64_t now)
{
    sslrl_skill_request_t rq;
    r->seq = rn->next_seq++;
    fill_request(rn, r, &rq);
    uint8_t buf[512];
    int n = sslrl_skill_request_t_encode(buf, 0, (int)sizeof buf, &rq);
    if (n > 0)
        lcm_publish(rn->tx, rn->o->request_channel, buf, (unsigned)n);
    r->sent_ns = now;
    r->phase = R_WAITING;
    rn->sent++;
}

/* Starts robot r's next episode; returns 0 when there is none (dmm mode,
 * all jobs handed out). */
static int start_episode(run *rn, robot *r)
{
    if (rn->o->mode_dmm) {
        if (rn->next_job >= rn->n_jobs)
            return 0;
        r->job = rn->next_job++;
        r->exp = rn->results[r->job].exp;
        r->episode = r->job % rn->o->episodes; /* jobs are laid out skill-major */
    } else {
        r->exp = rn->o->skills[(r->id + r->cycle) % rn->o->n_skills];
        r->episode = rn->bench_episode_counter++;
        r->cycle++;
    }
    const skill_info *si = &rn->skills[r->exp];
    if (sslrl_experiment_start(&si->e, &si->p, rn->o->seed_base + (uint64_t)r->episode, &r->s) !=
        SSLRL_OK)
        return 0;
    if (rn->o->kicker) {
        /* The slowest kind of decision: the ball at the kicker, so that the
         * kick is followed to its end and many moves push the ball. */
        sslrl_state *s = &r->s;
        double h = s->robot[2], reach = si->p.robot_radius + si->p.ball_radius + 0.001;
        s->robot[0] = 0.5 - 0.1 * r->id;
        s->robot[1] = 0.3 - 0.1 * r->id;
        s->ball[0] = s->robot[0] + reach * cos(h);
        s->ball[1] = s->robot[1] + reach * sin(h);
        s->robot_vel[0] = s->robot_vel[1] = s->robot_vel[2] = 0;
    }
    r->steps = 0;
    return 1;
}

static void finish_episode(run *rn, robot *r, int outcome)
{
    rn->episodes_done++;
    if (rn->o->mode_dmm) {
        rn->results[r->job].outcome = outcome;
        rn->results[r->job].steps = r->steps;
        rn->jobs_done++;
    }
    if (rn->stop_sending || !start_episode(rn, r))
        r->phase = R_IDLE;
    else
        r->phase = R_READY;
}

/* The robot's next tick after a reply: on the 60 Hz grid (skipping the
 * ticks that passed), or at once when flat out. */
static void schedule(run *rn, robot *r, uint64_t now)
{
    if (!rn->period_ns) {
        r->next_tick_ns = now;
        return;
    }
    r->next_tick_ns += rn->period_ns;
    while (r->next_tick_ns < now) {
        r->next_tick_ns += rn->period_ns;
        rn->skipped_ticks++;
    }
}

static void on_reply(const lcm_recv_buf_t *rb, const char *channel, void *user)
{
    (void)channel;
    run *rn = user;
    uint64_t now = mono_ns();
    sslrl_skill_reply_t rp;
    int n = sslrl_skill_reply_t_decode(rb->data, 0, (int)rb->data_size, &rp);
    if (n < 0)
        return;
    sslrl_skill_reply_t_decode_cleanup(&rp);
    if (rp.robot_id < 0 || rp.robot_id >= rn->n_robots) {
        rn->stray++;
        return;
    }
    robot *r = &rn->robots[rp.robot_id];
    if (r->phase != R_WAITING || rp.seq != r->seq) {
        rn->stray++;
        return;
    }
    rn->replies++;
    if (rp.status >= 0 && rp.status < N_STATUS)
        rn->by_status[rp.status]++;
    double rtt_us = (now - r->sent_ns) / 1e3;
    samples_add(&rn->rtt, rtt_us);
    if (rn->csv)
        fprintf(rn->csv, "%s,%d,%d,%d,%.1f,%d,%d\n", rn->period_ns ? "paced" : "flat",
                rn->n_robots, r->id, rp.status, rtt_us, rp.queue_us, rp.compute_us);
    if (rtt_us > rn->o->deadline_ms * 1e3 || rp.status == SSLRL_SKILL_REPLY_T_STATUS_DEADLINE ||
        rp.status == SSLRL_SKILL_REPLY_T_STATUS_LATE)
        rn->misses++;

    if (rp.status == SSLRL_SKILL_REPLY_T_STATUS_DEADLINE ||
        rp.status == SSLRL_SKILL_REPLY_T_STATUS_SUPERSEDED) {
        rn->resent++; /* no command: ask again for the same state */
        r->phase = rn->stop_sending ? R_IDLE : R_READY;
        schedule(rn, r, now);
        return;
    }
    if (rp.status != SSLRL_SKILL_REPLY_T_STATUS_OK && rp.status != SSLRL_SKILL_REPLY_T_STATUS_LATE) {
        rn->refused++;
        if (rn->refused <= 5)
            fprintf(stderr, "sslrl-latency: robot %d, experiment %d episode %lld step %d: status %d\n",
                    r->id, r->exp, (long long)r->episode, r->steps, rp.status);
        finish_episode(rn, r, -1);
        schedule(rn, r, now);
        return;
    }
    samples_add(&rn->compute, rp.compute_us);
    skill_info *si = &rn->skills[r->exp];
    if (rn->o->verify && si->local) {
        sslrl_decision d;
        rn->verify_checked++;
        if (sslrl_skill_decide(si->local, &r->s, &d) != SSLRL_OK || d.action != rp.action ||
            memcmp(&d.value, &rp.value, sizeof d.value) != 0) {
            if (rn->verify_differ++ < 5)
                fprintf(stderr, "sslrl-latency: experiment %d episode %lld step %d: server chose "
                        "%d (%.17g), the local lookahead %d (%.17g)\n", r->exp,
                        (long long)r->episode, r->steps, rp.action, rp.value, d.action, d.value);
        }
    }
    if (rn->o->kicker) { /* the same worst-case state again: no episode */
        r->phase = rn->stop_sending ? R_IDLE : R_READY;
        schedule(rn, r, now);
        return;
    }
    sslrl_world *w = r->world[r->exp];
    int rc = sslrl_world_set_state(w, &r->s);
    if (rc == SSLRL_OK)
        rc = sslrl_experiment_step(&si->e, w, rp.action);
    if (rc != SSLRL_OK) {
        rn->refused++;
        finish_episode(rn, r, -1);
        schedule(rn, r, now);
        return;
    }
    sslrl_world_get_state(w, &r->s);
    r->steps++;
    if (r->s.outcome != SSLRL_OUTCOME_NONE)
        finish_episode(rn, r, r->s.outcome);
    else
        r->phase = rn->stop_sending ? R_IDLE : R_READY;
    schedule(rn, r, mono_ns());
}

/* Runs the robots until `until_ns` (bench) or until every job is done
 * (dmm). Returns 0, or -1 when interrupted. */
static int run_loop(run *rn, uint64_t until_ns)
{
    int fd = lcm_get_fileno(rn->rx);
    for (;;) {
        if (interrupted)
            return -1;
        uint64_t now = mono_ns();
        if (!rn->o->mode_dmm && now >= until_ns && !rn->stop_sending) {
            rn->stop_sending = 1;
            for (int i = 0; i < rn->n_robots; i++)
                if (rn->robots[i].phase == R_READY)
                    rn->robots[i].phase = R_IDLE;
        }
        int waiting = 0;
        uint64_t wake = now + 100000000ull;
        for (int i = 0; i < rn->n_robots; i++) {
            robot *r = &rn->robots[i];
            if (r->phase == R_READY && now >= r->next_tick_ns) {
                send_request(rn, r, now);
            } else if (r->phase == R_WAITING && now - r->sent_ns > REPLY_TIMEOUT_NS) {
                rn->lost++;
                send_request(rn, r, now);
            }
            if (r->phase == R_READY && r->next_tick_ns < wake)
                wake = r->next_tick_ns;
            if (r->phase == R_WAITING) {
                waiting++;
                if (r->sent_ns + REPLY_TIMEOUT_NS < wake)
                    wake = r->sent_ns + REPLY_TIMEOUT_NS;
            }
        }
        int busy = waiting;
        for (int i = 0; i < rn->n_robots; i++)
            busy += rn->robots[i].phase == R_READY;
        if (!busy)
            return 0;
        now = mono_ns();
        struct timespec ts = {0, 0};
        if (wake > now) {
            ts.tv_sec = (time_t)((wake - now) / 1000000000ull);
            ts.tv_nsec = (long)((wake - now) % 1000000000ull);
        }
        struct pollfd p = {fd, POLLIN, 0};
        int k = ppoll(&p, 1, &ts, NULL);
        if (k < 0 && errno != EINTR) {
            perror("sslrl-latency: ppoll");
            return -1;
        }
        if (k > 0)
            while (lcm_handle_timeout(rn->rx, 0) > 0) {
            }
    }
}

static void reset_counters(run *rn)
{
    rn->rtt.n = rn->compute.n = 0;
    rn->sent = rn->replies = rn->resent = rn->lost = rn->stray = rn->misses = 0;
    rn->skipped_ticks = rn->refused = rn->episodes_done = 0;
    rn->verify_checked = rn->verify_differ = 0;
    memset(rn->by_status, 0, sizeof rn->by_status);
}

static void start_robots(run *rn, int n)
{
    uint64_t now = mono_ns();
    rn->n_robots = n;
    rn->stop_sending = 0;
    for (int i = 0; i < n; i++) {
        robot *r = &rn->robots[i];
        r->phase = start_episode(rn, r) ? R_READY : R_IDLE;
        /* Burst: every robot on the same tick; otherwise spread over the
         * period, as a DMM that handles its robots in turn. */
        r->next_tick_ns = now + ((rn->period_ns && !rn->o->burst) ? rn->period_ns * (uint64_t)i / (uint64_t)n : 0);
    }
}

/* ---- the LCM echo (--echo): LCM's own round trip, no server ------------------- */

typedef struct echo {
    const options *o;
    lcm_t *rx, *tx;
    volatile sig_atomic_t stop;
    pthread_t thread;
} echo;

/* Answers every request at once with an OK reply of action 0: the same
 * decode, encode and publish as the server, without a decision. */
static void on_echo(const lcm_recv_buf_t *rb, const char *channel, void *user)
{
    (void)channel;
    echo *ec = user;
    sslrl_skill_request_t rq;
    if (sslrl_skill_request_t_decode(rb->data, 0, (int)rb->data_size, &rq) < 0)
        return;
    sslrl_skill_reply_t rp;
    memset(&rp, 0, sizeof rp);
    rp.seq = rq.seq;
    rp.timestamp_us = rq.timestamp_us;
    rp.robot_id = rq.robot_id;
    rp.skill = rq.skill;
    rp.status = SSLRL_SKILL_REPLY_T_STATUS_OK;
    sslrl_skill_request_t_decode_cleanup(&rq);
    uint8_t buf[256];
    int n = sslrl_skill_reply_t_encode(buf, 0, (int)sizeof buf, &rp);
    if (n > 0)
        lcm_publish(ec->tx, ec->o->reply_channel, buf, (unsigned)n);
}

static void *echo_main(void *arg)
{
    echo *ec = arg;
    int fd = lcm_get_fileno(ec->rx);
    while (!ec->stop) {
        struct pollfd p = {fd, POLLIN, 0};
        if (poll(&p, 1, 100) > 0)
            lcm_handle_timeout(ec->rx, 0);
    }
    return NULL;
}

static int echo_start(echo *ec, const options *o)
{
    memset(ec, 0, sizeof *ec);
    ec->o = o;
    ec->rx = lcm_create(o->request_url);
    ec->tx = strcmp(o->request_url, o->reply_url) ? lcm_create(o->reply_url) : ec->rx;
    if (!ec->rx || !ec->tx || !lcm_subscribe(ec->rx, o->request_channel, on_echo, ec))
        return -1;
    return pthread_create(&ec->thread, NULL, echo_main, ec) ? -1 : 0;
}

static void echo_stop(echo *ec)
{
    ec->stop = 1;
    pthread_join(ec->thread, NULL);
    if (ec->tx != ec->rx)
        lcm_destroy(ec->tx);
    lcm_destroy(ec->rx);
}

/* ---- reporting ------------------------------------------------------------------ */

static void print_latency_row(run *rn, const char *label, double seconds)
{
    qsort(rn->rtt.v, rn->rtt.n, sizeof *rn->rtt.v, cmp_double);
    qsort(rn->compute.v, rn->compute.n, sizeof *rn->compute.v, cmp_double);
    printf("%-14s %7lld %8.1f %8.1f %8.1f %8.1f %8.1f | %8.1f %8.1f %8.1f | %6.1f %6lld %5lld\n",
           label, (long long)rn->replies, rn->replies / seconds, quantile(&rn->rtt, 0.5),
           quantile(&rn->rtt, 0.99), quantile(&rn->rtt, 0.999), quantile(&rn->rtt, 1.0),
           quantile(&rn->compute, 0.5), quantile(&rn->compute, 0.99), quantile(&rn->compute, 1.0),
           quantile(&rn->rtt, 0.99) - quantile(&rn->compute, 0.99), (long long)rn->misses,
           (long long)(rn->lost + rn->refused));
    fflush(stdout);
}

static void print_latency_header(void)
{
    printf("%-14s %7s %8s %8s %8s %8s %8s | %8s %8s %8s | %6s %6s %5s\n", "setting", "replies",
           "per_s", "rtt_p50", "rtt_p99", "rtt_p999", "rtt_max", "dec_p50", "dec_p99", "dec_max",
           "p99gap", "misses", "lost");
    printf("%-14s %7s %8s %8s %8s %8s %8s | %8s %8s %8s | %6s %6s %5s\n", "", "", "", "us", "us",
           "us", "us", "us", "us", "us", "us", ">16ms", "");
}

static int bench(run *rn)
{
    const options *o = rn->o;
    printf("sslrl-latency: round trip through %s, %s -> %s, episodes of experiments",
           o->echo ? "an LCM echo in this process (no server, no decision)" : "sslrl-server",
           o->request_url, o->reply_url);
    for (int i = 0; i < o->n_skills; i++)
        printf(" %d", o->skills[i]);
    printf(", %s%s\n", o->burst ? "robots in one burst per tick" : "robots spread over the tick",
           o->kicker ? ", every state with the ball at the kicker (worst case)" : "");
    print_latency_header();
    for (int k = 0; k < o->n_robot_settings; k++) {
        for (int pass = 0; pass < 2; pass++) {
            double secs = pass ? o->flat_seconds : o->seconds;
            if (secs <= 0 || (pass == 0 && o->rate <= 0))
                continue;
            rn->period_ns = pass ? 0 : (uint64_t)llround(1e9 / o->rate);
            reset_counters(rn);
            start_robots(rn, o->robots[k]);
            uint64_t t0 = mono_ns();
            if (run_loop(rn, t0 + (uint64_t)llround(secs * 1e9)) < 0)
                return -1;
            double took = (mono_ns() - t0) / 1e9;
            char label[32];
            if (pass)
                snprintf(label, sizeof label, "%dx flat out", o->robots[k]);
            else
                snprintf(label, sizeof label, "%dx %.0f Hz", o->robots[k], o->rate);
            print_latency_row(rn, label, took);
        }
    }
    printf("rtt = request published -> reply received by this DMM; dec = the server's decision "
           "time (reply.compute_us); p99gap = rtt_p99 - dec_p99; misses = round trips over "
           "%.0f ms or DEADLINE/LATE replies\n", o->deadline_ms);
    return 0;
}

static int dmm(run *rn)
{
    const options *o = rn->o;
    rn->n_jobs = o->n_skills * o->episodes;
    rn->results = calloc((size_t)rn->n_jobs, sizeof *rn->results);
    if (!rn->results)
        return -1;
    for (int i = 0; i < o->n_skills; i++)
        for (int j = 0; j < o->episodes; j++)
            rn->results[i * o->episodes + j].exp = o->skills[i];
    rn->period_ns = o->rate > 0 ? (uint64_t)llround(1e9 / o->rate) : 0;
    reset_counters(rn);
    uint64_t t0 = mono_ns();
    start_robots(rn, o->robots[0]);
    int rc = run_loop(rn, UINT64_MAX);
    double took = (mono_ns() - t0) / 1e9;

    printf("sslrl-dmm: %d test episodes per experiment (seeds %llu + i), %d robots, %s, "
           "through sslrl-server (%s -> %s)\n",
           o->episodes, (unsigned long long)o->seed_base, o->robots[0],
           o->rate > 0 ? "60 Hz per robot" : "flat out", o->request_url, o->reply_url);
    printf("%-4s %8s %6s %9s %17s %10s  %s\n", "exp", "episodes", "goals", "success", "95% Wilson",
           "mean_steps", "outcomes");
    int all_ok = rc == 0;
    for (int i = 0; i < o->n_skills; i++) {
        int e = o->skills[i], n = 0, goals = 0, refused = 0, unfinished = 0;
        long steps = 0;
        int by_outcome[SSLRL_OUTCOME_COUNT] = {0};
        for (int j = 0; j < rn->n_jobs; j++) {
            const result *r = &rn->results[j];
            if (r->exp != e)
                continue;
            if (r->outcome == 0) {
                unfinished++;
                continue;
            }
            if (r->outcome < 0) {
                refused++;
                continue;
            }
            n++;
            steps += r->steps;
            by_outcome[r->outcome]++;
            goals += r->outcome == SSLRL_OUTCOME_GOAL;
        }
        double lo, hi;
        wilson(goals, n, &lo, &hi);
        printf("%-4d %8d %6d %8.1f%% %7.1f-%5.1f%% %10.1f  ", e, n, goals,
               n ? 100.0 * goals / n : 0.0, 100 * lo, 100 * hi, n ? (double)steps / n : 0.0);
        for (int k = 1; k < SSLRL_OUTCOME_COUNT; k++)
            if (by_outcome[k])
                printf("%s %d  ", sslrl_outcome_name((sslrl_outcome)k), by_outcome[k]);
        if (refused || unfinished) {
            printf("REFUSED %d UNFINISHED %d", refused, unfinished);
            all_ok = 0;
        }
        printf("\n");
    }
    qsort(rn->rtt.v, rn->rtt.n, sizeof *rn->rtt.v, cmp_double);
    qsort(rn->compute.v, rn->compute.n, sizeof *rn->compute.v, cmp_double);
    printf("decisions: %lld requests, %lld replies (", (long long)rn->sent, (long long)rn->replies);
    for (int s = 0; s < N_STATUS; s++)
        if (rn->by_status[s] || s == 0)
            printf("%sstatus %d: %lld", s ? ", " : "", s, (long long)rn->by_status[s]);
    printf("), %lld lost, %.1f s\n", (long long)rn->lost, took);
    printf("round trip us: p50 %.1f  p99 %.1f  p99.9 %.1f  max %.1f; server decision us: p50 %.1f "
           " p99 %.1f  max %.1f; over %.0f ms: %lld\n",
           quantile(&rn->rtt, 0.5), quantile(&rn->rtt, 0.99), quantile(&rn->rtt, 0.999),
           quantile(&rn->rtt, 1), quantile(&rn->compute, 0.5), quantile(&rn->compute, 0.99),
           quantile(&rn->compute, 1), o->deadline_ms, (long long)rn->misses);
    if (o->rate <= 0)
        printf("(flat out: each robot asks again as soon as its reply arrives, so the round "
               "trips include queueing at full load; paced figures: sslrl-latency --mode bench)\n");
    if (o->verify) {
        printf("verify: %lld of %lld server decisions identical to the local lookahead\n",
               (long long)(rn->verify_checked - rn->verify_differ), (long long)rn->verify_checked);
        if (rn->verify_differ)
            all_ok = 0;
    }
    if (rn->refused || rn->lost)
        all_ok = 0;
    if (o->episodes_csv) {
        FILE *fp = fopen(o->episodes_csv, "w");
        if (!fp) {
            fprintf(stderr, "sslrl-latency: %s: %s\n", o->episodes_csv, strerror(errno));
            all_ok = 0;
        } else {
            fprintf(fp, "experiment,index,seed,outcome,steps\n");
            for (int j = 0; j < rn->n_jobs; j++) {
                const result *r = &rn->results[j];
                int idx = j % o->episodes;
                fprintf(fp, "%d,%d,%llu,%s,%d\n", r->exp, idx,
                        (unsigned long long)(o->seed_base + (uint64_t)idx),
                        r->outcome > 0 ? sslrl_outcome_name((sslrl_outcome)r->outcome)
                                       : (r->outcome < 0 ? "refused" : "unfinished"),
                        r->steps);
            }
            fclose(fp);
        }
    }
    free(rn->results);
    return all_ok ? 0 : 1;
}

/* ---- setup ----------------------------------------------------------------------- */

static int parse_list(const char *s, int lo, int hi, int *out, int max)
{
    int n = 0;
    while (*s) {
        char *end;
        long a = strtol(s, &end, 10), b = a;
        if (end == s)
            return -1;
        if (*end == '-') {
            s = end + 1;
            b = strtol(s, &end, 10);
            if (end == s)
                return -1;
        }
        for (long v = a; v <= b; v++) {
            if (v < lo || v > hi || n >= max)
                return -1;
            out[n++] = (int)v;
        }
        s = end;
        if (*s == ',')
            s++;
        else if (*s)
            return -1;
    }
    return n;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: sslrl-latency [options]\n"
            "  --mode bench|dmm       latency harness (default) or the simulated DMM of the demo\n"
            "  --weights DIR          directory of expN.sslrlw (default weights); the episodes\n"
            "                         run on the world parameters recorded in them\n"
            "  --request-url URL      (default udpm://239.255.76.67:7667?ttl=0)\n"
            "  --reply-url URL        (default udpm://239.255.76.67:7668?ttl=0)\n"
            "  --url URL              one URL for both\n"
            "  --request-channel CH   (default SSLRL_REQUEST)\n"
            "  --reply-channel CH     (default SSLRL_REPLY)\n"
            "  --skills LIST          experiments, e.g. 1-6 or 1,3 (default 1-6)\n"
            "  --robots LIST          bench: robot counts (default 1-6); dmm: robots in parallel\n"
            "                         (default 6)\n"
            "  --rate HZ              requests per second per robot (bench default 60; dmm\n"
            "                         default 0 = flat out)\n"
            "  --burst                bench: all robots ask on the same tick (default: spread)\n"
            "  --rt-priority P        run this DMM's threads SCHED_FIFO at priority P (root)\n"
            "  --echo                 bench: answer the requests from an LCM echo thread in this\n"
            "                         process instead of sslrl-server: LCM's own round trip\n"
            "  --kicker               bench: every request has the ball at the robot's kicker,\n"
            "                         the slowest kind of decision (no episodes are played)\n"
            "  --seconds S            bench: seconds per paced setting (default 10)\n"
            "  --flat-seconds S       bench: seconds flat out per robot count (default 3, 0: none)\n"
            "  --episodes N           dmm: test episodes per experiment (default 50)\n"
            "  --verify               dmm: check every reply against the local lookahead\n"
            "  --attack-sign S        +1 (default) or -1: the frame the requests are sent in\n"
            "  --deadline-ms MS       a round trip over this is a miss (default 16)\n"
            "  --seed-base N          first test seed (default SSLRL_TEST_SEED_BASE)\n"
            "  --csv FILE             every round trip: pacing,robots,robot,status,rtt_us,queue_us,\n"
            "                         compute_us\n"
            "  --episodes-csv FILE    dmm: one line per episode: experiment,index,seed,outcome,steps\n");
}

static int parse_args(int argc, char **argv, options *o)
{
    enum { O_MODE = 256, O_WEIGHTS, O_RQ_URL, O_RP_URL, O_URL, O_RQ_CH, O_RP_CH, O_SKILLS,
           O_ROBOTS, O_RATE, O_BURST, O_SECONDS, O_FLAT, O_EPISODES, O_VERIFY, O_SIGN,
           O_DEADLINE, O_SEED, O_CSV, O_EPCSV, O_KICKER, O_ECHO, O_RT, O_HELP };
    static const struct option longopts[] = {
        {"mode", required_argument, 0, O_MODE},
        {"weights", required_argument, 0, O_WEIGHTS},
        {"request-url", required_argument, 0, O_RQ_URL},
        {"reply-url", required_argument, 0, O_RP_URL},
        {"url", required_argument, 0, O_URL},
        {"request-channel", required_argument, 0, O_RQ_CH},
        {"reply-channel", required_argument, 0, O_RP_CH},
        {"skills", required_argument, 0, O_SKILLS},
        {"robots", required_argument, 0, O_ROBOTS},
        {"rate", required_argument, 0, O_RATE},
        {"burst", no_argument, 0, O_BURST},
        {"seconds", required_argument, 0, O_SECONDS},
        {"flat-seconds", required_argument, 0, O_FLAT},
        {"episodes", required_argument, 0, O_EPISODES},
        {"verify", no_argument, 0, O_VERIFY},
        {"attack-sign", required_argument, 0, O_SIGN},
        {"deadline-ms", required_argument, 0, O_DEADLINE},
        {"seed-base", required_argument, 0, O_SEED},
        {"csv", required_argument, 0, O_CSV},
        {"episodes-csv", required_argument, 0, O_EPCSV},
        {"kicker", no_argument, 0, O_KICKER},
        {"echo", no_argument, 0, O_ECHO},
        {"rt-priority", required_argument, 0, O_RT},
        {"help", no_argument, 0, O_HELP},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->request_url = SRV_DEFAULT_REQUEST_URL;
    o->reply_url = SRV_DEFAULT_REPLY_URL;
    o->request_channel = SRV_DEFAULT_REQUEST_CHANNEL;
    o->reply_channel = SRV_DEFAULT_REPLY_CHANNEL;
    o->weights_dir = "weights";
    o->rate = -1;
    o->seconds = 10;
    o->flat_seconds = 3;
    o->episodes = 50;
    o->deadline_ms = 16;
    o->attack_sign = 1;
    o->seed_base = SSLRL_TEST_SEED_BASE;
    o->n_skills = parse_list("1-6", 1, 6, o->skills, SSLRL_EXPERIMENT_MAX);
    o->n_robot_settings = -1;
    const char *robots = NULL;
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "h", longopts, NULL)) != -1) {
        char *end = NULL;
        switch (c) {
        case O_MODE:
            if (!strcmp(optarg, "dmm"))
                o->mode_dmm = 1;
            else if (strcmp(optarg, "bench"))
                goto bad;
            break;
        case O_WEIGHTS: o->weights_dir = optarg; break;
        case O_RQ_URL: o->request_url = optarg; break;
        case O_RP_URL: o->reply_url = optarg; break;
        case O_URL: o->request_url = o->reply_url = optarg; break;
        case O_RQ_CH: o->request_channel = optarg; break;
        case O_RP_CH: o->reply_channel = optarg; break;
        case O_SKILLS:
            if ((o->n_skills = parse_list(optarg, 1, 6, o->skills, SSLRL_EXPERIMENT_MAX)) < 1)
                goto bad;
            break;
        case O_ROBOTS: robots = optarg; break;
        case O_RATE:
            o->rate = strtod(optarg, &end);
            if (*end || !(o->rate >= 0 && o->rate <= 10000))
                goto bad;
            break;
        case O_BURST: o->burst = 1; break;
        case O_SECONDS:
            o->seconds = strtod(optarg, &end);
            if (*end || !(o->seconds >= 0 && o->seconds <= 86400))
                goto bad;
            break;
        case O_FLAT:
            o->flat_seconds = strtod(optarg, &end);
            if (*end || !(o->flat_seconds >= 0 && o->flat_seconds <= 86400))
                goto bad;
            break;
        case O_EPISODES:
            o->episodes = (int)strtol(optarg, &end, 10);
            if (*end || o->episodes < 1 || o->episodes > 1000000)
                goto bad;
            break;
        case O_VERIFY: o->verify = 1; break;
        case O_SIGN:
            o->attack_sign = (int)strtol(optarg, &end, 10);
            if (*end || (o->attack_sign != 1 && o->attack_sign != -1))
                goto bad;
            break;
        case O_DEADLINE:
            o->deadline_ms = strtod(optarg, &end);
            if (*end || !(o->deadline_ms > 0))
                goto bad;
            break;
        case O_SEED:
            o->seed_base = strtoull(optarg, &end, 10);
            if (*end)
                goto bad;
            break;
        case O_CSV: o->csv = optarg; break;
        case O_EPCSV: o->episodes_csv = optarg; break;
        case O_KICKER: o->kicker = 1; break;
        case O_ECHO: o->echo = 1; break;
        case O_RT:
            o->rt_priority = (int)strtol(optarg, &end, 10);
            if (*end || o->rt_priority < 1 || o->rt_priority > 99)
                goto bad;
            break;
        case 'h':
        case O_HELP: usage(stdout); return 1;
        default: goto bad;
        }
    }
    if (optind < argc)
        goto bad;
    if (!robots)
        robots = o->mode_dmm ? "6" : "1-6";
    if ((o->n_robot_settings = parse_list(robots, 1, MAX_ROBOTS, o->robots, MAX_ROBOTS)) < 1)
        goto bad;
    if (o->rate < 0)
        o->rate = o->mode_dmm ? 0 : 60;
    if ((o->kicker || o->echo) && o->mode_dmm)
        goto bad;
    return 0;
bad:
    fprintf(stderr, "sslrl-latency: bad arguments (%s)\n", argv[optind - 1 < argc ? optind - 1 : 0]);
    usage(stderr);
    return -1;
}

static int load_skills(run *rn)
{
    const options *o = rn->o;
    for (int i = 0; i < o->n_skills; i++) {
        int e = o->skills[i];
        skill_info *si = &rn->skills[e];
        if (si->loaded)
            continue;
        char path[4096], err[512] = "";
        snprintf(path, sizeof path, "%s/exp%d.sslrlw", o->weights_dir, e);
        sslrl_mlp *m = NULL;
        sslrl_weights_meta meta;
        int rc = sslrl_weights_load(path, e, 1, &m, &meta, err, sizeof err);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-latency: %s\n", err[0] ? err : sslrl_strerror(rc));
            return -1;
        }
        si->p = meta.world;
        sslrl_experiment_for_world(e, &si->p, &si->e);
        if (o->verify)
            rc = sslrl_skill_create(&si->e, &si->p, m, meta.train.gamma, &si->local);
        sslrl_mlp_destroy(m);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-latency: %s: %s\n", path, sslrl_strerror(rc));
            return -1;
        }
        si->loaded = 1;
    }
    int max_r = 0;
    for (int k = 0; k < o->n_robot_settings; k++)
        if (o->robots[k] > max_r)
            max_r = o->robots[k];
    for (int r = 0; r < max_r; r++) {
        rn->robots[r].id = r;
        for (int i = 0; i < o->n_skills; i++) {
            int e = o->skills[i];
            if (sslrl_world_create(&rn->skills[e].p, &rn->robots[r].world[e]) != SSLRL_OK) {
                fprintf(stderr, "sslrl-latency: cannot create a world\n");
                return -1;
            }
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    options o;
    int rc = parse_args(argc, argv, &o);
    if (rc)
        return rc > 0 ? 0 : 2;
    signal(SIGINT, on_sigint);
    signal(SIGTERM, on_sigint);
    static run rn_storage;
    run *rn = &rn_storage;
    rn->o = &o;
    if (o.rt_priority) {
        struct sched_param sp = {.sched_priority = o.rt_priority};
        int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
        if (e) {
            fprintf(stderr, "sslrl-latency: --rt-priority: %s\n", strerror(e));
            return 1;
        }
    }
    if (load_skills(rn) < 0)
        return 1;
    rn->rx = lcm_create(o.reply_url);
    rn->tx = strcmp(o.request_url, o.reply_url) ? lcm_create(o.request_url) : rn->rx;
    if (!rn->rx || !rn->tx) {
        fprintf(stderr, "sslrl-latency: cannot start LCM on %s / %s\n", o.request_url,
                o.reply_url);
        return 1;
    }
    lcm_subscription_t *sub = lcm_subscribe(rn->rx, o.reply_channel, on_reply, rn);
    if (!sub)
        return 1;
    lcm_subscription_set_queue_capacity(sub, 1024);
    if (o.csv && !(rn->csv = fopen(o.csv, "w"))) {
        fprintf(stderr, "sslrl-latency: %s: %s\n", o.csv, strerror(errno));
        return 1;
    }
    if (rn->csv)
        fprintf(rn->csv, "pacing,robots,robot,status,rtt_us,queue_us,compute_us\n");
    static echo ec;
    if (o.echo && echo_start(&ec, &o) < 0) {
        fprintf(stderr, "sslrl-latency: cannot start the LCM echo\n");
        return 1;
    }
    rc = o.mode_dmm ? dmm(rn) : (bench(rn) < 0 ? 1 : 0);
    if (o.echo)
        echo_stop(&ec);
    if (interrupted) {
        fprintf(stderr, "sslrl-latency: interrupted\n");
        rc = 130;
    }
    if (rn->csv)
        fclose(rn->csv);
    lcm_unsubscribe(rn->rx, sub);
    if (rn->tx != rn->rx)
        lcm_destroy(rn->tx);
    lcm_destroy(rn->rx);
    for (int r = 0; r < MAX_ROBOTS; r++)
        for (int e = 0; e <= SSLRL_EXPERIMENT_MAX; e++)
            sslrl_world_destroy(rn->robots[r].world[e]);
    for (int e = 0; e <= SSLRL_EXPERIMENT_MAX; e++)
        sslrl_skill_destroy(rn->skills[e].local);
    free(rn->rtt.v);
    free(rn->compute.v);
    return rc;
}
