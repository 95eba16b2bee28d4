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
        return -1;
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

void late_reset(late_robot *l) { memset(l->flight, 0, sizeof l->flight); }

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

/* The step from *s whose acting command is seq[0] (its kick spent) and
 * whose next is seq[1]: r of seq[0], then the rest of seq[1] (a whole
 * step of seq[1] when r = 0). */
static int two_parts(late_robot *l, sslrl_state *s, const sslrl_command seq[2], int follow)
{
    if (!l->part[0])
        return run(l, l->whole, s, &seq[1], follow);
    sslrl_command acting = seq[0];
    acting.kick = 0;
    int rc = run(l, l->part[0], s, &acting, follow);
    if (rc == SSLRL_OK && s->outcome == SSLRL_OUTCOME_NONE)
        rc = run(l, l->part[1], s, &seq[1], follow);
    return rc;
}

void late_lead(late_robot *l, const sslrl_state *s, sslrl_state *out)
{
    *out = *s;
    sslrl_state on = *s;
    int rc = SSLRL_OK;
    if (l->part[0]) { /* the first r under the acting command */
        sslrl_command acting = l->flight[0];
        acting.kick = 0;
        rc = run(l, l->part[0], &on, &acting, 0);
    }
    for (int i = 1; i <= l->q && rc == SSLRL_OK && on.outcome == SSLRL_OUTCOME_NONE; i++)
        rc = run(l, l->whole, &on, &l->flight[i], 0);
    if (rc == SSLRL_OK && on.outcome == SSLRL_OUTCOME_NONE)
        *out = on;
}

int late_step(late_robot *l, sslrl_state *s, const sslrl_command *c)
{
    sslrl_command seq[2] = {l->flight[0], l->q > 0 ? l->flight[1] : *c};
    const int rc = two_parts(l, s, seq, 1);
    memmove(&l->flight[0], &l->flight[1], (size_t)l->q * sizeof l->flight[0]);
    l->flight[l->q] = *c;
    return rc;
}
