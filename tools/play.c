/* Robots playing episodes through sslrl-server: the loop of sslrl-latency
 * and sslrl-dmm (play.h). */
#include "play.h"

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sslrl/error.h"
#include "tool_common.h"

#define REPLY_TIMEOUT_NS 500000000ull /* resend a request unanswered this long */

volatile sig_atomic_t play_interrupted;

static void on_signal(int sig)
{
    (void)sig;
    play_interrupted = 1;
}

void play_catch_signals(void)
{
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
}

void play_config_default(play_config *c)
{
    memset(c, 0, sizeof *c);
    c->request_url = SSLRL_DMM_REQUEST_URL;
    c->reply_url = SSLRL_DMM_REPLY_URL;
    c->request_channel = SSLRL_DMM_REQUEST_CHANNEL;
    c->reply_channel = SSLRL_DMM_REPLY_CHANNEL;
    c->weights_dir = "weights";
    c->n_skills = play_parse_list("1-6", 1, 6, c->skills, SSLRL_EXPERIMENT_MAX);
    c->attack_sign = 1;
    c->seed_base = SSLRL_TEST_SEED_BASE;
    c->deadline_ms = 16;
}

int play_option(play_config *c, int opt, const char *arg)
{
    long n;
    switch (opt) {
    case PLAY_OPT_WEIGHTS: c->weights_dir = arg; return 1;
    case PLAY_OPT_RQ_URL: c->request_url = arg; return 1;
    case PLAY_OPT_RP_URL: c->reply_url = arg; return 1;
    case PLAY_OPT_URL: c->request_url = c->reply_url = arg; return 1;
    case PLAY_OPT_RQ_CH: c->request_channel = arg; return 1;
    case PLAY_OPT_RP_CH: c->reply_channel = arg; return 1;
    case PLAY_OPT_SKILLS:
        c->n_skills = play_parse_list(arg, 1, 6, c->skills, SSLRL_EXPERIMENT_MAX);
        if (c->n_skills > 0)
            return 1;
        fprintf(stderr, "--skills: expected experiments like 1-6 or 1,3, got '%s'\n", arg);
        return -1;
    case PLAY_OPT_SIGN:
        if (tool_int("--attack-sign", arg, -1, 1, &n) || n == 0)
            return -1;
        c->attack_sign = (int)n;
        return 1;
    case PLAY_OPT_DEADLINE:
        return tool_double("--deadline-ms", arg, 1e-3, 1e6, &c->deadline_ms) ? -1 : 1;
    case PLAY_OPT_SEED: return tool_u64("--seed-base", arg, &c->seed_base) ? -1 : 1;
    default: return 0;
    }
}

void play_usage(FILE *out)
{
    fprintf(out,
            "  --weights DIR          directory of expN.sslrlw (default weights); the episodes\n"
            "                         run on the world parameters recorded in them\n"
            "  --request-url URL      (default " SSLRL_DMM_REQUEST_URL ")\n"
            "  --reply-url URL        (default " SSLRL_DMM_REPLY_URL ")\n"
            "  --url URL              one URL for both\n"
            "  --request-channel CH   (default " SSLRL_DMM_REQUEST_CHANNEL ")\n"
            "  --reply-channel CH     (default " SSLRL_DMM_REPLY_CHANNEL ")\n"
            "  --skills LIST          experiments, e.g. 1-6 or 1,3 (default 1-6)\n"
            "  --attack-sign S        +1 (default) or -1: the frame the requests are sent in\n"
            "  --deadline-ms MS       a round trip over this is a miss (default 16)\n"
            "  --seed-base N          first test seed (default SSLRL_TEST_SEED_BASE)\n");
}

int play_parse_list(const char *s, int lo, int hi, int *out, int max)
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

int play_rt_priority(int prio, const char *tool)
{
    struct sched_param sp = {.sched_priority = prio};
    int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (e)
        fprintf(stderr, "%s: --rt-priority: %s\n", tool, strerror(e));
    return e ? -1 : 0;
}

/* ---- samples -------------------------------------------------------------------- */

static void samples_add(play_samples *s, double v)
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

void play_sort(play *pl)
{
    qsort(pl->rtt.v, pl->rtt.n, sizeof *pl->rtt.v, cmp_double);
    qsort(pl->compute.v, pl->compute.n, sizeof *pl->compute.v, cmp_double);
    qsort(pl->over.v, pl->over.n, sizeof *pl->over.v, cmp_double);
}

double play_quantile(const play_samples *s, double q)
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

/* ---- episodes ---------------------------------------------------------------- */

int play_episode_start(play *pl, play_robot *r)
{
    const play_skill *si = &pl->skills[r->exp];
    return sslrl_experiment_start(&si->e, &si->p, pl->cfg->seed_base + (uint64_t)r->episode,
                                  &r->s) == SSLRL_OK ? 0 : -1;
}

/* Starts robot r's next episode; 0 when there is none. */
static int start_episode(play *pl, play_robot *r)
{
    if (!pl->hooks.next_episode(pl, r) || play_episode_start(pl, r) != 0)
        return 0;
    if (pl->hooks.place)
        pl->hooks.place(pl, r);
    r->cycle++;
    r->steps = 0;
    sslrl_dmm_begin(&r->dmm, r->dmm.robot_id, r->exp, pl->cfg->attack_sign);
    return 1;
}

static void finish_episode(play *pl, play_robot *r, int outcome)
{
    pl->episodes_done++;
    if (pl->hooks.episode_done)
        pl->hooks.episode_done(pl, r, outcome);
    r->phase = !pl->stop_sending && start_episode(pl, r) ? PLAY_READY : PLAY_IDLE;
}

static void send_request(play *pl, play_robot *r, uint64_t now)
{
    sslrl_state view = r->s;
    if (pl->cfg->attack_sign < 0)
        sslrl_state_mirror(&r->s, &view);
    sslrl_dmm_sync(&r->dmm, &r->s);
    sslrl_skill_request_t rq;
    sslrl_dmm_fill_request(&r->dmm, &view, (int64_t)(now / 1000u), &rq);
    uint8_t buf[512];
    int n = sslrl_skill_request_t_encode(buf, 0, (int)sizeof buf, &rq);
    if (n > 0)
        lcm_publish(pl->tx, pl->cfg->request_channel, buf, (unsigned)n);
    r->sent_ns = now;
    r->phase = PLAY_WAITING;
    pl->sent++;
}

/* The robot's next tick after a reply: on its period's grid (skipping the
 * ticks that passed), or at once when flat out. */
static void schedule(play *pl, play_robot *r, uint64_t now)
{
    if (!pl->period_ns) {
        r->next_tick_ns = now;
        return;
    }
    r->next_tick_ns += pl->period_ns;
    while (r->next_tick_ns < now) {
        r->next_tick_ns += pl->period_ns;
        pl->skipped_ticks++;
    }
}

/* One step of r's episode under the replied action. */
static void step_episode(play *pl, play_robot *r, int action)
{
    const play_skill *si = &pl->skills[r->exp];
    sslrl_world *w = r->world[r->exp];
    int rc = sslrl_world_set_state(w, &r->s);
    if (rc == SSLRL_OK)
        rc = sslrl_experiment_step(&si->e, w, action);
    if (rc != SSLRL_OK) {
        pl->refused++;
        finish_episode(pl, r, -1);
        return;
    }
    sslrl_world_get_state(w, &r->s);
    r->steps++;
    if (r->s.outcome != SSLRL_OUTCOME_NONE)
        finish_episode(pl, r, r->s.outcome);
    else
        r->phase = pl->stop_sending ? PLAY_IDLE : PLAY_READY;
}

/* One reply that arrived at a->arrived_ns (play_rx.h): the round trip ends
 * there; the robot's next tick counts from now. */
static void on_reply(play *pl, const play_arrival *a)
{
    uint64_t now = play_now_ns();
    sslrl_skill_reply_t rp;
    if (sslrl_skill_reply_t_decode(a->data, 0, (int)a->size, &rp) < 0)
        return;
    sslrl_skill_reply_t_decode_cleanup(&rp);
    play_robot *r = rp.robot_id >= 0 && rp.robot_id < pl->n_robots ? &pl->robots[rp.robot_id] : NULL;
    sslrl_dmm_verdict v = r && r->phase == PLAY_WAITING ? sslrl_dmm_read_reply(&r->dmm, &rp)
                                                        : SSLRL_DMM_STRAY;
    if (v == SSLRL_DMM_STRAY) {
        pl->stray++;
        return;
    }
    pl->replies++;
    if (rp.status >= 0 && rp.status < SSLRL_DMM_N_STATUS)
        pl->by_status[rp.status]++;
    double rtt_us = (a->arrived_ns - r->sent_ns) / 1e3;
    samples_add(&pl->rtt, rtt_us);
    if (pl->hooks.on_reply)
        pl->hooks.on_reply(pl, r, &rp, rtt_us);
    if (rtt_us > pl->cfg->deadline_ms * 1e3 || rp.status == SSLRL_SKILL_REPLY_T_STATUS_DEADLINE ||
        rp.status == SSLRL_SKILL_REPLY_T_STATUS_LATE)
        pl->misses++;

    if (v == SSLRL_DMM_RETRY) {
        pl->resent++; /* no command: ask again for the same state */
        r->phase = pl->stop_sending ? PLAY_IDLE : PLAY_READY;
    } else if (v == SSLRL_DMM_REFUSED) {
        pl->refused++;
        if (pl->refused <= 5)
            fprintf(stderr, "robot %d, experiment %d episode %lld step %d: status %d (%s)\n",
                    r->dmm.robot_id, r->exp, (long long)r->episode, r->steps, rp.status,
                    sslrl_dmm_status_name(rp.status));
        finish_episode(pl, r, -1);
    } else {
        samples_add(&pl->compute, rp.compute_us);
        samples_add(&pl->over, rtt_us - rp.compute_us);
        if (pl->hooks.on_command && pl->hooks.on_command(pl, r, &rp))
            r->phase = pl->stop_sending ? PLAY_IDLE : PLAY_READY;
        else
            step_episode(pl, r, rp.action);
        now = play_now_ns();
    }
    schedule(pl, r, now);
}

/* ---- the loop ------------------------------------------------------------------ */

int play_run(play *pl, uint64_t until_ns)
{
    int fd = play_rx_fileno(pl->rx);
    for (;;) {
        if (play_interrupted)
            return -1;
        uint64_t now = play_now_ns();
        if (now >= until_ns && !pl->stop_sending) {
            pl->stop_sending = 1;
            for (int i = 0; i < pl->n_robots; i++)
                if (pl->robots[i].phase == PLAY_READY)
                    pl->robots[i].phase = PLAY_IDLE;
        }
        int busy = 0;
        uint64_t wake = now + 100000000ull;
        for (int i = 0; i < pl->n_robots; i++) {
            play_robot *r = &pl->robots[i];
            if (r->phase == PLAY_READY && now >= r->next_tick_ns) {
                send_request(pl, r, now);
            } else if (r->phase == PLAY_WAITING && now - r->sent_ns > REPLY_TIMEOUT_NS) {
                pl->lost++;
                send_request(pl, r, now);
            }
            if (r->phase == PLAY_READY && r->next_tick_ns < wake)
                wake = r->next_tick_ns;
            if (r->phase == PLAY_WAITING && r->sent_ns + REPLY_TIMEOUT_NS < wake)
                wake = r->sent_ns + REPLY_TIMEOUT_NS;
            busy += r->phase != PLAY_IDLE;
        }
        if (!busy)
            return 0;
        now = play_now_ns();
        struct timespec ts = {0, 0};
        if (wake > now) {
            ts.tv_sec = (time_t)((wake - now) / 1000000000ull);
            ts.tv_nsec = (long)((wake - now) % 1000000000ull);
        }
        struct pollfd p = {fd, POLLIN, 0};
        int k = ppoll(&p, 1, &ts, NULL);
        if (k < 0 && errno != EINTR) {
            perror("ppoll");
            return -1;
        }
        if (k > 0) {
            play_arrival a;
            while (play_rx_pop(pl->rx, &a))
                on_reply(pl, &a);
            pl->dropped += play_rx_take_dropped(pl->rx);
        }
    }
}

void play_reset_counters(play *pl)
{
    pl->rtt.n = pl->compute.n = pl->over.n = 0;
    pl->sent = pl->replies = pl->resent = pl->lost = pl->stray = pl->misses = 0;
    pl->skipped_ticks = pl->refused = pl->episodes_done = 0;
    memset(pl->by_status, 0, sizeof pl->by_status);
    pl->dropped = 0;
    if (pl->rx)
        play_rx_take_dropped(pl->rx); /* those were of an earlier run */
}

void play_report_dropped(const play *pl)
{
    if (pl->dropped)
        printf("dropped: %lld replies arrived while the receiving queue (%d) was full\n",
               (long long)pl->dropped, PLAY_RX_CAPACITY);
}

void play_start_robots(play *pl, int n)
{
    uint64_t now = play_now_ns();
    pl->n_robots = n;
    pl->stop_sending = 0;
    for (int i = 0; i < n; i++) {
        play_robot *r = &pl->robots[i];
        r->phase = start_episode(pl, r) ? PLAY_READY : PLAY_IDLE;
        /* Burst: every robot on the same tick; otherwise spread over the
         * period, as a DMM that handles its robots in turn. */
        r->next_tick_ns =
            now + ((pl->period_ns && !pl->burst) ? pl->period_ns * (uint64_t)i / (uint64_t)n : 0);
    }
}

/* ---- setup ----------------------------------------------------------------------- */

static int load_skills(play *pl, const char *tool)
{
    const play_config *c = pl->cfg;
    for (int i = 0; i < c->n_skills; i++) {
        int e = c->skills[i];
        play_skill *si = &pl->skills[e];
        if (si->loaded)
            continue;
        char path[4096], err[512] = "";
        snprintf(path, sizeof path, "%s/exp%d.sslrlw", c->weights_dir, e);
        sslrl_skill *k = NULL;
        if (sslrl_skill_load(path, e, &k, NULL, err, sizeof err) != SSLRL_OK) {
            fprintf(stderr, "%s: %s\n", tool, err);
            return -1;
        }
        si->e = *sslrl_skill_experiment(k);
        si->p = *sslrl_world_params_of(sslrl_skill_world(k));
        if (c->local_skills)
            si->local = k;
        else
            sslrl_skill_destroy(k);
        si->loaded = 1;
    }
    return 0;
}

int play_open(play *pl, const play_config *cfg, int max_robots, const play_hooks *hooks,
              const char *tool)
{
    memset(pl, 0, sizeof *pl);
    pl->cfg = cfg;
    pl->hooks = *hooks;
    if (load_skills(pl, tool) < 0)
        return -1;
    for (int r = 0; r < max_robots && r < PLAY_MAX_ROBOTS; r++, pl->n_worlds++) {
        pl->robots[r].dmm.robot_id = r;
        for (int i = 0; i < cfg->n_skills; i++) {
            int e = cfg->skills[i];
            if (sslrl_world_create(&pl->skills[e].p, &pl->robots[r].world[e]) != SSLRL_OK) {
                fprintf(stderr, "%s: cannot create a world\n", tool);
                return -1;
            }
        }
    }
    sslrl_skill_reply_t none;
    memset(&none, 0, sizeof none);
    if (sslrl_skill_reply_t_encoded_size(&none) > PLAY_RX_MAX_MESSAGE) {
        fprintf(stderr, "%s: a reply does not fit PLAY_RX_MAX_MESSAGE\n", tool);
        return -1;
    }
    /* Two instances even on one URL: each lcm_t belongs to one thread. */
    if (!(pl->rx = play_rx_open(cfg->reply_url, cfg->reply_channel, tool)))
        return -1;
    if (!(pl->tx = lcm_create(cfg->request_url))) {
        fprintf(stderr, "%s: cannot start LCM on %s\n", tool, cfg->request_url);
        return -1;
    }
    return 0;
}

void play_close(play *pl)
{
    play_rx_close(pl->rx);
    if (pl->tx)
        lcm_destroy(pl->tx);
    for (int r = 0; r < PLAY_MAX_ROBOTS; r++)
        for (int e = 0; e <= SSLRL_EXPERIMENT_MAX; e++)
            sslrl_world_destroy(pl->robots[r].world[e]);
    for (int e = 0; e <= SSLRL_EXPERIMENT_MAX; e++)
        sslrl_skill_destroy(pl->skills[e].local);
    free(pl->rtt.v);
    free(pl->compute.v);
    free(pl->over.v);
    memset(pl, 0, sizeof *pl);
}
