/* sslrl-dmm: the simulated DMM of `make demo`. Plays test episodes
 * SSLRL_TEST_SEED_BASE + i, i < --episodes, of every experiment through
 * sslrl-server over LCM (the shared loop of tools/play.h), each stepped
 * with the action the server replied; prints goals, success rates and
 * latency. --verify also runs the lookahead locally and counts the
 * decisions that differ from the server's.
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "play.h"
#include "sslrl/error.h"
#include "tool_common.h"

typedef struct options {
    play_config play;
    int robots;
    double rate;
    int episodes;
    const char *episodes_csv;
} options;

typedef struct result {
    int exp;
    int outcome;          /* 0 while not finished, -1 if refused by the server */
    int steps;
    double start_chance;  /* the server's goal_chance at the first decision; -1: none */
} result;

typedef struct dmm {
    const options *o;
    result *results;      /* skill-major: skill i, episode j at i * episodes + j */
    int n_jobs, next_job;
    int64_t verify_checked, verify_differ;
} dmm;

/* ---- hooks ------------------------------------------------------------------ */

static int next_episode(play *pl, play_robot *r)
{
    dmm *d = pl->hooks.user;
    if (d->next_job >= d->n_jobs)
        return 0;
    r->job = d->next_job++;
    r->exp = d->results[r->job].exp;
    r->episode = r->job % d->o->episodes;
    return 1;
}

static void episode_done(play *pl, play_robot *r, int outcome)
{
    dmm *d = pl->hooks.user;
    d->results[r->job].outcome = outcome;
    d->results[r->job].steps = r->steps;
}

/* --verify: the same decision and its calibrated reading, bit for bit,
 * from the local lookahead on what the request told the server (a request
 * has no ball spin: the server takes the ball as rolling). */
static int verify(play *pl, play_robot *r, const sslrl_skill_reply_t *rp)
{
    dmm *d = pl->hooks.user;
    sslrl_skill *local = pl->skills[r->exp].local;
    sslrl_state told = r->s;
    sslrl_state_assume_rolling(&told);
    sslrl_decision dec;
    d->verify_checked++;
    if (sslrl_skill_decide(local, &told, &dec) != SSLRL_OK || dec.action != rp->action ||
        memcmp(&dec.value, &rp->value, sizeof dec.value) != 0 ||
        memcmp(&dec.goal_chance, &rp->goal_chance, sizeof dec.goal_chance) != 0 ||
        memcmp(&dec.time_to_end, &rp->time_to_end, sizeof dec.time_to_end) != 0 ||
        memcmp(&dec.cost, &rp->expected_cost, sizeof dec.cost) != 0) {
        if (d->verify_differ++ < 5)
            fprintf(stderr, "sslrl-dmm: experiment %d episode %lld step %d: server chose %d "
                    "(%.17g), the local lookahead %d (%.17g)\n", r->exp, (long long)r->episode,
                    r->steps, rp->action, rp->value, dec.action, dec.value);
    }
    return 0;
}

/* Every command: its first goal chance kept for the report, then --verify
 * where there are local skills. */
static int on_command(play *pl, play_robot *r, const sslrl_skill_reply_t *rp)
{
    dmm *d = pl->hooks.user;
    if (r->steps == 0)
        d->results[r->job].start_chance = rp->goal_chance;
    return pl->skills[r->exp].local ? verify(pl, r, rp) : 0;
}

/* ---- reporting ------------------------------------------------------------------ */

/* One line per experiment; returns 0 if every episode finished. */
static int print_outcomes(const dmm *d, int e)
{
    int n = 0, goals = 0, refused = 0, unfinished = 0, n_chance = 0;
    long steps = 0;
    double chance = 0;
    int by_outcome[SSLRL_OUTCOME_COUNT] = {0};
    for (int j = 0; j < d->n_jobs; j++) {
        const result *r = &d->results[j];
        if (r->exp != e)
            continue;
        if (r->outcome == 0) {
            unfinished++;
        } else if (r->outcome < 0) {
            refused++;
        } else {
            n++;
            steps += r->steps;
            if (r->start_chance >= 0) {
                chance += r->start_chance;
                n_chance++;
            }
            by_outcome[r->outcome]++;
            goals += r->outcome == SSLRL_OUTCOME_GOAL;
        }
    }
    double lo, hi;
    tool_wilson(goals, n, &lo, &hi);
    printf("%-4d %8d %6d %8.1f%% %7.1f-%5.1f%% ", e, n, goals, n ? 100.0 * goals / n : 0.0,
           100 * lo, 100 * hi);
    if (n_chance == n && n > 0)
        printf("%13.1f%% ", 100 * chance / n);
    else
        printf("%14s ", "-");
    printf("%10.1f  ", n ? (double)steps / n : 0.0);
    for (int k = 1; k < SSLRL_OUTCOME_COUNT; k++)
        if (by_outcome[k])
            printf("%s %d  ", sslrl_outcome_name((sslrl_outcome)k), by_outcome[k]);
    if (refused || unfinished)
        printf("REFUSED %d UNFINISHED %d", refused, unfinished);
    printf("\n");
    return refused || unfinished ? -1 : 0;
}

static void print_latency(play *pl, const options *o, double took)
{
    play_sort(pl);
    printf("decisions: %lld requests, %lld replies (", (long long)pl->sent, (long long)pl->replies);
    for (int s = 0; s < SSLRL_DMM_N_STATUS; s++)
        if (pl->by_status[s] || s == 0)
            printf("%sstatus %d: %lld", s ? ", " : "", s, (long long)pl->by_status[s]);
    printf("), %lld lost, %.1f s\n", (long long)pl->lost, took);
    printf("round trip us: p50 %.1f  p99 %.1f  p99.9 %.1f  max %.1f; server decision us: p50 %.1f "
           " p99 %.1f  max %.1f; over %.0f ms: %lld\n",
           play_quantile(&pl->rtt, 0.5), play_quantile(&pl->rtt, 0.99),
           play_quantile(&pl->rtt, 0.999), play_quantile(&pl->rtt, 1),
           play_quantile(&pl->compute, 0.5), play_quantile(&pl->compute, 0.99),
           play_quantile(&pl->compute, 1), o->play.deadline_ms, (long long)pl->misses);
    play_report_dropped(pl);
    if (o->rate <= 0)
        printf("(flat out: each robot asks again as soon as its reply arrives, so the round "
               "trips include queueing at full load; paced figures: sslrl-latency)\n");
}

static int write_episodes_csv(const dmm *d, const char *path)
{
    FILE *fp = fopen(path, "w");
    if (!fp) {
        fprintf(stderr, "sslrl-dmm: %s: %s\n", path, strerror(errno));
        return -1;
    }
    fprintf(fp, "experiment,index,seed,outcome,steps\n");
    for (int j = 0; j < d->n_jobs; j++) {
        const result *r = &d->results[j];
        int idx = j % d->o->episodes;
        fprintf(fp, "%d,%d,%llu,%s,%d\n", r->exp, idx,
                (unsigned long long)(d->o->play.seed_base + (uint64_t)idx),
                r->outcome > 0 ? sslrl_outcome_name((sslrl_outcome)r->outcome)
                               : (r->outcome < 0 ? "refused" : "unfinished"),
                r->steps);
    }
    return fclose(fp) == 0 ? 0 : -1;
}

/* Plays every job and reports; returns 0 if all went well. */
static int run_dmm(play *pl, dmm *d)
{
    const options *o = d->o;
    pl->period_ns = o->rate > 0 ? (uint64_t)llround(1e9 / o->rate) : 0;
    play_reset_counters(pl);
    uint64_t t0 = play_now_ns();
    play_start_robots(pl, o->robots);
    int ok = play_run(pl, UINT64_MAX) == 0;
    double took = (play_now_ns() - t0) / 1e9;

    printf("sslrl-dmm: %d test episodes per experiment (seeds %llu + i), %d robots, %s, "
           "through sslrl-server (%s -> %s)\n",
           o->episodes, (unsigned long long)o->play.seed_base, o->robots,
           o->rate > 0 ? "paced" : "flat out", o->play.request_url, o->play.reply_url);
    printf("%-4s %8s %6s %9s %17s %14s %10s  %s\n", "exp", "episodes", "goals", "success",
           "95% Wilson", "chance@start", "mean_steps", "outcomes");
    for (int i = 0; i < o->play.n_skills; i++)
        ok &= print_outcomes(d, o->play.skills[i]) == 0;
    print_latency(pl, o, took);
    if (o->play.local_skills) {
        printf("verify: %lld of %lld server decisions identical to the local lookahead\n",
               (long long)(d->verify_checked - d->verify_differ), (long long)d->verify_checked);
        ok &= d->verify_differ == 0;
    }
    ok &= !pl->refused && !pl->lost;
    if (o->episodes_csv)
        ok &= write_episodes_csv(d, o->episodes_csv) == 0;
    return ok ? 0 : 1;
}

/* ---- command line ----------------------------------------------------------------- */

static void usage(FILE *out)
{
    fprintf(out, "usage: sslrl-dmm [options]\n");
    play_usage(out);
    fprintf(out,
            "  --robots N             robots playing at once (default 6)\n"
            "  --rate HZ              requests per second per robot (default 0 = flat out)\n"
            "  --episodes N           test episodes per experiment (default 50)\n"
            "  --verify               check every reply against the local lookahead\n"
            "  --episodes-csv FILE    one line per episode: experiment,index,seed,outcome,steps\n");
}

/* Returns 0 to run, 1 after --help, -1 on a usage error. */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_ROBOTS = PLAY_OPT_END, O_RATE, O_EPISODES, O_VERIFY, O_EPCSV, O_HELP };
    static const struct option longopts[] = {
        PLAY_LONGOPTS,
        {"robots", required_argument, 0, O_ROBOTS}, {"rate", required_argument, 0, O_RATE},
        {"episodes", required_argument, 0, O_EPISODES}, {"verify", no_argument, 0, O_VERIFY},
        {"episodes-csv", required_argument, 0, O_EPCSV}, {"help", no_argument, 0, O_HELP},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    play_config_default(&o->play);
    o->robots = 6;
    o->episodes = 50;
    long n = 0;
    int opt, bad = 0;
    opterr = 0;
    while (!bad && (opt = getopt_long(argc, argv, "h", longopts, NULL)) != -1) {
        switch (opt) {
        case O_ROBOTS:
            bad = tool_int("--robots", optarg, 1, PLAY_MAX_ROBOTS, &n);
            o->robots = (int)n;
            break;
        case O_RATE: bad = tool_double("--rate", optarg, 0, 10000, &o->rate); break;
        case O_EPISODES:
            bad = tool_int("--episodes", optarg, 1, 1000000, &n);
            o->episodes = (int)n;
            break;
        case O_VERIFY: o->play.local_skills = 1; break;
        case O_EPCSV: o->episodes_csv = optarg; break;
        case 'h':
        case O_HELP: usage(stdout); return 1;
        default: bad = play_option(&o->play, opt, optarg) <= 0;
        }
    }
    if (bad || optind < argc) {
        fprintf(stderr, "sslrl-dmm: bad arguments (%s)\n", argv[optind - 1 < argc ? optind - 1 : 0]);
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
    dmm d = {.o = &o, .n_jobs = o.play.n_skills * o.episodes};
    if (!(d.results = calloc((size_t)d.n_jobs, sizeof *d.results)))
        return 1;
    for (int i = 0; i < o.play.n_skills; i++)
        for (int j = 0; j < o.episodes; j++)
            d.results[i * o.episodes + j] = (result){.exp = o.play.skills[i], .start_chance = -1};
    const play_hooks hooks = {.next_episode = next_episode,
                              .episode_done = episode_done,
                              .on_command = on_command,
                              .user = &d};
    rc = play_open(&pl, &o.play, o.robots, &hooks, "sslrl-dmm") < 0 ? 1 : run_dmm(&pl, &d);
    if (play_interrupted) {
        fprintf(stderr, "sslrl-dmm: interrupted\n");
        rc = 130;
    }
    play_close(&pl);
    free(d.results);
    return rc;
}
