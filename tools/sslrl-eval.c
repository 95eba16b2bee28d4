/* sslrl-eval: success rate of a weights file on held-out test episodes. */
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
            "usage: sslrl-eval [options] WEIGHTS\n"
            "       sslrl-eval --scripted -e N [options]\n"
            "Plays N greedy test episodes (seeds SSLRL_TEST_SEED_BASE + i, which training never\n"
            "uses) and prints the success rate with its 95 %% Wilson interval and the count of\n"
            "every failure cause.\n"
            "  -n, --episodes N   test episodes (default 500)\n"
            "      --first I      first test episode index (default 0)\n"
            "  -e, --experiment N with --scripted: the experiment; with a weights file: the\n"
            "                     experiment the file must be for (refused otherwise)\n"
            "      --scripted     evaluate the hand-written baseline instead of a net\n"
            "      --gamma G      discount of the lookahead (default: the file's)\n"
            "      --field NAME   paper | divb | diva (default: the file's field)\n"
            "      --robot NAME   with --scripted: robot model paper | ssl (default paper)\n"
            "      --validation   use the validation seeds (for choosing hyperparameters)\n"
            "                     instead of the test seeds\n"
            "      --json         one JSON object on stdout instead of text\n"
            "      --episodes-csv FILE  one line per episode (index, seed, outcome, steps, time)\n"
            "  -q, --quiet        no progress on stderr\n");
}

int main(int argc, char **argv)
{
    long n = 500, first = 0, exp_id = 0;
    int scripted = 0, json = 0, quiet = 0, validation = 0;
    double gamma = 0;
    const char *field_name = NULL, *csv_path = NULL, *robot_name = "paper";
    enum { O_FIRST = 256, O_SCRIPTED, O_GAMMA, O_FIELD, O_JSON, O_CSV, O_VALIDATION, O_ROBOT };
    static const struct option longopts[] = {
        {"episodes", required_argument, 0, 'n'}, {"first", required_argument, 0, O_FIRST},
        {"experiment", required_argument, 0, 'e'}, {"scripted", no_argument, 0, O_SCRIPTED},
        {"gamma", required_argument, 0, O_GAMMA}, {"field", required_argument, 0, O_FIELD},
        {"robot", required_argument, 0, O_ROBOT},
        {"json", no_argument, 0, O_JSON},         {"episodes-csv", required_argument, 0, O_CSV},
        {"validation", no_argument, 0, O_VALIDATION},
        {"quiet", no_argument, 0, 'q'},           {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0}};
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "n:e:qh", longopts, NULL)) != -1) {
        switch (c) {
        case 'n': bad |= tool_int("--episodes", optarg, 1, 100000000, &n); break;
        case O_FIRST: bad |= tool_int("--first", optarg, 0, 100000000, &first); break;
        case 'e': bad |= tool_int("--experiment", optarg, 1, 6, &exp_id); break;
        case O_SCRIPTED: scripted = 1; break;
        case O_GAMMA: bad |= tool_double("--gamma", optarg, 1e-6, 1.0, &gamma); break;
        case O_FIELD: field_name = optarg; break;
        case O_ROBOT: robot_name = optarg; break;
        case O_JSON: json = 1; break;
        case O_CSV: csv_path = optarg; break;
        case O_VALIDATION: validation = 1; break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return 0;
        default: bad = 1;
        }
    }
    if (bad || (scripted ? optind != argc || exp_id == 0 : optind != argc - 1)) {
        usage(stderr);
        return 2;
    }
    const char *path = scripted ? NULL : argv[optind];
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    sslrl_skill *k = NULL;
    if (!scripted) { /* the file's world and gamma, unless --field / --gamma */
        char err[512];
        int rc = sslrl_skill_load(path, (int)exp_id, &k, &meta, err, sizeof err);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-eval: %s\n", err);
            return 1;
        }
        exp_id = meta.experiment;
        if (gamma == 0)
            gamma = meta.train.gamma;
    } else {
        sslrl_robot_model model;
        if (sslrl_robot_model_parse(robot_name, &model) != SSLRL_OK) {
            fprintf(stderr, "--robot: unknown robot model '%s' (paper, ssl)\n", robot_name);
            return 2;
        }
        sslrl_world_params_init(&meta.world, SSLRL_FIELD_PAPER, model);
    }
    sslrl_world_params p = meta.world;
    if (field_name) {
        sslrl_field_preset preset;
        if (sslrl_field_preset_parse(field_name, &preset) != SSLRL_OK) {
            fprintf(stderr, "--field: unknown field '%s' (paper, divb, diva)\n", field_name);
            return 2;
        }
        sslrl_field_preset_get(preset, &p.field);
    }
    if (sslrl_world_params_check(&p) != SSLRL_OK) {
        fprintf(stderr, "sslrl-eval: %s: the world parameters in the file are not usable\n", path);
        return 1;
    }
    sslrl_experiment e;
    sslrl_experiment_for_world((int)exp_id, &p, &e);
    sslrl_world *w = NULL;
    int rc = SSLRL_OK;
    if (scripted) {
        rc = sslrl_world_create(&p, &w);
    } else if (field_name || gamma != meta.train.gamma) {
        sslrl_skill *file_skill = k;
        rc = sslrl_skill_create(&e, &p, sslrl_skill_mlp(file_skill), gamma, &k);
        sslrl_skill_destroy(file_skill);
    }
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-eval: cannot set up: %s\n", sslrl_strerror(rc));
        return 1;
    }
    FILE *csv = NULL;
    if (csv_path) {
        if (!(csv = fopen(csv_path, "w"))) {
            fprintf(stderr, "sslrl-eval: cannot write %s: %s\n", csv_path, strerror(errno));
            return 1;
        }
        fprintf(csv, "index,seed,outcome,steps,time_s\n");
    }
    int causes[SSLRL_OUTCOME_COUNT] = {0};
    long total_steps = 0;
    double t0 = tool_now(), last = t0;
    for (long i = 0; i < n; i++) {
        uint64_t seed = (validation ? TOOL_VALIDATION_SEED_BASE : SSLRL_TEST_SEED_BASE) + (uint64_t)(first + i);
        sslrl_state fin;
        int steps = 0;
        if (scripted) {
            sslrl_experiment_start(&e, &p, seed, &fin);
            sslrl_world_set_state(w, &fin);
            while (fin.outcome == SSLRL_OUTCOME_NONE) {
                sslrl_experiment_step(&e, w, sslrl_experiment_scripted_action(&e, &p, &fin));
                sslrl_world_get_state(w, &fin);
                steps++;
            }
        } else if ((rc = sslrl_skill_play(k, seed, 0, NULL, NULL, NULL, &fin, &steps)) != SSLRL_OK) {
            fprintf(stderr, "sslrl-eval: episode %ld failed: %s\n", first + i, sslrl_strerror(rc));
            return 1;
        }
        causes[fin.outcome]++;
        total_steps += steps;
        if (csv)
            fprintf(csv, "%ld,%llu,%s,%d,%.2f\n", first + i, (unsigned long long)seed,
                    sslrl_outcome_name((sslrl_outcome)fin.outcome), steps, fin.time);
        double now = tool_now();
        if (!quiet && (now - last > 2.0 || i + 1 == n)) {
            fprintf(stderr, "\rsslrl-eval: %ld/%ld episodes, %d goals", i + 1, n, causes[SSLRL_OUTCOME_GOAL]);
            last = now;
        }
    }
    if (!quiet)
        fprintf(stderr, "\n");
    if (csv)
        fclose(csv);
    int goals = causes[SSLRL_OUTCOME_GOAL];
    double lo, hi;
    tool_wilson(goals, (int)n, &lo, &hi);
    double el = tool_now() - t0;
    const char *what = scripted ? "scripted baseline" : path;
    if (json) {
        printf("{\"experiment\": %ld, \"policy\": \"%s\", \"episodes\": %ld, \"first\": %ld, "
               "\"goals\": %d, \"success_rate\": %.4f, \"wilson95\": [%.4f, %.4f], \"causes\": {",
               exp_id, what, n, first, goals, (double)goals / n, lo, hi);
        for (int o = 1; o < SSLRL_OUTCOME_COUNT; o++)
            printf("%s\"%s\": %d", o > 1 ? ", " : "", sslrl_outcome_name((sslrl_outcome)o), causes[o]);
        printf("}, \"mean_steps\": %.1f, \"seconds\": %.1f}\n", (double)total_steps / n, el);
    } else {
        printf("experiment %ld, %s: %d/%ld goals = %.1f %% (95 %% Wilson %.1f-%.1f %%)\n", exp_id, what,
               goals, n, 100.0 * goals / n, 100 * lo, 100 * hi);
        for (int o = 2; o < SSLRL_OUTCOME_COUNT; o++)
            if (causes[o])
                printf("  %-10s %d\n", sslrl_outcome_name((sslrl_outcome)o), causes[o]);
        printf("  mean %.1f decisions per episode, %.1f s\n", (double)total_steps / n, el);
    }
    sslrl_skill_destroy(k);
    sslrl_world_destroy(w);
    return 0;
}
