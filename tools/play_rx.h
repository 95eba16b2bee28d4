/* tools/play_rx.h - the receiving side of the episode loop (play.h): a
 * thread that owns the reply lcm_t, stamps every reply with the clock the
 * moment it arrives and queues its bytes, so that the loop measures a round
 * trip from the request to the reply's arrival, however long the program
 * then spends on the replies before it (--verify's lookahead, the step of
 * the episode).
 *
 * The queue is a fixed ring (play_ring) made at open: no allocation per
 * message. A reply that finds the ring full is dropped and counted.
 */
#ifndef SSLRL_TOOLS_PLAY_RX_H
#define SSLRL_TOOLS_PLAY_RX_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

/* CLOCK_MONOTONIC in nanoseconds: the clock of sent requests and of
 * arrivals. */
uint64_t play_now_ns(void);

/* Bytes of one queued message; an encoded sslrl_skill_reply_t is smaller
 * (play_open checks). */
#define PLAY_RX_MAX_MESSAGE 256
/* Messages the receiver queues before it drops. */
#define PLAY_RX_CAPACITY 1024

typedef struct play_arrival {
    uint64_t arrived_ns; /* play_now_ns() when the receiver got it */
    uint32_t size;
    uint8_t data[PLAY_RX_MAX_MESSAGE];
} play_arrival;

/* A first-in first-out ring of arrivals between one thread that pushes and
 * one that pops. */
typedef struct play_ring {
    play_arrival *slot;
    int capacity, head, count;
    int64_t dropped;          /* pushes refused because it was full */
    pthread_mutex_t lock;
} play_ring;

/* capacity slots, allocated here: 0, or -1 when out of memory. */
int play_ring_init(play_ring *q, int capacity);
void play_ring_free(play_ring *q);
/* Queues a copy of size bytes stamped arrived_ns: 1; 0 when the ring is
 * full (counted in dropped); -1 when size is over PLAY_RX_MAX_MESSAGE (not
 * a reply: ignored, not counted). */
int play_ring_push(play_ring *q, const void *data, size_t size, uint64_t arrived_ns);
/* Moves the oldest arrival into *out: 1, or 0 when the ring is empty. */
int play_ring_pop(play_ring *q, play_arrival *out);
/* The drops since the last call. */
int64_t play_ring_take_dropped(play_ring *q);

typedef struct play_rx play_rx;

/* Subscribes to channel on url and starts the receiving thread. Returns
 * the receiver, or NULL with a message on stderr (tool: its name). The
 * thread is the only one that handles this lcm_t. */
play_rx *play_rx_open(const char *url, const char *channel, const char *tool);
/* Stops the thread and frees everything; NULL is fine. */
void play_rx_close(play_rx *x);
/* A descriptor for poll, readable while arrivals are queued. */
int play_rx_fileno(const play_rx *x);
/* Moves the oldest queued arrival into *out: 1, or 0 when none is. */
int play_rx_pop(play_rx *x, play_arrival *out);
/* Replies dropped because the queue was full, since the last call. */
int64_t play_rx_take_dropped(play_rx *x);

#endif
