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
/* The robot's terminal checks alone (out, defense area, time limit), for
 * a state whose pose and velocity are already set. */
void sslrl__robot_checks(const sslrl_world_params *p, sslrl_state *s);
/* 1 if the acceleration-limited (SSL) robot at pos with velocity vel, braking
 * straight at robot_accel, would leave the field or enter a defense area
 * before it stops (the failures of the robot rule). A state from which it
 * would not stays so while it brakes (its stopping point does not move),
 * so a lookahead that counts these next states as failures keeps a robot
 * that starts at rest on the field and out of the defense areas. Always 0
 * for the paper model, which stops at once. */
/* 1 when a and b are the same world: the robot model, the defense
 * shape and every real-valued parameter, bit for bit (not the padding). */
int sslrl__world_params_same(const sslrl_world_params *a, const sslrl_world_params *b);
int sslrl__robot_cannot_stay(const sslrl_world_params *p, const double pos[2], const double vel[2]);
/* 1 when the SSL model's ball (x, y, vx, vy), left alone, comes to rest in
 * the defense area deeper than the robot's front distance from its edge
 * (along x and y): no robot outside the area can then reach it with its
 * kicker, and the robot rule keeps it outside. Rolling at ball_decel, the
 * farthest it could go. Always 0 for the paper model. */
int sslrl__ball_lost_in_defense(const sslrl_world_params *p, const double ball[4]);
/* The SSL robot's motion in two independent halves: the translation of
 * command c over n substeps from s, and the turning at omega. Together
 * they are sslrl_world_robot_motion(). */
void sslrl__ssl_translation(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                            int n, double pos[2], double vel[2]);
void sslrl__ssl_turning(const sslrl_world_params *p, const sslrl_state *s, double omega, int n,
                        double *h, double *w);
/* The agent's centre at the start of each of n substeps of each of the
 * count (1..SSLRL__MAX_PATHS) commands c[t] begun in s, and after the last:
 * 2 (n + 1) doubles into xy[t]. These are the places where every rollout
 * puts it for that substep's contacts, and where sslrl__ssl_translation()
 * puts it after i substeps. vxy[t] gets its velocity at the same instants,
 * as sslrl__ssl_translation() does (the commanded velocity for the paper
 * model). */
#define SSLRL__MAX_PATHS 4
void sslrl__robot_paths(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                        int count, int n, double *const *xy, double *const *vxy);
/* sslrl_world_step_ghost() also writing the whole state at the start of
 * each substep run into states (n_step of them; may be NULL). */
int sslrl__world_step_ghost_states(sslrl_world *w, const sslrl_command *c, double *ball_xy,
                                   sslrl_state *states, int *n_run);
/* sslrl_world_step() of a command without a kick from *from, resumed at
 * substep k0 (0 <= k0 < n_step) in state *at, with the agent's path over
 * the whole step from sslrl__robot_paths() (xy, vxy: 2 (n_step + 1)
 * doubles each; the SSL robot then stands and moves there, the paper
 * model's is computed as in the step): equal, bit for bit, to the whole
 * step when no substep before k0 had the agent touch the ball (each is
 * then the ghost's substep, and *at the ghost's state). Returns SSLRL_OK
 * or SSLRL_EINVAL (a kick, k0 out of range, a terminal state). */
int sslrl__world_step_resume(sslrl_world *w, const sslrl_state *from, const sslrl_command *c, int k0,
                             const sslrl_state *at, const double *xy, const double *vxy);
/* 1 if the SSL agent at substep k of its path (xy, vxy from
 * sslrl__robot_paths(); its heading's cosine and sine c, sn, the step's
 * first) pushes the ball (x, y, vx, vy) in that substep of w: the rule by
 * which a step makes its contacts, without ODE. A step in which no
 * substep's agent pushes the ghost's ball is the ghost's. */
int sslrl__world_ssl_pushes(const sslrl_world *w, const double ball[4], const double *xy,
                            const double *vxy, int k, double c, double sn);
/* Centre distance below which a ball may overlap the agent's body: its
 * farthest point from the centre plus the ball's radius. */
double sslrl__body_reach(const sslrl_world_params *p);
/* Centre distance below which the agent may touch the ball (body reach
 * plus a safety margin). */
double sslrl__touch_distance(const sslrl_world_params *p);

/* The rounded defense area's border point of sslrl_field_defense_border()
 * ((x, y) outside the area): a bisection that tests only the midpoints
 * within band of the closed-form border (band <= 0: every midpoint, the
 * plain bisection; for the test that the two agree). */
void sslrl__defense_border_bisect(const sslrl_field *f, double x, double y, double band, double *bx,
                                  double *by);

/* on = 1: ODE's dWorldStep also moves the paper model's ball when it
 * touches nothing (instead of the same step written out); for the test
 * that the two agree. */
void sslrl__world_ode_free_ball(sslrl_world *w, int on);

/* The smallest squared ball-agent distance at a substep's start since the
 * last reset. */
void sslrl__world_reset_gap(sslrl_world *w);
double sslrl__world_min_gap2(const sslrl_world *w);

/* A lookahead that holds each action for `hold` decision steps: every
 * sslrl_world_step() (and ghost step) of w then runs hold x the decision's
 * substeps with the command's field-frame velocity, set at the start,
 * kept throughout, and the robot's terminal checks at the end. hold = 1
 * is the ordinary step. Returns SSLRL_OK or SSLRL_EINVAL (more than
 * SSLRL_MAX_SUBSTEPS substeps). */
int sslrl__world_set_hold(sslrl_world *w, int hold);
/* Substeps one step of w runs now. */
int sslrl__world_step_substeps(const sslrl_world *w);

/* Substeps run by the last sslrl_world_step() (0 if it started terminal). */
int sslrl__world_last_substeps(const sslrl_world *w);

struct sslrl_experiment;
/* sslrl_experiment_step(), also telling how many substeps its first
 * decision step ran and whether a kick was then followed to its outcome. */
int sslrl__experiment_step(const struct sslrl_experiment *e, sslrl_world *w, int a, int *n_first,
                           int *followed);

/* A state's aim (its target and the ball-target direction bt), computed
 * for the ball's and keeper's places it holds; set = 0 for none yet. */
typedef struct sslrl__aim {
    double ball[2], keeper[2];
    double t[2], bt, c, sn; /* c, sn: cos and sin of bt */
    int set;
} sslrl__aim;
/* The last two aims; zeroed: none. */
typedef struct sslrl__aims {
    sslrl__aim slot[2];
    int next; /* the slot to fill next */
} sslrl__aims;
/* A memo of one computation, keyed by up to 3 doubles (bit for bit). */
typedef struct sslrl__memo {
    double key[3];
    double val[4];
    int set;
} sslrl__memo;
#define SSLRL__HEADING_MEMO_BITS 6

/* A moving ball's lead for one robot place: keyed by the robot's x, y and
 * the ball's x, y, vx, vy (bit for bit), the distance it rolls. */
typedef struct sslrl__lead_memo {
    double key[6];
    double d;
    int set;
} sslrl__lead_memo;

/* What the features of the lookahead's next states share, so that each is
 * computed once: a moving ball's lead, the last two aims (most next states share the ghost
 * ball's, the rest their translation's rollout's); the robot's place
 * against the ball (the nine turning rates of one translation share it);
 * its heading against the aim (the nine rates' headings come back in
 * every translation). Zeroed: empty. */
typedef struct sslrl__features_cache {
    sslrl__aims aims;
    sslrl__lead_memo lead; /* the nine turning rates of a translation share it */
    sslrl__memo place;
    sslrl__memo heading[1 << SSLRL__HEADING_MEMO_BITS];
    int n_heading; /* entries set */
} sslrl__features_cache;

/* sslrl_experiment_features() with what it shares with earlier states
 * taken from *cache: the same values. */
void sslrl__experiment_features(const struct sslrl_experiment *e, const sslrl_world_params *p,
                                const sslrl_state *s, sslrl__features_cache *cache, double *x);

#endif
