// A team's C++ AI using the installed library through its C headers: the
// lookahead over every action of one state, the best one printed. Built by
// tests/install-check with `pkg-config --cflags --libs sslrl` alone.
#include <cstdio>
#include <memory>

#include <sslrl/error.h>
#include <sslrl/skill.h>
#include <sslrl/weights.h>

namespace {
struct skill_deleter {
    void operator()(sslrl_skill *k) const { sslrl_skill_destroy(k); }
};
using skill_ptr = std::unique_ptr<sslrl_skill, skill_deleter>;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        std::fprintf(stderr, "usage: consumer WEIGHTS\n");
        return 2;
    }
    sslrl_mlp *net = nullptr;
    sslrl_weights_meta meta;
    char err[256];
    if (sslrl_weights_load(argv[1], 0, 1, &net, &meta, err, sizeof err) != SSLRL_OK) {
        std::fprintf(stderr, "%s\n", err);
        return 1;
    }
    sslrl_experiment e;
    sslrl_skill *raw = nullptr;
    int rc = sslrl_weights_experiment(&meta, &e); /* its experiment, world and lead */
    if (rc == SSLRL_OK)
        rc = sslrl_skill_create(&e, &meta.world, net, meta.train.gamma, &raw);
    sslrl_mlp_destroy(net);
    skill_ptr skill(raw);
    sslrl_state s;
    sslrl_decision d;
    if (rc == SSLRL_OK)
        rc = sslrl_experiment_start(&e, &meta.world, SSLRL_TEST_SEED_BASE + 1, &s);
    if (rc == SSLRL_OK)
        rc = sslrl_skill_decide(skill.get(), &s, &d);
    if (rc != SSLRL_OK) {
        std::fprintf(stderr, "%s\n", sslrl_strerror(rc));
        return 1;
    }
    std::printf("experiment %d (C++): action %d of %d, cost-to-go %.3f\n", e.id, d.action,
                e.n_actions, d.value);
    return 0;
}
