/* How well a skill's values predict what happens: every decision's value
 * (min_a q_a, the predicted cost-to-go) against the cost-to-go the episode
 * then realised from that decision on (0.01 a remaining step, discounted
 * by gamma, plus the terminal cost: 0 for a goal, 1 for a failure).
 * Used by sslrl-eval. */
#ifndef SSLRL_TOOLS_CALIB_H
#define SSLRL_TOOLS_CALIB_H

#include <stddef.h>
#include <stdio.h>

#include "sslrl/experiment.h"
#include "sslrl/weights.h"

enum { CALIB_BINS = 10 };

typedef struct calib {
    double gamma;
    size_t n, cap;     /* decisions */
    double *pred, *real;
    long *episode;     /* the episode index of each decision */
    int *step;         /* its step within the episode */
    int *left;         /* decisions from it to the episode's end (1 = the last) */
    unsigned char *goal; /* the episode ended in a goal */
    size_t n_start;    /* the first decision of every episode */
} calib;

typedef struct calib_summary {
    long n;                        /* decisions */
    double mean_pred, mean_real;
    double bias;                   /* mean_pred - mean_real */
    double bias_se;                /* its standard error, episodes as clusters
                                      (the decisions of one episode are not
                                      independent) */
    double ece;                    /* over CALIB_BINS equal-count bins of pred */
    double spearman;               /* rank correlation of pred and real */
    long bin_n[CALIB_BINS];
    double bin_pred[CALIB_BINS], bin_real[CALIB_BINS];
    long n_start;                  /* the same at the episodes' starts */
    double start_bias, start_sd_pred, start_sd_real, start_spearman;
} calib_summary;

void calib_init(calib *c, double gamma);
void calib_free(calib *c);
/* Adds one episode: values[0..steps-1] are its decisions' values, o its
 * outcome. Returns 0, or -1 out of memory. */
int calib_add_episode(calib *c, long episode, const double *values, int steps, sslrl_outcome o);
/* Fills *s from everything added. Returns 0, -1 with no decisions or out of
 * memory. */
int calib_summarise(const calib *c, calib_summary *s);
/* The value calibration of everything added (pred taken as the lookahead's
 * value), in `groups` time groups: the episodes' first decisions, then
 * groups - 1 runs of equal counts by step (a step is decision_step
 * seconds), never splitting one step; a group holds from half a step
 * before its first step. In each, equal-count bins of pred,
 * at most `knots` and never splitting equal values, merged where the
 * realised cost would fall (pool adjacent violators), each bin a knot: its
 * largest value, and its decisions' mean cost, goal rate and steps left. episodes and first_seed are recorded as given. Returns 0, or
 * -1 with nothing added, groups x knots beyond 64 or out of memory. */
int calib_fit(const calib *c, int groups, int knots, double decision_step, int episodes,
              uint64_t first_seed, sslrl_value_calibration *out);
/* One CSV line per decision: episode,step,predicted,realised, and with
 * `calibrated` (the same decisions, the calibrated costs as pred; NULL or
 * empty: none) a fifth column, calibrated. Returns 0 or -1 (write error,
 * or calibrated of other decisions). */
int calib_write_csv(const calib *c, const calib *calibrated, FILE *f);

#endif
