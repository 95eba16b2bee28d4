/* trace.h - grSim traces (sslrl-grsim-record) cut into 50 ms steps and
 * replayed through a world model: the one-step prediction error that
 * tests/test_trace.c asserts and docs/MODEL.md reports. */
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
    double ball_median, ball_p90, ball_max;          /* metres, every step */
    double moving_ball_median, moving_ball_p90;      /* metres, steps with a moving ball */
} trace_errors;

/* Replays every step through a world of parameters p (its field is
 * ignored: the steps are placed on a field large enough that no terminal
 * rule ends them). If pred is not NULL it receives the n predicted end
 * states. Returns 0 or -1. */
int trace_replay(const trace *t, const sslrl_world_params *p, trace_errors *e, sslrl_state *pred);

#endif
