/* sslrl-eval: success rate of a weights file on held-out test episodes. */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "calib.h"
#include "late.h"
#include "shooter.h"
#include "tool_common.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sslrl-eval [options] WEIGHTS\n"
            "       sslrl-eval --scripted -e N [options]\n"
            "       sslrl-eval --shooter -e N [options]\n"
            "Plays N greedy test episodes (seeds SSLRL_TEST_SEED_BASE + i, which training never\n"
            "uses) and prints the success rate with its 95 %% Wilson interval and the count of\n"
            "every failure cause, and (for a net) how well its values predict the realised\n"
            "cost-to-go: bias, expected calibration error over ten equal-count bins of the\n"
            "predicted value, and rank correlation, over every decision and at the starts.\n"
            "  -n, --episodes N   test episodes (default 500)\n"
            "      --first I      first test episode index (default 0)\n"
            "  -e, --experiment N with --scripted: the experiment; with a weights file: the\n"
            "                     experiment the file must be for (refused otherwise)\n"
            "      --scripted     evaluate the hand-written baseline instead of a net\n"
            "      --shooter      evaluate the hand-written shooter of the grSim results\n"
            "                     (tools/shooter.c, continuous commands) instead of a net\n"
            "      --gamma G      discount of the lookahead (default: the file's)\n"
            "      --field NAME   paper | divb | diva (default: the file's field)\n"
            "      --robot NAME   with --scripted or --shooter: robot model paper | ssl (default paper)\n"
            "      --validation   use the validation seeds (for choosing hyperparameters)\n"
            "                     instead of the test seeds\n"
            "      --fit-calibration OUT  play the value-calibration seeds instead of the test\n"
            "                     seeds, fit the map from the value to the cost-to-go, the chance\n"
            "                     of a goal and the time left (docs/WEIGHTS.md), and write the\n"
            "                     weights file with it to OUT (WEIGHTS itself is allowed); the\n"
            "                     net and every decision stay the same\n"
            "      --groups G     with --fit-calibration: G time groups, the first the starts\n"
            "                     (1..8, default 6)\n"
            "      --knots K      with --fit-calibration: at most K knots a group (G x K <= 64,\n"
            "                     default 10)\n"
            "      --json         one JSON object on stdout instead of text\n"
            "      --episodes-csv FILE  one line per episode (index, seed, outcome, steps, time)\n"
            "      --as-seen      decide on the state as vision (and so sslrl-server) sees it:\n"
            "                     the ball taken as rolling, its spin unknown; the episode\n"
            "                     still moves on the true state\n"
            "      --latency-ms L a robot that carries out each command L ms late (whole\n"
            "                     substeps of the file's world, up to 10 decision steps;\n"
            "                     tools/late.h)\n"
            "      --lead         with --latency-ms: decide on the state L ms on, moved on by\n"
            "                     the commands in flight, as a DMM that knows its latency would\n"
            "      --reach        also count the reachable starts: those where a robot from rest,\n"
            "                     at the action set's top speed and the model's acceleration,\n"
            "                     could touch the ball's free path before it leaves the field\n"
            "                     (an upper bound on the success rate of any policy)\n"
            "      --calibration-csv FILE  one line per decision (episode, step, predicted and\n"
            "                     realised cost-to-go, and the file's calibrated cost if it has\n"
            "                     a calibration); tools/plot_calibration.py draws it\n"
            "  -q, --quiet        no progress on stderr\n");
}

typedef struct options {
    long n, first, exp_id, groups, knots;
    int scripted, shooter, json, quiet, validation, as_seen, reach, lead;
    double gamma;          /* 0: the file's */
    double latency_ms;     /* 0: commands act at once */
    const char *path, *field_name, *csv_path, *robot_name, *calib_path, *fit_path;
} options;

static uint64_t seed_base(const options *o)
{
    return o->fit_path     ? TOOL_CALIBRATION_SEED_BASE
           : o->validation ? TOOL_VALIDATION_SEED_BASE
                           : SSLRL_TEST_SEED_BASE;
}

/* Returns 0 to evaluate, 1 after --help, 2 on a usage error. */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_FIRST = 256, O_SCRIPTED, O_GAMMA, O_FIELD, O_JSON, O_CSV, O_VALIDATION, O_ROBOT, O_CALIB, O_AS_SEEN, O_SHOOTER, O_FIT, O_GROUPS, O_KNOTS, O_REACH, O_LATENCY, O_LEAD };
    static const struct option longopts[] = {
        {"episodes", required_argument, 0, 'n'}, {"first", required_argument, 0, O_FIRST},
        {"experiment", required_argument, 0, 'e'}, {"scripted", no_argument, 0, O_SCRIPTED},
        {"gamma", required_argument, 0, O_GAMMA}, {"field", required_argument, 0, O_FIELD},
        {"robot", required_argument, 0, O_ROBOT},
        {"json", no_argument, 0, O_JSON},         {"episodes-csv", required_argument, 0, O_CSV},
        {"validation", no_argument, 0, O_VALIDATION}, {"calibration-csv", required_argument, 0, O_CALIB},
        {"as-seen", no_argument, 0, O_AS_SEEN}, {"shooter", no_argument, 0, O_SHOOTER},
        {"fit-calibration", required_argument, 0, O_FIT}, {"knots", required_argument, 0, O_KNOTS},
        {"groups", required_argument, 0, O_GROUPS}, {"reach", no_argument, 0, O_REACH},
        {"latency-ms", required_argument, 0, O_LATENCY}, {"lead", no_argument, 0, O_LEAD},
        {"quiet", no_argument, 0, 'q'},           {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->n = 500;
    o->groups = 6;
    o->knots = 10;
    o->robot_name = "paper";
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "n:e:qh", longopts, NULL)) != -1) {
        switch (c) {
        case 'n': bad |= tool_int("--episodes", optarg, 1, 100000000, &o->n); break;
        case O_FIRST: bad |= tool_int("--first", optarg, 0, 100000000, &o->first); break;
        case 'e': bad |= tool_int("--experiment", optarg, 1, 6, &o->exp_id); break;
        case O_SCRIPTED: o->scripted = 1; break;
        case O_SHOOTER: o->scripted = o->shooter = 1; break;
        case O_GAMMA: bad |= tool_double("--gamma", optarg, 1e-6, 1.0, &o->gamma); break;
        case O_FIELD: o->field_name = optarg; break;
        case O_ROBOT: o->robot_name = optarg; break;
        case O_JSON: o->json = 1; break;
        case O_CSV: o->csv_path = optarg; break;
        case O_VALIDATION: o->validation = 1; break;
        case O_CALIB: o->calib_path = optarg; break;
        case O_AS_SEEN: o->as_seen = 1; break;
        case O_REACH: o->reach = 1; break;
        case O_LATENCY: bad |= tool_double("--latency-ms", optarg, 0, 1000, &o->latency_ms); break;
        case O_LEAD: o->lead = 1; break;
        case O_FIT: o->fit_path = optarg; break;
        case O_GROUPS: bad |= tool_int("--groups", optarg, 1, 8, &o->groups); break;
        case O_KNOTS: bad |= tool_int("--knots", optarg, 1, SSLRL_CALIBRATION_MAX_KNOTS, &o->knots); break;
        case 'q': o->quiet = 1; break;
        case 'h': usage(stdout); return 1;
        default: bad = 1;
        }
    }
    if (bad || (o->scripted ? optind != argc || o->exp_id == 0 : optind != argc - 1)) {
        usage(stderr);
        return 2;
    }
    o->path = o->scripted ? NULL : argv[optind];
    if (o->scripted && (o->calib_path || o->as_seen || o->latency_ms > 0)) {
        fprintf(stderr, "sslrl-eval: --calibration-csv, --as-seen and --latency-ms need a net\n");
        return 2;
    }
    if (o->lead && o->latency_ms == 0) {
        fprintf(stderr, "sslrl-eval: --lead needs a --latency-ms above 0\n");
        return 2;
    }
    if (o->groups * o->knots > SSLRL_CALIBRATION_MAX_KNOTS) {
        fprintf(stderr, "sslrl-eval: --groups x --knots is %ld, at most %d\n", o->groups * o->knots,
                SSLRL_CALIBRATION_MAX_KNOTS);
        return 2;
    }
    if (o->fit_path && (o->scripted || o->validation || o->as_seen || o->field_name || o->gamma ||
                        o->latency_ms > 0)) {
        fprintf(stderr, "sslrl-eval: --fit-calibration fits the file's own skill: a net, on its "
                        "own seeds, field and gamma (no --scripted, --validation, --as-seen, "
                        "--field, --gamma, --latency-ms)\n");
        return 2;
    }
    return 0;
}

/* What plays the episodes: the skill of the weights file (its world and
 * gamma, unless --field / --gamma), or the scripted baseline in a world. */
typedef struct policy {
    sslrl_world_params p;
    sslrl_experiment e;
    sslrl_skill *k;
    sslrl_world *w;        /* the scripted baseline's, and --reach's */
    late_robot late;       /* --latency-ms */
    sslrl_weights_meta meta; /* the weights file's */
    double *values, *costs; /* the current episode's decision values and
                               their calibrated costs */
    double start_goal;     /* the goal chance at its first decision */
    int n_values, cap_values, oom;
} policy;

/* Returns 0, or the exit code after saying why. */
static int set_up(options *o, policy *pl)
{
    sslrl_weights_meta *meta = &pl->meta; /* zero: main() cleared pl */
    if (!o->scripted) {
        char err[512];
        if (sslrl_skill_load(o->path, (int)o->exp_id, &pl->k, meta, err, sizeof err) != SSLRL_OK) {
            fprintf(stderr, "sslrl-eval: %s\n", err);
            return 1;
        }
        o->exp_id = meta->experiment;
        if (o->gamma == 0)
            o->gamma = meta->train.gamma;
    } else {
        sslrl_robot_model model;
        if (sslrl_robot_model_parse(o->robot_name, &model) != SSLRL_OK) {
            fprintf(stderr, "--robot: unknown robot model '%s' (paper, ssl)\n", o->robot_name);
            return 2;
        }
        sslrl_world_params_init(&meta->world, SSLRL_FIELD_PAPER, model);
    }
    pl->p = meta->world;
    if (o->field_name) {
        sslrl_field_preset preset;
        if (sslrl_field_preset_parse(o->field_name, &preset) != SSLRL_OK) {
            fprintf(stderr, "--field: unknown field '%s' (paper, divb, diva)\n", o->field_name);
            return 2;
        }
        sslrl_field_preset_get(preset, &pl->p.field);
    }
    char why[256];
    if (sslrl_world_params_validate(&pl->p, why, sizeof why) != SSLRL_OK) {
        fprintf(stderr, "sslrl-eval: %s: world parameter %s\n", o->path ? o->path : "(scripted)",
                why);
        return 1;
    }
    sslrl_experiment_for_world((int)o->exp_id, &pl->p, &pl->e);
    sslrl_experiment_set_lead(&pl->e, meta->lead_speed); /* checked by the loader; 0 when scripted */
    int rc = SSLRL_OK;
    if (o->scripted || o->reach)
        rc = sslrl_world_create(&pl->p, &pl->w);
    const int late = rc == SSLRL_OK && o->latency_ms > 0
                         ? late_open(&pl->late, &pl->p, o->latency_ms * 1e-3, why, sizeof why)
                         : 0;
    if (late != 0) {
        fprintf(stderr, "sslrl-eval: --latency-ms: %s\n", why);
        return late == -1 ? 2 : 1;
    }
    if (rc == SSLRL_OK && !o->scripted && (o->field_name || o->gamma != meta->train.gamma)) {
        /* another world: the file's calibration does not describe it */
        sslrl_skill *file_skill = pl->k;
        rc = sslrl_skill_create(&pl->e, &pl->p, sslrl_skill_mlp(file_skill), o->gamma, &pl->k);
        sslrl_skill_destroy(file_skill);
    } else if (rc == SSLRL_OK && o->fit_path) {
        sslrl_skill_set_calibration(pl->k, NULL); /* the old map, if any, is not measured */
    }
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-eval: cannot set up: %s\n", sslrl_strerror(rc));
        return 1;
    }
    return 0;
}

static void keep_value(void *user, const sslrl_state *s, const sslrl_decision *d, int action)
{
    (void)s;
    (void)action;
    policy *pl = user;
    if (pl->n_values == pl->cap_values) {
        int cap = pl->cap_values ? 2 * pl->cap_values : 256;
        if (tool_resize(&pl->values, sizeof(double) * (size_t)cap) ||
            tool_resize(&pl->costs, sizeof(double) * (size_t)cap)) {
            pl->oom = 1;
            return;
        }
        pl->cap_values = cap;
    }
    if (pl->n_values == 0)
        pl->start_goal = d->goal_chance;
    pl->costs[pl->n_values] = d->cost;
    pl->values[pl->n_values++] = d->value;
}

/* --as-seen and --latency-ms: each decision on the state as seen (as
 * vision sees it: the ball rolling; with --lead, moved on by the latency
 * under the commands in flight), each step from the true state, by a
 * robot that carries its commands out that late (late.h). */
static int play_seen(const options *o, policy *pl, uint64_t seed, sslrl_state *fin, int *steps)
{
    int rc = sslrl_experiment_start(&pl->e, &pl->p, seed, fin);
    late_reset(&pl->late);
    *steps = 0;
    while (rc == SSLRL_OK && fin->outcome == SSLRL_OUTCOME_NONE) {
        sslrl_state seen = *fin;
        if (o->as_seen) /* as vision sees it, */
            sslrl_state_assume_rolling(&seen);
        if (o->lead) { /* and led from there */
            late_lead(&pl->late, &seen, &seen);
            if (o->as_seen)
                sslrl_state_assume_rolling(&seen);
        }
        sslrl_decision d;
        if ((rc = sslrl_skill_decide(pl->k, &seen, &d)) != SSLRL_OK)
            break;
        keep_value(pl, &seen, &d, d.action);
        ++*steps;
        rc = o->latency_ms > 0 ? late_step(&pl->late, fin, &d.command)
                               : sslrl_skill_transition(pl->k, fin, d.action, fin);
    }
    return rc;
}

/* One episode from seed to its terminal state (a net's decision values in
 * pl->values). */
static int play_one(const options *o, policy *pl, uint64_t seed, sslrl_state *fin, int *steps)
{
    pl->n_values = 0;
    if (pl->k && (o->as_seen || o->latency_ms > 0))
        return play_seen(o, pl, seed, fin, steps);
    if (pl->k)
        return sslrl_skill_play(pl->k, seed, 0, NULL, keep_value, pl, fin, steps);
    *steps = 0;
    sslrl_experiment_start(&pl->e, &pl->p, seed, fin);
    sslrl_world_set_state(pl->w, fin);
    while (fin->outcome == SSLRL_OUTCOME_NONE) {
        if (o->shooter) {
            int rc = shooter_step(&pl->e, &pl->p, pl->w, fin);
            if (rc != SSLRL_OK)
                return rc;
        } else {
            sslrl_experiment_step(&pl->e, pl->w, sslrl_experiment_scripted_action(&pl->e, &pl->p, fin));
            sslrl_world_get_state(pl->w, fin);
        }
        ++*steps;
    }
    return SSLRL_OK;
}

/* --reach: 1 if a robot at rest at s's place, at the action set's top
 * speed and (SSL model) the model's acceleration, could come within
 * touching distance of the ball's free path (the ball as it moves with the
 * agent left out) before the ball leaves the field or the episode's time
 * runs out; a ball that stops inside the field counts as reachable. */
static int reachable(const policy *pl, const sslrl_state *s)
{
    const sslrl_world_params *p = &pl->p;
    const double v = pl->e.speeds[pl->e.n_speeds - 1];
    const double a = p->robot_model == SSLRL_ROBOT_SSL ? p->robot_accel : 0; /* 0: at once */
    double touch = sslrl_world_front_distance(p);
    if (p->robot_radius + p->ball_radius > touch) /* the body's outermost point */
        touch = p->robot_radius + p->ball_radius;
    double xy[2 * 128];
    const int n_sub = sslrl_world_substeps(pl->w);
    if (n_sub > 128)
        return 1; /* never with a checked world (at most 100 substeps a step) */
    const sslrl_command stop = {0};
    sslrl_state q = *s;
    sslrl_world_set_state(pl->w, &q);
    while (q.outcome == SSLRL_OUTCOME_NONE && q.time < p->episode_limit) {
        int n_run = 0;
        const double t0 = q.time;
        sslrl_world_step_ghost(pl->w, &stop, xy, &n_run);
        for (int j = 0; j < n_run; j++) {
            const double t = t0 + j * p->substep;
            const double reach = a <= 0 ? v * t : t < v / a ? 0.5 * a * t * t : v * t - 0.5 * v * v / a;
            if (hypot(xy[2 * j] - s->robot[0], xy[2 * j + 1] - s->robot[1]) - touch <= reach)
                return 1;
        }
        sslrl_world_get_state(pl->w, &q);
        if (q.ball[2] == 0 && q.ball[3] == 0)
            return 1;
    }
    return 0;
}

typedef struct tally {
    int causes[SSLRL_OUTCOME_COUNT];
    int reachable;         /* --reach's count */
    long total_steps;
    double seconds;
    calib values;          /* a net's values against the realised cost-to-go */
    calib costs;           /* its calibrated costs, when it has a calibration */
    double start_goal;     /* the sum of the goal chances at the starts */
} tally;

/* --fit-calibration: the map of the values played, written with the file's
 * net and record to o->fit_path. Returns 0 or 1. */
static int fit_and_write(const options *o, policy *pl, const tally *t)
{
    sslrl_weights_meta meta = pl->meta;
    if (calib_fit(&t->values, (int)o->groups, (int)o->knots, pl->p.decision_step, (int)o->n,
                  seed_base(o) + (uint64_t)o->first, &meta.calib) != 0) {
        fprintf(stderr, "sslrl-eval: cannot fit the calibration (no decisions, or out of memory)\n");
        return 1;
    }
    char why[256];
    int rc = sslrl_value_calibration_check(&meta.calib, why, sizeof why);
    if (rc == SSLRL_OK)
        rc = sslrl_weights_save(o->fit_path, sslrl_skill_mlp(pl->k), &meta);
    else
        fprintf(stderr, "sslrl-eval: the fitted calibration is impossible: %s\n", why);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-eval: cannot write %s: %s\n", o->fit_path, sslrl_strerror(rc));
        return 1;
    }
    { /* the map itself (not progress: also with -q) */
        const sslrl_value_calibration *c = &meta.calib;
        fprintf(stderr, "sslrl-eval: wrote %s with a calibration of %d knots from %d episodes:\n"
                        "  from_s  value    cost     goal     time_to_end_s\n", o->fit_path, c->n,
                c->episodes);
        for (int k = 0; k < c->n; k++)
            fprintf(stderr, "  %6.3f  %.9g  %.4f  %.4f  %.2f\n", c->time[k], c->value[k], c->cost[k],
                    c->goal[k], c->steps[k] * pl->p.decision_step);
    }
    return 0;
}

/* Plays the n episodes (their seeds, --episodes-csv, progress). Returns 0
 * or 1. */
static int run(const options *o, policy *pl, tally *t)
{
    FILE *csv = NULL;
    if (o->csv_path) {
        if (!(csv = fopen(o->csv_path, "w"))) {
            fprintf(stderr, "sslrl-eval: cannot write %s: %s\n", o->csv_path, strerror(errno));
            return 1;
        }
        fprintf(csv, "index,seed,outcome,steps,time_s\n");
    }
    double t0 = tool_now(), last = t0;
    for (long i = 0; i < o->n; i++) {
        uint64_t seed = seed_base(o) + (uint64_t)(o->first + i);
        sslrl_state fin;
        if (o->reach) {
            sslrl_state s0;
            if (sslrl_experiment_start(&pl->e, &pl->p, seed, &s0) != SSLRL_OK) {
                fprintf(stderr, "sslrl-eval: no start for episode %ld\n", o->first + i);
                return 1;
            }
            t->reachable += reachable(pl, &s0);
        }
        int steps = 0, rc = play_one(o, pl, seed, &fin, &steps);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-eval: episode %ld failed: %s\n", o->first + i, sslrl_strerror(rc));
            return 1;
        }
        t->causes[fin.outcome]++;
        t->total_steps += steps;
        t->start_goal += pl->start_goal;
        const sslrl_outcome out = (sslrl_outcome)fin.outcome;
        const int calibrated = pl->k && pl->n_values > 0 && pl->start_goal >= 0;
        if (pl->k && (pl->oom ||
                      calib_add_episode(&t->values, o->first + i, pl->values, pl->n_values, out) != 0 ||
                      (calibrated &&
                       calib_add_episode(&t->costs, o->first + i, pl->costs, pl->n_values, out) != 0))) {
            fprintf(stderr, "sslrl-eval: out of memory\n");
            return 1;
        }
        if (csv)
            fprintf(csv, "%ld,%llu,%s,%d,%.2f\n", o->first + i, (unsigned long long)seed,
                    sslrl_outcome_name((sslrl_outcome)fin.outcome), steps, fin.time);
        double now = tool_now();
        if (!o->quiet && (now - last > 2.0 || i + 1 == o->n)) {
            fprintf(stderr, "\rsslrl-eval: %ld/%ld episodes, %d goals", i + 1, o->n, t->causes[SSLRL_OUTCOME_GOAL]);
            last = now;
        }
    }
    if (!o->quiet)
        fprintf(stderr, "\n");
    if (csv)
        fclose(csv);
    t->seconds = tool_now() - t0;
    if (o->calib_path) {
        FILE *f = fopen(o->calib_path, "w");
        int bad = !f || calib_write_csv(&t->values, &t->costs, f) != 0;
        if ((f && fclose(f) != 0) || bad) {
            fprintf(stderr, "sslrl-eval: cannot write %s: %s\n", o->calib_path, strerror(errno));
            return 1;
        }
    }
    return 0;
}

static void report_json_calibration(const char *key, const calib_summary *c)
{
    printf(", \"%s\": {\"decisions\": %ld, \"mean_predicted\": %.4f, \"mean_realised\": %.4f, "
           "\"bias\": %.4f, \"bias_se\": %.4f, \"ece\": %.4f, \"spearman\": %.4f, \"bins\": [",
           key, c->n, c->mean_pred, c->mean_real, c->bias, c->bias_se, c->ece, c->spearman);
    for (int b = 0; b < CALIB_BINS; b++)
        printf("%s{\"n\": %ld, \"predicted\": %.4f, \"realised\": %.4f}", b ? ", " : "", c->bin_n[b],
               c->bin_pred[b], c->bin_real[b]);
    printf("], \"start\": {\"episodes\": %ld, \"bias\": %.4f, \"sd_predicted\": %.4f, "
           "\"sd_realised\": %.4f, \"spearman\": %.4f}}",
           c->n_start, c->start_bias, c->start_sd_pred, c->start_sd_real, c->start_spearman);
}

static void report_text_calibration(const char *what, const calib_summary *c)
{
    printf("  %s against the realised cost-to-go, %ld decisions: bias %+.4f +- %.4f (1.96 "
           "standard errors, episodes as clusters; predicted %.4f, realised %.4f), ECE %.4f (%d "
           "equal-count bins), Spearman %.3f\n",
           what, c->n, c->bias, 1.96 * c->bias_se, c->mean_pred, c->mean_real, c->ece, CALIB_BINS,
           c->spearman);
    printf("  at the %ld starts: bias %+.4f, sd predicted %.4f / realised %.4f, Spearman %.3f\n", c->n_start,
           c->start_bias, c->start_sd_pred, c->start_sd_real, c->start_spearman);
}

static void report(const options *o, const tally *t)
{
    long n = o->n;
    int goals = t->causes[SSLRL_OUTCOME_GOAL];
    double lo, hi;
    tool_wilson(goals, (int)n, &lo, &hi);
    const char *what = o->shooter ? "hand-written shooter" : o->scripted ? "scripted baseline" : o->path;
    calib_summary cs, cc;
    int have_calib = !o->scripted && calib_summarise(&t->values, &cs) == 0;
    int have_costs = have_calib && calib_summarise(&t->costs, &cc) == 0;
    if (o->json) {
        printf("{\"experiment\": %ld, \"policy\": \"%s\", \"episodes\": %ld, \"first\": %ld, "
               "\"goals\": %d, \"success_rate\": %.4f, \"wilson95\": [%.4f, %.4f], \"causes\": {",
               o->exp_id, what, n, o->first, goals, (double)goals / n, lo, hi);
        for (int c = 1; c < SSLRL_OUTCOME_COUNT; c++)
            printf("%s\"%s\": %d", c > 1 ? ", " : "", sslrl_outcome_name((sslrl_outcome)c), t->causes[c]);
        printf("}, \"mean_steps\": %.1f, \"seconds\": %.1f", (double)t->total_steps / n, t->seconds);
        if (o->latency_ms > 0)
            printf(", \"latency_ms\": %g, \"lead\": %s", o->latency_ms, o->lead ? "true" : "false");
        if (o->reach)
            printf(", \"reachable\": %d", t->reachable);
        if (have_calib)
            report_json_calibration("calibration", &cs);
        if (have_costs) {
            report_json_calibration("calibrated", &cc);
            printf(", \"start_goal_chance\": %.4f", t->start_goal / n);
        }
        printf("}\n");
    } else {
        printf("experiment %ld, %s: %d/%ld goals = %.1f %% (95 %% Wilson %.1f-%.1f %%)\n", o->exp_id, what,
               goals, n, 100.0 * goals / n, 100 * lo, 100 * hi);
        for (int c = 2; c < SSLRL_OUTCOME_COUNT; c++)
            if (t->causes[c])
                printf("  %-10s %d\n", sslrl_outcome_name((sslrl_outcome)c), t->causes[c]);
        printf("  mean %.1f decisions per episode, %.1f s\n", (double)t->total_steps / n, t->seconds);
        if (o->reach)
            printf("  reachable starts %d/%ld = %.1f %% (an upper bound on any policy's success)\n",
                   t->reachable, n, 100.0 * t->reachable / n);
        if (have_calib)
            report_text_calibration("values", &cs);
        if (have_costs) {
            report_text_calibration("the file's calibrated costs", &cc);
            printf("  mean goal chance at the starts %.3f, goal rate %.3f\n", t->start_goal / n,
                   (double)goals / n);
        }
    }
}

int main(int argc, char **argv)
{
    options o;
    int rc = parse_args(argc, argv, &o);
    if (rc)
        return rc == 1 ? 0 : 2;
    policy pl;
    memset(&pl, 0, sizeof pl);
    tally t;
    memset(&t, 0, sizeof t);
    rc = set_up(&o, &pl);
    calib_init(&t.values, o.gamma > 0 ? o.gamma : 1.0);
    calib_init(&t.costs, o.gamma > 0 ? o.gamma : 1.0);
    if (rc == 0)
        rc = run(&o, &pl, &t);
    if (rc == 0)
        report(&o, &t);
    if (rc == 0 && o.fit_path)
        rc = fit_and_write(&o, &pl, &t);
    calib_free(&t.values);
    calib_free(&t.costs);
    free(pl.values);
    free(pl.costs);
    sslrl_skill_destroy(pl.k);
    sslrl_world_destroy(pl.w);
    late_close(&pl.late); /* nothing to close without --latency-ms */
    return rc;
}
