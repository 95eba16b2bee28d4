/* The paper's six shooting experiments: actions, starts, targets, features. */
#include "sslrl/experiment.h"

#include <math.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/rng.h"
#include "world_internal.h"

#define START_TRIES 10000 /* draws of the ball, then of the robot, before giving up */

int sslrl_experiment_get(int id, sslrl_experiment *e)
{
    if (!e || id < SSLRL_EXPERIMENT_MIN || id > SSLRL_EXPERIMENT_MAX)
        return SSLRL_EINVAL;
    static const int keeper[7] = {0, SSLRL_KEEPER_NONE, SSLRL_KEEPER_NONE, SSLRL_KEEPER_CONFINED,
                                  SSLRL_KEEPER_SMARTER, SSLRL_KEEPER_CONFINED, SSLRL_KEEPER_SMARTER};
    memset(e, 0, sizeof *e);
    e->id = id;
    e->moving_ball = id == 2 || id == 5 || id == 6;
    e->keeper_mode = keeper[id];
    e->n_dirs = id <= 2 ? 36 : 72;
    e->n_speeds = id == 1 ? 2 : 3;
    e->speeds[0] = 0.5;
    e->speeds[1] = 1.0;
    e->speeds[2] = 2.0;
    /* {0, +-2pi, +-pi, +-pi/2, +-pi/4} for 1-2, {0, +-pi, ..., +-pi/8} for 3-6 */
    double top = id <= 2 ? 2 * M_PI : M_PI;
    const double frac[SSLRL_N_OMEGAS] = {-1, -0.5, -0.25, -0.125, 0, 0.125, 0.25, 0.5, 1};
    for (int i = 0; i < SSLRL_N_OMEGAS; i++)
        e->omegas[i] = frac[i] * top;
    e->n_actions = e->n_dirs * e->n_speeds * SSLRL_N_OMEGAS + SSLRL_N_OMEGAS;
    e->hold = 1;
    e->n_vars = e->moving_ball ? 7 : 3;
    e->n_features = e->n_vars + 2;
    return SSLRL_OK;
}

int sslrl_experiment_for_world(int id, const sslrl_world_params *p, sslrl_experiment *e)
{
    int rc = sslrl_experiment_get(id, e);
    if (rc != SSLRL_OK || !p || p->robot_model != SSLRL_ROBOT_SSL)
        return p ? rc : SSLRL_EINVAL;
    e->velocity_inputs = 1;
    e->hold = SSLRL_SSL_HOLD;
    e->n_features = e->moving_ball ? 10 : 8;
    return SSLRL_OK;
}

int sslrl_experiment_set_lead(sslrl_experiment *e, double speed)
{
    if (!e || !(speed == 0 || (e->moving_ball && speed >= SSLRL_LEAD_SPEED_MIN && speed <= SSLRL_LEAD_SPEED_MAX)))
        return SSLRL_EINVAL;
    e->lead_speed = speed;
    return SSLRL_OK;
}

int sslrl_experiment_is_kick(const sslrl_experiment *e, int a)
{
    return e && a >= e->n_actions - SSLRL_N_OMEGAS && a < e->n_actions;
}

int sslrl_experiment_action(const sslrl_experiment *e, int a, sslrl_command *out)
{
    if (!e || !out || a < 0 || a >= e->n_actions)
        return SSLRL_EINVAL;
    memset(out, 0, sizeof *out);
    int moving = e->n_actions - SSLRL_N_OMEGAS;
    out->omega = e->omegas[a % SSLRL_N_OMEGAS];
    if (a >= moving) {
        out->kick = 1;
        return SSLRL_OK;
    }
    int t = a / SSLRL_N_OMEGAS;
    out->v = e->speeds[t % e->n_speeds];
    out->theta = 2 * M_PI * (t / e->n_speeds) / e->n_dirs;
    return SSLRL_OK;
}

double sslrl_experiment_cost(sslrl_outcome o)
{
    if (o == SSLRL_OUTCOME_GOAL)
        return 0.0;
    return o == SSLRL_OUTCOME_NONE ? 0.01 : 1.0;
}

int sslrl_outcome_is_failure(sslrl_outcome o)
{
    return o != SSLRL_OUTCOME_NONE && o != SSLRL_OUTCOME_GOAL;
}

int sslrl_experiment_start(const sslrl_experiment *e, const sslrl_world_params *p, uint64_t seed,
                           sslrl_state *out)
{
    if (!e || !p || !out || sslrl_world_params_check(p) != SSLRL_OK)
        return SSLRL_EINVAL;
    sslrl_state st, *s = &st; /* *out is written only on success */
    const sslrl_field *f = &p->field;
    const double margin = 0.1, hx = f->length / 2, hy = f->width / 2;
    sslrl_rng rng;
    sslrl_rng_seed(&rng, seed);
    memset(s, 0, sizeof *s);
    s->touch_time = -1;
    s->keeper_mode = e->keeper_mode;
    /* Rejection sampling, bounded: a world that passes the parameter check
     * leaves room, so this gives up only on a field that does not. */
    int tries = 0;
    do {
        if (++tries > START_TRIES)
            return SSLRL_ENOSTART;
        s->ball[0] = sslrl_rng_range(&rng, 0, hx - margin);
        s->ball[1] = sslrl_rng_range(&rng, -hy + margin, hy - margin);
    } while (sslrl_field_in_defense(f, s->ball[0], s->ball[1]));
    for (tries = 0;; tries++) {
        if (tries >= START_TRIES)
            return SSLRL_ENOSTART;
        double d = sslrl_rng_range(&rng, 0.3, 2.0);
        double a = sslrl_rng_range(&rng, -M_PI, M_PI);
        double x = s->ball[0] + d * cos(a), y = s->ball[1] + d * sin(a);
        if (fabs(x) <= hx && fabs(y) <= hy && !sslrl_field_in_defense(f, x, y)) {
            s->robot[0] = x;
            s->robot[1] = y;
            break;
        }
    }
    s->robot[2] = sslrl_rng_range(&rng, -M_PI, M_PI);
    if (e->moving_ball) {
        double sp = sslrl_rng_range(&rng, 0.5, 1.5);
        double a = sslrl_rng_range(&rng, 0, 2 * M_PI);
        s->ball[2] = sp * cos(a);
        s->ball[3] = sp * sin(a);
        sslrl_state_assume_rolling(s); /* it starts rolling */
    }
    if (e->keeper_mode == SSLRL_KEEPER_CONFINED) {
        s->keeper[0] = hx;
        s->keeper[1] = sslrl_rng_range(&rng, -f->goal_width / 2, f->goal_width / 2);
    } else if (e->keeper_mode == SSLRL_KEEPER_SMARTER) {
        s->keeper[0] = hx;
        s->keeper[1] = 0;
    }
    s->keeper_home[0] = s->keeper[0];
    s->keeper_home[1] = s->keeper[1];
    *out = st;
    return SSLRL_OK;
}

void sslrl_experiment_target(const sslrl_experiment *e, const sslrl_world_params *p,
                             const sslrl_state *s, double target[2])
{
    const sslrl_field *f = &p->field;
    double gx = f->length / 2, gw = f->goal_width / 2;
    const double *b = s->ball;
    target[0] = gx;
    target[1] = 0;
    if (e->keeper_mode == SSLRL_KEEPER_NONE || b[0] >= gx)
        return;
    /* Angles of the posts and of the keeper's shadow, as seen from the ball. */
    double a_lo = atan2(-gw - b[1], gx - b[0]);
    double a_hi = atan2(gw - b[1], gx - b[0]);
    double kx = s->keeper[0] - b[0], ky = s->keeper[1] - b[1];
    double kd = sqrt(kx * kx + ky * ky);
    double r = p->robot_radius + p->ball_radius;
    double half = kd > r ? asin(r / kd) : M_PI / 2;
    double ka = atan2(ky, kx);
    double s_lo = ka - half, s_hi = ka + half;
    double best_lo = a_lo, best_hi = a_hi;
    if (s_hi > a_lo && s_lo < a_hi) { /* the shadow falls on the mouth */
        double left = s_lo - a_lo, right = a_hi - s_hi;
        if (left <= 0 && right <= 0)
            return; /* fully covered: aim at the centre */
        if (left >= right) {
            best_hi = s_lo;
        } else {
            best_lo = s_hi;
        }
    }
    double mid = 0.5 * (best_lo + best_hi);
    target[1] = b[1] + (gx - b[0]) * tan(mid);
}

static int aim_is_for(const sslrl__aim *aim, const sslrl_state *s)
{
    return aim->set && memcmp(aim->ball, s->ball, sizeof aim->ball) == 0 &&
           memcmp(aim->keeper, s->keeper, sizeof aim->keeper) == 0;
}

/* The aim of s: its target and the ball-target direction, which depend on
 * the ball's and the keeper's places only. A cached aim is reused while
 * those are the same bits; a new one replaces the older of the two. */
static const sslrl__aim *aim_of(const sslrl_experiment *e, const sslrl_world_params *p,
                                const sslrl_state *s, sslrl__aims *cache)
{
    for (int i = 0; i < 2; i++)
        if (aim_is_for(&cache->slot[i], s))
            return &cache->slot[i];
    sslrl__aim *aim = &cache->slot[cache->next];
    cache->next ^= 1;
    memcpy(aim->ball, s->ball, sizeof aim->ball);
    memcpy(aim->keeper, s->keeper, sizeof aim->keeper);
    sslrl_experiment_target(e, p, s, aim->t);
    aim->bt = atan2(aim->t[1] - s->ball[1], aim->t[0] - s->ball[0]);
    aim->c = cos(aim->bt);
    aim->sn = sin(aim->bt);
    aim->set = 1;
    return aim;
}

/* The memo entry for key k (n doubles, compared bit for bit), or NULL
 * after making *m that entry (its values for the caller to fill). */
static const double *memo_get(sslrl__memo *m, const double *k, size_t n)
{
    if (m->set && memcmp(m->key, k, n * sizeof *k) == 0)
        return m->val;
    memcpy(m->key, k, n * sizeof *k);
    m->set = 1;
    return NULL;
}

/* The robot's place against the ball: D, beta and cos, sin beta. */
static const double *place_of(const sslrl_state *s, const sslrl__aim *aim, sslrl__memo *m)
{
    const double *b = s->ball, *r = s->robot;
    double dx = b[0] - r[0], dy = b[1] - r[1];
    const double key[3] = {dx, dy, aim->bt};
    const double *v = memo_get(m, key, 3);
    if (v)
        return v;
    double *out = m->val;
    out[0] = sqrt(dx * dx + dy * dy);
    out[1] = sslrl_wrap_angle(atan2(dy, dx) - aim->bt);
    out[2] = cos(out[1]);
    out[3] = sin(out[1]);
    return out;
}

/* The robot's heading against the aim: alpha and cos, sin alpha. */
static const double *heading_of(const sslrl_state *s, const sslrl__aim *aim, sslrl__memo *m)
{
    const double key[2] = {s->robot[2], aim->bt};
    const double *v = memo_get(m, key, 2);
    if (v)
        return v;
    double *out = m->val;
    out[0] = sslrl_wrap_angle(s->robot[2] - aim->bt);
    out[1] = cos(out[0]);
    out[2] = sin(out[0]);
    return out;
}

/* The heading memo entry for (heading, bt): open addressing from the
 * heading's hash; a full table starts again empty. The lookahead's next
 * states take the nine turning rates' headings over and over. */
static sslrl__memo *heading_slot(sslrl__features_cache *cache, double heading, double bt)
{
    enum { N = 1 << SSLRL__HEADING_MEMO_BITS };
    const double key[2] = {heading, bt};
    uint64_t bits;
    memcpy(&bits, &heading, sizeof bits);
    const unsigned h = (unsigned)((bits * 0x9E3779B97F4A7C15ull) >> (64 - SSLRL__HEADING_MEMO_BITS));
    unsigned i = h;
    while (cache->heading[i].set && memcmp(cache->heading[i].key, key, sizeof key) != 0)
        i = (i + 1) % N;
    if (!cache->heading[i].set && ++cache->n_heading > N / 2) { /* keep probes short */
        for (int j = 0; j < N; j++)
            cache->heading[j].set = 0;
        cache->n_heading = 1;
        i = h;
    }
    return &cache->heading[i];
}

/* D, alpha, beta, and the velocities of a moving ball's experiment. */
static void state_vars(const sslrl_experiment *e, const sslrl_state *s, const sslrl__aim *aim,
                       const double *place, const double *heading, double *x)
{
    x[0] = place[0];
    x[1] = heading[0];
    x[2] = place[1];
    if (!e->moving_ball)
        return;
    const double *b = s->ball, c = aim->c, sn = aim->sn;
    x[3] = b[2] * c + b[3] * sn;
    x[4] = -b[2] * sn + b[3] * c;
    x[5] = s->robot_vel[0] * c + s->robot_vel[1] * sn;
    x[6] = -s->robot_vel[0] * sn + s->robot_vel[1] * c;
}

void sslrl_experiment_state_vars(const sslrl_experiment *e, const sslrl_world_params *p,
                                 const sslrl_state *s, double *x)
{
    sslrl__aims aims = {0};
    sslrl__memo place = {0}, heading = {0};
    const sslrl__aim *aim = aim_of(e, p, s, &aims);
    state_vars(e, s, aim, place_of(s, aim, &place), heading_of(s, aim, &heading), x);
}

/* How far a ball rolling at speed sp has gone after time t. */
static double rolled(const sslrl_world_params *p, double sp, double t)
{
    if (p->ball_decel <= 0)
        return sp * t;
    const double stop = sp / p->ball_decel;
    if (t > stop)
        t = stop;
    return sp * t - 0.5 * p->ball_decel * t * t;
}

/* *led = *s with the ball where the robot, at e->lead_speed, meets it
 * (sslrl_experiment_features); returns led, or s itself when the ball is
 * still. memo (may be NULL) keeps the last robot place's distance. */
static const sslrl_state *lead_ball(const sslrl_experiment *e, const sslrl_world_params *p,
                                    const sslrl_state *s, sslrl__lead_memo *memo, sslrl_state *led)
{
    const double vx = s->ball[2], vy = s->ball[3], sp = sqrt(vx * vx + vy * vy);
    if (!(sp > 0))
        return s;
    const double ux = vx / sp, uy = vy / sp;
    const double key[6] = {s->robot[0], s->robot[1], s->ball[0], s->ball[1], vx, vy};
    double d = 0;
    if (memo && memo->set && memcmp(memo->key, key, sizeof key) == 0) {
        d = memo->d;
    } else {
        const double front = sslrl_world_front_distance(p);
        for (int i = 0; i < 5; i++) {
            const double dx = s->ball[0] + ux * d - s->robot[0], dy = s->ball[1] + uy * d - s->robot[1];
            const double gap = sqrt(dx * dx + dy * dy) - front;
            d = rolled(p, sp, (gap > 0 ? gap : 0) / e->lead_speed);
        }
        if (memo) {
            memcpy(memo->key, key, sizeof key);
            memo->d = d;
            memo->set = 1;
        }
    }
    *led = *s;
    led->ball[0] += ux * d;
    led->ball[1] += uy * d;
    return led;
}

/* The features from the aim, the place and the heading memo entries. */
static void features(const sslrl_experiment *e, const sslrl_world_params *p, const sslrl_state *s,
                     sslrl__aims *aims, sslrl__memo *place_memo, sslrl__features_cache *cache,
                     double *x)
{
    sslrl_state led;
    if (e->moving_ball && e->lead_speed > 0)
        s = lead_ball(e, p, s, cache ? &cache->lead : NULL, &led);
    const sslrl__aim *aim = aim_of(e, p, s, aims);
    const double *place = place_of(s, aim, place_memo);
    sslrl__memo one = {0};
    const double *heading =
        heading_of(s, aim, cache ? heading_slot(cache, s->robot[2], aim->bt) : &one);
    double v[SSLRL_MAX_VARS];
    state_vars(e, s, aim, place, heading, v);
    /* The robot's place relative to the ball in the ball-target frame
     * (-D cos beta, -D sin beta): the kick spot is a point there. */
    x[0] = -v[0] * place[2];
    x[1] = -v[0] * place[3];
    x[2] = heading[1];
    x[3] = heading[2];
    x[4] = v[0];
    if (!e->velocity_inputs) {
        for (int i = 3; i < e->n_vars; i++)
            x[i + 2] = v[i];
        return;
    }
    /* The robot's velocity first, so that a stationary-ball net's inputs
     * are the first inputs of the moving-ball experiment's (warm starts). */
    const double c = aim->c, sn = aim->sn;
    x[5] = s->robot_vel[0] * c + s->robot_vel[1] * sn;
    x[6] = -s->robot_vel[0] * sn + s->robot_vel[1] * c;
    x[7] = s->robot_vel[2];
    if (e->moving_ball) {
        x[8] = v[3];
        x[9] = v[4];
    }
}

void sslrl__experiment_features(const sslrl_experiment *e, const sslrl_world_params *p,
                                const sslrl_state *s, sslrl__features_cache *cache, double *x)
{
    features(e, p, s, &cache->aims, &cache->place, cache, x);
}

void sslrl_experiment_features(const sslrl_experiment *e, const sslrl_world_params *p,
                               const sslrl_state *s, double *x)
{
    sslrl__aims aims = {0};
    sslrl__memo place = {0};
    features(e, p, s, &aims, &place, NULL, x);
}

int sslrl__experiment_step(const sslrl_experiment *e, sslrl_world *w, int a, int *n_first,
                           int *followed)
{
    sslrl_command c;
    if (!w || sslrl_experiment_action(e, a, &c) != SSLRL_OK)
        return SSLRL_EINVAL;
    sslrl_state s;
    sslrl_world_get_state(w, &s);
    int was_kicked = s.kicked;
    int rc = sslrl_world_step(w, &c);
    if (rc != SSLRL_OK)
        return rc;
    *n_first = sslrl__world_last_substeps(w);
    *followed = 0;
    sslrl_world_get_state(w, &s);
    if (s.kicked && !was_kicked) {
        const sslrl_command still = {0, 0, 0, 0};
        while (s.outcome == SSLRL_OUTCOME_NONE) {
            *followed = 1;
            sslrl_world_step(w, &still);
            sslrl_world_get_state(w, &s);
        }
    }
    return SSLRL_OK;
}

int sslrl_experiment_step(const sslrl_experiment *e, sslrl_world *w, int a)
{
    int n, followed;
    return sslrl__experiment_step(e, w, a, &n, &followed);
}

/* Index of the value in v[0..n) nearest to x. */
static int nearest(const double *v, int n, double x)
{
    int best = 0;
    for (int i = 1; i < n; i++)
        if (fabs(v[i] - x) < fabs(v[best] - x))
            best = i;
    return best;
}

int sslrl_experiment_scripted_action(const sslrl_experiment *e, const sslrl_world_params *p,
                                     const sslrl_state *s)
{
    double t[2];
    sslrl_experiment_target(e, p, s, t);
    const double *b = s->ball, *r = s->robot;
    double aim = atan2(t[1] - b[1], t[0] - b[0]);
    double ux = cos(aim), uy = sin(aim);
    double turn = sslrl_wrap_angle(aim - r[2]);
    int om = nearest(e->omegas, SSLRL_N_OMEGAS, turn / p->decision_step);
    int n_moving = e->n_actions - SSLRL_N_OMEGAS;
    if (sslrl_world_ball_at_kicker(p, r, b) && fabs(turn) < 0.03)
        return n_moving + SSLRL_N_OMEGAS / 2; /* kick, omega 0 */
    /* The spot behind the ball; from the wrong side, a detour around it. */
    double behind = sslrl_world_front_distance(p) + 0.005;
    double gx = b[0] - behind * ux, gy = b[1] - behind * uy;
    double rx = r[0] - b[0], ry = r[1] - b[1];
    if (rx * ux + ry * uy > -0.05) {
        double side = (-uy * rx + ux * ry) >= 0 ? 1.0 : -1.0;
        gx = b[0] - 0.3 * ux - side * 0.3 * uy;
        gy = b[1] - 0.3 * uy + side * 0.3 * ux;
    }
    double dx = gx - r[0], dy = gy - r[1], d = sqrt(dx * dx + dy * dy);
    if (d < 0.01)
        return n_moving + om; /* in place: turn only (no kick: the ball is not at the kicker) */
    double rel = fmod(atan2(dy, dx) - r[2] + 4 * M_PI, 2 * M_PI);
    int dir = (int)lround(rel / (2 * M_PI) * e->n_dirs) % e->n_dirs;
    int sp = 0;
    while (sp + 1 < e->n_speeds && e->speeds[sp + 1] * p->decision_step <= d)
        sp++;
    return (dir * e->n_speeds + sp) * SSLRL_N_OMEGAS + om;
}

void sslrl_experiment_normalisation(const sslrl_experiment *e, double *offset, double *scale)
{
    for (int i = 0; i < e->n_features; i++) {
        offset[i] = i == 4 ? 1.0 : 0.0;
        scale[i] = i < 5 ? 1.0 : 1.0 / 1.5;
    }
    if (e->velocity_inputs)
        scale[7] = 1.0 / M_PI; /* the turning rate */
}
