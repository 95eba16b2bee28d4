/* Library-private helpers shared by world.c, experiment.c and skill.c. */
#ifndef SSLRL_WORLD_INTERNAL_H
#define SSLRL_WORLD_INTERNAL_H

#include "sslrl/world.h"

#define SSLRL_MAX_SUBSTEPS 100

/* The field-frame velocity (vx, vy, omega) of command c from heading. */
void sslrl__command_velocity(double heading, const sslrl_command *c, double vel[3]);
/* Sets the agent's pose and velocity after n_run substeps of c begun in
 * state `from`, then (if the state is not yet terminal) the robot's
 * terminal checks: out of the field, in the defense area, time limit. */
void sslrl__finish_robot(const sslrl_world_params *p, sslrl_state *s, const sslrl_state *from,
                         const sslrl_command *c, int n_run);
/* The agent's centre at the start of each of n substeps of c begun in s
 * (2 n doubles): where every rollout puts it for that substep's contacts. */
void sslrl__robot_path(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                       int n, double *xy);
/* Centre distance below which the agent may touch the ball (contact
 * distance plus a safety margin). */
double sslrl__touch_distance(const sslrl_world_params *p);

/* What one rollout saw at each substep's start: the ball (x, y, vx, vy)
 * and whether the agent touched it. */
typedef struct sslrl__substep_log {
    double ball[4 * SSLRL_MAX_SUBSTEPS];
    unsigned char contact[SSLRL_MAX_SUBSTEPS];
} sslrl__substep_log;

/* The SSL model: sslrl_world_step() with the agent's body made round (no
 * flat front), logging every substep. Returns the substeps run. */
int sslrl__world_step_round(sslrl_world *w, const sslrl_command *c, sslrl__substep_log *log);
/* 1 if the real (flat-fronted) body under command c from s meets the
 * ball at every one of the n logged substeps of a round-body rollout
 * exactly as the round body did: no front contact, and a round contact
 * where the rollout had one. Then the two rollouts are identical. */
int sslrl__same_contacts(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                         int n, const sslrl__substep_log *log);
/* The smallest squared ball-agent distance at a substep's start since the
 * last reset. */
void sslrl__world_reset_gap(sslrl_world *w);
double sslrl__world_min_gap2(const sslrl_world *w);

/* Substeps run by the last sslrl_world_step() (0 if it started terminal). */
int sslrl__world_last_substeps(const sslrl_world *w);

struct sslrl_experiment;
/* sslrl_experiment_step(), also telling how many substeps its first
 * decision step ran and whether a kick was then followed to its outcome. */
int sslrl__experiment_step(const struct sslrl_experiment *e, sslrl_world *w, int a, int *n_first,
                           int *followed);

#endif
