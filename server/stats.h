/* server/stats.h - sslrl-server's counters and latency histograms.
 *
 * A histogram has constant size: values (nanoseconds) below 128 ns get a
 * bin each, larger ones fall into 64 bins per power of two, so a quantile
 * is exact to 1/64 (1.6 %) of its value, up to ~18 minutes.
 */
#ifndef SSLRL_SERVER_STATS_H
#define SSLRL_SERVER_STATS_H

#include <stdint.h>
#include <stdio.h>

#include "service.h"
#include "sslrl_server_stats_t.h"

#define SRV_HIST_BINS (64 * 36)

typedef struct srv_hist {
    uint64_t count;
    uint64_t max_ns;
    uint32_t bins[SRV_HIST_BINS];
} srv_hist;

void srv_hist_clear(srv_hist *h);
void srv_hist_add(srv_hist *h, uint64_t ns);
/* The q-quantile (0 <= q <= 1) in microseconds; 0 for an empty histogram.
 * q = 1 gives the exact maximum. */
double srv_hist_quantile_us(const srv_hist *h, double q);

typedef struct srv_counters {
    int64_t requests;
    int64_t replies;
    int64_t by_status[SRV_N_STATUS];
    int64_t decode_errors;
    int64_t reloads;
    int64_t reload_failures;
    srv_hist latency;      /* arrival -> reply published, every reply */
    srv_hist latency_last; /* the same since the last report */
    srv_hist compute;      /* decision compute time */
    int64_t split;         /* decisions split over idle threads (--split) */
} srv_counters;

void srv_counters_init(srv_counters *c);
/* Counts one reply of `status` published latency_ns after its request
 * arrived. */
void srv_counters_reply(srv_counters *c, int status, uint64_t latency_ns);

/* Fills a stats message (by_status must have room for SRV_N_STATUS). */
void srv_counters_message(const srv_counters *c, int64_t now_us, int64_t uptime_us, int mask,
                          int64_t *by_status, sslrl_server_stats_t *msg);
/* One line of counters (the periodic report). */
void srv_counters_print_line(const srv_counters *c, double uptime_s, FILE *out);
/* The final summary. */
void srv_counters_print_summary(const srv_counters *c, double uptime_s, FILE *out);

#endif
