/* Replaying grSim traces through a world model. */
#include "trace.h"

#include "grsim_wire.h"
#include "sslrl/experiment.h"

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

/* Whether the ball moved over a step: by more than 2 mm. */
static int ball_moved(const double from[2], const double to[2])
{
    return hypot(to[0] - from[0], to[1] - from[1]) > 0.002;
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
        velocity(rows, (int)i + 3, 1, s->robot_vel_end);
        memcpy(s->ball_end, e->b, sizeof e->b);
        s->ball_moving = ball_moved(r->b, e->b);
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
    double *er = malloc(6 * (size_t)t->n * sizeof *er);
    if (!er) {
        sslrl_world_destroy(w);
        return -1;
    }
    double *eh = er + t->n, *eb = eh + t->n, *em = eb + t->n, *ev = em + t->n, *ew = ev + t->n;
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
        ev[i] = hypot(st.robot_vel[0] - s->robot_vel_end[0], st.robot_vel[1] - s->robot_vel_end[1]);
        ew[i] = fabs(st.robot_vel[2] - s->robot_vel_end[2]);
        if (s->ball_moving)
            em[nm++] = eb[i];
    }
    sslrl_world_destroy(w);
    memset(e, 0, sizeof *e);
    e->n = t->n;
    e->n_ball_moving = nm;
    quantiles(er, t->n, &e->robot_median, &e->robot_p90, &e->robot_max);
    quantiles(eh, t->n, &e->heading_median, &e->heading_p90, NULL);
    quantiles(ev, t->n, &e->vel_median, &e->vel_p90, NULL);
    quantiles(ew, t->n, &e->omega_median, &e->omega_p90, NULL);
    quantiles(eb, t->n, &e->ball_median, &e->ball_p90, &e->ball_max);
    quantiles(em, nm, &e->moving_ball_median, &e->moving_ball_p90, NULL);
    free(er);
    return 0;
}

/* ---- sslrl-grsim --csv files: kicked balls, and the server's decisions ---------- */

/* One frame of sslrl-grsim --csv. */
typedef struct bridge_row {
    unsigned long long seed;
    int frame, armed, kicked, action;
    double ball[4], robot[6], keeper[4], touch;
} bridge_row;

static int parse_bridge_row(const char *line, bridge_row *r)
{
    double value;
    return sscanf(line,
                  "%llu,%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d,%lf",
                  &r->seed, &r->frame, &r->ball[0], &r->ball[1], &r->robot[0], &r->robot[1],
                  &r->robot[2], &r->keeper[0], &r->keeper[1], &r->armed, &r->ball[2], &r->ball[3],
                  &r->robot[3], &r->robot[4], &r->robot[5], &r->keeper[2], &r->keeper[3], &r->touch,
                  &r->kicked, &r->action, &value) == 21;
}

/* What vision saw at row r into *s: the ball (taken as rolling: vision
 * cannot see spin), the agent's pose and velocity. */
static void bridge_row_state(const bridge_row *r, sslrl_state *s)
{
    memcpy(s->ball, r->ball, sizeof r->ball);
    sslrl_state_assume_rolling(s);
    memcpy(s->robot, r->robot, 3 * sizeof r->robot[0]);
    memcpy(s->robot_vel, r->robot + 3, 3 * sizeof r->robot[0]);
}

/* Adds a copy of *k to *ks. Returns 0 or -1 (out of memory). */
static int kicks_append(kick_set *ks, const kick_path *k)
{
    if ((ks->n & (ks->n - 1)) == 0) { /* capacity: powers of two */
        kick_path *m = realloc(ks->k, (size_t)(ks->n ? 2 * ks->n : 1) * sizeof *m);
        if (!m)
            return -1;
        ks->k = m;
    }
    ks->k[ks->n++] = *k;
    return 0;
}

/* The path of a kick decided at rows[i], or 0 if it is not one. */
static int cut_kick(const bridge_row *rows, int n, int i, const sslrl_experiment *e,
                    const sslrl_world_params *p, kick_path *k)
{
    const bridge_row *r = &rows[i];
    if (!sslrl_experiment_is_kick(e, r->action) || r->kicked || i + 1 >= n ||
        rows[i + 1].seed != r->seed || rows[i + 1].frame != r->frame + 1)
        return 0;
    memset(k, 0, sizeof *k);
    k->seed = r->seed;
    sslrl_state *s = &k->start;
    if (sslrl_experiment_start(e, p, r->seed, s) != 0) /* the keeper's mode and home */
        return 0;
    bridge_row_state(r, s);
    if (s->keeper_mode != SSLRL_KEEPER_NONE)
        memcpy(s->keeper, r->keeper, sizeof r->keeper);
    s->time = (r->frame - 1) / GRSIM_FPS; /* a row's frame counts the frame it saw */
    s->touch_time = r->touch >= 0 ? r->touch : s->time;
    if (!sslrl_world_ball_at_kicker(p, s->robot, s->ball) ||
        !grsim_kick_fired(r->ball, rows[i + 1].ball, sslrl_world_kick_speed(p)) ||
        sslrl_experiment_action(e, r->action, &k->cmd) != 0)
        return 0;
    k->cmd.kick = 1;
    const double xl = p->field.length / 2 - 0.1, yl = p->field.width / 2 - 0.1;
    for (int j = i + 1; j < n && rows[j].seed == r->seed && k->n < KICK_PATH_STEPS; j++) {
        const bridge_row *b = &rows[j];
        if ((b->frame - r->frame) % GRSIM_FRAMES_PER_DECISION != 0)
            continue;
        if (b->frame != r->frame + GRSIM_FRAMES_PER_DECISION * (k->n + 1) || fabs(b->ball[0]) > xl || fabs(b->ball[1]) > yl ||
            (s->keeper_mode != SSLRL_KEEPER_NONE &&
             hypot(b->ball[0] - b->keeper[0], b->ball[1] - b->keeper[1]) < 0.25))
            break;
        memcpy(k->ball[k->n], b->ball, sizeof k->ball[0]);
        memcpy(k->keeper[k->n], b->keeper, sizeof k->keeper[0]);
        k->n++;
    }
    return k->n >= 3;
}

/* The rows of an sslrl-grsim --csv file into *rows (n of them; free()
 * it), and experiment exp on world p into *e. Returns 0, or -1 with a
 * message in err. */
static int read_bridge(const char *path, int exp, const sslrl_world_params *p, sslrl_experiment *e,
                       bridge_row **rows, int *n, char *err, size_t errlen)
{
    *rows = NULL;
    *n = 0;
    if (sslrl_experiment_for_world(exp, p, e) != 0) {
        snprintf(err, errlen, "experiment %d: no such experiment", exp);
        return -1;
    }
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open", path);
        return -1;
    }
    int cap = 0, lineno = 0, rc = 0;
    char line[512];
    while (fgets(line, sizeof line, f)) {
        lineno++;
        if (strncmp(line, "seed,", 5) == 0)
            continue;
        if (*n == cap) {
            bridge_row *m = realloc(*rows, (size_t)(cap ? 2 * cap : 4096) * sizeof *m);
            if (!m) {
                snprintf(err, errlen, "%s: out of memory", path);
                rc = -1;
                break;
            }
            *rows = m;
            cap = cap ? 2 * cap : 4096;
        }
        if (!parse_bridge_row(line, &(*rows)[*n])) {
            snprintf(err, errlen, "%s:%d: not an sslrl-grsim --csv row", path, lineno);
            rc = -1;
            break;
        }
        (*n)++;
    }
    fclose(f);
    if (rc != 0) {
        free(*rows);
        *rows = NULL;
        *n = 0;
    }
    return rc;
}

int kicks_from_bridge(const char *path, int exp, const sslrl_world_params *p, kick_set *ks,
                      char *err, size_t errlen)
{
    sslrl_experiment e;
    bridge_row *rows;
    int n;
    if (read_bridge(path, exp, p, &e, &rows, &n, err, errlen) != 0)
        return -1;
    int rc = 0;
    kick_path k;
    for (int i = 0; rc == 0 && i < n; i++)
        if (cut_kick(rows, n, i, &e, p, &k) && kicks_append(ks, &k) != 0) {
            snprintf(err, errlen, "%s: out of memory", path);
            rc = -1;
        }
    free(rows);
    return rc;
}

int trace_from_bridge(const char *path, int exp, const sslrl_world_params *p, trace *t, char *err,
                      size_t errlen)
{
    sslrl_experiment e;
    bridge_row *rows;
    int n;
    if (read_bridge(path, exp, p, &e, &rows, &n, err, errlen) != 0)
        return -1;
    trace_step *m = realloc(t->steps, (size_t)(t->n + n + 1) * sizeof *m);
    if (!m) {
        free(rows);
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    t->steps = m;
    const int had = t->n;
    for (int i = 0; i + GRSIM_FRAMES_PER_DECISION < n; i++) {
        const bridge_row *r = &rows[i], *x = &rows[i + GRSIM_FRAMES_PER_DECISION];
        sslrl_command cmd;
        if (r->action < 0 || r->kicked || sslrl_experiment_is_kick(&e, r->action) ||
            x->seed != r->seed || x->frame != r->frame + GRSIM_FRAMES_PER_DECISION ||
            sslrl_experiment_action(&e, r->action, &cmd) != 0)
            continue;
        trace_step *s = &t->steps[t->n++];
        memset(s, 0, sizeof *s);
        s->segment = (int)(r->seed % 1000000);
        s->start.touch_time = -1;
        bridge_row_state(r, &s->start);
        s->cmd = cmd;
        s->cmd.kick = 0;
        memcpy(s->robot_end, x->robot, sizeof s->robot_end);
        memcpy(s->robot_vel_end, x->robot + 3, sizeof s->robot_vel_end);
        memcpy(s->ball_end, x->ball, sizeof s->ball_end);
        s->ball_moving = ball_moved(r->ball, x->ball);
    }
    free(rows);
    if (t->n == had) {
        snprintf(err, errlen, "%s: no decision with its step", path);
        return -1;
    }
    return 0;
}

#define KICK_HEAD 24 /* numbers before a kick's path */

int kicks_save(const char *path, const kick_set *ks)
{
    FILE *f = fopen(path, "w");
    if (!f)
        return -1;
    fprintf(f, "# kicked balls in grSim (sslrl-trace --cut-kicks): seed, the kick decision's ball "
               "x y vx vy, robot x y heading vx vy omega, command theta v omega, keeper mode x y vx "
               "vy, keeper home x y, time, touch time, n, then the ball's and the keeper's x y after "
               "each of n 50 ms steps\n");
    for (int i = 0; i < ks->n; i++) {
        const kick_path *k = &ks->k[i];
        const sslrl_state *s = &k->start;
        fprintf(f, "%llu,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d,%.4f,%.4f,"
                   "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d",
                k->seed, s->ball[0], s->ball[1], s->ball[2], s->ball[3], s->robot[0], s->robot[1],
                s->robot[2], s->robot_vel[0], s->robot_vel[1], s->robot_vel[2], k->cmd.theta, k->cmd.v,
                k->cmd.omega, s->keeper_mode, s->keeper[0], s->keeper[1], s->keeper[2], s->keeper[3],
                s->keeper_home[0], s->keeper_home[1], s->time, s->touch_time, k->n);
        for (int j = 0; j < k->n; j++)
            fprintf(f, ",%.4f,%.4f,%.4f,%.4f", k->ball[j][0], k->ball[j][1], k->keeper[j][0],
                    k->keeper[j][1]);
        fprintf(f, "\n");
    }
    return fclose(f) == 0 ? 0 : -1;
}

/* Reads the next comma-separated number of *s. */
static int next_number(const char **s, double *v)
{
    char *end;
    *v = strtod(*s, &end);
    if (end == *s || !isfinite(*v) || (*end != ',' && *end != '\n' && *end != '\0'))
        return 0;
    *s = *end == ',' ? end + 1 : end;
    return 1;
}

static int parse_kick(const char *line, kick_path *k)
{
    memset(k, 0, sizeof *k);
    double v[KICK_HEAD];
    const char *s = line;
    for (int i = 0; i < KICK_HEAD; i++)
        if (!next_number(&s, &v[i]))
            return 0;
    const double n = v[KICK_HEAD - 1];
    if (v[0] < 0 || n < 1 || n > KICK_PATH_STEPS || n != floor(n) ||
        (v[14] != SSLRL_KEEPER_NONE && v[14] != SSLRL_KEEPER_CONFINED && v[14] != SSLRL_KEEPER_SMARTER))
        return 0;
    k->seed = (unsigned long long)v[0];
    sslrl_state *st = &k->start;
    memcpy(st->ball, v + 1, 4 * sizeof v[0]);
    sslrl_state_assume_rolling(st);
    memcpy(st->robot, v + 5, 3 * sizeof v[0]);
    memcpy(st->robot_vel, v + 8, 3 * sizeof v[0]);
    k->cmd = (sslrl_command){v[11], v[12], v[13], 1};
    st->keeper_mode = (int)v[14];
    memcpy(st->keeper, v + 15, 4 * sizeof v[0]);
    memcpy(st->keeper_home, v + 19, 2 * sizeof v[0]);
    st->time = v[21];
    st->touch_time = v[22];
    k->n = (int)n;
    for (int j = 0; j < k->n; j++)
        if (!next_number(&s, &k->ball[j][0]) || !next_number(&s, &k->ball[j][1]) ||
            !next_number(&s, &k->keeper[j][0]) || !next_number(&s, &k->keeper[j][1]))
            return 0;
    return *s == '\0' || *s == '\n';
}

int kicks_load(const char *path, kick_set *ks, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open", path);
        return -1;
    }
    char line[4096];
    int lineno = 0, had = ks->n;
    kick_path k;
    while (fgets(line, sizeof line, f)) {
        lineno++;
        if (line[0] == '#' || line[0] == '\n')
            continue;
        if (!parse_kick(line, &k) || kicks_append(ks, &k) != 0) {
            snprintf(err, errlen, "%s:%d: not a kick", path, lineno);
            kicks_free(ks);
            fclose(f);
            return -1;
        }
    }
    fclose(f);
    if (ks->n == had) {
        snprintf(err, errlen, "%s: no kick", path);
        return -1;
    }
    return 0;
}

void kicks_free(kick_set *ks)
{
    free(ks->k);
    ks->k = NULL;
    ks->n = 0;
}

/* Adds the error d after `step` steps to e (err: its list of errors). */
static void path_add(path_errors *e, double *err, int step, double d)
{
    static const int at[3] = {5, 10, 15};
    err[e->steps++] = d;
    e->mean += d;
    for (int a = 0; a < 3; a++)
        if (step == at[a]) {
            e->at[a] += d;
            e->n_at[a]++;
        }
}

static void path_finish(path_errors *e, double *err)
{
    e->mean = e->steps ? e->mean / e->steps : 0;
    for (int a = 0; a < 3; a++)
        e->at[a] = e->n_at[a] ? e->at[a] / e->n_at[a] : 0;
    quantiles(err, e->steps, &e->median, &e->p90, &e->max);
}

int kicks_replay(const kick_set *ks, const sslrl_world_params *p, kick_errors *e)
{
    sslrl_world *w;
    if (sslrl_world_create(p, &w) != 0)
        return -1;
    const size_t most = (size_t)(ks->n ? ks->n : 1) * KICK_PATH_STEPS;
    double *eb = malloc(2 * most * sizeof *eb);
    if (!eb) {
        sslrl_world_destroy(w);
        return -1;
    }
    double *ek = eb + most;
    memset(e, 0, sizeof *e);
    e->kicks = ks->n;
    const sslrl_command still = {0, 0, 0, 0};
    for (int i = 0; i < ks->n; i++) {
        const kick_path *k = &ks->k[i];
        const int keeper = k->start.keeper_mode != SSLRL_KEEPER_NONE;
        sslrl_state s;
        if (sslrl_world_set_state(w, &k->start) != 0)
            continue;
        for (int j = 0; j < k->n; j++) {
            sslrl_world_step(w, j == 0 ? &k->cmd : &still);
            sslrl_world_get_state(w, &s);
            path_add(&e->ball, eb, j + 1, hypot(s.ball[0] - k->ball[j][0], s.ball[1] - k->ball[j][1]));
            if (keeper)
                path_add(&e->keeper, ek, j + 1,
                         hypot(s.keeper[0] - k->keeper[j][0], s.keeper[1] - k->keeper[j][1]));
            if (s.outcome != SSLRL_OUTCOME_NONE)
                break;
        }
    }
    sslrl_world_destroy(w);
    path_finish(&e->ball, eb);
    path_finish(&e->keeper, ek);
    free(eb);
    return 0;
}
