/* sslrl/experiment.h - the paper's six shooting experiments.
 *
 *  exp  ball        keeper    state vars  directions  speeds      actions
 *   1   stationary  none      3           36          0.5 1       657
 *   2   moving      none      7           36          0.5 1 2     981
 *   3   stationary  confined  3           72          0.5 1 2     1953
 *   4   stationary  smarter   3           72          0.5 1 2     1953
 *   5   moving      confined  7           72          0.5 1 2     1953
 *   6   moving      smarter   7           72          0.5 1 2     1953
 *
 * Action index layout: index = (dir * n_speeds + speed) * 9 + omega for
 * the moving actions, then the nine kick actions (v = 0, one per omega)
 * at the end. Omega sets: {0, +-pi/4, +-pi/2, +-pi, +-2pi} for
 * experiments 1-2 and {0, +-pi/8, +-pi/4, +-pi/2, +-pi} for 3-6, stored in
 * ascending order.
 *
 * State variables (paper Fig. 6), T = target, B = ball, R = robot:
 *   D     = |B - R|
 *   alpha = wrap(heading - angle(T - B))
 *   beta  = wrap(angle(B - R) - angle(T - B))
 * with wrap() into [-pi, pi). Moving-ball experiments add the ball and
 * robot velocities expressed in the frame whose x axis points from the
 * ball to the target (vbx, vby, vx, vy).
 *
 * Target rule: without a keeper, the goal centre. With a keeper, the
 * middle of the wider of the two open gaps of the goal mouth as seen from
 * the ball (between a post and the keeper's shadow, the keeper widened by
 * the ball radius); if neither gap is open, the goal centre.
 *
 * Cost, paper eq. (3): 0 on reaching success, 1 on reaching failure, 0.01
 * for every other step.
 */
#ifndef SSLRL_EXPERIMENT_H
#define SSLRL_EXPERIMENT_H

#include <stdint.h>

#include "sslrl/world.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SSLRL_EXPERIMENT_MIN 1
#define SSLRL_EXPERIMENT_MAX 6
#define SSLRL_MAX_ACTIONS 1953
#define SSLRL_MAX_VARS 7
#define SSLRL_MAX_FEATURES 12
#define SSLRL_N_OMEGAS 9
#define SSLRL_SSL_HOLD 3

/* Episode seeds: training uses seeds below SSLRL_TEST_SEED_BASE, every
 * evaluation (sslrl-eval, the demo, the latency harness) uses
 * SSLRL_TEST_SEED_BASE + i for its i-th test episode. */
#define SSLRL_TEST_SEED_BASE 1000000000ull

typedef struct sslrl_experiment {
    int id;               /* 1..6 */
    int moving_ball;      /* 1 for experiments 2, 5, 6 */
    int keeper_mode;      /* sslrl_keeper_mode */
    int n_dirs;           /* 36 or 72 */
    int n_speeds;         /* 2 or 3 */
    int n_actions;        /* n_dirs * n_speeds * 9 + 9 */
    int n_vars;           /* state variables: 3 or 7 */
    int n_features;       /* net inputs: 5 or 9, 8 or 10 with velocity_inputs
                             (see sslrl_experiment_features) */
    int hold;             /* decision steps the lookahead holds each action
                             for (1: the paper's one-step lookahead; the SSL
                             robot: SSLRL_SSL_HOLD, so that actions differ
                             where an acceleration-limited robot gets to) */
    int velocity_inputs;  /* 1: the net also sees the robot's velocity and
                             turning rate (the SSL robot model, whose
                             velocity is part of the state) */
    double speeds[3];
    double omegas[SSLRL_N_OMEGAS];
    double lead_speed;    /* moving ball: 0 (the paper's), or the speed in
                             m/s at which the net's inputs assume the robot
                             goes to meet the ball: they then describe the
                             ball where it will be when it gets there
                             (sslrl_experiment_features). Set by
                             sslrl_experiment_set_lead(); a weights file
                             records it. */
} sslrl_experiment;

#define SSLRL_LEAD_SPEED_MIN 0.05 /* m/s; 0 is off */
#define SSLRL_LEAD_SPEED_MAX 10.0

/* Fills *out for experiment id (1..6) as the paper defines it. Returns
 * SSLRL_OK or SSLRL_EINVAL. */
int sslrl_experiment_get(int id, sslrl_experiment *out);
/* The same experiment in world p: with the SSL robot model the net's
 * inputs gain the robot's velocity (velocity_inputs = 1) and the lookahead
 * holds each action for SSLRL_SSL_HOLD steps. Returns SSLRL_OK or
 * SSLRL_EINVAL. */
int sslrl_experiment_for_world(int id, const sslrl_world_params *p, sslrl_experiment *out);

/* Sets e->lead_speed: 0, or in [SSLRL_LEAD_SPEED_MIN, SSLRL_LEAD_SPEED_MAX]
 * for a moving-ball experiment. Returns SSLRL_OK or SSLRL_EINVAL (NULL, out
 * of range, not finite, or a lead for a stationary ball), leaving e as it
 * was. */
int sslrl_experiment_set_lead(sslrl_experiment *e, double speed);

/* The command of action index a. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_experiment_action(const sslrl_experiment *e, int a, sslrl_command *out);
/* 1 if action a is one of the nine kick actions. */
int sslrl_experiment_is_kick(const sslrl_experiment *e, int a);

/* A random start for episode `seed` under the fixed evaluation conditions
 * (docs/MODEL.md): ball uniform over the attacking half at least 0.1 m inside
 * the lines and outside the defense area; robot 0.3-2.0 m from the ball
 * inside the field, heading uniform; moving ball 0.5-1.5 m/s in a uniform
 * direction; confined keeper on the goal line between the posts, smarter
 * keeper at the goal centre. The same seed always gives the same start.
 * Returns SSLRL_OK, SSLRL_EINVAL (NULL, or p fails sslrl_world_params_check())
 * or SSLRL_ENOSTART when 10000 draws of the ball (or then of the robot)
 * found no allowed place; *out is written only on success. */
int sslrl_experiment_start(const sslrl_experiment *e, const sslrl_world_params *p,
                           uint64_t seed, sslrl_state *out);

/* The point (on the goal line x = length/2) the agent aims at. */
void sslrl_experiment_target(const sslrl_experiment *e, const sslrl_world_params *p,
                             const sslrl_state *s, double target[2]);

/* The state variables (D, alpha, beta[, vbx, vby, vx, vy]); writes
 * e->n_vars doubles. */
void sslrl_experiment_state_vars(const sslrl_experiment *e, const sslrl_world_params *p,
                                 const sslrl_state *s, double *x);

/* The net's inputs: the same state variables, encoded for a smooth value
 * function: the robot's place relative to the ball in the frame whose x
 * axis points from the ball to the target (-D cos beta, -D sin beta), the
 * heading error as (cos alpha, sin alpha), D itself, then the velocities
 * as they are; with velocity_inputs instead the robot's velocity in the
 * same frame, its turning rate, then (moving ball) the ball's velocity;
 * writes e->n_features doubles. With a lead speed u (moving ball), the
 * ball's place in all of them is moved along its rolling path (constant
 * deceleration p->ball_decel, stopping at rest; walls, the field's edge
 * and an SSL ball's sliding ignored) by the time tau a robot at u needs to
 * reach it: tau_0 = 0, tau_{i+1} = (distance robot - ball at tau_i, less
 * the robot's front distance) / u, five steps. The steps need not have
 * converged (a ball running away from or straight at the robot); the
 * shipped speeds were chosen with exactly these five. */
void sslrl_experiment_features(const sslrl_experiment *e, const sslrl_world_params *p,
                               const sslrl_state *s, double *x);

/* Cost of reaching a state with this outcome, eq. (3). */
double sslrl_experiment_cost(sslrl_outcome o);

/* 1 for a failure outcome, 0 for NONE and GOAL. */
int sslrl_outcome_is_failure(sslrl_outcome o);

/* One transition of the experiment from the world's current state under
 * action a: one decision step; if a kick hit the ball, the world then
 * runs on (robot standing still) until the kicked ball's outcome is known,
 * so a kick's next state is always terminal. Returns SSLRL_OK or
 * SSLRL_EINVAL. */
int sslrl_experiment_step(const sslrl_experiment *e, sslrl_world *w, int a);

/* The input normalisation the trainer gives a new net for experiment e:
 * D - 1 m, the others as they are, velocities / 1.5 m/s. Writes
 * e->n_features offsets and scales (x_n = (x - offset) * scale). */
void sslrl_experiment_normalisation(const sslrl_experiment *e, double *offset, double *scale);

/* A hand-written baseline policy: go to the spot behind the ball on the
 * ball-target line (around the ball when on the wrong side), turn to the
 * target, kick when the ball is at the kicker and the heading is within
 * 0.03 rad of the target direction. Used by the episode drawings and as a
 * baseline in the evaluation. Returns an action index. */
int sslrl_experiment_scripted_action(const sslrl_experiment *e, const sslrl_world_params *p,
                                     const sslrl_state *s);

#ifdef __cplusplus
}
#endif
#endif
