/* sslrl/skill.h - the one-step lookahead: from a state to the best action.
 *
 * For a state s, the lookahead computes the next state s'_a of every action
 * a of the experiment with ODE, the cost c(s, a, s'_a) of eq. (3), one
 * batched MLP forward over all non-terminal next states, and
 *     q_a = c(s, a, s'_a) + gamma * V(s'_a)     (V = 0 at terminal s'_a)
 *     v   = min_a q_a,   best = argmin_a q_a    (lowest index on ties,
 *                                               but see kicks below)
 * (with one refinement for kicks, below).
 * It is the code both sslrl-train and sslrl-server run.
 *
 * Fast path: the ball's rollout without the agent (the ghost) is computed
 * once; an action whose swept robot never comes near that ball path shares
 * it, and its robot pose comes from the robot's own motion. Actions that
 * may touch the ball are rolled out in ODE, once per distinct translation
 * (theta, v): turning within a step moves no ball (the paper robot is
 * round; the SSL body keeps the step's first heading). Until the substep at
 * which the robot may first touch the ball, the rollout is the ghost's, so
 * it resumes from the ghost's state there; for the SSL robot, at the
 * substep at which it first pushes the ghost's ball (the step's own contact
 * rule), and a translation that never pushes it shares the ghost. A kick
 * whose ball is at the kicker is followed to its outcome once for all nine
 * kick actions where their robots cannot meet the ball again. The result
 * equals a full per-action rollout (sslrl_skill_rollout) bit for bit.
 *
 * Known dynamics also settle the kick one step ahead: for the (at most
 * SSLRL_SKILL_KICK_CHECKS) live next states best aimed at the target from
 * which a kick would cross the goal mouth, the kick is followed to its
 * outcome; if it scores, V(s'_a) = 0 instead of the net's value. The net
 * then only has to learn the smooth approach, not the sharp edge of the
 * kicker's reach. Where an action is held for several steps (the SSL
 * model's hold), the kick after each earlier step of the hold is followed
 * too, and one that scores makes q_a the cost of the steps before it: only
 * the first held step is taken before the next decision, which then finds
 * that kick again and makes it.
 *
 * Ties among the kick actions (a kick followed to its end gives all nine
 * the same q) go to the one that turns least (the smallest |omega|), not to
 * the lowest index, the fastest turn: a real robot's kicker fires a frame
 * or two after the command, and should find the robot where it faced.
 *
 * And they keep the SSL robot (acceleration-limited) on the field: a live
 * next state from which the robot, braking straight at robot_accel, would
 * cross a field line or enter a defense area before it stops (after the
 * action's held steps, or after its first step, the one really taken)
 * counts as a failure, q_a = 1, while any live next state is safe. Braking
 * keeps a safe state safe, so a robot that starts at rest never drives off
 * the field or into a defense area by its own motion (a push by the ball or
 * the keeper aside). Among the safe ones, while any remains, a next state
 * that leaves the ball (not kicked) coming to rest deep in the defense
 * area, farther than the robot's front distance from its edges, also
 * counts as a failure: no robot outside the area can reach the ball there,
 * and the episode could only run out. A kick check does not rescue a next
 * state the shield ruled out: only the first held step is taken, and a
 * robot that could not stop there must not count on kicking at that very
 * moment (carrying the ball at a defense area, it would enter the area
 * before the next decision's shot). The paper model stops at once and has
 * no such checks.
 *
 * A handle owns its world, a copy of the net and every buffer a decision
 * needs: sslrl_skill_decide() never allocates. One handle per thread.
 */
#ifndef SSLRL_SKILL_H
#define SSLRL_SKILL_H

#include <stddef.h>

#include "sslrl/experiment.h"
#include "sslrl/mlp.h"
#include "sslrl/rng.h"
#include "sslrl/weights.h"
#include "sslrl/world.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sslrl_skill sslrl_skill;

/* Next states per decision whose kick is followed, at most (each also from
 * the earlier steps of its hold). */
#define SSLRL_SKILL_KICK_CHECKS 8

typedef struct sslrl_decision {
    int action;            /* argmin_a q_a */
    double value;          /* min_a q_a: the lookahead's predicted cost-to-go,
                              a ranking score (see cost below) */
    sslrl_command command; /* the command of that action, whose kick is 1
                              only when the step kicks: a kick action
                              from a state with the ball at the kicker,
                              not yet kicked. Elsewhere a kick action
                              only turns in place (the lookahead's step
                              decides the kick once, at its start), so a
                              robot must not be told to fire when the
                              ball reaches its kicker later. */
    int n_rollouts;        /* ODE rollouts this decision ran (ghost and
                              kick checks included) */
    /* What `value` means in episodes, from the skill's value calibration
     * (sslrl_value_calibration in weights.h; a file's, or one set with
     * sslrl_skill_set_calibration()); -1 each when it has none. The
     * decision itself never depends on them. */
    double cost;           /* expected cost-to-go */
    double goal_chance;    /* chance the episode ends in a goal */
    double time_to_end;    /* expected seconds to the episode's end */
} sslrl_decision;

/* Creates a skill for experiment e (copied) on world parameters p with a
 * copy of net m (whose input count must be e->n_features; SSLRL_EMISMATCH
 * otherwise). gamma in (0, 1]; e->lead_speed one that
 * sslrl_experiment_set_lead() accepts. Returns SSLRL_OK and *out, SSLRL_EINVAL,
 * SSLRL_EMISMATCH or SSLRL_ENOMEM. */
int sslrl_skill_create(const sslrl_experiment *e, const sslrl_world_params *p,
                       const sslrl_mlp *m, double gamma, sslrl_skill **out);
/* A weights file as a ready skill: sslrl_weights_load(), then a skill for
 * the file's experiment (sslrl_weights_experiment(): with its lead speed)
 * on the world parameters and with the gamma the file records, and its
 * value calibration. expect_experiment 1..6 refuses a file of another experiment
 * (SSLRL_EMISMATCH); 0 accepts any. Beyond sslrl_weights_load()'s refusals
 * (same codes, same messages), refuses world parameters that
 * sslrl_world_params_check() rejects and a gamma outside (0, 1]
 * (SSLRL_EFORMAT). Fills *out and, if meta is not NULL, *meta; on failure
 * leaves both and writes a one-line explanation starting with the path
 * into err (errlen bytes, may be NULL / 0). */
int sslrl_skill_load(const char *path, int expect_experiment, sslrl_skill **out,
                     sslrl_weights_meta *meta, char *err, size_t errlen);
/* Sets the map from the value to what it means in episodes (copied; NULL
 * or n = 0: none). sslrl_skill_load() sets the file's. Returns SSLRL_OK or
 * SSLRL_EINVAL (a map sslrl_value_calibration_check() refuses: the old
 * one stays). */
int sslrl_skill_set_calibration(sslrl_skill *k, const sslrl_value_calibration *c);
/* Frees a skill; NULL is ignored. */
void sslrl_skill_destroy(sslrl_skill *k);

/* The skill's own net (train it in place, or copy weights into it). */
sslrl_mlp *sslrl_skill_mlp(sslrl_skill *k);
/* The skill's world (for rollouts of the chosen action). */
sslrl_world *sslrl_skill_world(sslrl_skill *k);
const sslrl_experiment *sslrl_skill_experiment(const sslrl_skill *k);

/* The lookahead from s (which must not be terminal). Fills *out and the
 * per-action arrays below. Returns SSLRL_OK or SSLRL_EINVAL (NULL, a
 * terminal or non-finite state). Never allocates. */
int sslrl_skill_decide(sslrl_skill *k, const sslrl_state *s, sslrl_decision *out);

/* One decision over several threads, for a caller with idle threads
 * (sslrl-server). Part i of n (1 <= n <= SSLRL_SKILL_MAX_PARTS) of the
 * decision from s, on its own handle of the same skill (the same file: the
 * same experiment, world, gamma and net), one thread each:
 *
 *     sslrl_skill_decide_part(parts[i], s, i, n);      for i = 0 .. n-1
 *     sslrl_skill_decide_join(k, s, parts, n, out);    once all have returned
 *
 * gives the decision, the per-action arrays of k and the rollout count of
 * sslrl_skill_decide(k, s, out), bit for bit (every part also runs the
 * ball's own rollout, which the count has once). A part takes a share of the
 * translations (and the last part the kick actions) with their rollouts
 * and net values; the join takes the shield, the kick checks and the
 * choice. k may be one of the parts. A part is joined once; the join
 * reads the parts' handles, which must not decide meanwhile. Both return
 * SSLRL_OK or SSLRL_EINVAL (NULL, a part index outside 0..n-1, a terminal
 * or non-finite state, n > 1 where sslrl_skill_can_split() says no; for
 * the join, a part not prepared on s as part i of n, already joined, or of
 * another skill). Neither allocates.
 *
 * sslrl_skill_can_split(k) is 1 when k's net gives each next state the
 * same value in any batch (its SIMD forward, which a CPU with AVX2 runs
 * for the shipped shapes); 0 otherwise (the Eigen forward: a CPU without
 * AVX2, or a shape the SIMD forward does not take, such as a 16-16 net's
 * output layer; its values can differ in the last bit with the batch's
 * size), and then only n = 1 is accepted. */
#define SSLRL_SKILL_MAX_PARTS 8
int sslrl_skill_can_split(const sslrl_skill *k);
int sslrl_skill_decide_part(sslrl_skill *k, const sslrl_state *s, int part, int n_parts);
int sslrl_skill_decide_join(sslrl_skill *k, const sslrl_state *s, sslrl_skill *const *parts,
                            int n_parts, sslrl_decision *out);

/* Per-action results of the last decision (n_actions entries each), owned
 * by the handle and valid until the next call. */
const sslrl_state *sslrl_skill_next_states(const sslrl_skill *k);
const double *sslrl_skill_q(const sslrl_skill *k);

/* The reference path: the next state of action a from s by a plain
 * per-action experiment step, held for the experiment's `hold` steps as
 * the lookahead holds it. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_skill_rollout(sslrl_skill *k, const sslrl_state *s, int a, sslrl_state *next);

/* What really follows action a in state s: one decision step (and a kick's
 * outcome). Call it right after sslrl_skill_decide(k, s): with hold = 1 it
 * is the lookahead's own next state, otherwise one more rollout. in and
 * out may be the same. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_skill_transition(sslrl_skill *k, const sslrl_state *s, int a, sslrl_state *next);

/* Called by sslrl_skill_play() after each decision from state s, with the
 * decision and the action actually taken (differs under exploration). */
typedef void (*sslrl_step_fn)(void *user, const sslrl_state *s, const sslrl_decision *d, int action);

/* Plays one episode of the skill's experiment from the start of `seed`:
 * each step decides, takes the best action (or, with probability epsilon,
 * a uniformly random one drawn from rng) and moves to its next state, until
 * a terminal state. on_step may be NULL; rng may be NULL when epsilon is 0.
 * Writes the terminal state to *final and the number of decisions to
 * *steps. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_skill_play(sslrl_skill *k, uint64_t seed, double epsilon, sslrl_rng *rng,
                     sslrl_step_fn on_step, void *user, sslrl_state *final, int *steps);

#ifdef __cplusplus
}
#endif
#endif
