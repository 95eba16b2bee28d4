/* libFuzzer target: what the server does with a packet on its request
 * channel, short of the network: decode it as sslrl.skill_request_t,
 * validate it against six loaded skills (srv_request_to_job), decide what
 * it accepts (one in 64, by seq) and encode the reply. A decodable request always gets a
 * status; an accepted one always gets a decision (SRV_INTERNAL, the
 * lookahead refusing a validated state, is a bug) with a value in [0, 1]
 * and a finite command.
 * Run by `make fuzz` (corpus: tests/fuzz/corpus/request). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "service.h"
#include "sslrl/error.h"
#include "sslrl/weights.h"

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static srv_skillset *set;

/* Six untrained nets on the paper field, written to a temporary directory
 * and loaded the way the server loads them. */
int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    char dir[] = "/tmp/sslrl-fuzz-request-XXXXXX", path[96];
    if (!mkdtemp(dir))
        abort();
    for (int e = 1; e <= 6; e++) {
        sslrl_experiment ex;
        sslrl_experiment_get(e, &ex);
        int sizes[4] = {ex.n_features, 16, 16, 1};
        sslrl_mlp *m = NULL;
        if (sslrl_mlp_create(4, sizes, 1, (uint64_t)e, &m) != SSLRL_OK)
            abort();
        sslrl_weights_meta meta;
        memset(&meta, 0, sizeof meta);
        meta.experiment = e;
        sslrl_world_params_default(&meta.world, SSLRL_FIELD_PAPER);
        meta.train.gamma = 0.95;
        snprintf(path, sizeof path, "%s/exp%d.sslrlw", dir, e);
        if (sslrl_weights_save(path, m, &meta) != SSLRL_OK)
            abort();
        sslrl_mlp_destroy(m);
    }
    srv_world world;
    if (srv_world_make(SSLRL_FIELD_PAPER, SSLRL_ROBOT_PAPER, &world) != SSLRL_OK)
        abort();
    char err[512];
    const char *paths[1] = {dir};
    if (srv_skillset_load(paths, 1, &world, 1, NULL, &set, err, sizeof err) != SSLRL_OK) {
        fprintf(stderr, "fuzz_request: %s\n", err);
        abort();
    }
    for (int e = 1; e <= 6; e++) {
        snprintf(path, sizeof path, "%s/exp%d.sslrlw", dir, e);
        unlink(path);
    }
    rmdir(dir);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > (1u << 20))
        return 0;
    sslrl_skill_request_t rq;
    int n = sslrl_skill_request_t_decode(data, 0, (int)size, &rq);
    if (n < 0)
        return 0; /* a decode error: counted, never answered */
    sslrl_skill_request_t_decode_cleanup(&rq);
    if ((size_t)n != size)
        return 0; /* trailing bytes: a decode error too */
    srv_job job;
    int status = srv_request_to_job(&rq, set, 16, &job);
    sslrl_skill_reply_t rp;
    srv_reply_init(&rp, rq.seq, rq.timestamp_us, rq.robot_id, rq.skill, status);
    /* A decision costs milliseconds (a contact rollout per action): run it
     * for one request in 64, chosen by seq, so that mutations of the
     * validation run a hundred times faster and the decisions still get
     * every kind of accepted state. */
    if (status == SRV_OK && (rq.seq & 63) == 0) {
        sslrl_skill *k = srv_skillset_skill(set, job.skill, 0);
        sslrl_decision d;
        if (!k || sslrl_skill_decide(k, &job.state, &d) != SSLRL_OK)
            abort(); /* SRV_INTERNAL */
        if (!(d.value >= 0 && d.value <= 1) || !isfinite(d.command.v) ||
            !isfinite(d.command.theta) || !isfinite(d.command.omega))
            abort();
        srv_reply_set_decision(&rp, &d, srv_skillset_params(set, job.skill));
    } else if (status < 0 || status >= SRV_N_STATUS) {
        abort();
    }
    uint8_t buf[512];
    if (sslrl_skill_reply_t_encode(buf, 0, (int)sizeof buf, &rp) <= 0)
        abort();
    return 0;
}
