/* trace.h - grSim traces (sslrl-grsim-record) cut into 50 ms steps and
 * replayed through a world model: the one-step prediction error that
 * tests/test_trace.c asserts and docs/MODEL.md reports. And kicked balls
 * in grSim (cut from sslrl-grsim --csv) followed open loop, from the kick
 * decision on, through a world model: the kicked ball's path error. */
#ifndef SSLRL_TRACE_H
#define SSLRL_TRACE_H

#include <stddef.h>

#include "sslrl/world.h"

/* One decision step as vision saw it: the state at its start (velocities
 * from a three-frame backward difference), its command, and where robot
 * and ball were 50 ms later. */
typedef struct trace_step {
    int segment;
    sslrl_state start;
    sslrl_command cmd;
    double robot_end[3];
    double robot_vel_end[3]; /* vx vy omega seen at the step's end */
    double ball_end[2];
    int ball_moving; /* the ball moved by more than 2 mm over the step */
} trace_step;

typedef struct trace {
    trace_step *steps;
    int n;
} trace;

/* Reads a trace CSV. Returns 0, or -1 with a message in err. */
int trace_load(const char *path, trace *t, char *err, size_t errlen);
void trace_free(trace *t);

typedef struct trace_errors {
    int n, n_ball_moving;
    double robot_median, robot_p90, robot_max;       /* metres */
    double heading_median, heading_p90;              /* radians */
    double vel_median, vel_p90;                      /* m/s: the robot's velocity (a vector) */
    double omega_median, omega_p90;                  /* rad/s: its turning rate */
    double ball_median, ball_p90, ball_max;          /* metres, every step */
    double moving_ball_median, moving_ball_p90;      /* metres, steps with a moving ball */
} trace_errors;

/* Replays every step through a world of parameters p (its field is
 * ignored: the steps are placed on a field large enough that no terminal
 * rule ends them). If pred is not NULL it receives the n predicted end
 * states. Returns 0 or -1. */
int trace_replay(const trace *t, const sslrl_world_params *p, trace_errors *e, sslrl_state *pred);

/* The server's decisions in an sslrl-grsim --csv file of experiment exp
 * on world p, as steps appended to *t (zeroed before the first call): each
 * decision of a move (not a kick action, before any kick) whose frame
 * three on is in the file, from the state vision saw (the ball taken as
 * rolling; no keeper) under the action's command, to where robot and ball
 * were three frames on. The closed loop's one-step error, for
 * trace_replay(). Returns 0, or -1 with a message in err (no such
 * experiment, cannot open, a damaged row, no decision with its step). */
int trace_from_bridge(const char *path, int exp, const sslrl_world_params *p, trace *t, char *err,
                      size_t errlen);

/* ---- kicked balls --------------------------------------------------------- */

#define KICK_PATH_STEPS 40

/* One kick in grSim: the decision's state as vision saw it (the ball taken
 * as rolling; the experiment's keeper, its home and the episode's clock),
 * the kick action's command, and where the ball and the keeper were after
 * each following 50 ms step, until the ball came within 0.25 m of the
 * keeper or 0.1 m of a field line. */
typedef struct kick_path {
    unsigned long long seed;
    sslrl_state start;
    sslrl_command cmd;
    int n;
    double ball[KICK_PATH_STEPS][2];
    double keeper[KICK_PATH_STEPS][2];
} kick_path;

typedef struct kick_set {
    kick_path *k;
    int n;
} kick_set;

/* Cuts the kicks out of an sslrl-grsim --csv file of experiment exp on
 * world p (a kick decision whose kick fired on the next frame, with at
 * least three steps of path). Appends to *ks (zeroed before the first
 * call). Returns 0, or -1 with a message in err. */
int kicks_from_bridge(const char *path, int exp, const sslrl_world_params *p, kick_set *ks,
                      char *err, size_t errlen);
/* The kicks file (tests/data/grsim_kicks.csv): one kick a line.
 * kicks_load() appends its kicks to *ks (zeroed before the first call).
 * Both return 0 or -1 (kicks_load with a message in err; a damaged line
 * frees *ks). */
int kicks_save(const char *path, const kick_set *ks);
int kicks_load(const char *path, kick_set *ks, char *err, size_t errlen);
void kicks_free(kick_set *ks);

/* The error of one body's path: over every step of every path, and the
 * mean after 5, 10 and 15 steps. */
typedef struct path_errors {
    int steps;
    double mean, median, p90, max; /* metres */
    double at[3];
    int n_at[3];
} path_errors;

typedef struct kick_errors {
    int kicks;
    path_errors ball, keeper; /* keeper: the kicks with one */
} kick_errors;

/* Follows every kick through a world of parameters p (the field the
 * kicks were played on). Returns 0 or -1. */
int kicks_replay(const kick_set *ks, const sslrl_world_params *p, kick_errors *e);

#endif
