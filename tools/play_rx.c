/* The receiving thread of the episode loop and its ring (play_rx.h). */
#include "play_rx.h"

#include <errno.h>
#include <lcm/lcm.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

uint64_t play_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

/* ---- the ring -------------------------------------------------------------------- */

int play_ring_init(play_ring *q, int capacity)
{
    memset(q, 0, sizeof *q);
    if (capacity < 1 || !(q->slot = calloc((size_t)capacity, sizeof *q->slot)))
        return -1;
    q->capacity = capacity;
    pthread_mutex_init(&q->lock, NULL);
    return 0;
}

void play_ring_free(play_ring *q)
{
    if (q->slot)
        pthread_mutex_destroy(&q->lock);
    free(q->slot);
    memset(q, 0, sizeof *q);
}

int play_ring_push(play_ring *q, const void *data, size_t size, uint64_t arrived_ns)
{
    if (size > PLAY_RX_MAX_MESSAGE)
        return -1;
    pthread_mutex_lock(&q->lock);
    int queued = q->count < q->capacity;
    if (queued) {
        play_arrival *a = &q->slot[(q->head + q->count) % q->capacity];
        a->arrived_ns = arrived_ns;
        a->size = (uint32_t)size;
        memcpy(a->data, data, size);
        q->count++;
    } else {
        q->dropped++;
    }
    pthread_mutex_unlock(&q->lock);
    return queued;
}

int play_ring_pop(play_ring *q, play_arrival *out)
{
    pthread_mutex_lock(&q->lock);
    int got = q->count > 0;
    if (got) {
        const play_arrival *a = &q->slot[q->head];
        out->arrived_ns = a->arrived_ns;
        out->size = a->size;
        memcpy(out->data, a->data, a->size);
        q->head = (q->head + 1) % q->capacity;
        q->count--;
    }
    pthread_mutex_unlock(&q->lock);
    return got;
}

int64_t play_ring_take_dropped(play_ring *q)
{
    pthread_mutex_lock(&q->lock);
    int64_t n = q->dropped;
    q->dropped = 0;
    pthread_mutex_unlock(&q->lock);
    return n;
}

/* ---- the thread ------------------------------------------------------------------ */

struct play_rx {
    lcm_t *lcm;               /* handled by the thread alone */
    lcm_subscription_t *sub;
    play_ring ring;
    int ready_fd;             /* eventfd (semaphore): one count per queued arrival */
    int stop_fd;              /* eventfd: written once to end the thread */
    pthread_t thread;
    int started;
};

/* Runs in the thread: the stamp first, then only a copy. */
static void on_message(const lcm_recv_buf_t *rb, const char *channel, void *user)
{
    uint64_t now = play_now_ns();
    (void)channel;
    play_rx *x = user;
    uint64_t one = 1;
    if (play_ring_push(&x->ring, rb->data, rb->data_size, now) == 1 &&
        write(x->ready_fd, &one, sizeof one) != (ssize_t)sizeof one)
        perror("play_rx: eventfd"); /* cannot happen below 2^64 - 1 counts */
}

static void *receive(void *arg)
{
    play_rx *x = arg;
    struct pollfd p[2] = {{lcm_get_fileno(x->lcm), POLLIN, 0}, {x->stop_fd, POLLIN, 0}};
    for (;;) {
        if (poll(p, 2, -1) < 0) {
            if (errno == EINTR)
                continue;
            perror("play_rx: poll");
            return NULL;
        }
        if (p[1].revents)
            return NULL;
        if (p[0].revents & POLLIN)
            while (lcm_handle_timeout(x->lcm, 0) > 0) {
            }
    }
}

play_rx *play_rx_open(const char *url, const char *channel, const char *tool)
{
    play_rx *x = calloc(1, sizeof *x);
    if (!x || play_ring_init(&x->ring, PLAY_RX_CAPACITY) < 0) {
        fprintf(stderr, "%s: out of memory\n", tool);
        free(x);
        return NULL;
    }
    x->ready_fd = eventfd(0, EFD_NONBLOCK | EFD_SEMAPHORE | EFD_CLOEXEC);
    x->stop_fd = eventfd(0, EFD_CLOEXEC);
    if (x->ready_fd < 0 || x->stop_fd < 0) {
        fprintf(stderr, "%s: eventfd: %s\n", tool, strerror(errno));
        goto fail;
    }
    if (!(x->lcm = lcm_create(url))) {
        fprintf(stderr, "%s: cannot start LCM on %s\n", tool, url);
        goto fail;
    }
    if (!(x->sub = lcm_subscribe(x->lcm, channel, on_message, x))) {
        fprintf(stderr, "%s: cannot subscribe to %s\n", tool, channel);
        goto fail;
    }
    lcm_subscription_set_queue_capacity(x->sub, PLAY_RX_CAPACITY);
    /* SIGINT and SIGTERM go to the program's own threads (play_catch_signals). */
    sigset_t all, old;
    sigfillset(&all);
    pthread_sigmask(SIG_BLOCK, &all, &old);
    int e = pthread_create(&x->thread, NULL, receive, x);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (e) {
        fprintf(stderr, "%s: cannot start the receiving thread: %s\n", tool, strerror(e));
        goto fail;
    }
    x->started = 1;
    return x;
fail:
    play_rx_close(x);
    return NULL;
}

void play_rx_close(play_rx *x)
{
    if (!x)
        return;
    uint64_t one = 1;
    if (x->started && write(x->stop_fd, &one, sizeof one) == (ssize_t)sizeof one)
        pthread_join(x->thread, NULL);
    if (x->sub)
        lcm_unsubscribe(x->lcm, x->sub);
    if (x->lcm)
        lcm_destroy(x->lcm);
    if (x->ready_fd >= 0)
        close(x->ready_fd);
    if (x->stop_fd >= 0)
        close(x->stop_fd);
    play_ring_free(&x->ring);
    free(x);
}

int play_rx_fileno(const play_rx *x)
{
    return x->ready_fd;
}

int play_rx_pop(play_rx *x, play_arrival *out)
{
    uint64_t n; /* the eventfd counts arrivals pushed before it was written */
    if (read(x->ready_fd, &n, sizeof n) != (ssize_t)sizeof n)
        return 0;
    return play_ring_pop(&x->ring, out);
}

int64_t play_rx_take_dropped(play_rx *x)
{
    return play_ring_take_dropped(&x->ring);
}
