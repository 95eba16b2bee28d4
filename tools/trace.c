/* Replaying grSim traces through a world model. */
#include "trace.h"

#include "grsim_wire.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct row {
    int segment, step, decision;
    unsigned frame;
    double r[3], b[2], theta, v, omega;
    int kick;
} row;

static int parse_row(const char *line, row *r)
{
    return sscanf(line, "%d,%d,%d,%u,%*f,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d", &r->segment, &r->step,
                  &r->decision, &r->frame, &r->r[0], &r->r[1], &r->r[2], &r->b[0], &r->b[1],
                  &r->theta, &r->v, &r->omega, &r->kick) == 13;
}

/* Velocity at row i from rows i-2, i-1, i (1/60 s apart): exact for a
 * constant acceleration. */
static void velocity(const row *rows, int i, int heading, double *out)
{
    const double fps = 60.0;
    int n = heading ? 3 : 2;
    for (int k = 0; k < n; k++) {
        double a = k < 2 ? rows[i].b[k] : 0, b = k < 2 ? rows[i - 1].b[k] : 0,
               c = k < 2 ? rows[i - 2].b[k] : 0;
        if (heading) {
            a = rows[i].r[k];
            b = rows[i - 1].r[k];
            c = rows[i - 2].r[k];
            if (k == 2) {
                b = a - sslrl_wrap_angle(a - b);
                c = b - sslrl_wrap_angle(b - c);
            }
        }
        out[k] = grsim_velocity3(a, b, c, fps);
    }
}

int trace_load(const char *path, trace *t, char *err, size_t errlen)
{
    memset(t, 0, sizeof *t);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open", path);
        return -1;
    }
    size_t cap = 1024, n = 0;
    row *rows = malloc(cap * sizeof *rows);
    char line[512];
    int lineno = 0;
    while (rows && fgets(line, sizeof line, f)) {
        lineno++;
        if (line[0] == '#' || strncmp(line, "segment", 7) == 0 || line[0] == '\n')
            continue;
        if (n == cap) {
            row *nr = realloc(rows, 2 * cap * sizeof *rows);
            if (!nr) {
                free(rows);
                rows = NULL;
                break;
            }
            rows = nr;
            cap *= 2;
        }
        if (!parse_row(line, &rows[n])) {
            snprintf(err, errlen, "%s:%d: not a trace row", path, lineno);
            free(rows);
            fclose(f);
            return -1;
        }
        n++;
    }
    fclose(f);
    if (!rows) {
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    t->steps = calloc(n ? n : 1, sizeof *t->steps);
    if (!t->steps) {
        free(rows);
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    for (size_t i = 2; i + 3 < n; i++) {
        const row *r = &rows[i], *e = &rows[i + 3];
        if (!r->decision || rows[i - 2].segment != r->segment || e->segment != r->segment ||
            rows[i - 2].frame + 2 != r->frame || e->frame != r->frame + 3)
            continue;
        trace_step *s = &t->steps[t->n++];
        memset(s, 0, sizeof *s);
        s->segment = r->segment;
        s->start.touch_time = -1;
        memcpy(s->start.robot, r->r, sizeof r->r);
        memcpy(s->start.ball, r->b, sizeof r->b);
        velocity(rows, (int)i, 1, s->start.robot_vel);
        velocity(rows, (int)i, 0, &s->start.ball[2]);
        sslrl_state_assume_rolling(&s->start); /* vision cannot see spin */
        s->cmd.theta = r->theta;
        s->cmd.v = r->v;
        s->cmd.omega = r->omega;
        s->cmd.kick = r->kick;
        memcpy(s->robot_end, e->r, sizeof e->r);
        memcpy(s->ball_end, e->b, sizeof e->b);
        s->ball_moving = hypot(e->b[0] - r->b[0], e->b[1] - r->b[1]) > 0.002;
    }
    free(rows);
    if (t->n == 0) {
        snprintf(err, errlen, "%s: no complete 50 ms step", path);
        trace_free(t);
        return -1;
    }
    return 0;
}

void trace_free(trace *t)
{
    free(t->steps);
    t->steps = NULL;
    t->n = 0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void quantiles(double *v, int n, double *median, double *p90, double *max)
{
    if (n == 0) {
        *median = *p90 = 0;
        if (max)
            *max = 0;
        return;
    }
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    *median = v[n / 2];
    *p90 = v[(int)(0.9 * (n - 1))];
    if (max)
        *max = v[n - 1];
}

int trace_replay(const trace *t, const sslrl_world_params *p, trace_errors *e, sslrl_state *pred)
{
    sslrl_world_params q = *p;
    /* no terminal rule may cut a step short: the largest field and episode
     * the world's bounds allow (sslrl_world_params_validate) */
    q.field.length = 30;
    q.field.width = 30;
    q.episode_limit = 600;
    sslrl_world *w;
    if (sslrl_world_create(&q, &w) != 0)
        return -1;
    double *er = malloc(4 * (size_t)t->n * sizeof *er);
    if (!er) {
        sslrl_world_destroy(w);
        return -1;
    }
    double *eh = er + t->n, *eb = eh + t->n, *em = eb + t->n;
    int nm = 0;
    for (int i = 0; i < t->n; i++) {
        const trace_step *s = &t->steps[i];
        sslrl_state st;
        sslrl_world_set_state(w, &s->start);
        sslrl_world_step(w, &s->cmd);
        sslrl_world_get_state(w, &st);
        if (pred)
            pred[i] = st;
        er[i] = hypot(st.robot[0] - s->robot_end[0], st.robot[1] - s->robot_end[1]);
        eh[i] = fabs(sslrl_wrap_angle(st.robot[2] - s->robot_end[2]));
        eb[i] = hypot(st.ball[0] - s->ball_end[0], st.ball[1] - s->ball_end[1]);
        if (s->ball_moving)
            em[nm++] = eb[i];
    }
    sslrl_world_destroy(w);
    memset(e, 0, sizeof *e);
    e->n = t->n;
    e->n_ball_moving = nm;
    quantiles(er, t->n, &e->robot_median, &e->robot_p90, &e->robot_max);
    quantiles(eh, t->n, &e->heading_median, &e->heading_p90, NULL);
    quantiles(eb, t->n, &e->ball_median, &e->ball_p90, &e->ball_max);
    quantiles(em, nm, &e->moving_ball_median, &e->moving_ball_p90, NULL);
    free(er);
    return 0;
}
