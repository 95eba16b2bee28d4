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

/* The shooter's command as the world's (direction relative to the heading). */
void shooter_command_of(const sslrl_state *s, const shooter_command *sc, sslrl_command *c);

/* One 50 ms step of the shooter in world w (whose state is *s), a kick
 * followed to its outcome as sslrl_experiment_step follows one; *s becomes
 * the new state. Returns SSLRL_OK or the world's error. */
int shooter_step(const sslrl_experiment *e, const sslrl_world_params *p, sslrl_world *w,
                 sslrl_state *s);

#endif
