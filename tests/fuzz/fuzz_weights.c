/* libFuzzer target: the weights parser (sslrl_weights_parse) on any bytes.
 *
 * Whatever the bytes: a return code, a one-line message that starts with
 * the name, no net unless it succeeded. What it accepts must be usable
 * without a second check: its world builds in ODE and steps, an episode
 * can be placed on its field, its net gives a finite value, and its value
 * calibration reads any value at any time as finite numbers in bounds.
 * Run by `make fuzz` (corpus: tests/fuzz/corpus/weights). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/mlp.h"
#include "sslrl/weights.h"
#include "sslrl/world.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check_accepted(sslrl_mlp *m, const sslrl_weights_meta *meta)
{
    if (sslrl_world_params_check(&meta->world) != SSLRL_OK)
        abort();
    sslrl_experiment e;
    if (sslrl_weights_experiment(meta, &e) != SSLRL_OK ||
        sslrl_mlp_size(m, 0) != e.n_features)
        abort();
    sslrl_state s;
    if (sslrl_experiment_start(&e, &meta->world, 1, &s) != SSLRL_OK)
        abort();
    sslrl_world *w = NULL;
    if (sslrl_world_create(&meta->world, &w) != SSLRL_OK || sslrl_world_set_state(w, &s) != SSLRL_OK)
        abort();
    sslrl_command c;
    sslrl_experiment_action(&e, e.n_actions - 1, &c); /* a kick, the most physics */
    if (sslrl_world_step(w, &c) != SSLRL_OK)
        abort();
    sslrl_world_destroy(w);
    double x[SSLRL_MLP_MAX_WIDTH], y;
    sslrl_experiment_features(&e, &meta->world, &s, x);
    if (sslrl_mlp_forward(m, x, &y) != SSLRL_OK || !isfinite(y))
        abort();
    const sslrl_value_calibration *cal = &meta->calib;
    if (sslrl_value_calibration_check(cal, NULL, 0) != SSLRL_OK)
        abort();
    for (int i = 0; cal->n > 0 && i < 4; i++) {
        const double v[] = {-1, 0, y, 2}, t[] = {-1, 0, 5, 2000};
        sslrl_value_estimate est = sslrl_value_calibration_apply(cal, v[i], t[i]);
        if (!(est.cost >= 0 && est.cost <= 100 && est.goal >= 0 && est.goal <= 1 &&
              est.steps >= 0 && est.steps <= 1e6))
            abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sslrl_mlp *m = NULL;
    sslrl_weights_meta meta;
    char err[512];
    int rc = sslrl_weights_parse(data, size, "fuzz", 0, 1, &m, &meta, err, sizeof err);
    if (rc == SSLRL_OK) {
        if (!m || err[0])
            abort();
        check_accepted(m, &meta);
        sslrl_mlp_destroy(m);
    } else if (m || strncmp(err, "fuzz: ", 6) != 0 || strchr(err, '\n')) {
        abort();
    }
    return 0;
}
