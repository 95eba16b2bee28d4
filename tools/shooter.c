/* The hand-written shooter. */
#include "shooter.h"

#include <math.h>

#include "sslrl/error.h"

#define MAX_SPEED 2.0      /* m/s, the experiments' top speed */
#define GAIN_POS 3.0       /* 1/s: speed per metre to the goal point */
#define GAIN_TURN 6.0      /* 1/s: turning rate per radian of heading error */
#define MAX_TURN 6.0       /* rad/s */
#define CREEP 0.5          /* m/s: the last approach to the ball */
#define AIM_TOLERANCE 0.04 /* rad: kick only this well aimed */
#define BEHIND 0.12        /* m behind the ball's contact point: the set-up spot */
#define DETOUR 0.30        /* m: the detour around the ball from the wrong side */

static double clamp(double v, double lim) { return v > lim ? lim : v < -lim ? -lim : v; }

/* Where the ball will be after t seconds of rolling (constant deceleration
 * plus drag, as the SSL model rolls it; a stop is a stop). */
static void ball_ahead(const sslrl_world_params *p, const sslrl_state *s, double t, double out[2])
{
    double vx = s->ball[2], vy = s->ball[3], v = hypot(vx, vy);
    out[0] = s->ball[0];
    out[1] = s->ball[1];
    if (v <= 0)
        return;
    double dec = p->ball_decel + p->ball_drag * v, stop = v / dec;
    double tt = t < stop ? t : stop, d = v * tt - 0.5 * dec * tt * tt;
    out[0] += vx / v * d;
    out[1] += vy / v * d;
}

void shooter_decide(const sslrl_experiment *e, const sslrl_world_params *p, const sslrl_state *s,
                    shooter_command *out)
{
    const double *r = s->robot;
    double b[2];
    /* A moving ball: aim at where it will be when the robot gets there. */
    double lead = hypot(s->ball[0] - r[0], s->ball[1] - r[1]) / 1.5;
    ball_ahead(p, s, e->moving_ball ? lead : 0, b);
    double t[2];
    sslrl_state at = *s;
    at.ball[0] = b[0];
    at.ball[1] = b[1];
    sslrl_experiment_target(e, p, &at, t);
    double aim = atan2(t[1] - b[1], t[0] - b[0]), ux = cos(aim), uy = sin(aim);
    double front = sslrl_world_front_distance(p);
    double rx = r[0] - b[0], ry = r[1] - b[1];
    double along = rx * ux + ry * uy, side = -uy * rx + ux * ry;
    double turn = sslrl_wrap_angle(aim - r[2]);
    out->omega = clamp(GAIN_TURN * turn, MAX_TURN);
    out->kick = sslrl_world_ball_at_kicker(p, r, s->ball) && fabs(turn) < AIM_TOLERANCE;
    double gx, gy, speed_cap = MAX_SPEED;
    if (along > -front + 0.02 || fabs(side) > 0.25) {
        /* Not behind the ball: the set-up spot, around the ball if needed. */
        gx = b[0] - (front + BEHIND) * ux;
        gy = b[1] - (front + BEHIND) * uy;
        if (along > -front && fabs(side) < DETOUR) {
            double sg = side >= 0 ? 1.0 : -1.0;
            gx = b[0] - DETOUR * ux - sg * DETOUR * uy;
            gy = b[1] - DETOUR * uy + sg * DETOUR * ux;
        }
    } else if (fabs(turn) > 0.15 || fabs(side) > 0.02) {
        /* Behind it: line up before going in. */
        gx = b[0] - (front + BEHIND) * ux;
        gy = b[1] - (front + BEHIND) * uy;
    } else {
        /* Lined up: creep onto the ball. */
        gx = b[0] - (front - 0.01) * ux;
        gy = b[1] - (front - 0.01) * uy;
        speed_cap = CREEP;
    }
    double dx = gx - r[0], dy = gy - r[1], d = hypot(dx, dy);
    double v = fmin(speed_cap, GAIN_POS * d);
    out->vx = d > 1e-6 ? v * dx / d : 0;
    out->vy = d > 1e-6 ? v * dy / d : 0;
}

void shooter_command_of(const sslrl_state *s, const shooter_command *sc, sslrl_command *c)
{
    double v = hypot(sc->vx, sc->vy);
    c->theta = v > 0 ? sslrl_wrap_angle(atan2(sc->vy, sc->vx) - s->robot[2]) : 0;
    c->v = v;
    c->omega = sc->omega;
    c->kick = sc->kick;
}

int shooter_step(const sslrl_experiment *e, const sslrl_world_params *p, sslrl_world *w,
                 sslrl_state *s)
{
    shooter_command sc;
    sslrl_command c;
    shooter_decide(e, p, s, &sc);
    shooter_command_of(s, &sc, &c);
    int was_kicked = s->kicked, rc = sslrl_world_step(w, &c);
    sslrl_world_get_state(w, s);
    if (rc == SSLRL_OK && s->kicked && !was_kicked) {
        const sslrl_command still = {0, 0, 0, 0};
        while (s->outcome == SSLRL_OUTCOME_NONE && rc == SSLRL_OK) {
            rc = sslrl_world_step(w, &still);
            sslrl_world_get_state(w, s);
        }
    }
    return rc;
}
