/* sslrl-episode: plays one episode and writes its trajectory as CSV, for
 * tools/plot_episode.py to draw. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "tool_common.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sslrl-episode (--scripted -e N | WEIGHTS) [options]\n"
            "Plays one episode and writes one CSV row per 50 ms step (the kicked ball is\n"
            "followed step by step to its outcome) to stdout or --out.\n"
            "  -e, --experiment N  experiment 1-6 (required with --scripted)\n"
            "      --scripted      the hand-written baseline instead of a net\n"
            "  -s, --seed S        episode seed (default: the first test episode)\n"
            "  -o, --out FILE      CSV file (default stdout)\n");
}

static void row(FILE *o, const sslrl_state *s, int action, int kick)
{
    fprintf(o, "%.3f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%d,%d,%d,%s\n", s->time, s->ball[0],
            s->ball[1], s->ball[2], s->ball[3], s->robot[0], s->robot[1], s->robot[2], s->keeper[0],
            s->keeper[1], s->keeper_mode, action, kick, sslrl_outcome_name((sslrl_outcome)s->outcome));
}

typedef struct options {
    long exp_id;
    int scripted;
    uint64_t seed;
    const char *weights, *out_path;
} options;

/* Returns 0 to play, 1 after --help, 2 on a usage error. */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_SCRIPTED = 256 };
    static const struct option longopts[] = {
        {"experiment", required_argument, 0, 'e'}, {"scripted", no_argument, 0, O_SCRIPTED},
        {"seed", required_argument, 0, 's'},       {"out", required_argument, 0, 'o'},
        {"help", no_argument, 0, 'h'},             {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->seed = SSLRL_TEST_SEED_BASE;
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "e:s:o:h", longopts, NULL)) != -1) {
        switch (c) {
        case 'e': bad |= tool_int("--experiment", optarg, 1, 6, &o->exp_id); break;
        case O_SCRIPTED: o->scripted = 1; break;
        case 's': bad |= tool_u64("--seed", optarg, &o->seed); break;
        case 'o': o->out_path = optarg; break;
        case 'h': usage(stdout); return 1;
        default: bad = 1;
        }
    }
    if (bad || (o->scripted ? optind != argc || !o->exp_id : optind != argc - 1)) {
        usage(stderr);
        return 2;
    }
    o->weights = o->scripted ? NULL : argv[optind];
    return 0;
}

/* Plays the episode from its start, one row per step, the kicked ball
 * followed step by step; leaves its terminal state in *s. */
static void draw(FILE *o, const sslrl_experiment *e, const sslrl_world_params *p, sslrl_skill *k,
                 sslrl_world *w, uint64_t seed, sslrl_state *s)
{
    sslrl_experiment_start(e, p, seed, s);
    row(o, s, -1, 0);
    while (s->outcome == SSLRL_OUTCOME_NONE) {
        int a;
        if (!k) {
            a = sslrl_experiment_scripted_action(e, p, s);
        } else {
            sslrl_decision d;
            if (sslrl_skill_decide(k, s, &d) != SSLRL_OK)
                break;
            a = d.action;
        }
        /* The step by hand, so that a kicked ball's flight is drawn too. */
        sslrl_command cmd;
        sslrl_experiment_action(e, a, &cmd);
        sslrl_world_set_state(w, s);
        sslrl_world_step(w, &cmd);
        sslrl_world_get_state(w, s);
        row(o, s, a, cmd.kick && s->kicked);
        const sslrl_command still = {0, 0, 0, 0};
        while (s->kicked && s->outcome == SSLRL_OUTCOME_NONE) {
            sslrl_world_step(w, &still);
            sslrl_world_get_state(w, s);
            row(o, s, -1, 0);
        }
    }
}

int main(int argc, char **argv)
{
    options opt;
    int rc = parse_args(argc, argv, &opt);
    if (rc)
        return rc == 1 ? 0 : 2;
    sslrl_world_params p;
    sslrl_world_params_default(&p, SSLRL_FIELD_PAPER);
    sslrl_skill *k = NULL;
    if (opt.weights) { /* the file's experiment and world */
        sslrl_weights_meta meta;
        char err[512];
        if (sslrl_skill_load(opt.weights, (int)opt.exp_id, &k, &meta, err, sizeof err) != SSLRL_OK) {
            fprintf(stderr, "sslrl-episode: %s\n", err);
            return 1;
        }
        opt.exp_id = meta.experiment;
        p = meta.world;
    }
    sslrl_experiment e;
    sslrl_experiment_for_world((int)opt.exp_id, &p, &e);
    sslrl_world *w = NULL;
    FILE *o = opt.out_path ? fopen(opt.out_path, "w") : stdout;
    if (!o || sslrl_world_create(&p, &w) != SSLRL_OK) {
        fprintf(stderr, "sslrl-episode: cannot write %s\n", opt.out_path);
        return 1;
    }
    fprintf(o, "# experiment %ld seed %llu policy %s field %.3fx%.3f goal %.3f\n", opt.exp_id,
            (unsigned long long)opt.seed, opt.weights ? opt.weights : "scripted", p.field.length,
            p.field.width, p.field.goal_width);
    fprintf(o, "t,bx,by,bvx,bvy,rx,ry,rh,kx,ky,keeper,action,kick,outcome\n");
    sslrl_state s;
    draw(o, &e, &p, k, w, opt.seed, &s);
    fprintf(stderr, "sslrl-episode: experiment %ld seed %llu: %s after %.2f s\n", opt.exp_id,
            (unsigned long long)opt.seed, sslrl_outcome_name((sslrl_outcome)s.outcome), s.time);
    if (opt.out_path)
        fclose(o);
    sslrl_world_destroy(w);
    sslrl_skill_destroy(k);
    return 0;
}
