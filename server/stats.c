/* Counters and latency histograms of sslrl-server. */
#include "stats.h"

#include <string.h>

static int bin_of(uint64_t v)
{
    if (v < 128)
        return (int)v;
    int e = 63 - __builtin_clzll(v); /* 2^e <= v < 2^(e+1), e >= 7 */
    int b = 64 * (e - 5) + (int)((v >> (e - 6)) - 64);
    return b < SRV_HIST_BINS ? b : SRV_HIST_BINS - 1;
}

/* The middle of bin b, in ns. */
static double bin_mid(int b)
{
    if (b < 128)
        return b;
    int e = b / 64 + 5, sub = b % 64 + 64;
    double lo = (double)((uint64_t)sub << (e - 6)), w = (double)(1ull << (e - 6));
    return lo + w / 2;
}

void srv_hist_clear(srv_hist *h) { memset(h, 0, sizeof *h); }

void srv_hist_add(srv_hist *h, uint64_t ns)
{
    h->bins[bin_of(ns)]++;
    h->count++;
    if (ns > h->max_ns)
        h->max_ns = ns;
}

double srv_hist_quantile_us(const srv_hist *h, double q)
{
    if (!h->count)
        return 0;
    if (q >= 1)
        return h->max_ns / 1e3;
    /* The smallest value with at least ceil(q * count) values at or below. */
    uint64_t rank = (uint64_t)(q * (double)h->count);
    if ((double)rank < q * (double)h->count)
        rank++;
    if (rank < 1)
        rank = 1;
    uint64_t seen = 0;
    for (int b = 0; b < SRV_HIST_BINS; b++) {
        seen += h->bins[b];
        if (seen >= rank) {
            double v = bin_mid(b);
            return (v < (double)h->max_ns ? v : (double)h->max_ns) / 1e3;
        }
    }
    return h->max_ns / 1e3;
}

void srv_counters_init(srv_counters *c) { memset(c, 0, sizeof *c); }

void srv_counters_reply(srv_counters *c, int status, uint64_t latency_ns)
{
    c->replies++;
    if (status >= 0 && status < SRV_N_STATUS)
        c->by_status[status]++;
    srv_hist_add(&c->latency, latency_ns);
    srv_hist_add(&c->latency_last, latency_ns);
}

void srv_counters_message(const srv_counters *c, int64_t now_us, int64_t uptime_us, int mask,
                          int64_t *by_status, sslrl_server_stats_t *m)
{
    memset(m, 0, sizeof *m);
    m->timestamp_us = now_us;
    m->uptime_us = uptime_us;
    m->requests = c->requests;
    m->replies = c->replies;
    m->n_status = SRV_N_STATUS;
    memcpy(by_status, c->by_status, sizeof c->by_status);
    m->replies_by_status = by_status;
    m->decode_errors = c->decode_errors;
    m->deadline_misses = c->by_status[SRV_DEADLINE] + c->by_status[SRV_LATE];
    m->reloads = c->reloads;
    m->reload_failures = c->reload_failures;
    m->skills_loaded = mask;
    m->latency_p50_us = srv_hist_quantile_us(&c->latency, 0.5);
    m->latency_p99_us = srv_hist_quantile_us(&c->latency, 0.99);
    m->latency_max_us = srv_hist_quantile_us(&c->latency, 1);
    m->last_p50_us = srv_hist_quantile_us(&c->latency_last, 0.5);
    m->last_p99_us = srv_hist_quantile_us(&c->latency_last, 0.99);
    m->last_max_us = srv_hist_quantile_us(&c->latency_last, 1);
    m->compute_p50_us = srv_hist_quantile_us(&c->compute, 0.5);
    m->compute_p99_us = srv_hist_quantile_us(&c->compute, 0.99);
    m->compute_max_us = srv_hist_quantile_us(&c->compute, 1);
}

static void print_statuses(const srv_counters *c, FILE *out)
{
    for (int s = 0; s < SRV_N_STATUS; s++)
        if (s == SRV_OK || c->by_status[s])
            fprintf(out, " %s=%lld", sslrl_dmm_status_name(s), (long long)c->by_status[s]);
}

void srv_counters_print_line(const srv_counters *c, double uptime_s, FILE *out)
{
    fprintf(out, "sslrl-server: t=%.0fs requests=%lld replies=%lld", uptime_s,
            (long long)c->requests, (long long)c->replies);
    print_statuses(c, out);
    fprintf(out, " decode_errors=%lld latency_us p50=%.0f p99=%.0f max=%.0f (last 1s: n=%llu "
                 "p50=%.0f p99=%.0f max=%.0f)\n",
            (long long)c->decode_errors, srv_hist_quantile_us(&c->latency, 0.5),
            srv_hist_quantile_us(&c->latency, 0.99), srv_hist_quantile_us(&c->latency, 1),
            (unsigned long long)c->latency_last.count, srv_hist_quantile_us(&c->latency_last, 0.5),
            srv_hist_quantile_us(&c->latency_last, 0.99),
            srv_hist_quantile_us(&c->latency_last, 1));
    fflush(out);
}

void srv_counters_print_summary(const srv_counters *c, double uptime_s, FILE *out)
{
    fprintf(out, "sslrl-server: summary after %.1f s\n", uptime_s);
    fprintf(out, "  requests       %lld\n", (long long)c->requests);
    fprintf(out, "  replies        %lld\n", (long long)c->replies);
    for (int s = 0; s < SRV_N_STATUS; s++)
        fprintf(out, "    %-14s %lld\n", sslrl_dmm_status_name(s), (long long)c->by_status[s]);
    fprintf(out, "  decode errors  %lld\n", (long long)c->decode_errors);
    fprintf(out, "  deadline misses %lld\n",
            (long long)(c->by_status[SRV_DEADLINE] + c->by_status[SRV_LATE]));
    fprintf(out, "  reloads        %lld (%lld refused)\n", (long long)c->reloads,
            (long long)c->reload_failures);
    fprintf(out, "  latency us     p50 %.1f  p99 %.1f  max %.1f  (arrival to reply, %llu replies)\n",
            srv_hist_quantile_us(&c->latency, 0.5), srv_hist_quantile_us(&c->latency, 0.99),
            srv_hist_quantile_us(&c->latency, 1), (unsigned long long)c->latency.count);
    fprintf(out, "  compute us     p50 %.1f  p99 %.1f  max %.1f  (%llu decisions)\n",
            srv_hist_quantile_us(&c->compute, 0.5), srv_hist_quantile_us(&c->compute, 0.99),
            srv_hist_quantile_us(&c->compute, 1), (unsigned long long)c->compute.count);
    fprintf(out, "  split          %lld (decisions shared with idle threads)\n", (long long)c->split);
    fflush(out);
}
