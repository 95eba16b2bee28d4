/* sslrl-server: the learned shooting skills over LCM (docs/SERVER.md).
 *
 * Threads. --threads decision threads, each with its own skill handles,
 * share the work as leader and followers: one thread, the leader, waits on
 * the LCM descriptor; the others sleep on their own eventfd. The leader
 * takes what LCM has queued (bounded per turn) into per-robot slots and,
 * before it starts deciding, hands the leadership to an idle follower, so
 * a request that arrives meanwhile is taken at once and only one thread
 * wakes per message. A request that decodes is validated at once; a valid
 * one goes into its robot's single slot, and a slot already full is
 * answered SUPERSEDED first: requests of one robot are answered newest
 * first and memory stays fixed. Slots are decided oldest arrival first,
 * and never two of one robot at a time, so a robot's replies leave in
 * order.
 *
 * A decision may be split (--split N): the thread that takes a request
 * recruits up to N - 1 followers that are idle (never the leader), each
 * prepares a part of it on its own skill handles
 * (sslrl_skill_decide_part), and the taker joins them; the same decision,
 * bit for bit, sooner when threads are idle.
 *
 * The main thread does nothing but wait on a signalfd (SIGINT, SIGTERM,
 * SIGHUP, blocked from the program's first instruction by a preinit
 * function) and publish the counters once a period, so a signal is
 * handled within milliseconds whatever the load. A loader thread (normal
 * priority even under --rt-priority) reads and checks the weights, at
 * start and on SIGHUP, off the request path; a new set replaces the old
 * one with one pointer swap. Every user of a set (a validation, a
 * decision, a report) holds a reference, so decisions in flight finish on
 * the weights they began with and the old set is freed after the last.
 */
#include <errno.h>
#include <getopt.h>
#include <lcm/lcm.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sched.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include "service.h"
#include "sslrl/error.h"
#include "sslrl_server_stats_t.h"
#include "sslrl_skill_reply_t.h"
#include "sslrl_skill_request_t.h"
#include "stats.h"

#define MAX_THREADS 8
#define MAX_ROBOTS_LIMIT 1024
#define MAX_PATHS 64
#define DRAIN_MAX 256         /* messages taken from LCM between two decisions */
#define LCM_QUEUE_CAPACITY 512

typedef struct options {
    const char *request_url, *reply_url;
    const char *request_channel, *reply_channel, *stats_channel;
    const char *field_name, *robot_name;
    srv_world world;
    int max_robots;
    double deadline_ms;
    int threads;
    int split;             /* parts a decision may have (1: not split) */
    int rt_priority;       /* 0: normal scheduling */
    double stats_period;
    int verbose;
    const char *paths[MAX_PATHS];
    int n_paths;
} options;

typedef struct slot {
    int pending;           /* a job waits here */
    int in_flight;         /* a thread is deciding for this robot */
    srv_job job;
    uint64_t arrival_ns;
} slot;

struct server;
struct live_set;

/* One decision split over threads: the taker's part 0, one recruited
 * follower's each further part. Lives on the taker's stack. */
typedef struct split {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    int pending;          /* parts not yet prepared (mu) */
    int joined;           /* the join has read the parts' handles (mu) */
    int inside;           /* helpers still using this record (mu) */
    int n;                /* parts */
    const sslrl_state *s;
    struct live_set *ls;  /* the taker's reference keeps it */
    int skill;
    sslrl_skill *parts[SSLRL_SKILL_MAX_PARTS]; /* NULL: that part failed */
} split;

typedef struct worker {
    struct server *srv;
    int index;             /* 0 = the main thread; also its skill handles */
    int wake_fd;           /* eventfd: you lead now, help, or quit */
    int idle;              /* waiting as a follower (lead_mu) */
    int polling;           /* in poll(), or just before it (lead_mu) */
    split *help;           /* a part to prepare, and which (lead_mu) */
    int help_part;
    pthread_t thread;
} worker;

typedef struct server {
    options o;
    lcm_t *rx, *tx;
    pthread_mutex_t set_mu;   /* cur and live_set.users */
    pthread_cond_t set_cv;    /* a retired set's last user left */
    struct live_set *cur;     /* the set new work uses */
    worker workers[MAX_THREADS];
    int n_workers;
    pthread_mutex_t lead_mu; /* leader, workers[].idle and .help */
    int leader;            /* index of the leading worker, -1 for none */
    atomic_int quit;
    uint64_t deadline_ns;
    uint64_t start_ns;
    /* Lock order: rx_mu, then slots_mu, set_mu or mu (never two of those). */
    pthread_mutex_t rx_mu;    /* one thread at a time in lcm_handle */
    pthread_mutex_t slots_mu; /* slots */
    slot *slots;
    /* the loader thread */
    pthread_t loader;
    pthread_mutex_t load_mu;  /* load_wanted, loader_quit */
    pthread_cond_t load_cv;
    int load_wanted;          /* a SIGHUP (or the start) asks for a load */
    int loader_quit;
    int initial_done_fd;      /* eventfd: the first load is done */
    int initial_rc;           /* its result, and its message: */
    char initial_err[1024];
    pthread_mutex_t mu;    /* tx publishing and the counters */
    srv_counters counters;
    int64_t last_requests;
    atomic_int internal_logged;
    lcm_subscription_t *sub;
} server;

/* A loaded set and how many are using it. */
typedef struct live_set {
    srv_skillset *set;
    int users;
} live_set;

/* ---- signals, before anything else ------------------------------------------ */

/* SIGINT, SIGTERM and SIGHUP are blocked in the program's first instruction
 * (a .preinit_array function runs before any library constructor and any
 * thread), inherited blocked by every thread, and read from a signalfd by
 * the main thread alone. */
static void stop_signals(sigset_t *mask)
{
    sigemptyset(mask);
    sigaddset(mask, SIGINT);
    sigaddset(mask, SIGTERM);
    sigaddset(mask, SIGHUP);
}

static void block_signals_first(int argc, char **argv, char **envp)
{
    (void)argc, (void)argv, (void)envp;
    sigset_t mask;
    stop_signals(&mask);
    pthread_sigmask(SIG_BLOCK, &mask, NULL);
}

__attribute__((section(".preinit_array"), used))
static void (*const preinit_block_signals)(int, char **, char **) = block_signals_first;

/* ---- clocks ----------------------------------------------------------------- */

static uint64_t mono_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

static int64_t wall_us(void)
{
    struct timeval tv;
    gettimeofday(&tv, NULL);
    return (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
}

/* The monotonic time at which LCM's receive thread got the message: its
 * age by the wall clock (recv_utime), clamped to [0, 1 s] against clock
 * steps, subtracted from now. */
static uint64_t arrival_of(const lcm_recv_buf_t *rb)
{
    uint64_t now = mono_ns();
    int64_t age_us = wall_us() - rb->recv_utime;
    if (age_us < 0)
        age_us = 0;
    if (age_us > 1000000)
        age_us = 1000000;
    uint64_t age = (uint64_t)age_us * 1000u;
    return age < now ? now - age : now;
}

/* ---- the loaded set ----------------------------------------------------------- */

static live_set *set_acquire(server *srv)
{
    pthread_mutex_lock(&srv->set_mu);
    live_set *ls = srv->cur;
    ls->users++;
    pthread_mutex_unlock(&srv->set_mu);
    return ls;
}

static void set_release(server *srv, live_set *ls)
{
    pthread_mutex_lock(&srv->set_mu);
    if (--ls->users == 0 && ls != srv->cur)
        pthread_cond_broadcast(&srv->set_cv);
    pthread_mutex_unlock(&srv->set_mu);
}

/* Makes fresh the set new work uses; waits until the old one's last user
 * is done and frees it (the loader thread, off the request path). */
static void set_install(server *srv, srv_skillset *fresh)
{
    live_set *ls = calloc(1, sizeof *ls), *old;
    if (!ls) {
        srv_skillset_destroy(fresh);
        return;
    }
    ls->set = fresh;
    pthread_mutex_lock(&srv->set_mu);
    old = srv->cur;
    srv->cur = ls;
    while (old && old->users > 0)
        pthread_cond_wait(&srv->set_cv, &srv->set_mu);
    pthread_mutex_unlock(&srv->set_mu);
    if (old) {
        srv_skillset_destroy(old->set);
        free(old);
    }
}

/* ---- replies ------------------------------------------------------------------ */

/* Publishes a reply and counts it. compute_ns > 0 also counts a decision. */
static void send_reply(server *srv, const sslrl_skill_reply_t *rp, uint64_t arrival_ns,
                       uint64_t compute_ns)
{
    uint8_t buf[256];
    int n = sslrl_skill_reply_t_encode(buf, 0, (int)sizeof buf, rp);
    pthread_mutex_lock(&srv->mu);
    if (n > 0)
        lcm_publish(srv->tx, srv->o.reply_channel, buf, (unsigned)n);
    uint64_t now = mono_ns();
    srv_counters_reply(&srv->counters, rp->status, now > arrival_ns ? now - arrival_ns : 0);
    if (compute_ns)
        srv_hist_add(&srv->counters.compute, compute_ns);
    pthread_mutex_unlock(&srv->mu);
}

static void reply_status(server *srv, const srv_job *j, int status, uint64_t arrival_ns)
{
    sslrl_skill_reply_t rp;
    srv_reply_init(&rp, j->seq, j->timestamp_us, j->robot_id, j->skill, status);
    send_reply(srv, &rp, arrival_ns, 0);
}

static int32_t us_of(uint64_t ns)
{
    uint64_t us = ns / 1000u;
    return us > INT32_MAX ? INT32_MAX : (int32_t)us;
}

/* ---- split decisions --------------------------------------------------------- */

static void wake(worker *w);

/* Makes idle followers (not the leader) helpers of sp, up to --split
 * parts in all: only those that sleep in poll(), not one that is about
 * to take a job of its own. Returns the parts (1: none recruited). */
static int recruit(server *srv, int self, split *sp)
{
    worker *got[SSLRL_SKILL_MAX_PARTS];
    int n = 1;
    if (srv->o.split < 2 || atomic_load(&srv->quit))
        return 1;
    pthread_mutex_lock(&srv->lead_mu);
    for (int i = 0; i < srv->n_workers && n < srv->o.split; i++) {
        worker *f = &srv->workers[i];
        if (i != self && f->idle && f->polling && i != srv->leader && !f->help) {
            f->idle = 0;
            f->help = sp;
            f->help_part = n;
            got[n++] = f;
        }
    }
    sp->n = n; /* before a helper can read it: helpers take sp under lead_mu */
    sp->pending = sp->inside = n - 1;
    pthread_mutex_unlock(&srv->lead_mu);
    for (int i = 1; i < n; i++)
        wake(got[i]);
    return n;
}

/* A helper's part of sp, on its own handles; it stays until the join has
 * read them (its handles must not decide meanwhile), then it is free. */
static void help_with(server *srv, worker *w, split *sp, int part)
{
    sslrl_skill *k = srv_skillset_skill(sp->ls->set, sp->skill, w->index);
    int rc = k ? sslrl_skill_decide_part(k, sp->s, part, sp->n) : SSLRL_EINVAL;
    pthread_mutex_lock(&srv->lead_mu);
    w->help = NULL; /* not idle: no one recruits it before its next turn */
    pthread_mutex_unlock(&srv->lead_mu);
    pthread_mutex_lock(&sp->mu);
    sp->parts[part] = rc == SSLRL_OK ? k : NULL;
    if (--sp->pending == 0)
        pthread_cond_broadcast(&sp->cv);
    while (!sp->joined)
        pthread_cond_wait(&sp->cv, &sp->mu);
    if (--sp->inside == 0)
        pthread_cond_broadcast(&sp->cv);
    pthread_mutex_unlock(&sp->mu); /* sp may be gone from here on */
}

/* Prepares the part w was given, if any, and returns 1; else, returns 0
 * and w is recruitable from now on if `then_poll` (it is about to sleep
 * in poll(), where a part given wakes it). */
static int help_if_asked(server *srv, worker *w, int then_poll)
{
    pthread_mutex_lock(&srv->lead_mu);
    split *help = w->help;
    int part = w->help_part;
    w->polling = then_poll && !help;
    pthread_mutex_unlock(&srv->lead_mu);
    if (help)
        help_with(srv, w, help, part);
    return help != NULL;
}

/* The decision of job j on handle k (worker `self`'s), split over idle
 * threads where --split allows and some are idle. */
static int decide_split(server *srv, int self, live_set *ls, const srv_job *j, sslrl_skill *k,
                        sslrl_decision *d)
{
    if (!sslrl_skill_can_split(k)) /* its net's values depend on the batch */
        return sslrl_skill_decide(k, &j->state, d);
    split sp = {.s = &j->state, .ls = ls, .skill = j->skill};
    pthread_mutex_init(&sp.mu, NULL);
    pthread_cond_init(&sp.cv, NULL);
    const int n = recruit(srv, self, &sp);
    int rc;
    if (n == 1) {
        rc = sslrl_skill_decide(k, &j->state, d);
    } else {
        sp.parts[0] = k;
        rc = sslrl_skill_decide_part(k, &j->state, 0, n);
        pthread_mutex_lock(&sp.mu);
        while (sp.pending > 0)
            pthread_cond_wait(&sp.cv, &sp.mu);
        pthread_mutex_unlock(&sp.mu);
        int all = rc == SSLRL_OK;
        for (int i = 1; i < n; i++)
            all &= sp.parts[i] != NULL;
        if (all && sslrl_skill_decide_join(k, &j->state, sp.parts, n, d) == SSLRL_OK)
            rc = SSLRL_OK;
        else /* a part or the join failed: alone */
            rc = sslrl_skill_decide(k, &j->state, d), all = 0;
        pthread_mutex_lock(&sp.mu); /* let the helpers go, and wait until they have */
        sp.joined = 1;
        pthread_cond_broadcast(&sp.cv);
        while (sp.inside > 0)
            pthread_cond_wait(&sp.cv, &sp.mu);
        pthread_mutex_unlock(&sp.mu);
        if (all) {
            pthread_mutex_lock(&srv->mu);
            srv->counters.split++;
            pthread_mutex_unlock(&srv->mu);
        }
    }
    pthread_cond_destroy(&sp.cv);
    pthread_mutex_destroy(&sp.mu);
    return rc;
}

/* Decides one job on skill handles `worker` and publishes the reply. */
static void decide_and_reply(server *srv, int worker, const srv_job *j, uint64_t arrival_ns)
{
    sslrl_skill_reply_t rp;
    uint64_t t0 = mono_ns();
    uint64_t deadline = arrival_ns + srv->deadline_ns;
    srv_reply_init(&rp, j->seq, j->timestamp_us, j->robot_id, j->skill, SRV_OK);
    rp.queue_us = us_of(t0 > arrival_ns ? t0 - arrival_ns : 0);
    if (t0 > deadline) {
        rp.status = SRV_DEADLINE;
        send_reply(srv, &rp, arrival_ns, 0);
        return;
    }
    live_set *ls = set_acquire(srv); /* held until the reply is out */
    sslrl_skill *k = srv_skillset_skill(ls->set, j->skill, worker);
    if (!k) { /* its weights went away in a reload */
        rp.status = SRV_UNKNOWN_SKILL;
        send_reply(srv, &rp, arrival_ns, 0);
        set_release(srv, ls);
        return;
    }
    sslrl_decision d;
    int rc = decide_split(srv, worker, ls, j, k, &d);
    uint64_t t1 = mono_ns();
    rp.compute_us = us_of(t1 - t0);
    if (rc != SSLRL_OK) {
        rp.status = SRV_INTERNAL;
        if (atomic_fetch_add(&srv->internal_logged, 1) == 0)
            fprintf(stderr, "sslrl-server: the lookahead refused a validated state: %s\n",
                    sslrl_strerror(rc));
    } else {
        srv_reply_set_decision(&rp, &d, srv_skillset_params(ls->set, j->skill));
        if (t1 > deadline)
            rp.status = SRV_LATE;
    }
    send_reply(srv, &rp, arrival_ns, t1 > t0 ? t1 - t0 : 1);
    set_release(srv, ls);
}

/* ---- requests ----------------------------------------------------------------- */

static void on_request(const lcm_recv_buf_t *rb, const char *channel, void *user)
{
    (void)channel;
    server *srv = user;
    uint64_t arrival = arrival_of(rb);
    sslrl_skill_request_t rq;
    int n = sslrl_skill_request_t_decode(rb->data, 0, (int)rb->data_size, &rq);
    if (n < 0 || (uint32_t)n != rb->data_size) {
        if (n >= 0)
            sslrl_skill_request_t_decode_cleanup(&rq);
        pthread_mutex_lock(&srv->mu);
        srv->counters.decode_errors++;
        pthread_mutex_unlock(&srv->mu);
        return;
    }
    pthread_mutex_lock(&srv->mu);
    srv->counters.requests++;
    pthread_mutex_unlock(&srv->mu);

    srv_job job;
    live_set *ls = set_acquire(srv);
    int status = srv_request_to_job(&rq, ls->set, srv->o.max_robots, &job);
    set_release(srv, ls);
    sslrl_skill_request_t_decode_cleanup(&rq);
    if (status != SRV_OK) {
        sslrl_skill_reply_t rp;
        srv_reply_init(&rp, rq.seq, rq.timestamp_us, rq.robot_id, rq.skill, status);
        send_reply(srv, &rp, arrival, 0);
        return;
    }
    srv_job old;
    uint64_t old_arrival = 0;
    pthread_mutex_lock(&srv->slots_mu);
    slot *s = &srv->slots[job.robot_id];
    int superseded = s->pending;
    if (superseded) {
        old = s->job;
        old_arrival = s->arrival_ns;
    }
    s->job = job;
    s->arrival_ns = arrival;
    s->pending = 1;
    pthread_mutex_unlock(&srv->slots_mu);
    if (superseded)
        reply_status(srv, &old, SRV_SUPERSEDED, old_arrival);
}

/* Takes what LCM has queued, without blocking on the network. */
static void drain(server *srv)
{
    pthread_mutex_lock(&srv->rx_mu);
    for (int i = 0; i < DRAIN_MAX; i++)
        if (lcm_handle_timeout(srv->rx, 0) <= 0)
            break;
    pthread_mutex_unlock(&srv->rx_mu);
}

/* Takes the waiting job with the oldest arrival whose robot no thread is
 * deciding. Returns 1 and the job, or 0 if there is none. */
static int take_job(server *srv, srv_job *job, uint64_t *arrival)
{
    pthread_mutex_lock(&srv->slots_mu);
    slot *best = NULL;
    for (int r = 0; r < srv->o.max_robots; r++) {
        slot *s = &srv->slots[r];
        if (s->pending && !s->in_flight && (!best || s->arrival_ns < best->arrival_ns))
            best = s;
    }
    if (best) {
        best->pending = 0;
        best->in_flight = 1;
        *job = best->job;
        *arrival = best->arrival_ns;
    }
    pthread_mutex_unlock(&srv->slots_mu);
    return best != NULL;
}

static void finish_job(server *srv, int robot)
{
    pthread_mutex_lock(&srv->slots_mu);
    srv->slots[robot].in_flight = 0;
    pthread_mutex_unlock(&srv->slots_mu);
}

/* ---- leader and followers ---------------------------------------------------- */

static void wake(worker *w)
{
    uint64_t one = 1;
    if (write(w->wake_fd, &one, sizeof one) < 0) {
        /* EAGAIN: it is being woken already */
    }
}

/* Makes w the leader if there is none; returns whether w leads. A part
 * of another thread's decision comes first: then *help (else NULL). */
static int try_lead(server *srv, worker *w, split **help, int *part)
{
    pthread_mutex_lock(&srv->lead_mu);
    *help = w->help;
    *part = w->help_part;
    if (*help) {
        w->idle = 0;
        pthread_mutex_unlock(&srv->lead_mu);
        return 0;
    }
    if (srv->leader < 0)
        srv->leader = w->index;
    int lead = srv->leader == w->index;
    w->idle = !lead;
    pthread_mutex_unlock(&srv->lead_mu);
    return lead;
}

/* w is about to decide (or to leave): if it leads, an idle follower leads
 * from now on (or, if every thread is busy, the first to finish). */
static void hand_over(server *srv, worker *w)
{
    worker *next = NULL;
    pthread_mutex_lock(&srv->lead_mu);
    w->idle = 0;
    if (srv->leader == w->index) {
        srv->leader = -1;
        for (int i = 0; i < srv->n_workers && !next; i++) {
            worker *f = &srv->workers[(w->index + 1 + i) % srv->n_workers];
            if (f != w && f->idle) {
                next = f;
                f->idle = 0;
                srv->leader = f->index;
            }
        }
    }
    pthread_mutex_unlock(&srv->lead_mu);
    if (next)
        wake(next);
}

/* One turn of a decision thread: decide a waiting robot if there is one,
 * else wait (as the leader on LCM, as a follower on wake_fd) up to
 * timeout_ms. */
static void turn(server *srv, worker *w, int timeout_ms)
{
    split *help;
    int part;
    int lead = try_lead(srv, w, &help, &part);
    if (help) {
        help_with(srv, w, help, part);
        return;
    }
    if (lead)
        drain(srv);
    srv_job job;
    uint64_t arrival;
    if (take_job(srv, &job, &arrival)) {
        hand_over(srv, w);
        decide_and_reply(srv, w->index, &job, arrival);
        finish_job(srv, job.robot_id);
        return;
    }
    struct pollfd fds[2];
    int n = 0;
    fds[n++] = (struct pollfd){w->wake_fd, POLLIN, 0};
    if (lead)
        fds[n++] = (struct pollfd){lcm_get_fileno(srv->rx), POLLIN, 0};
    /* recruitable while it sleeps (a part given since try_lead: at once) */
    if (help_if_asked(srv, w, 1))
        return;
    int ready = poll(fds, (nfds_t)n, timeout_ms);
    pthread_mutex_lock(&srv->lead_mu);
    w->polling = 0;
    pthread_mutex_unlock(&srv->lead_mu);
    if (ready <= 0)
        return;
    if (fds[0].revents & POLLIN) {
        uint64_t v;
        if (read(w->wake_fd, &v, sizeof v) < 0) {
            /* EAGAIN: nothing to clear */
        }
    }
}

/* Decides everything that waits (used at exit, all other threads gone). */
static void finish_all(server *srv, worker *w)
{
    drain(srv);
    srv_job job;
    uint64_t arrival;
    while (take_job(srv, &job, &arrival)) {
        decide_and_reply(srv, w->index, &job, arrival);
        finish_job(srv, job.robot_id);
    }
}

static void *helper_main(void *arg)
{
    worker *w = arg;
    server *srv = w->srv;
    while (!atomic_load(&srv->quit))
        turn(srv, w, 200);
    /* Leave the leadership to someone who is still there; no one recruits
     * w from here on (it is not idle), but a part given before is done. */
    hand_over(srv, w);
    help_if_asked(srv, w, 0);
    sslrl_world_thread_cleanup();
    return NULL;
}

/* ---- stats, reload -------------------------------------------------------------- */

static void report(server *srv, int always)
{
    sslrl_server_stats_t m;
    int64_t by_status[SRV_N_STATUS];
    uint64_t now = mono_ns();
    double up = (now - srv->start_ns) / 1e9;
    live_set *ls = set_acquire(srv);
    int mask = srv_skillset_mask(ls->set);
    set_release(srv, ls);
    pthread_mutex_lock(&srv->mu);
    srv_counters_message(&srv->counters, wall_us(), (int64_t)((now - srv->start_ns) / 1000u),
                         mask, by_status, &m);
    sslrl_server_stats_t_publish(srv->tx, srv->o.stats_channel, &m);
    int active = srv->counters.requests != srv->last_requests;
    if (always || active)
        srv_counters_print_line(&srv->counters, up, stderr);
    srv->last_requests = srv->counters.requests;
    srv_hist_clear(&srv->counters.latency_last);
    pthread_mutex_unlock(&srv->mu);
}

/* Loads and checks every weights path; returns an sslrl code, the new set
 * in *out, the reason in err. */
static int load_set(server *srv, srv_skillset **out, char *err, size_t errlen)
{
    return srv_skillset_load(srv->o.paths, srv->o.n_paths, &srv->o.world, srv->o.threads, stderr,
                             out, err, errlen);
}

/* One SIGHUP's reload, on the loader thread: requests keep being taken and
 * decided on the old set all the while. */
static void reload(server *srv)
{
    char err[1024] = "";
    srv_skillset *fresh = NULL;
    fprintf(stderr, "sslrl-server: SIGHUP: reloading weights\n");
    int rc = load_set(srv, &fresh, err, sizeof err);
    pthread_mutex_lock(&srv->mu);
    if (rc != SSLRL_OK)
        srv->counters.reload_failures++;
    else
        srv->counters.reloads++;
    pthread_mutex_unlock(&srv->mu);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-server: reload refused, the old weights keep running: %s\n", err);
        return;
    }
    int count = srv_skillset_count(fresh), mask = srv_skillset_mask(fresh);
    set_install(srv, fresh);
    fprintf(stderr, "sslrl-server: reloaded %d weights files (skills mask 0x%02x)\n", count,
            mask);
}

/* The loader thread: the first load, then one reload per burst of SIGHUPs
 * (a SIGHUP during a load asks for one more, however many arrive). */
static void *loader_main(void *arg)
{
    server *srv = arg;
    int first = 1;
    pthread_mutex_lock(&srv->load_mu);
    for (;;) {
        while (!srv->load_wanted && !srv->loader_quit)
            pthread_cond_wait(&srv->load_cv, &srv->load_mu);
        if (srv->loader_quit)
            break;
        srv->load_wanted = 0;
        pthread_mutex_unlock(&srv->load_mu);
        if (first) {
            srv_skillset *set = NULL;
            char err[sizeof srv->initial_err] = "";
            int rc = load_set(srv, &set, err, sizeof err);
            if (rc == SSLRL_OK)
                set_install(srv, set);
            first = 0;
            /* under load_mu: the eventfd wakes the main thread, but only a
             * lock orders memory for every tool that checks it (TSan) */
            pthread_mutex_lock(&srv->load_mu);
            srv->initial_rc = rc;
            memcpy(srv->initial_err, err, sizeof err);
            pthread_mutex_unlock(&srv->load_mu);
            uint64_t one = 1;
            if (write(srv->initial_done_fd, &one, sizeof one) < 0) {
                /* cannot fail: a fresh eventfd */
            }
        } else {
            reload(srv);
        }
        pthread_mutex_lock(&srv->load_mu);
    }
    pthread_mutex_unlock(&srv->load_mu);
    sslrl_world_thread_cleanup();
    return NULL;
}

static void request_load(server *srv)
{
    pthread_mutex_lock(&srv->load_mu);
    srv->load_wanted = 1;
    pthread_cond_signal(&srv->load_cv);
    pthread_mutex_unlock(&srv->load_mu);
}

/* Starts the loader at normal priority, whatever the server's. */
static int start_loader(server *srv)
{
    pthread_attr_t a;
    pthread_attr_init(&a);
    if (srv->o.rt_priority) {
        struct sched_param sp = {.sched_priority = 0};
        pthread_attr_setinheritsched(&a, PTHREAD_EXPLICIT_SCHED);
        pthread_attr_setschedpolicy(&a, SCHED_OTHER);
        pthread_attr_setschedparam(&a, &sp);
    }
    int e = pthread_create(&srv->loader, &a, loader_main, srv);
    pthread_attr_destroy(&a);
    return e;
}

static void stop_loader(server *srv)
{
    pthread_mutex_lock(&srv->load_mu);
    srv->loader_quit = 1;
    pthread_cond_signal(&srv->load_cv);
    pthread_mutex_unlock(&srv->load_mu);
    pthread_join(srv->loader, NULL);
}

/* ---- command line ----------------------------------------------------------------- */

static void usage(FILE *out)
{
    fprintf(out,
            "usage: sslrl-server [options] [WEIGHTS...]\n"
            "  WEIGHTS                weights files or directories of *.sslrlw (default: weights/)\n"
            "  --field NAME           field preset: paper, divb, diva (default paper); every\n"
            "                         weights file must have been trained on it\n"
            "  --robot NAME           robot model: paper or ssl (default: paper on the paper\n"
            "                         field, ssl on the others); a weights directory serves\n"
            "                         its subdirectory FIELD-ROBOT (weights/divb-ssl/) if it\n"
            "                         has one, else its own files\n"
            "  --request-url URL      LCM URL the requests arrive on\n"
            "                         (default udpm://239.255.76.67:7667?ttl=0)\n"
            "  --reply-url URL        LCM URL replies and stats are published on\n"
            "                         (default udpm://239.255.76.67:7668?ttl=0)\n"
            "  --url URL              one URL for both (slower: see docs/SERVER.md)\n"
            "  --request-channel CH   (default SSLRL_REQUEST)\n"
            "  --reply-channel CH     (default SSLRL_REPLY)\n"
            "  --stats-channel CH     (default SSLRL_STATS)\n"
            "  --max-robots N         robot ids 0..N-1 are served (default 16)\n"
            "  --deadline-ms MS       answer DEADLINE / LATE after this long (default 16)\n"
            "  --threads N            decision threads (default 2)\n"
            "  --split N              a decision may be shared with up to N - 1 idle decision\n"
            "                         threads (1..%d, default 4; 1: never)\n"
            "  --stats-period S       seconds between stats messages (default 1)\n"
            "  --rt-priority P        run every thread SCHED_FIFO at priority P (1..99) with\n"
            "                         memory locked (needs root or CAP_SYS_NICE)\n"
            "  --verbose              print the counters every period even when idle\n"
            "Signals: SIGHUP reloads the weights (a bad file keeps the old ones),\n"
            "SIGINT / SIGTERM stop cleanly. See docs/SERVER.md.\n",
            SSLRL_SKILL_MAX_PARTS);
}

static int parse_int(const char *s, int lo, int hi, int *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return -1;
    *out = (int)v;
    return 0;
}

static int parse_double(const char *s, double lo, double hi, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !(v >= lo && v <= hi))
        return -1;
    *out = v;
    return 0;
}

/* Returns 0 to run, 1 for --help, -1 on a usage error (already printed). */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_FIELD = 256, O_ROBOT, O_RQ_URL, O_RP_URL, O_URL, O_RQ_CH, O_RP_CH, O_ST_CH, O_ROBOTS,
           O_DEADLINE, O_THREADS, O_SPLIT, O_PERIOD, O_RT, O_VERBOSE, O_HELP };
    static const struct option longopts[] = {
        {"field", required_argument, 0, O_FIELD},
        {"robot", required_argument, 0, O_ROBOT},
        {"request-url", required_argument, 0, O_RQ_URL},
        {"reply-url", required_argument, 0, O_RP_URL},
        {"url", required_argument, 0, O_URL},
        {"request-channel", required_argument, 0, O_RQ_CH},
        {"reply-channel", required_argument, 0, O_RP_CH},
        {"stats-channel", required_argument, 0, O_ST_CH},
        {"max-robots", required_argument, 0, O_ROBOTS},
        {"deadline-ms", required_argument, 0, O_DEADLINE},
        {"threads", required_argument, 0, O_THREADS},
        {"split", required_argument, 0, O_SPLIT},
        {"stats-period", required_argument, 0, O_PERIOD},
        {"rt-priority", required_argument, 0, O_RT},
        {"verbose", no_argument, 0, O_VERBOSE},
        {"help", no_argument, 0, O_HELP},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->request_url = SSLRL_DMM_REQUEST_URL;
    o->reply_url = SSLRL_DMM_REPLY_URL;
    o->request_channel = SSLRL_DMM_REQUEST_CHANNEL;
    o->reply_channel = SSLRL_DMM_REPLY_CHANNEL;
    o->stats_channel = SSLRL_DMM_STATS_CHANNEL;
    o->field_name = "paper";
    o->max_robots = 16;
    o->deadline_ms = 16;
    o->threads = 2;
    o->split = 4;
    o->stats_period = 1;
    int c, bad = 0;
    opterr = 0;
    while (!bad && (c = getopt_long(argc, argv, "hv", longopts, NULL)) != -1) {
        switch (c) {
        case O_FIELD: o->field_name = optarg; break;
        case O_ROBOT: o->robot_name = optarg; break;
        case O_RQ_URL: o->request_url = optarg; break;
        case O_RP_URL: o->reply_url = optarg; break;
        case O_URL: o->request_url = o->reply_url = optarg; break;
        case O_RQ_CH: o->request_channel = optarg; break;
        case O_RP_CH: o->reply_channel = optarg; break;
        case O_ST_CH: o->stats_channel = optarg; break;
        case O_ROBOTS:
            if (parse_int(optarg, 1, MAX_ROBOTS_LIMIT, &o->max_robots))
                bad = fprintf(stderr, "sslrl-server: --max-robots wants 1..%d\n",
                              MAX_ROBOTS_LIMIT);
            break;
        case O_DEADLINE:
            if (parse_double(optarg, 0.001, 10000, &o->deadline_ms))
                bad = fprintf(stderr, "sslrl-server: --deadline-ms wants 0.001..10000\n");
            break;
        case O_THREADS:
            if (parse_int(optarg, 1, MAX_THREADS, &o->threads))
                bad = fprintf(stderr, "sslrl-server: --threads wants 1..%d\n", MAX_THREADS);
            break;
        case O_SPLIT:
            if (parse_int(optarg, 1, SSLRL_SKILL_MAX_PARTS, &o->split))
                bad = fprintf(stderr, "sslrl-server: --split wants 1..%d\n", SSLRL_SKILL_MAX_PARTS);
            break;
        case O_PERIOD:
            if (parse_double(optarg, 0.01, 3600, &o->stats_period))
                bad = fprintf(stderr, "sslrl-server: --stats-period wants 0.01..3600\n");
            break;
        case O_RT:
            if (parse_int(optarg, 1, 99, &o->rt_priority))
                bad = fprintf(stderr, "sslrl-server: --rt-priority wants 1..99\n");
            break;
        case 'v':
        case O_VERBOSE: o->verbose = 1; break;
        case 'h':
        case O_HELP: usage(stdout); return 1;
        default:
            bad = fprintf(stderr, "sslrl-server: unknown option '%s'\n", argv[optind - 1]);
        }
    }
    if (bad) {
        usage(stderr);
        return -1;
    }
    sslrl_field_preset preset;
    sslrl_robot_model robot = SSLRL_ROBOT_PAPER;
    if (sslrl_field_preset_parse(o->field_name, &preset) != SSLRL_OK) {
        fprintf(stderr, "sslrl-server: unknown field '%s' (paper, divb or diva)\n", o->field_name);
        return -1;
    }
    if (!o->robot_name) /* the paper's field is played by the paper's robot */
        o->robot_name = preset == SSLRL_FIELD_PAPER ? "paper" : "ssl";
    if (sslrl_robot_model_parse(o->robot_name, &robot) != SSLRL_OK ||
        srv_world_make(preset, robot, &o->world) != SSLRL_OK) {
        fprintf(stderr, "sslrl-server: unknown robot model '%s' (paper or ssl)\n", o->robot_name);
        return -1;
    }
    for (int i = optind; i < argc; i++) {
        if (o->n_paths >= MAX_PATHS) {
            fprintf(stderr, "sslrl-server: more than %d weights paths\n", MAX_PATHS);
            return -1;
        }
        o->paths[o->n_paths++] = argv[i];
    }
    if (!o->n_paths)
        o->paths[o->n_paths++] = "weights";
    return 0;
}

/* ---- main ------------------------------------------------------------------------ */

/* Everything that needs no thread, no file and no network. */
static void init_state(server *srv)
{
    pthread_mutex_init(&srv->mu, NULL);
    pthread_mutex_init(&srv->rx_mu, NULL);
    pthread_mutex_init(&srv->slots_mu, NULL);
    pthread_mutex_init(&srv->lead_mu, NULL);
    pthread_mutex_init(&srv->set_mu, NULL);
    pthread_cond_init(&srv->set_cv, NULL);
    pthread_mutex_init(&srv->load_mu, NULL);
    pthread_cond_init(&srv->load_cv, NULL);
    srv->leader = -1;
    atomic_init(&srv->quit, 0);
    atomic_init(&srv->internal_logged, 0);
    srv_counters_init(&srv->counters);
    srv->deadline_ns = (uint64_t)llround(srv->o.deadline_ms * 1e6);
    srv->start_ns = mono_ns();
    /* lcm-gen's encoders compute their type hash into a static on first
     * use: compute it here, before any thread, so that threads only read it. */
    (void)__sslrl_skill_request_t_get_hash();
    (void)__sslrl_skill_reply_t_get_hash();
    (void)__sslrl_server_stats_t_get_hash();
}

/* The signals, already blocked since the first instruction, as a
 * descriptor; -1 on failure. */
static int open_signals(void)
{
    sigset_t mask;
    stop_signals(&mask);
    pthread_sigmask(SIG_BLOCK, &mask, NULL);
    signal(SIGPIPE, SIG_IGN);
    return signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK);
}

/* Real-time scheduling for the main thread, before LCM's receive thread
 * and the decision threads exist (they inherit it). */
static int set_rt_priority(server *srv)
{
    struct sched_param sp = {.sched_priority = srv->o.rt_priority};
    int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (e) {
        fprintf(stderr, "sslrl-server: --rt-priority: %s\n", strerror(e));
        return -1;
    }
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        fprintf(stderr, "sslrl-server: --rt-priority: memory not locked: %s\n", strerror(errno));
    return 0;
}

/* Reads the waiting signals: returns 1 if one of them stops the server. A
 * SIGHUP asks the loader for a reload once the server runs. */
static int read_signals(server *srv, int sig_fd, int running)
{
    struct signalfd_siginfo si;
    int stop = 0;
    while (read(sig_fd, &si, sizeof si) == (ssize_t)sizeof si) {
        if (si.ssi_signo != SIGHUP) {
            fprintf(stderr, "sslrl-server: %s: stopping\n", strsignal((int)si.ssi_signo));
            stop = 1;
        } else if (running) {
            request_load(srv);
        } else {
            fprintf(stderr, "sslrl-server: SIGHUP while starting: the weights are being loaded\n");
        }
    }
    return stop;
}

/* Waits for the first load while answering signals. Returns 0 when the
 * weights are in, 1 when they were refused, 2 when a signal stops the
 * server first. */
static int wait_first_load(server *srv, int sig_fd)
{
    for (;;) {
        struct pollfd fds[2] = {{sig_fd, POLLIN, 0}, {srv->initial_done_fd, POLLIN, 0}};
        if (poll(fds, 2, -1) < 0 && errno != EINTR)
            return 1;
        if ((fds[0].revents & POLLIN) && read_signals(srv, sig_fd, 0))
            return 2;
        if (fds[1].revents & POLLIN) {
            pthread_mutex_lock(&srv->load_mu);
            int rc = srv->initial_rc;
            if (rc != SSLRL_OK)
                fprintf(stderr, "sslrl-server: refusing to start: %s\n", srv->initial_err);
            pthread_mutex_unlock(&srv->load_mu);
            return rc == SSLRL_OK ? 0 : 1;
        }
    }
}

static int start_lcm(server *srv)
{
    srv->slots = calloc((size_t)srv->o.max_robots, sizeof *srv->slots);
    srv->rx = lcm_create(srv->o.request_url);
    srv->tx = strcmp(srv->o.request_url, srv->o.reply_url) ? lcm_create(srv->o.reply_url) : srv->rx;
    if (!srv->slots || !srv->rx || !srv->tx) {
        fprintf(stderr, "sslrl-server: cannot start LCM on %s / %s%s\n", srv->o.request_url,
                srv->o.reply_url,
                strncmp(srv->o.request_url, "udpm", 4) ? ""
                                                       : " (udpm needs a multicast route: "
                                                         "see docs/SERVER.md)");
        return -1;
    }
    srv->sub = lcm_subscribe(srv->rx, srv->o.request_channel, on_request, srv);
    if (!srv->sub) {
        fprintf(stderr, "sslrl-server: cannot subscribe to %s\n", srv->o.request_channel);
        return -1;
    }
    lcm_subscription_set_queue_capacity(srv->sub, LCM_QUEUE_CAPACITY);
    return 0;
}

static int start_workers(server *srv)
{
    srv->n_workers = srv->o.threads;
    for (int i = 0; i < srv->n_workers; i++) {
        worker *w = &srv->workers[i];
        w->srv = srv;
        w->index = i;
        w->wake_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
        if (w->wake_fd < 0) {
            fprintf(stderr, "sslrl-server: eventfd: %s\n", strerror(errno));
            return -1;
        }
    }
    for (int i = 0; i < srv->n_workers; i++) {
        if (pthread_create(&srv->workers[i].thread, NULL, helper_main, &srv->workers[i]) != 0) {
            fprintf(stderr, "sslrl-server: cannot start a decision thread\n");
            return -1;
        }
    }
    if (srv->o.rt_priority && srv->o.rt_priority < 99) {
        /* signals and reports before decisions */
        struct sched_param sp = {.sched_priority = srv->o.rt_priority + 1};
        pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    }
    return 0;
}

/* The main thread's life once the server runs: signals and reports. */
static void control_loop(server *srv, int sig_fd)
{
    const uint64_t period = (uint64_t)llround(srv->o.stats_period * 1e9);
    uint64_t next_report = srv->start_ns + period;
    for (;;) {
        uint64_t now = mono_ns();
        int timeout = now >= next_report ? 0 : (int)((next_report - now + 999999) / 1000000);
        struct pollfd p = {sig_fd, POLLIN, 0};
        if (poll(&p, 1, timeout) > 0 && read_signals(srv, sig_fd, 1))
            return;
        now = mono_ns();
        if (now >= next_report) {
            report(srv, srv->o.verbose);
            next_report += period;
            if (next_report <= now)
                next_report = now + period;
        }
    }
}

/* Lets the decision threads finish what they decide, answers what still
 * waits, reports, and frees everything. */
static void shut_down(server *srv)
{
    atomic_store(&srv->quit, 1);
    for (int i = 0; i < srv->n_workers; i++)
        wake(&srv->workers[i]);
    for (int i = 0; i < srv->n_workers; i++)
        pthread_join(srv->workers[i].thread, NULL);
    finish_all(srv, &srv->workers[0]);
    report(srv, 0);
    pthread_mutex_lock(&srv->mu); /* a reload in progress still counts */
    srv_counters_print_summary(&srv->counters, (mono_ns() - srv->start_ns) / 1e9, stderr);
    pthread_mutex_unlock(&srv->mu);
    stop_loader(srv); /* after the summary: a reload in progress ends first */
    lcm_unsubscribe(srv->rx, srv->sub);
    if (srv->tx != srv->rx)
        lcm_destroy(srv->tx);
    lcm_destroy(srv->rx);
    srv_skillset_destroy(srv->cur->set);
    free(srv->cur);
    free(srv->slots);
    for (int i = 0; i < srv->n_workers; i++)
        close(srv->workers[i].wake_fd);
    close(srv->initial_done_fd);
    sslrl_world_thread_cleanup();
}

/* The threads and descriptors that need no weights and no network: the
 * signalfd, the loader thread (real-time scheduling first, if asked).
 * Returns the signalfd, or -1 with a message. */
static int prepare(server *srv)
{
    init_state(srv);
    int sig_fd = open_signals();
    srv->initial_done_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (sig_fd < 0 || srv->initial_done_fd < 0) {
        fprintf(stderr, "sslrl-server: signalfd/eventfd: %s\n", strerror(errno));
        return -1;
    }
    if (srv->o.rt_priority && set_rt_priority(srv) != 0)
        return -1;
    if (start_loader(srv) != 0) {
        fprintf(stderr, "sslrl-server: cannot start the loader thread\n");
        return -1;
    }
    return sig_fd;
}

static void print_ready(server *srv)
{
    live_set *ls = set_acquire(srv);
    fprintf(stderr,
            "sslrl-server: ready: %d skills (mask 0x%02x), world %s, requests %s on %s, "
            "replies %s and stats %s on %s, %d robots, deadline %.3g ms, %d threads%s\n",
            srv_skillset_count(ls->set), srv_skillset_mask(ls->set), srv->o.world.name,
            srv->o.request_channel, srv->o.request_url, srv->o.reply_channel,
            srv->o.stats_channel, srv->o.reply_url, srv->o.max_robots, srv->o.deadline_ms,
            srv->o.threads, srv->o.rt_priority ? ", SCHED_FIFO" : "");
    set_release(srv, ls);
}

int main(int argc, char **argv)
{
    static server srv_storage;
    server *srv = &srv_storage;
    int rc = parse_args(argc, argv, &srv->o);
    if (rc)
        return rc > 0 ? 0 : 2;
    setvbuf(stderr, NULL, _IOLBF, 0);
    int sig_fd = prepare(srv);
    if (sig_fd < 0)
        return 1;
    request_load(srv);
    rc = wait_first_load(srv, sig_fd);
    if (rc == 2) { /* stopped before it ever ran: exit 0 with the (empty) summary */
        pthread_mutex_lock(&srv->mu);
        srv_counters_print_summary(&srv->counters, (mono_ns() - srv->start_ns) / 1e9, stderr);
        pthread_mutex_unlock(&srv->mu);
        return 0;
    }
    if (rc != 0 || start_lcm(srv) != 0 || start_workers(srv) != 0)
        return 1;
    print_ready(srv);
    control_loop(srv, sig_fd);
    shut_down(srv);
    close(sig_fd);
    return 0;
}
