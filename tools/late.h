/* tools/late.h - a robot that carries out its commands late.
 *
 * A real robot acts on a command some time after the vision frame it was
 * decided on (vision, the AI, the radio, the motors). late_robot plays
 * the experiments' world with such a latency L = q decision steps + r
 * (r a whole number of substeps): the command sent at the start of step
 * k starts to act at k T + L and acts until the next one does, for a
 * decision step. Its direction is taken against the heading at which it
 * starts to act (as a robot takes a robot-frame command when it arrives)
 * and then kept in the field, as the world's own step keeps it. Each step
 * runs, from the true state, the command acting when it began for its
 * first r, then the next one in flight for the rest; a kick in a command
 * fires when that command starts to act (if the ball is at the kicker
 * then), and a kicked ball is followed to its outcome, as the
 * experiment's own step does. A robot starts at rest, nothing in flight.
 *
 * late_lead() is what a decision-making module that knows its latency
 * can do about it: the state L on, moved on by the commands in flight.
 * sslrl-eval --latency-ms [--lead] plays its episodes so.
 */
#ifndef SSLRL_TOOLS_LATE_H
#define SSLRL_TOOLS_LATE_H

#include <stddef.h>

#include "sslrl/world.h"

#define LATE_MAX_STEPS 10 /* the latency, at most this many decision steps */

typedef struct late_robot {
    int q;                 /* whole decision steps of the latency */
    sslrl_world *part[2];  /* steps of r and of T - r; NULL when r = 0 */
    sslrl_world *whole;    /* whole decision steps */
    /* the commands sent and not yet acting, and the one acting, oldest
     * (acting) first: q + 1 of them */
    sslrl_command flight[LATE_MAX_STEPS + 1];
    double acting_heading; /* the heading at which flight[0] started to act */
} late_robot;

/* Opens a late robot in world p with a latency of latency_s seconds (a
 * whole number of substeps, at most LATE_MAX_STEPS decision steps).
 * Returns 0, or with the reason in why -1 (a bad latency) or -2 (no
 * world). */
int late_open(late_robot *l, const sslrl_world_params *p, double latency_s, char *why, size_t n);
void late_close(late_robot *l);
/* A new episode: the robot at rest, nothing in flight. */
void late_reset(late_robot *l);
/* The state L on from s under the commands in flight, into *out (s itself
 * where the world refuses s or the episode ends within L). */
void late_lead(late_robot *l, const sslrl_state *s, sslrl_state *out);
/* One decision step from *s with command c sent at its start. Returns
 * SSLRL_OK, or the world's error (a state or command it refuses; the
 * episode is then over: *s and the commands in flight are left part of
 * the way through the step). */
int late_step(late_robot *l, sslrl_state *s, const sslrl_command *c);

#endif
