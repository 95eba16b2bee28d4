/* shooter.h - a team's ordinary hand-written shooter, the fair baseline of
 * the grSim results: drive to the spot behind the ball on the line to the
 * open target (around the ball when on the wrong side), face the target,
 * creep in and kick once the ball is in the kick zone and the aim is good.
 * Continuous velocity commands, not the experiments' discrete actions; its
 * gains are tuned in grSim (docs/RESULTS.md). */
#ifndef SSLRL_SHOOTER_H
#define SSLRL_SHOOTER_H

#include "sslrl/experiment.h"

typedef struct shooter_command {
    double vx, vy;  /* field frame, m/s */
    double omega;   /* rad/s */
    int kick;
} shooter_command;

/* The shooter's command for state s of experiment e in world p. */
void shooter_decide(const sslrl_experiment *e, const sslrl_world_params *p, const sslrl_state *s,
                    shooter_command *out);

#endif
