/* sslrl-latency: the latency bench. Plays real episodes of the six
 * experiments through sslrl-server over LCM, as a team's DMM would (the
 * shared loop of tools/play.h): for each robot count of --robots, --seconds
 * of episodes at --rate Hz per robot, then --flat-seconds flat out; prints
 * round-trip p50 / p99 / p99.9 / max and deadline misses. Against
 * sslrl-echo instead of the server it measures LCM alone.
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "play.h"
#include "tool_common.h"

typedef struct options {
    play_config play;
    int robots[PLAY_MAX_ROBOTS];
    int n_robot_settings;
    double rate, seconds, flat_seconds;
    int burst, kicker, rt_priority;
    const char *csv;
} options;

typedef struct bench {
    const options *o;
    int64_t episode_counter;
    FILE *csv;
} bench;

/* ---- hooks ------------------------------------------------------------------ */

/* Robot r rotates through the skills, one episode each. */
static int next_episode(play *pl, play_robot *r)
{
    bench *b = pl->hooks.user;
    r->exp = b->o->play.skills[(r->dmm.robot_id + r->cycle) % b->o->play.n_skills];
    r->episode = b->episode_counter++;
    return 1;
}

/* --kicker: the slowest kind of decision, the ball at the kicker, so that
 * the kick is followed to its end and many moves push the ball. */
static void place_at_kicker(play *pl, play_robot *r)
{
    const sslrl_world_params *p = &pl->skills[r->exp].p;
    sslrl_state *s = &r->s;
    double h = s->robot[2], reach = sslrl_world_front_distance(p) + 0.001;
    s->robot[0] = 0.5 - 0.1 * r->dmm.robot_id;
    s->robot[1] = 0.3 - 0.1 * r->dmm.robot_id;
    s->ball[0] = s->robot[0] + reach * cos(h);
    s->ball[1] = s->robot[1] + reach * sin(h);
    s->robot_vel[0] = s->robot_vel[1] = s->robot_vel[2] = 0;
}

/* --kicker asks again for the same worst-case state: no episode. */
static int stay(play *pl, play_robot *r, const sslrl_skill_reply_t *rp)
{
    (void)pl, (void)r, (void)rp;
    return 1;
}

static void csv_row(play *pl, play_robot *r, const sslrl_skill_reply_t *rp, double rtt_us)
{
    bench *b = pl->hooks.user;
    fprintf(b->csv, "%s,%d,%d,%d,%.1f,%d,%d\n", pl->period_ns ? "paced" : "flat", pl->n_robots,
            r->dmm.robot_id, rp->status, rtt_us, rp->queue_us, rp->compute_us);
}

/* ---- the bench ----------------------------------------------------------------- */

static void print_header(const options *o)
{
    printf("sslrl-latency: round trip %s -> %s, episodes of experiments", o->play.request_url,
           o->play.reply_url);
    for (int i = 0; i < o->play.n_skills; i++)
        printf(" %d", o->play.skills[i]);
    printf(", %s%s\n", o->burst ? "robots in one burst per tick" : "robots spread over the tick",
           o->kicker ? ", every state with the ball at the kicker (worst case)" : "");
    printf("%-14s %7s %8s %8s %8s %8s %8s | %8s %8s %8s | %6s %8s %6s %5s\n", "setting",
           "replies", "per_s", "rtt_p50", "rtt_p99", "rtt_p999", "rtt_max", "dec_p50", "dec_p99",
           "dec_max", "p99gap", "over_p99", "misses", "lost");
    printf("%-14s %7s %8s %8s %8s %8s %8s | %8s %8s %8s | %6s %8s %6s %5s\n", "", "", "", "us",
           "us", "us", "us", "us", "us", "us", "us", "us", ">16ms", "");
}

static void print_row(play *pl, const char *label, double seconds)
{
    play_sort(pl);
    const play_samples *t = &pl->rtt, *c = &pl->compute;
    printf("%-14s %7lld %8.1f %8.1f %8.1f %8.1f %8.1f | %8.1f %8.1f %8.1f | %6.1f %8.1f %6lld %5lld\n",
           label, (long long)pl->replies, pl->replies / seconds, play_quantile(t, 0.5),
           play_quantile(t, 0.99), play_quantile(t, 0.999), play_quantile(t, 1.0),
           play_quantile(c, 0.5), play_quantile(c, 0.99), play_quantile(c, 1.0),
           play_quantile(t, 0.99) - play_quantile(c, 0.99), play_quantile(&pl->over, 0.99),
           (long long)pl->misses, (long long)(pl->lost + pl->refused));
    play_report_dropped(pl);
    fflush(stdout);
}

/* One setting: n robots, paced (pass 0) or flat out (pass 1). */
static int run_setting(play *pl, const options *o, int n, int pass)
{
    double secs = pass ? o->flat_seconds : o->seconds;
    if (secs <= 0 || (pass == 0 && o->rate <= 0))
        return 0;
    pl->period_ns = pass ? 0 : (uint64_t)llround(1e9 / o->rate);
    pl->burst = o->burst;
    play_reset_counters(pl);
    play_start_robots(pl, n);
    uint64_t t0 = play_now_ns();
    if (play_run(pl, t0 + (uint64_t)llround(secs * 1e9)) < 0)
        return -1;
    char label[32];
    if (pass)
        snprintf(label, sizeof label, "%dx flat out", n);
    else
        snprintf(label, sizeof label, "%dx %.0f Hz", n, o->rate);
    print_row(pl, label, (play_now_ns() - t0) / 1e9);
    return 0;
}

static int run_bench(play *pl, const options *o)
{
    print_header(o);
    for (int k = 0; k < o->n_robot_settings; k++)
        for (int pass = 0; pass < 2; pass++)
            if (run_setting(pl, o, o->robots[k], pass) < 0)
                return -1;
    printf("rtt = request published -> reply received by this DMM; dec = the server's decision "
           "time (reply.compute_us); p99gap = rtt_p99 - dec_p99; over_p99 = the p99 of rtt - dec, "
           "request by request (against sslrl-echo: LCM's own round trip); misses = round trips "
           "over %.0f ms or DEADLINE/LATE replies\n", o->play.deadline_ms);
    return 0;
}

/* ---- command line ----------------------------------------------------------------- */

static void usage(FILE *out)
{
    fprintf(out, "usage: sslrl-latency [options]\n");
    play_usage(out);
    fprintf(out,
            "  --robots LIST          robot counts (default 1-6)\n"
            "  --rate HZ              requests per second per robot (default 60)\n"
            "  --burst                all robots ask on the same tick (default: spread)\n"
            "  --kicker               every request has the ball at the robot's kicker,\n"
            "                         the slowest kind of decision (no episodes are played)\n"
            "  --seconds S            seconds per paced setting (default 10)\n"
            "  --flat-seconds S       seconds flat out per robot count (default 3, 0: none)\n"
            "  --rt-priority P        run this DMM SCHED_FIFO at priority P (root)\n"
            "  --csv FILE             every round trip: pacing,robots,robot,status,rtt_us,\n"
            "                         queue_us,compute_us\n"
            "LCM alone: run sslrl-echo instead of sslrl-server (docs/BENCHMARKS.md).\n");
}


/* Returns 0 to run, 1 after --help, -1 on a usage error. */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_ROBOTS = PLAY_OPT_END, O_RATE, O_BURST, O_KICKER, O_SECONDS, O_FLAT, O_RT, O_CSV,
           O_HELP };
    static const struct option longopts[] = {
        PLAY_LONGOPTS,
        {"robots", required_argument, 0, O_ROBOTS}, {"rate", required_argument, 0, O_RATE},
        {"burst", no_argument, 0, O_BURST},         {"kicker", no_argument, 0, O_KICKER},
        {"seconds", required_argument, 0, O_SECONDS},
        {"flat-seconds", required_argument, 0, O_FLAT},
        {"rt-priority", required_argument, 0, O_RT}, {"csv", required_argument, 0, O_CSV},
        {"help", no_argument, 0, O_HELP},           {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    play_config_default(&o->play);
    o->rate = 60;
    o->seconds = 10;
    o->flat_seconds = 3;
    o->n_robot_settings = play_parse_list("1-6", 1, PLAY_MAX_ROBOTS, o->robots, PLAY_MAX_ROBOTS);
    long n = 0;
    int opt, bad = 0;
    opterr = 0;
    while (!bad && (opt = getopt_long(argc, argv, "h", longopts, NULL)) != -1) {
        switch (opt) {
        case O_ROBOTS:
            bad = (o->n_robot_settings = play_parse_list(optarg, 1, PLAY_MAX_ROBOTS, o->robots,
                                                         PLAY_MAX_ROBOTS)) < 1;
            break;
        case O_RATE: bad = tool_double("--rate", optarg, 0, 10000, &o->rate); break;
        case O_BURST: o->burst = 1; break;
        case O_KICKER: o->kicker = 1; break;
        case O_SECONDS: bad = tool_double("--seconds", optarg, 0, 86400, &o->seconds); break;
        case O_FLAT: bad = tool_double("--flat-seconds", optarg, 0, 86400, &o->flat_seconds); break;
        case O_RT:
            bad = tool_int("--rt-priority", optarg, 1, 99, &n);
            o->rt_priority = (int)n;
            break;
        case O_CSV: o->csv = optarg; break;
        case 'h':
        case O_HELP: usage(stdout); return 1;
        default: bad = play_option(&o->play, opt, optarg) <= 0;
        }
    }
    if (bad || optind < argc) {
        fprintf(stderr, "sslrl-latency: bad arguments (%s)\n", argv[optind - 1 < argc ? optind - 1 : 0]);
        usage(stderr);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static options o;
    static play pl;
    int rc = parse_args(argc, argv, &o);
    if (rc)
        return rc > 0 ? 0 : 2;
    play_catch_signals();
    if (o.rt_priority && play_rt_priority(o.rt_priority, "sslrl-latency") < 0)
        return 1;
    bench b = {.o = &o};
    if (o.csv && !(b.csv = fopen(o.csv, "w"))) {
        fprintf(stderr, "sslrl-latency: %s: %s\n", o.csv, strerror(errno));
        return 1;
    }
    if (b.csv)
        fprintf(b.csv, "pacing,robots,robot,status,rtt_us,queue_us,compute_us\n");
    const play_hooks hooks = {.next_episode = next_episode,
                              .place = o.kicker ? place_at_kicker : NULL,
                              .on_reply = b.csv ? csv_row : NULL,
                              .on_command = o.kicker ? stay : NULL,
                              .user = &b};
    int max_robots = 0;
    for (int k = 0; k < o.n_robot_settings; k++)
        max_robots = o.robots[k] > max_robots ? o.robots[k] : max_robots;
    rc = play_open(&pl, &o.play, max_robots, &hooks, "sslrl-latency") < 0 ? 1
         : run_bench(&pl, &o) < 0                                       ? 1
                                                                        : 0;
    if (play_interrupted) {
        fprintf(stderr, "sslrl-latency: interrupted\n");
        rc = 130;
    }
    play_close(&pl);
    if (b.csv)
        fclose(b.csv);
    return rc;
}
