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

int main(int argc, char **argv)
{
    long exp_id = 0;
    int scripted = 0;
    uint64_t seed = SSLRL_TEST_SEED_BASE;
    const char *out_path = NULL;
    enum { O_SCRIPTED = 256 };
    static const struct option longopts[] = {
        {"experiment", required_argument, 0, 'e'}, {"scripted", no_argument, 0, O_SCRIPTED},
        {"seed", required_argument, 0, 's'},       {"out", required_argument, 0, 'o'},
        {"help", no_argument, 0, 'h'},             {0, 0, 0, 0}};
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "e:s:o:h", longopts, NULL)) != -1) {
        switch (c) {
        case 'e': bad |= tool_int("--experiment", optarg, 1, 6, &exp_id); break;
        case O_SCRIPTED: scripted = 1; break;
        case 's': bad |= tool_u64("--seed", optarg, &seed); break;
        case 'o': out_path = optarg; break;
        case 'h': usage(stdout); return 0;
        default: bad = 1;
        }
    }
    if (bad || (scripted ? optind != argc || !exp_id : optind != argc - 1)) {
        usage(stderr);
        return 2;
    }
    sslrl_world_params p;
    sslrl_world_params_default(&p, SSLRL_FIELD_PAPER);
    sslrl_skill *k = NULL;
    if (!scripted) {
        sslrl_weights_meta meta;
        char err[512];
        if (sslrl_skill_load(argv[optind], (int)exp_id, &k, &meta, err, sizeof err) != SSLRL_OK) {
            fprintf(stderr, "sslrl-episode: %s\n", err);
            return 1;
        }
        exp_id = meta.experiment;
        p = meta.world;
    }
    sslrl_experiment e;
    sslrl_experiment_for_world((int)exp_id, &p, &e);
    sslrl_world *w = NULL;
    if (sslrl_world_create(&p, &w) != SSLRL_OK)
        return 1;
    FILE *o = out_path ? fopen(out_path, "w") : stdout;
    if (!o) {
        fprintf(stderr, "sslrl-episode: cannot write %s\n", out_path);
        return 1;
    }
    fprintf(o, "# experiment %ld seed %llu policy %s field %.3fx%.3f goal %.3f\n", exp_id,
            (unsigned long long)seed, scripted ? "scripted" : argv[optind], p.field.length, p.field.width,
            p.field.goal_width);
    fprintf(o, "t,bx,by,bvx,bvy,rx,ry,rh,kx,ky,keeper,action,kick,outcome\n");
    sslrl_state s;
    sslrl_experiment_start(&e, &p, seed, &s);
    row(o, &s, -1, 0);
    while (s.outcome == SSLRL_OUTCOME_NONE) {
        int a;
        if (scripted) {
            a = sslrl_experiment_scripted_action(&e, &p, &s);
        } else {
            sslrl_decision d;
            if (sslrl_skill_decide(k, &s, &d) != SSLRL_OK)
                break;
            a = d.action;
        }
        /* The step by hand, so that a kicked ball's flight is drawn too. */
        sslrl_command cmd;
        sslrl_experiment_action(&e, a, &cmd);
        sslrl_world_set_state(w, &s);
        sslrl_world_step(w, &cmd);
        sslrl_world_get_state(w, &s);
        row(o, &s, a, cmd.kick && s.kicked);
        const sslrl_command still = {0, 0, 0, 0};
        while (s.kicked && s.outcome == SSLRL_OUTCOME_NONE) {
            sslrl_world_step(w, &still);
            sslrl_world_get_state(w, &s);
            row(o, &s, -1, 0);
        }
    }
    fprintf(stderr, "sslrl-episode: experiment %ld seed %llu: %s after %.2f s\n", exp_id,
            (unsigned long long)seed, sslrl_outcome_name((sslrl_outcome)s.outcome), s.time);
    if (out_path)
        fclose(o);
    sslrl_world_destroy(w);
    sslrl_skill_destroy(k);
    return 0;
}
