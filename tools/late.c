/* A robot that carries out its commands late (late.h). */
#include "late.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "sslrl/error.h"

int late_open(late_robot *l, const sslrl_world_params *p, double latency_s, char *why, size_t n)
{
    memset(l, 0, sizeof *l);
    const double subs = latency_s / p->substep;
    const long whole = lround(subs), per_step = lround(p->decision_step / p->substep);
    if (!(latency_s >= 0) || fabs(subs - (double)whole) > 1e-6 || whole > LATE_MAX_STEPS * per_step) {
        snprintf(why, n, "%g ms is not a whole number of %g ms substeps up to %d decision steps",
                 latency_s * 1e3, p->substep * 1e3, LATE_MAX_STEPS);
        return -1;
    }
    l->q = (int)(whole / per_step);
    const long r = whole % per_step;
    int rc = sslrl_world_create(p, &l->whole);
    for (int i = 0; i < 2 && r > 0 && rc == SSLRL_OK; i++) {
        sslrl_world_params lp = *p;
        lp.decision_step = (double)(i ? per_step - r : r) * p->substep;
        rc = sslrl_world_create(&lp, &l->part[i]);
    }
    if (rc != SSLRL_OK) {
        snprintf(why, n, "cannot create its worlds: %s", sslrl_strerror(rc));
        late_close(l);
        return -2;
    }
    return 0;
}

void late_close(late_robot *l)
{
    sslrl_world_destroy(l->whole);
    sslrl_world_destroy(l->part[0]);
    sslrl_world_destroy(l->part[1]);
    memset(l, 0, sizeof *l);
}

void late_reset(late_robot *l)
{
    memset(l->flight, 0, sizeof l->flight);
    l->acting_heading = 0;
}

/* One step of world w from *s under c; a kick it fires followed (with
 * whole steps, the robot still) to the outcome. */
static int run(late_robot *l, sslrl_world *w, sslrl_state *s, const sslrl_command *c, int follow)
{
    const int was_kicked = s->kicked;
    int rc = sslrl_world_set_state(w, s);
    if (rc == SSLRL_OK)
        rc = sslrl_world_step(w, c);
    if (rc != SSLRL_OK)
        return rc;
    sslrl_world_get_state(w, s);
    if (!follow || !s->kicked || was_kicked)
        return SSLRL_OK;
    const sslrl_command still = {0, 0, 0, 0};
    if ((rc = sslrl_world_set_state(l->whole, s)) != SSLRL_OK)
        return rc;
    while (s->outcome == SSLRL_OUTCOME_NONE && (rc = sslrl_world_step(l->whole, &still)) == SSLRL_OK)
        sslrl_world_get_state(l->whole, s);
    return rc;
}

/* The first r from *s under the acting command: its direction kept in
 * the field from the heading at which it started to act, its kick spent
 * (it fired when the command started). */
static int run_acting(late_robot *l, sslrl_state *s, int follow)
{
    sslrl_command c = l->flight[0];
    c.theta = sslrl_wrap_angle(c.theta + l->acting_heading - s->robot[2]);
    c.kick = 0;
    return run(l, l->part[0], s, &c, follow);
}

/* The step from *s: r of the acting command, then the rest of `next`,
 * which starts to act there (a whole step of it when r = 0). */
static int two_parts(late_robot *l, sslrl_state *s, const sslrl_command *next)
{
    int rc = SSLRL_OK;
    if (l->part[0]) {
        rc = run_acting(l, s, 1);
        if (rc != SSLRL_OK || s->outcome != SSLRL_OUTCOME_NONE)
            return rc;
    }
    l->acting_heading = s->robot[2];
    return run(l, l->part[0] ? l->part[1] : l->whole, s, next, 1);
}

void late_lead(late_robot *l, const sslrl_state *s, sslrl_state *out)
{
    *out = *s;
    sslrl_state on = *s;
    int rc = SSLRL_OK;
    if (l->part[0])
        rc = run_acting(l, &on, 0);
    for (int i = 1; i <= l->q && rc == SSLRL_OK && on.outcome == SSLRL_OUTCOME_NONE; i++)
        rc = run(l, l->whole, &on, &l->flight[i], 0);
    if (rc == SSLRL_OK && on.outcome == SSLRL_OUTCOME_NONE)
        *out = on;
}

int late_step(late_robot *l, sslrl_state *s, const sslrl_command *c)
{
    const sslrl_command next = l->q > 0 ? l->flight[1] : *c;
    const int rc = two_parts(l, s, &next);
    memmove(&l->flight[0], &l->flight[1], (size_t)l->q * sizeof l->flight[0]);
    l->flight[l->q] = *c;
    return rc;
}
