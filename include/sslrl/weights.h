/* sslrl/weights.h - trained value functions on disk.
 *
 * A weights file holds one MLP and everything needed to know what it is:
 * magic, format version, experiment, the world parameters it was trained
 * with (field geometry included), the input normalisation, the layer
 * sizes, the parameters, the training hyperparameters and a CRC-32 of
 * everything before it. All numbers are little-endian; doubles are IEEE
 * 754 binary64. See docs/WEIGHTS.md for the byte layout and the error
 * messages.
 */
#ifndef SSLRL_WEIGHTS_H
#define SSLRL_WEIGHTS_H

#include <stddef.h>
#include <stdint.h>

#include "sslrl/experiment.h"
#include "sslrl/mlp.h"
#include "sslrl/world.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SSLRL_WEIGHTS_VERSION 5 /* 2: the robot model and its parameters; 3: the SSL body;
                                   4: the value calibration; 5: the moving ball's lead speed
                                   (versions 3 and 4 still load) */

/* How a net was trained (recorded, not used at run time). */
typedef struct sslrl_train_meta {
    uint64_t seed;
    int episodes;
    int epochs;            /* Adam steps per training round */
    double gamma;
    double epsilon;        /* initial exploration rate */
    double epsilon_min;    /* final exploration rate */
    double lr;
    int replay;            /* training examples kept from past episodes, 0 = paper */
    int sample;            /* fixed sample of states (fitted value iteration), 0 = paper */
    int sweeps;            /* target refreshes per round, 0 = paper */
    int guide_episodes;    /* episodes over which the scripted guide fades */
    int tests;             /* learning-curve test episodes per round */
    double l2;             /* weight decay */
    double init_value;     /* the untrained net's output, 0 = random init */
    double guide;          /* initial probability of a scripted exploratory step */
} sslrl_train_meta;

/* What a skill's value means in episodes: a map, fitted on episodes of the
 * file's experiment and world that neither training nor the test seeds
 * use, from the lookahead's value (min_a q_a, a ranking score) and the
 * skill's time to what followed decisions of that value at that time: the
 * realised cost-to-go (0.01 a remaining decision, discounted by the file's
 * gamma, plus 1 for a failure), the fraction that ended in a goal and the
 * decisions left to the episode's end.
 *
 * The knots come in groups of one `time` each (the group holds from that
 * skill time on, until the next group's): the times never decrease, the
 * first is 0; within a group the values strictly increase and the costs
 * never decrease, so a lower value never means a higher cost. A knot holds
 * the values above the group's previous knot's up to its own (the first
 * all below it, the last all above): a step function, which on the
 * episodes it was fitted on gives every bin its own means exactly. n = 0:
 * the file has none (every version 3 file). */
#define SSLRL_CALIBRATION_MAX_KNOTS 64
typedef struct sslrl_value_calibration {
    int n;                 /* knots, 0..SSLRL_CALIBRATION_MAX_KNOTS */
    int episodes;          /* episodes it was fitted on (>= 1 when n > 0) */
    uint64_t first_seed;   /* their seeds: first_seed + 0 .. episodes - 1 */
    double time[SSLRL_CALIBRATION_MAX_KNOTS];  /* s, the knot's group; in [0, 1000] */
    double value[SSLRL_CALIBRATION_MAX_KNOTS]; /* in [0, 1]: the largest value it holds */
    double cost[SSLRL_CALIBRATION_MAX_KNOTS];  /* in [0, 100] */
    double goal[SSLRL_CALIBRATION_MAX_KNOTS];  /* in [0, 1] */
    double steps[SSLRL_CALIBRATION_MAX_KNOTS]; /* in [0, 1e6] */
} sslrl_value_calibration;

/* What the map says of one value. */
typedef struct sslrl_value_estimate {
    double cost;   /* expected cost-to-go */
    double goal;   /* chance the episode ends in a goal */
    double steps;  /* expected decisions to the episode's end */
} sslrl_value_estimate;

/* Returns SSLRL_OK if c is a map a file may carry (the bounds and order
 * above, n = 0 included), else SSLRL_EINVAL with the first problem in why
 * (n bytes, may be NULL / 0), naming the knot and the bound. */
int sslrl_value_calibration_check(const sslrl_value_calibration *c, char *why, size_t n);
/* The map at value v and skill time t (s; c checked, n >= 1). */
sslrl_value_estimate sslrl_value_calibration_apply(const sslrl_value_calibration *c, double v,
                                                   double t);

typedef struct sslrl_weights_meta {
    int experiment;               /* 1..6 */
    sslrl_world_params world;     /* physics and field it was trained on */
    sslrl_train_meta train;
    sslrl_value_calibration calib; /* n = 0: none */
    double lead_speed;            /* the net's inputs lead a moving ball at this
                                     speed (sslrl_experiment.lead_speed); 0: none,
                                     as in every version 3 and 4 file */
} sslrl_weights_meta;

/* The experiment a file's net was trained for: sslrl_experiment_for_world()
 * of its experiment and world, with its lead speed. Returns SSLRL_OK or
 * SSLRL_EINVAL (meta NULL or not as sslrl_weights_load() leaves it). */
int sslrl_weights_experiment(const sslrl_weights_meta *meta, sslrl_experiment *out);

/* Writes m and meta to path (atomically: a temporary file path.tmpXXXXXX in
 * the same directory, fsync'd, renamed into place; mode 0644). Refuses with
 * SSLRL_EINVAL what load would refuse: experiment out of 1..6, a net whose
 * input count is not the experiment's n_features, a non-finite world or
 * training value, an unknown defense shape, a negative count, a
 * calibration that sslrl_value_calibration_check() refuses, a lead speed
 * that sslrl_experiment_set_lead() refuses. Always writes the current
 * version. Returns
 * SSLRL_OK, SSLRL_EINVAL, SSLRL_ENOMEM or SSLRL_EIO. */
int sslrl_weights_save(const char *path, const sslrl_mlp *m, const sslrl_weights_meta *meta);

/* Reads a weights file. expect_experiment 1..6 refuses a file of another
 * experiment (SSLRL_EMISMATCH); 0 accepts any. The net is created with
 * room for max_batch (>= 1) samples; meta may be NULL. On failure, returns
 * SSLRL_EINVAL (bad arguments), SSLRL_EIO (cannot open or read, not a
 * regular file), SSLRL_EFORMAT (bad magic, impossible contents, larger
 * than 64 MiB, data after the checksum), SSLRL_EVERSION, SSLRL_ETRUNCATED
 * (also an empty file or a prefix of the magic), SSLRL_ECHECKSUM,
 * SSLRL_EMISMATCH (other experiment, or inputs != the experiment's
 * n_features) or SSLRL_ENOMEM, leaves *out and *meta untouched, and writes
 * a one-line explanation starting with the path into err (errlen bytes,
 * may be NULL / 0; "" on success). Every number is range-checked before
 * anything is built from it: the world parameters against their physical
 * bounds (sslrl_world_params_validate(), whose reason the message
 * carries), the training record's rates and counts, the normalisation
 * (|offset| <= 1e6, 1e-6 <= |scale| <= 1e6) and the net's parameters
 * (|p| <= 1e6), the calibration (sslrl_value_calibration_check()) and
 * the lead speed (sslrl_experiment_set_lead()); any of these is
 * SSLRL_EFORMAT. Versions 3, 4 and 5 load; a version 3 or 4 file has no
 * lead speed (meta->lead_speed = 0), a version 3 file no calibration
 * (meta->calib.n = 0). The file is opened without
 * blocking (O_NONBLOCK): a FIFO, a device or a directory is refused
 * (SSLRL_EIO, "not a regular file") without waiting for a writer. */
int sslrl_weights_load(const char *path, int expect_experiment, int max_batch,
                       sslrl_mlp **out, sslrl_weights_meta *meta,
                       char *err, size_t errlen);

/* sslrl_weights_load() on the len bytes at buf instead of a file: the same
 * checks, return codes and messages, which start with name (NULL:
 * "(buffer)"). buf is only read, and may be NULL when len is 0. For
 * weights that come from elsewhere than a file, and for fuzzing. */
int sslrl_weights_parse(const void *buf, size_t len, const char *name, int expect_experiment,
                        int max_batch, sslrl_mlp **out, sslrl_weights_meta *meta, char *err,
                        size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
