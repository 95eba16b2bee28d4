/* The shared episode loop of sslrl-dmm and sslrl-latency (tools/play.h):
 * its queue of arrivals, and the loop over real LCM (udpm:// in the
 * private network namespace tests/netns-run makes) against the real
 * sslrl-server on untrained weights (support_server.h).
 *
 * What is checked is the round trip's meaning: the time from sending a
 * request to its reply arriving at the client, without the client's own
 * work on other replies (--verify's local lookahead, the episode's step).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <string.h>

#include "support_server.h"

#include "../tools/play.h"

/* ---- the ring --------------------------------------------------------------- */

/* First in, first out, through the wrap-around; bytes and stamps kept. */
static void test_ring_order(void **st)
{
    (void)st;
    play_ring q;
    assert_int_equal(play_ring_init(&q, 3), 0);
    play_arrival a;
    assert_int_equal(play_ring_pop(&q, &a), 0);
    uint8_t next = 0, want = 0;
    for (int round = 0; round < 5; round++) {
        for (int k = 0; k < 2; k++, next++) {
            uint8_t msg[3] = {next, (uint8_t)(next + 1), (uint8_t)(next + 2)};
            assert_int_equal(play_ring_push(&q, msg, 1 + next % 3, 1000u + next), 1);
        }
        for (int k = 0; k < 2; k++, want++) {
            assert_int_equal(play_ring_pop(&q, &a), 1);
            assert_int_equal(a.arrived_ns, 1000u + want);
            assert_int_equal(a.size, 1 + want % 3);
            for (uint32_t j = 0; j < a.size; j++)
                assert_int_equal(a.data[j], (uint8_t)(want + j));
        }
    }
    assert_int_equal(play_ring_pop(&q, &a), 0);
    assert_int_equal(play_ring_take_dropped(&q), 0);
    play_ring_free(&q);
}

/* A full ring refuses and counts; what it holds stays; a message too big
 * for a slot is no reply: refused, not counted. */
static void test_ring_full_drops(void **st)
{
    (void)st;
    play_ring q;
    assert_int_equal(play_ring_init(&q, 4), 0);
    uint8_t big[PLAY_RX_MAX_MESSAGE + 1];
    memset(big, 7, sizeof big);
    assert_int_equal(play_ring_push(&q, big, sizeof big, 1), -1);
    assert_int_equal(play_ring_push(&q, big, PLAY_RX_MAX_MESSAGE, 1), 1);
    for (uint8_t i = 1; i < 10; i++)
        assert_int_equal(play_ring_push(&q, &i, 1, i), i < 4 ? 1 : 0);
    assert_int_equal(play_ring_take_dropped(&q), 6);
    assert_int_equal(play_ring_take_dropped(&q), 0);
    play_arrival a;
    assert_int_equal(play_ring_pop(&q, &a), 1);
    assert_int_equal(a.size, PLAY_RX_MAX_MESSAGE);
    assert_int_equal(a.data[PLAY_RX_MAX_MESSAGE - 1], 7);
    for (uint8_t i = 1; i < 4; i++) {
        assert_int_equal(play_ring_pop(&q, &a), 1);
        assert_int_equal(a.data[0], i);
        assert_int_equal(a.arrived_ns, i);
    }
    assert_int_equal(play_ring_pop(&q, &a), 0);
    assert_int_equal(play_ring_push(&q, big, 1, 11), 1); /* room again */
    assert_int_equal(play_ring_take_dropped(&q), 0);
    play_ring_free(&q);
}

/* ---- a witness of the replies on the wire --------------------------------------- */

/* Counts the replies on the reply channel from a thread and lcm_t of its
 * own: when it has seen one, the client's socket has it too. */
typedef struct witness {
    lcm_t *lcm;
    pthread_t thread;
    atomic_int stop;
    atomic_llong seen;
} witness;

static void count_reply(const lcm_recv_buf_t *rb, const char *channel, void *user)
{
    (void)rb, (void)channel;
    witness *w = user;
    atomic_fetch_add(&w->seen, 1);
}

static void *witness_main(void *arg)
{
    witness *w = arg;
    while (!atomic_load(&w->stop)) {
        struct pollfd p = {lcm_get_fileno(w->lcm), POLLIN, 0};
        if (poll(&p, 1, 20) > 0)
            lcm_handle_timeout(w->lcm, 0);
    }
    return NULL;
}

static void witness_start(witness *w, const char *url)
{
    memset(w, 0, sizeof *w);
    assert_non_null(w->lcm = lcm_create(url));
    lcm_subscription_t *sub = lcm_subscribe(w->lcm, SSLRL_DMM_REPLY_CHANNEL, count_reply, w);
    assert_non_null(sub);
    lcm_subscription_set_queue_capacity(sub, 1024);
    assert_int_equal(pthread_create(&w->thread, NULL, witness_main, w), 0);
}

static void witness_stop(witness *w)
{
    atomic_store(&w->stop, 1);
    pthread_join(w->thread, NULL);
    lcm_destroy(w->lcm);
}

/* ---- a client that is slow with every reply ----------------------------------- */

#define MAX_SEEN 1024
#define WORK_MS 5.0 /* what the client spends on each reply */

typedef struct seen {
    uint64_t sent_ns;    /* when its request went out */
    uint64_t arrived_ns; /* the loop's arrival time: sent_ns + the round trip */
    uint64_t handed_ns;  /* when the loop gave it to on_reply */
    uint64_t done_ns;    /* when the client's work on it ended */
} seen;

typedef struct slow_client {
    witness *w;
    int64_t episodes;
    seen s[MAX_SEEN];
    int n;
    int unanswered;      /* the server fell silent (a broken test) */
} slow_client;

static int next_episode(play *pl, play_robot *r)
{
    slow_client *c = pl->hooks.user;
    r->exp = 1;
    r->episode = c->episodes++;
    return 1;
}

static void record(play *pl, play_robot *r, const sslrl_skill_reply_t *rp, double rtt_us)
{
    (void)rp;
    slow_client *c = pl->hooks.user;
    if (c->n >= MAX_SEEN)
        return;
    seen *x = &c->s[c->n++];
    x->sent_ns = r->sent_ns;
    x->arrived_ns = r->sent_ns + (uint64_t)llround(rtt_us * 1e3);
    x->handed_ns = play_now_ns();
}

/* The first reply of a tick waits until the witness has seen the replies
 * to every request sent so far; every reply then takes WORK_MS (a sleep:
 * what matters is the order of the times, not what the work is). */
static int slow_work(play *pl, play_robot *r, const sslrl_skill_reply_t *rp)
{
    (void)r, (void)rp;
    slow_client *c = pl->hooks.user;
    if (c->n == 0)
        return 0;
    seen *x = &c->s[c->n - 1];
    if (c->n == 1 || c->s[c->n - 2].sent_ns != x->sent_ns) {
        double end = fx_now_s() + 10;
        while (atomic_load(&c->w->seen) < pl->sent && fx_now_s() < end)
            fx_sleep_ms(0.2);
        c->unanswered |= atomic_load(&c->w->seen) < pl->sent;
    }
    fx_sleep_ms(WORK_MS);
    x->done_ns = play_now_ns();
    return 0;
}

/* Six robots ask on the same tick and their six replies arrive close
 * together; the client then spends WORK_MS on each. Every reply must have
 * been stamped on arrival: before the client finished its work on the
 * reply handed to it just before (a stamp taken when the reply's turn
 * comes would be after it, and would charge the client's work to the
 * round trip). */
static void test_round_trip_excludes_client_work(void **state)
{
    fixture *f = *state;
    char path[256];
    fx_weights_path(f, 1, path, sizeof path);
    fx_make_weights(path, 1, 7, SSLRL_FIELD_PAPER);
    fx_start_server(f, NULL);
    static witness w;
    witness_start(&w, f->rp_url);

    play_config cfg;
    play_config_default(&cfg);
    cfg.request_url = f->rq_url;
    cfg.reply_url = f->rp_url;
    cfg.weights_dir = f->weights;
    cfg.n_skills = 1;
    cfg.skills[0] = 1;
    static slow_client c;
    memset(&c, 0, sizeof c);
    c.w = &w;
    const play_hooks hooks = {.next_episode = next_episode, .on_reply = record,
                              .on_command = slow_work, .user = &c};
    static play pl;
    const int robots = 6, ticks = 6; /* on an idle machine */
    assert_int_equal(play_open(&pl, &cfg, robots, &hooks, "test_play"), 0);
    pl.period_ns = 200000000ull; /* 5 Hz: six decisions and 6 x WORK_MS fit in a tick */
    pl.burst = 1;
    play_reset_counters(&pl);
    play_start_robots(&pl, robots);
    int rc = play_run(&pl, play_now_ns() + (uint64_t)ticks * pl.period_ns - pl.period_ns / 2);
    static play done; /* its counters, after play_close */
    done = pl;
    play_close(&pl);
    witness_stop(&w);
    assert_int_equal(rc, 0);
    assert_false(c.unanswered);

    /* Every request answered once, nothing lost or dropped on the way. */
    assert_true(done.sent >= robots);
    assert_int_equal(done.replies, done.sent);
    assert_int_equal(done.lost, 0);
    assert_int_equal(done.stray, 0);
    assert_int_equal(done.dropped, 0);
    assert_int_equal(c.n, done.replies);

    int sends = 0, later = 0; /* groups of one send time; the replies after a group's first */
    for (int i = 0, pos = 0; i < c.n; i++) {
        const seen *x = &c.s[i];
        assert_true(x->arrived_ns >= x->sent_ns);
        assert_true(x->arrived_ns <= x->handed_ns);
        assert_true(x->done_ns >= x->handed_ns);
        if (i == 0 || c.s[i - 1].sent_ns != x->sent_ns) {
            sends++;
            pos = 1;
            continue;
        }
        later++;
        pos++;
        if (x->arrived_ns >= c.s[i - 1].done_ns)
            fail_msg("reply %d (%d of its tick) stamped %.3f ms after its request, %.3f ms "
                     "after the client finished the reply before it: the stamp waited for "
                     "the client", i, pos, (x->arrived_ns - x->sent_ns) / 1e6,
                     (double)(x->arrived_ns - c.s[i - 1].done_ns) / 1e6);
    }
    /* Not vacuous: the first tick at least (every robot starts on it) was
     * a burst of replies that came together. The later ones may split
     * where a slow machine (the sanitizers) takes longer than a period. */
    assert_int_equal(later, c.n - sends);
    assert_true(later >= robots - 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ring_order),
        cmocka_unit_test(test_ring_full_drops),
        cmocka_unit_test_setup_teardown(test_round_trip_excludes_client_work, fx_setup,
                                        fx_teardown),
    };
    return cmocka_run_group_tests_name("play", tests, NULL, NULL);
}
