/* sslrl/world.h - the ODE model of an SSL field, its ball and its robots.
 *
 * Frame: metres, seconds, radians; the origin is the centre of the field,
 * +x points at the goal the agent attacks, +y to its left. Headings are
 * measured from +x, counter-clockwise.
 *
 * What is simulated (docs/MODEL.md has the numbers and why):
 *  - the ball: an ODE sphere moving in the ground plane, slowed by a
 *    constant rolling deceleration, bouncing off goal walls, goal posts,
 *    boundary walls and robots (ODE contacts, restitution, no friction);
 *  - the agent: an omnidirectional robot, an ODE cylinder driven
 *    kinematically. A command (theta, v, omega) is reached at once and held
 *    for the whole decision step: the robot translates at speed v along
 *    the direction heading0 + theta (heading0 = heading when the step
 *    starts) and turns at omega. The cylinder is round, so contacts depend
 *    only on where it is, never on its heading;
 *  - the kicker: the flat front of the robot. A kick pushes the ball with
 *    the constant kick force along the heading for kick_duration, and only
 *    when the ball touches the kicker at the start of the step;
 *  - an optional keeper: the same robot body, driven kinematically by the
 *    confined or the smarter policy with speed, acceleration and reaction
 *    limits.
 *
 * One call to sslrl_world_step() advances one decision step (50 ms by
 * default) in substeps of dWorldStep. The whole state of a world is an
 * sslrl_state value: sslrl_world_set_state() followed by a step gives
 * bit-identical results every time. Worlds share nothing: several can be
 * used side by side and from several threads (one thread per world).
 */
#ifndef SSLRL_WORLD_H
#define SSLRL_WORLD_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- field geometry ---------------------------------------------------- */

typedef enum {
    SSLRL_DEFENSE_ROUNDED = 0, /* points within defense_radius of a segment of
                                  defense_stretch on the goal line (2012 rules) */
    SSLRL_DEFENSE_RECT = 1     /* a defense_width x defense_depth rectangle */
} sslrl_defense_shape;

typedef enum {
    SSLRL_FIELD_PAPER = 0, /* 6.05 x 4.05 m, goal 0.70 m, 2012 defense area */
    SSLRL_FIELD_DIV_B = 1, /* 9 x 6 m, goal 1.0 m, defense 2 x 1 m */
    SSLRL_FIELD_DIV_A = 2  /* 12 x 9 m, goal 1.8 m, defense 3.6 x 1.8 m */
} sslrl_field_preset;

typedef struct sslrl_field {
    double length;          /* field of play along x (between goal lines) */
    double width;           /* field of play along y (between touch lines) */
    double goal_width;      /* inner distance between the goal posts */
    double goal_depth;      /* inner depth of the goal behind the goal line */
    double goal_wall;       /* thickness of the goal walls (posts) */
    double boundary;        /* distance from the field lines to the walls */
    sslrl_defense_shape defense_shape;
    double defense_radius;  /* ROUNDED: quarter-circle radius */
    double defense_stretch; /* ROUNDED: straight part on the goal line */
    double defense_width;   /* RECT: extent along y */
    double defense_depth;   /* RECT: extent along x from the goal line */
} sslrl_field;

/* Fills *out with a preset. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_field_preset_get(sslrl_field_preset preset, sslrl_field *out);
/* Parses "paper", "divb" or "diva" (case-insensitive) into a preset.
 * Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_field_preset_parse(const char *name, sslrl_field_preset *out);
/* 1 if (x, y) lies inside (or on the border of) the defense area of the
 * attacked goal (the one at +x), else 0. */
int sslrl_field_in_defense(const sslrl_field *f, double x, double y);
/* The point where the segment from the goal centre (length/2, 0) towards
 * (x, y) leaves the attacked defense area; (x, y) must be outside it. For
 * a point behind the goal line (x > length/2), whose segment never enters
 * the area, the nearest point of the area's edge on the goal line instead
 * ((length/2, y), y clamped to the area's extent along the line).
 * Returns SSLRL_OK, or SSLRL_EINVAL when (x, y) is inside the area. */
int sslrl_field_defense_border(const sslrl_field *f, double x, double y,
                               double *bx, double *by);

/* ---- physical parameters ----------------------------------------------- */

/* The robot model, a world parameter recorded in every weights file. */
typedef enum {
    SSLRL_ROBOT_PAPER = 0, /* the paper's setting (Table 2): the command is
                              reached at once, the body is a round cylinder,
                              a kick pushes a ball touching its front */
    SSLRL_ROBOT_SSL = 1    /* a real SSL robot, grSim's Parsian robot by
                              default: acceleration-limited translation and
                              rotation, a flat kicker plate, ball-robot
                              friction, a ball that slides, then rolls
                              (docs/MODEL.md) */
} sslrl_robot_model;

/* Parses "paper" or "ssl" (case-insensitive). Returns SSLRL_OK or
 * SSLRL_EINVAL. */
int sslrl_robot_model_parse(const char *name, sslrl_robot_model *out);
/* "paper" or "ssl"; "unknown" for anything else. */
const char *sslrl_robot_model_name(int model);

typedef struct sslrl_world_params {
    sslrl_field field;
    double ball_radius;       /* 0.0215 m */
    double ball_mass;         /* 0.046 kg */
    double ball_decel;        /* rolling deceleration, 0.5 m/s^2 */
    double ball_max_speed;    /* rules' kick speed limit, 6.5 m/s */
    double robot_radius;      /* 0.09 m */
    double robot_height;      /* 0.15 m */
    double kicker_half_width; /* half the width of the flat kicker, 0.04 m */
    double kick_reach;        /* gap ball-kicker still counted as touching, 0.01 m */
    double kick_force;        /* 50 N (paper) */
    double kick_duration;     /* 0.005 s: 50 N x 5 ms on 46 g = 5.43 m/s */
    double substep;           /* ODE substep, 0.005 s */
    double decision_step;     /* 0.05 s (paper); a multiple of substep */
    double wall_restitution;  /* ball on walls and posts, 0.5 */
    double robot_restitution; /* ball on robots, 0.3 */
    double keeper_max_speed;  /* 2.0 m/s */
    double keeper_max_accel;  /* 4.0 m/s^2 */
    double keeper_reaction;   /* delay from the agent's touch to the keeper's
                                 post-kick move, 0.05 s */
    double episode_limit;     /* simulated time before TIMEOUT, 10 s */
    /* The robot model, and the parameters only the SSL model uses (their
     * defaults are grSim's Parsian robot and ball, docs/MODEL.md). The SSL
     * model also reads ball_decel (rolling), kicker_half_width and
     * robot_restitution, with defaults of its own. */
    int robot_model;          /* sslrl_robot_model */
    double robot_accel;       /* largest change of the robot's velocity, m/s^2 */
    double robot_alpha;       /* largest change of its turning rate, rad/s^2 */
    double kicker_distance;   /* robot centre to the kicker plate's front face, m */
    double kick_zone;         /* a kick fires while the ball's centre is within
                                 this of the plate's front face (and within
                                 kicker_half_width sideways) */
    double kick_speed;        /* the ball speed a kick sets along the heading */
    double kick_damp;         /* share of the ball's own speed along the heading
                                 the kick takes away */
    double ball_slide_decel;  /* deceleration of a sliding ball, m/s^2 */
    double ball_spin_gain;    /* how much faster sliding spins the ball up than
                                 it slows it down (5/2 for a solid sphere) */
    double ball_drag;         /* speed-proportional deceleration, 1/s */
    double robot_friction;    /* ball-kicker plate contact friction coefficient */
    /* The SSL body below the ball's top, where grSim's robot meets a ball:
     * the kicker plate (kicker_distance, kicker_half_width), four wheels
     * whose outer faces stand at robot_radius, and between them an open
     * underside where a ball stops at capture_distance from the centre.
     * capture_distance 0: the closed body of weights format 2 instead (a
     * cylinder of robot_radius cut flat at the plate; the wheels unused). */
    double capture_distance;  /* robot centre to the centre of a ball under the body, m */
    double wheel_front_angle; /* the front wheels at +-this from the heading, rad */
    double wheel_back_angle;  /* the back wheels at +-this, rad */
    double wheel_half_chord;  /* half a wheel's width at the ball centre's height, m */
    double wheel_thickness;   /* a wheel's thickness along its axle, m */
    double wheel_friction;    /* ball-wheel and ball-underside friction coefficient */
} sslrl_world_params;

/* Fills *p with the paper model's defaults above on the given field preset
 * (sslrl_world_params_init(p, preset, SSLRL_ROBOT_PAPER)). */
void sslrl_world_params_default(sslrl_world_params *p, sslrl_field_preset preset);
/* Fills *p with the defaults of robot model `model` on the given field. */
void sslrl_world_params_init(sslrl_world_params *p, sslrl_field_preset preset,
                             sslrl_robot_model model);
/* Checks every parameter against its physical bounds (one table in
 * lib/world.c, listed in docs/WEIGHTS.md) and the relations between them:
 * a goal narrower than the field, a defense area that ends at least 0.5 m
 * before the halfway line (so that an episode can be placed), a ball that
 * fits in the goal, a kicker no wider than the robot, a decision step of
 * 1..100 whole substeps, a kick no longer than a decision step, an episode
 * limit of 1..100000 decision steps; for the ssl model also a kicker plate
 * inside the body and a kick speed within ball_max_speed (the ssl model's
 * own parameters are carried unused by the paper model and need only be
 * finite there). A world that passes never makes ODE
 * assert. Returns SSLRL_OK, or SSLRL_EINVAL and a one-line reason that
 * names the parameter and its bound in why (whylen bytes, may be NULL / 0;
 * "" on success), e.g. "ball_mass = 1e-30 kg: outside its bounds [0.01, 1] kg". */
int sslrl_world_params_validate(const sslrl_world_params *p, char *why, size_t whylen);
/* sslrl_world_params_validate() without the reason. Returns SSLRL_OK or
 * SSLRL_EINVAL. */
int sslrl_world_params_check(const sslrl_world_params *p);

/* ---- state --------------------------------------------------------------- */

typedef enum {
    SSLRL_KEEPER_NONE = 0,
    SSLRL_KEEPER_CONFINED = 1, /* stays on the goal line; moves once the ball
                                  has been touched by the agent */
    SSLRL_KEEPER_SMARTER = 2   /* comes out to the defense-area border on the
                                  ball-goal line; intercepts once touched */
} sslrl_keeper_mode;

/* Why a state is terminal. SSLRL_OUTCOME_NONE: not terminal. */
typedef enum {
    SSLRL_OUTCOME_NONE = 0,
    SSLRL_OUTCOME_GOAL = 1,        /* ball crossed the goal line between posts */
    SSLRL_OUTCOME_WIDE = 2,        /* ball crossed the goal line outside the posts */
    SSLRL_OUTCOME_OUT = 3,         /* ball left the field over another line */
    SSLRL_OUTCOME_KEEPER = 4,      /* ball touched the keeper */
    SSLRL_OUTCOME_SHORT = 5,       /* kicked ball stopped inside the field */
    SSLRL_OUTCOME_ROBOT_OUT = 6,   /* agent's centre left the field of play */
    SSLRL_OUTCOME_DEFENSE = 7,     /* agent's centre entered the defense area */
    SSLRL_OUTCOME_TIMEOUT = 8      /* episode time limit reached */
} sslrl_outcome;
#define SSLRL_OUTCOME_COUNT 9

/* A short lower-case name ("goal", "wide", ...); never NULL. */
const char *sslrl_outcome_name(sslrl_outcome o);

/* Everything that evolves. A plain value: copy it to save, pass it to
 * sslrl_world_set_state() to restore. */
typedef struct sslrl_state {
    double ball[4];       /* x, y, vx, vy */
    double robot[3];      /* x, y, heading */
    double robot_vel[3];  /* vx, vy (field frame), omega: the paper model's
                             last command, the SSL model's actual velocity */
    double keeper[4];     /* x, y, vx, vy (ignored without a keeper) */
    double keeper_home[2];/* the confined keeper's start point */
    double time;          /* simulated seconds since the episode started */
    double touch_time;    /* when the agent first touched the ball, or -1 */
    int keeper_mode;      /* sslrl_keeper_mode */
    int kicked;           /* 1 once a kick has hit the ball */
    int outcome;          /* sslrl_outcome; NONE while the episode goes on */
    double ball_roll[2];  /* SSL model: the velocity the ball's spin would
                             roll it at; equal to ball[2..3] when it rolls,
                             apart when it slides (after a kick or a push).
                             A DMM that cannot see spin sets it to the
                             ball's velocity. Ignored by the paper model. */
} sslrl_state;

/* ---- rules of a state ------------------------------------------------------ */

/* Checks a state that did not come out of a step (a DMM's view of the
 * field, a recorded trace) against the field and the terminal rules that
 * sslrl_world_step() applies, in this order: the ball over the attacked
 * goal line (GOAL between the posts, else WIDE) or over another line
 * (OUT), a kicked ball at rest (SHORT), the agent's centre out of the
 * field of play (ROBOT_OUT) or inside the defense area (DEFENSE), the
 * episode's time limit (TIMEOUT); on a line counts as inside. Writes the
 * first rule the state meets, or SSLRL_OUTCOME_NONE for a live state, to
 * *outcome. Returns SSLRL_OK, or SSLRL_EINVAL (*outcome untouched) for a
 * state that cannot be: NULL, a non-finite number, an unknown keeper mode,
 * time < 0, a touch after `time`, a keeper or its home beyond the boundary
 * walls. */
int sslrl_state_check(const sslrl_world_params *p, const sslrl_state *s, sslrl_outcome *outcome);

/* The same state seen from the other goal: turned by 180 degrees about the
 * centre of the field (positions and velocities negated, the heading turned
 * by pi and wrapped, turning rate, times and flags kept). A DMM that
 * attacks the goal at -x turns its state with this before a decision (and
 * the decision's field-frame velocities back with a minus sign). in and out
 * may be the same. */
void sslrl_state_mirror(const sslrl_state *in, sslrl_state *out);

/* The state as vision sees it: a ball's spin cannot be observed, so the
 * ball is taken as rolling (ball_roll set to the ball's velocity). What
 * sslrl-server decides on; a state with a sliding ball (just pushed or
 * kicked) then decides slightly differently from the true one. */
void sslrl_state_assume_rolling(sslrl_state *s);

/* A velocity command in the robot's frame, held for one decision step. */
typedef struct sslrl_command {
    double theta; /* moving direction relative to the heading (rad) */
    double v;     /* moving speed (m/s) */
    double omega; /* turning rate (rad/s, counter-clockwise) */
    int kick;     /* 1: kick at the start of the step if the ball touches the kicker */
} sslrl_command;

/* ---- the world ----------------------------------------------------------- */

typedef struct sslrl_world sslrl_world;

/* Creates a world with its own ODE world, geoms and threading object.
 * Calls dInitODE2 / dAllocateODEDataForThread for the calling thread as
 * needed (safe to call from any thread). Returns SSLRL_OK and *out, or
 * SSLRL_EINVAL (bad params) / SSLRL_ENOMEM. */
int sslrl_world_create(const sslrl_world_params *p, sslrl_world **out);
/* Frees the world; NULL is ignored. */
void sslrl_world_destroy(sslrl_world *w);
/* The parameters the world was made with (owned by the world). */
const sslrl_world_params *sslrl_world_params_of(const sslrl_world *w);

/* Sets the whole state. Returns SSLRL_EINVAL on a NULL or non-finite state. */
int sslrl_world_set_state(sslrl_world *w, const sslrl_state *s);
/* Copies the whole state out. */
void sslrl_world_get_state(const sslrl_world *w, sslrl_state *s);

/* The speed a kick gives a ball at rest under p: the paper model's
 * min(kick_force * kick_duration / ball_mass, ball_max_speed), the SSL
 * model's kick_speed. It is what a DMM tells its robot's kicker when a
 * decision kicks. */
double sslrl_world_kick_speed(const sslrl_world_params *p);

/* 1 when a kick of a robot at (x, y, heading) would reach the ball: the
 * paper model's ball touching the front, the SSL model's kick zone. */
int sslrl_world_ball_at_kicker(const sslrl_world_params *p, const double robot[3],
                               const double ball[2]);

/* Advances one decision step under the command (or fewer substeps if the
 * state becomes terminal inside the step). A state that is already terminal
 * is left as it is. Never allocates. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_world_step(sslrl_world *w, const sslrl_command *c);

/* Like sslrl_world_step(), but the agent robot is left out of the ball's
 * collisions: the rollout the ball would follow if the agent never touched
 * it. Writes the ball position before each substep into ball_xy
 * (2 * n doubles, n = decision_step / substep, zero-padded after an early
 * end) and returns the number of substeps run in *n_run. Used by the
 * lookahead. */
int sslrl_world_step_ghost(sslrl_world *w, const sslrl_command *c,
                           double *ball_xy, int *n_run);

/* The keeper's velocity after dt seconds of its policy from state s (the
 * confined or smarter keeper of s->keeper_mode, as sslrl_world_step()
 * moves it every substep): towards its target, within keeper_max_speed
 * and keeper_max_accel, from its velocity s->keeper[2..3]. Writes (0, 0)
 * without a keeper. */
void sslrl_world_keeper_velocity(const sslrl_world_params *p, const sslrl_state *s, double dt,
                                 double vel[2]);

/* The velocity to command a simulated keeper robot that has its own
 * acceleration limit (grSim's, in sslrl-grsim): the velocity the keeper's
 * policy wants at s before keeper_max_accel limits its change, i.e.
 * towards its target at the speed from which it can still stop there at
 * keeper_max_accel, within keeper_max_speed, and no further than the
 * target in dt. A robot that follows such commands stops at the target;
 * one commanded sslrl_world_keeper_velocity() instead would be asked only
 * for a small change of its speed every frame. (0, 0) without a keeper,
 * and for p or s NULL or dt not above 0. */
void sslrl_world_keeper_command(const sslrl_world_params *p, const sslrl_state *s, double dt,
                                double vel[2]);

/* Moves the keeper of *s on by dt as sslrl_world_step() moves it in one
 * substep: its velocity towards its target within its limits, then its
 * position, kept on its ground (the goal mouth, the defense area), with
 * the ball where *s has it. s->time is left to the caller (the keeper's
 * reaction to the touch is timed by it). Nothing without a keeper, and
 * for p or s NULL or dt not above 0. sslrl-grsim runs this keeper beside
 * grSim's and makes grSim's robot follow it. */
void sslrl_world_keeper_move(const sslrl_world_params *p, sslrl_state *s, double dt);

/* Number of substeps in one decision step. */
int sslrl_world_substeps(const sslrl_world *w);

/* The agent's pose after t seconds of a command begun at robot[3]: the
 * paper model's closed form, which its ODE rollout and lookahead share. */
void sslrl_world_robot_pose(const double robot[3], const sslrl_command *c,
                            double t, double out[3]);

/* The agent's pose and velocity after n substeps of command c begun in
 * state s, under p's robot model (the paper model's closed form, or the
 * SSL model's acceleration-limited motion): what every rollout and the
 * lookahead use. */
void sslrl_world_robot_motion(const sslrl_world_params *p, const sslrl_state *s,
                              const sslrl_command *c, int n, double pose[3], double vel[3]);

/* Centre distance from the robot at which a ball rests on its front (paper:
 * robot_radius; SSL: kicker_distance), plus the ball's radius. */
double sslrl_world_front_distance(const sslrl_world_params *p);

/* Angle a wrapped into [-pi, pi). */
double sslrl_wrap_angle(double a);

/* Ends the use of ODE by the calling thread (optional, at thread exit). */
void sslrl_world_thread_cleanup(void);

#ifdef __cplusplus
}
#endif
#endif
