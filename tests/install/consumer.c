/* A team's C program using the installed library: load a shipped weights
 * file, decide one state, print the command. Built by tests/install-check
 * with `pkg-config --cflags --libs sslrl` alone. */
#include <stdio.h>

#include <sslrl/error.h>
#include <sslrl/skill.h>
#include <sslrl/weights.h>

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: consumer WEIGHTS\n");
        return 2;
    }
    sslrl_mlp *net;
    sslrl_weights_meta meta;
    char err[256];
    if (sslrl_weights_load(argv[1], 0, 1, &net, &meta, err, sizeof err) != SSLRL_OK) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    sslrl_experiment e;
    sslrl_skill *skill;
    int rc = sslrl_weights_experiment(&meta, &e); /* its experiment, world and lead */
    if (rc == SSLRL_OK)
        rc = sslrl_skill_create(&e, &meta.world, net, meta.train.gamma, &skill);
    /* what the values mean, if the file says (sslrl_skill_load() does this itself) */
    if (rc == SSLRL_OK && (rc = sslrl_skill_set_calibration(skill, &meta.calib)) != SSLRL_OK)
        sslrl_skill_destroy(skill);
    sslrl_mlp_destroy(net);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "%s\n", sslrl_strerror(rc));
        return 1;
    }
    sslrl_state s;
    sslrl_decision d;
    rc = sslrl_experiment_start(&e, &meta.world, SSLRL_TEST_SEED_BASE, &s);
    if (rc == SSLRL_OK)
        rc = sslrl_skill_decide(skill, &s, &d);
    sslrl_skill_destroy(skill);
    /* built by hand, it decides as the loader's skill does */
    sslrl_skill *loaded;
    sslrl_decision dl;
    if (rc == SSLRL_OK && (rc = sslrl_skill_load(argv[1], 0, &loaded, NULL, err, sizeof err)) == SSLRL_OK) {
        rc = sslrl_skill_decide(loaded, &s, &dl);
        sslrl_skill_destroy(loaded);
        if (rc == SSLRL_OK && (dl.action != d.action || dl.value != d.value)) {
            fprintf(stderr, "the skill built by hand chose action %d, sslrl_skill_load()'s %d\n", d.action,
                    dl.action);
            return 1;
        }
    }
    if (rc != SSLRL_OK) {
        fprintf(stderr, "%s\n", sslrl_strerror(rc));
        return 1;
    }
    printf("experiment %d: action %d, v %.2f m/s, omega %.3f rad/s, kick %d, value %.3f, "
           "goal chance %.3f\n",
           e.id, d.action, d.command.v, d.command.omega, d.command.kick, d.value, d.goal_chance);
    return 0;
}
