/* sslrl-echo: LCM's own round trip, no server. Answers every request on
 * the request channel at once with an OK reply of action 0: the same
 * decode, encode and publish as sslrl-server, without a decision. Run
 * sslrl-latency against it to see what LCM alone costs
 * (docs/BENCHMARKS.md); --rt-priority as the server's, so that LCM alone
 * is measured under the scheduling the server is. --hold-us N keeps the
 * core busy N microseconds before each reply, as a decision does, and
 * says so in the reply's compute_us: LCM's round trip beside a busy core.
 * Stops on SIGINT / SIGTERM, or after --seconds.
 */
#include <getopt.h>
#include <lcm/lcm.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "play.h"
#include "sslrl_dmm.h"
#include "tool_common.h"

typedef struct echo {
    const char *request_url, *reply_url, *request_channel, *reply_channel;
    double seconds;        /* 0: until a signal */
    int rt_priority;       /* 0: normal scheduling */
    double hold_us;        /* busy before each reply */
    lcm_t *rx, *tx;
    long answered;
} echo;

static volatile sig_atomic_t stop;
static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

static void on_request(const lcm_recv_buf_t *rb, const char *channel, void *user)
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
    rp.expected_cost = rp.goal_chance = rp.time_to_end = -1; /* no calibration here */
    sslrl_skill_request_t_decode_cleanup(&rq);
    if (ec->hold_us > 0) {
        double t0 = tool_now(), t = t0;
        while ((t - t0) * 1e6 < ec->hold_us)
            t = tool_now();
        rp.compute_us = (int32_t)((t - t0) * 1e6);
    }
    uint8_t buf[256];
    int n = sslrl_skill_reply_t_encode(buf, 0, (int)sizeof buf, &rp);
    if (n > 0 && lcm_publish(ec->tx, ec->reply_channel, buf, (unsigned)n) == 0)
        ec->answered++;
}

static int parse_args(int argc, char **argv, echo *ec)
{
    enum { O_RQ_URL = 256, O_RP_URL, O_URL, O_RQ_CH, O_RP_CH, O_SECONDS, O_RT, O_HOLD, O_HELP };
    static const struct option longopts[] = {
        {"request-url", required_argument, 0, O_RQ_URL}, {"reply-url", required_argument, 0, O_RP_URL},
        {"url", required_argument, 0, O_URL},            {"request-channel", required_argument, 0, O_RQ_CH},
        {"reply-channel", required_argument, 0, O_RP_CH}, {"seconds", required_argument, 0, O_SECONDS},
        {"rt-priority", required_argument, 0, O_RT},     {"hold-us", required_argument, 0, O_HOLD},
        {"help", no_argument, 0, O_HELP},                {0, 0, 0, 0}};
    ec->request_url = SSLRL_DMM_REQUEST_URL;
    ec->reply_url = SSLRL_DMM_REPLY_URL;
    ec->request_channel = SSLRL_DMM_REQUEST_CHANNEL;
    ec->reply_channel = SSLRL_DMM_REPLY_CHANNEL;
    int c, bad = 0;
    long n = 0;
    while (!bad && (c = getopt_long(argc, argv, "h", longopts, NULL)) != -1) {
        switch (c) {
        case O_RQ_URL: ec->request_url = optarg; break;
        case O_RP_URL: ec->reply_url = optarg; break;
        case O_URL: ec->request_url = ec->reply_url = optarg; break;
        case O_RQ_CH: ec->request_channel = optarg; break;
        case O_RP_CH: ec->reply_channel = optarg; break;
        case O_SECONDS: bad = tool_double("--seconds", optarg, 0, 86400, &ec->seconds); break;
        case O_RT:
            bad = tool_int("--rt-priority", optarg, 1, 99, &n);
            ec->rt_priority = (int)n;
            break;
        case O_HOLD: bad = tool_double("--hold-us", optarg, 0, 1e6, &ec->hold_us); break;
        case 'h':
        case O_HELP:
            printf("usage: sslrl-echo [--request-url URL] [--reply-url URL] [--url URL]\n"
                   "                  [--request-channel CH] [--reply-channel CH] [--seconds S]\n"
                   "                  [--rt-priority P] [--hold-us N]\n"
                   "Answers every skill request at once with an OK reply of action 0.\n"
                   "--rt-priority P: SCHED_FIFO at priority P (1..99; root), LCM's own\n"
                   "threads too.\n"
                   "--hold-us N: keep the core busy N us before each reply, as a decision\n"
                   "does (the reply's compute_us says how long it was).\n");
            return 1;
        default: bad = 1;
        }
    }
    if (bad || optind < argc) {
        fprintf(stderr, "sslrl-echo: bad arguments (see --help)\n");
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    echo ec;
    memset(&ec, 0, sizeof ec);
    int rc = parse_args(argc, argv, &ec);
    if (rc)
        return rc > 0 ? 0 : 2;
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    /* before lcm_create(): LCM's receive thread inherits the policy */
    if (ec.rt_priority && play_rt_priority(ec.rt_priority, "sslrl-echo") < 0)
        return 1;
    ec.rx = lcm_create(ec.request_url);
    ec.tx = strcmp(ec.request_url, ec.reply_url) ? lcm_create(ec.reply_url) : ec.rx;
    if (!ec.rx || !ec.tx || !lcm_subscribe(ec.rx, ec.request_channel, on_request, &ec)) {
        fprintf(stderr, "sslrl-echo: cannot start LCM on %s / %s\n", ec.request_url, ec.reply_url);
        return 1;
    }
    fprintf(stderr, "sslrl-echo: ready: %s on %s, replies %s on %s\n", ec.request_channel,
            ec.request_url, ec.reply_channel, ec.reply_url);
    double end = ec.seconds > 0 ? tool_now() + ec.seconds : 0;
    while (!stop && (!end || tool_now() < end)) {
        struct pollfd p = {lcm_get_fileno(ec.rx), POLLIN, 0};
        if (poll(&p, 1, 100) > 0)
            lcm_handle_timeout(ec.rx, 0);
    }
    fprintf(stderr, "sslrl-echo: answered %ld requests\n", ec.answered);
    if (ec.tx != ec.rx)
        lcm_destroy(ec.tx);
    lcm_destroy(ec.rx);
    return 0;
}
