/* The one-step lookahead shared by the trainer and the server. */
#include "sslrl/skill.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "error_internal.h"
#include "mlp_internal.h"
#include "world_internal.h"

/* A decision's part as sslrl_skill_decide_part() left it. */
typedef struct sslrl__skill_part {
    sslrl_state s;
    int index, of, rollouts;
} sslrl__skill_part;

struct sslrl_skill {
    sslrl_experiment e;
    sslrl_world_params p;
    sslrl_world *w;
    sslrl_mlp *m;
    double gamma;
    sslrl_command cmd[SSLRL_MAX_ACTIONS];
    sslrl_state next[SSLRL_MAX_ACTIONS];
    double q[SSLRL_MAX_ACTIONS];
    double X[SSLRL_MAX_ACTIONS * SSLRL_MAX_FEATURES];
    double y[SSLRL_MAX_ACTIONS];
    int idx[SSLRL_MAX_ACTIONS];      /* the live next states' actions */
    int net_of[SSLRL_MAX_ACTIONS];   /* the live index of each row of X */
    unsigned char unsafe[SSLRL_MAX_ACTIONS]; /* per live next state */
    unsigned char level[SSLRL_MAX_ACTIONS];  /* per action: shield_levels() */
    double v[SSLRL_MAX_ACTIONS];             /* per action: the net's value of its next state */
    int cand[SSLRL_MAX_ACTIONS];
    double cand_score[SSLRL_MAX_ACTIONS];
    double ball_xy[2 * SSLRL_MAX_SUBSTEPS];
    sslrl_state ghost_at[SSLRL_MAX_SUBSTEPS];       /* the ghost's state at each substep */
    /* the paths of up to SSLRL__MAX_PATHS translations, and of the one at hand */
    double path_xy[SSLRL__MAX_PATHS][2 * (SSLRL_MAX_SUBSTEPS + 1)];
    double path_vxy[SSLRL__MAX_PATHS][2 * (SSLRL_MAX_SUBSTEPS + 1)];
    const double *robot_xy, *robot_vxy;
    /* SSL: each translation's place and velocity after its first step
     * (pos x, y, vel x, y), from its path; first_ok[g] when known */
    double first_pv[SSLRL_MAX_ACTIONS / SSLRL_N_OMEGAS][4];
    unsigned char first_ok[SSLRL_MAX_ACTIONS / SSLRL_N_OMEGAS];
    int turn_n;                      /* SSL: substeps of the cached turning, */
    double turn_h[SSLRL_N_OMEGAS];   /* heading and turning rate after them */
    double turn_w[SSLRL_N_OMEGAS];   /* at each of the nine rates */
    sslrl__features_cache fc;        /* what the next states' features share */
    double touch2, reach2;           /* squares of sslrl__touch_distance() and
                                        sslrl__body_reach(), once per handle */
    double body_c, body_s;           /* SSL: the cosine and sine of the decision's
                                        heading, which the body keeps */
    sslrl_value_calibration calib;   /* n = 0: none */
    sslrl__skill_part part;          /* what this handle last prepared, */
    int part_ok;                     /* until a join took it */
};

/* The same experiment, member by member (not the padding). */
static int same_experiment(const sslrl_experiment *a, const sslrl_experiment *b)
{
    return a->id == b->id && a->moving_ball == b->moving_ball && a->keeper_mode == b->keeper_mode &&
           a->n_dirs == b->n_dirs && a->n_speeds == b->n_speeds && a->n_actions == b->n_actions &&
           a->n_vars == b->n_vars && a->n_features == b->n_features && a->hold == b->hold &&
           a->velocity_inputs == b->velocity_inputs &&
           memcmp(a->speeds, b->speeds, sizeof a->speeds) == 0 &&
           memcmp(a->omegas, b->omegas, sizeof a->omegas) == 0 &&
           memcmp(&a->lead_speed, &b->lead_speed, sizeof a->lead_speed) == 0;
}

/* Handles of one skill: the same experiment, world, discount and net. */
static int siblings(const sslrl_skill *a, const sslrl_skill *b)
{
    return a == b || (same_experiment(&a->e, &b->e) && sslrl__world_params_same(&a->p, &b->p) &&
                      a->gamma == b->gamma && sslrl__mlp_same(a->m, b->m));
}

/* The same state, bit for bit, member by member (not the padding). */
static int same_state(const sslrl_state *a, const sslrl_state *b)
{
    return memcmp(a->ball, b->ball, sizeof a->ball) == 0 && memcmp(a->robot, b->robot, sizeof a->robot) == 0 &&
           memcmp(a->robot_vel, b->robot_vel, sizeof a->robot_vel) == 0 &&
           memcmp(a->keeper, b->keeper, sizeof a->keeper) == 0 &&
           memcmp(a->keeper_home, b->keeper_home, sizeof a->keeper_home) == 0 &&
           memcmp(&a->time, &b->time, sizeof a->time) == 0 &&
           memcmp(&a->touch_time, &b->touch_time, sizeof a->touch_time) == 0 &&
           a->keeper_mode == b->keeper_mode && a->kicked == b->kicked && a->outcome == b->outcome &&
           memcmp(a->ball_roll, b->ball_roll, sizeof a->ball_roll) == 0;
}

int sslrl_skill_create(const sslrl_experiment *e, const sslrl_world_params *p, const sslrl_mlp *m,
                       double gamma, sslrl_skill **out)
{
    if (!e || !p || !m || !out || !(gamma > 0 && gamma <= 1) || e->n_actions < 1 ||
        e->n_actions > SSLRL_MAX_ACTIONS || e->n_features < 1 || e->n_features > SSLRL_MAX_FEATURES)
        return SSLRL_EINVAL;
    sslrl_experiment lead_check = *e; /* a lead a file could not carry: refused */
    if (sslrl_experiment_set_lead(&lead_check, e->lead_speed) != SSLRL_OK)
        return SSLRL_EINVAL;
    if (sslrl_mlp_size(m, 0) != e->n_features)
        return SSLRL_EMISMATCH;
    sslrl_skill *k = calloc(1, sizeof *k);
    if (!k)
        return SSLRL_ENOMEM;
    k->e = *e;
    k->p = *p;
    k->gamma = gamma;
    const double td = sslrl__touch_distance(p), reach = sslrl__body_reach(p);
    k->touch2 = td * td;
    k->reach2 = reach * reach;
    int rc = sslrl_world_create(p, &k->w);
    if (rc == SSLRL_OK)
        rc = sslrl__world_set_hold(k->w, e->hold);
    if (rc == SSLRL_OK) {
        int n = sslrl_mlp_n_layers(m), sizes[SSLRL_MLP_MAX_LAYERS];
        for (int i = 0; i < n; i++)
            sizes[i] = sslrl_mlp_size(m, i);
        rc = sslrl_mlp_create(n, sizes, e->n_actions, 0, &k->m);
        if (rc == SSLRL_OK)
            rc = sslrl_mlp_copy_params(k->m, m);
    }
    for (int a = 0; rc == SSLRL_OK && a < e->n_actions; a++)
        rc = sslrl_experiment_action(e, a, &k->cmd[a]);
    if (rc != SSLRL_OK) {
        sslrl_skill_destroy(k);
        return rc;
    }
    *out = k;
    return SSLRL_OK;
}

void sslrl_skill_destroy(sslrl_skill *k)
{
    if (!k)
        return;
    sslrl_world_destroy(k->w);
    sslrl_mlp_destroy(k->m);
    free(k);
}

sslrl_mlp *sslrl_skill_mlp(sslrl_skill *k) { return k->m; }
sslrl_world *sslrl_skill_world(sslrl_skill *k) { return k->w; }
const sslrl_experiment *sslrl_skill_experiment(const sslrl_skill *k) { return &k->e; }
const sslrl_state *sslrl_skill_next_states(const sslrl_skill *k) { return k->next; }
const double *sslrl_skill_q(const sslrl_skill *k) { return k->q; }

/* The paths of the count (<= SSLRL__MAX_PATHS) translations first,
 * first + 9, ... from s over a whole (held) step into path_xy / path_vxy
 * (one place and velocity per substep and after the last); for the SSL
 * robot also each translation's place and velocity after its first step. */
static void paths(sslrl_skill *k, const sslrl_state *s, int first, int count)
{
    const int n_first = sslrl_world_substeps(k->w), len = sslrl__world_step_substeps(k->w);
    const int ssl = k->p.robot_model == SSLRL_ROBOT_SSL;
    sslrl_command c[SSLRL__MAX_PATHS];
    double *xy[SSLRL__MAX_PATHS], *vxy[SSLRL__MAX_PATHS];
    for (int t = 0; t < count; t++) {
        c[t] = k->cmd[first + t * SSLRL_N_OMEGAS];
        xy[t] = k->path_xy[t];
        vxy[t] = k->path_vxy[t];
    }
    sslrl__robot_paths(&k->p, s, c, count, len, xy, vxy);
    for (int t = 0; ssl && t < count; t++) {
        const int g = first / SSLRL_N_OMEGAS + t;
        k->first_pv[g][0] = xy[t][2 * n_first];
        k->first_pv[g][1] = xy[t][2 * n_first + 1];
        k->first_pv[g][2] = vxy[t][2 * n_first];
        k->first_pv[g][3] = vxy[t][2 * n_first + 1];
        k->first_ok[g] = 1;
    }
}

/* The first of the n_run substeps at which the robot on the path could
 * come within touching distance of the ghost ball, or -1. */
static int first_touch(const sslrl_skill *k, int n_run)
{
    for (int i = 0; i < n_run; i++) {
        double dx = k->ball_xy[2 * i] - k->robot_xy[2 * i];
        double dy = k->ball_xy[2 * i + 1] - k->robot_xy[2 * i + 1];
        if (dx * dx + dy * dy < k->touch2)
            return i;
    }
    return -1;
}

/* Fills next[a] for the nine actions first..first+8 that share one
 * translation, from one physical state `base` reached after n substeps.
 * The robot's place comes from the translation's path, and the SSL robot's
 * turning of each rate once per decision (k->turn_*). */
static void fan_out(sslrl_skill *k, const sslrl_state *s, const sslrl_state *base, int first, int n)
{
    if (k->p.robot_model != SSLRL_ROBOT_SSL) {
        /* sslrl__finish_robot() of each rate: the translation's velocity,
         * the same for the nine, from the path */
        const double t = n * k->p.substep, vx = k->robot_vxy[0], vy = k->robot_vxy[1];
        for (int j = 0; j < SSLRL_N_OMEGAS; j++) {
            sslrl_state *nx = &k->next[first + j];
            const double omega = k->cmd[first + j].omega;
            *nx = *base;
            nx->robot[0] = s->robot[0] + vx * t;
            nx->robot[1] = s->robot[1] + vy * t;
            nx->robot[2] = sslrl_wrap_angle(s->robot[2] + omega * t);
            nx->robot_vel[0] = vx;
            nx->robot_vel[1] = vy;
            nx->robot_vel[2] = omega;
            sslrl__robot_checks(&k->p, nx);
        }
        return;
    }
    const double *pos = &k->robot_xy[2 * n], *vel = &k->robot_vxy[2 * n];
    for (int j = 0; j < SSLRL_N_OMEGAS; j++) {
        sslrl_state *nx = &k->next[first + j];
        *nx = *base;
        nx->robot[0] = pos[0];
        nx->robot[1] = pos[1];
        nx->robot_vel[0] = vel[0];
        nx->robot_vel[1] = vel[1];
        if (n == k->turn_n) {
            nx->robot[2] = k->turn_h[j];
            nx->robot_vel[2] = k->turn_w[j];
        } else {
            sslrl__ssl_turning(&k->p, s, k->cmd[first + j].omega, n, &nx->robot[2], &nx->robot_vel[2]);
        }
        sslrl__robot_checks(&k->p, nx);
    }
}

/* next[a] by a plain experiment step of action a from s. */
static void rollout(sslrl_skill *k, const sslrl_state *s, int a)
{
    sslrl_world_set_state(k->w, s);
    sslrl_experiment_step(&k->e, k->w, a);
    sslrl_world_get_state(k->w, &k->next[a]);
}

/* The first of the substeps from..n_run-1 at which the SSL robot on the
 * path pushes the ghost's ball, or -1: until then the rollout is the
 * ghost's. */
static int first_push(const sslrl_skill *k, int from, int n_run)
{
    for (int i = from; i < n_run; i++)
        if (sslrl__world_ssl_pushes(k->w, k->ghost_at[i].ball, k->robot_xy, k->robot_vxy, i, k->body_c,
                                    k->body_s))
            return i;
    return -1;
}

/* The nine actions first..first+8 of one translation, whose path is the
 * t-th of paths(): the ghost's ball if they cannot touch it; else one ODE
 * rollout for all nine, since turning within a step moves no ball (the
 * paper model's body is round, the SSL model's body keeps the step's
 * first heading). Until the substep at which the robot may first touch
 * the ball (the SSL robot: first pushes it), the rollout is the ghost's:
 * it resumes from the ghost's state there. Returns the rollouts run. */
static int translation(sslrl_skill *k, const sslrl_state *s, int first, int t, const sslrl_state *ghost,
                       int n_run)
{
    k->robot_xy = k->path_xy[t];
    k->robot_vxy = k->path_vxy[t];
    const int ssl = k->p.robot_model == SSLRL_ROBOT_SSL;
    int m = first_touch(k, n_run);
    if (m >= 0 && ssl)
        m = first_push(k, m, n_run);
    if (m < 0) {
        fan_out(k, s, ghost, first, n_run);
        return 0;
    }
    /* (a kick here cannot fire: the ball is not at the kicker, or kicked) */
    sslrl_command c = k->cmd[first];
    c.kick = 0;
    if (m == 0 && !ssl) {
        sslrl_world_set_state(k->w, s);
        sslrl_world_step(k->w, &k->cmd[first]);
    } else {
        sslrl__world_step_resume(k->w, s, &c, m, &k->ghost_at[m], k->robot_xy, k->robot_vxy);
    }
    sslrl_state rep;
    sslrl_world_get_state(k->w, &rep);
    fan_out(k, s, &rep, first, sslrl__world_last_substeps(k->w));
    return 1;
}

/* Does a kick from next state s' reach the goal mouth if nothing stops it?
 * Writes how far (rad) its direction is from the target's. */
static int kick_candidate(const sslrl_skill *k, const sslrl_state *nx, double *score)
{
    const sslrl_field *f = &k->p.field;
    const double *b = nx->ball, *r = nx->robot;
    if (nx->kicked || !sslrl_world_ball_at_kicker(&k->p, r, b))
        return 0;
    double c = cos(r[2]), gx = f->length / 2;
    if (c <= 1e-6)
        return 0;
    double y = b[1] + sin(r[2]) / c * (gx - b[0]);
    if (fabs(y) >= f->goal_width / 2)
        return 0;
    double t[2];
    sslrl_experiment_target(&k->e, &k->p, nx, t);
    *score = fabs(sslrl_wrap_angle(r[2] - atan2(t[1] - b[1], t[0] - b[0])));
    return 1;
}

/* A kick from inside action a's hold. Only the first of the held steps is
 * taken before the next decision, so a kick the lookahead counts on after
 * the whole hold is one the robot never makes: the next decision plans
 * another hold and again a kick after it, while the keeper closes the
 * gap. Steps a from s one decision step at a time (a kick action only its
 * first: held, it would not kick later) and, from each step before the
 * hold's end whose kick could score, follows that kick; the first that
 * scores sets q[a] to the cost of the steps before it. The next decision
 * then finds that kick again, from the first step's state, and makes it.
 * Returns the rollouts run. */
static int early_kick(sslrl_skill *k, const sslrl_state *s, int a, int kick)
{
    const int steps = a >= kick ? 2 : k->e.hold;
    sslrl_state at = *s, after;
    int runs = 0, n1, followed;
    double score;
    sslrl__world_set_hold(k->w, 1);
    for (int i = 1; i < steps; i++) {
        sslrl_world_set_state(k->w, &at);
        sslrl__experiment_step(&k->e, k->w, a, &n1, &followed);
        sslrl_world_get_state(k->w, &at);
        runs++;
        if (at.outcome != SSLRL_OUTCOME_NONE)
            break;
        if (!kick_candidate(k, &at, &score))
            continue;
        sslrl__experiment_step(&k->e, k->w, kick, &n1, &followed);
        sslrl_world_get_state(k->w, &after);
        runs++;
        if (after.outcome == SSLRL_OUTCOME_GOAL) {
            const double q = i * sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
            if (q < k->q[a])
                k->q[a] = q;
            break;
        }
    }
    sslrl__world_set_hold(k->w, k->e.hold);
    return runs;
}

/* For the (at most SSLRL_SKILL_KICK_CHECKS) best-aimed live next states
 * whose kick could score, follows that kick to its outcome; a scoring one
 * makes the next state's value 0 (known dynamics, not the net). With a
 * hold of more than one step, the kicks from inside the hold too
 * (early_kick). While the shield has ruled some next states out
 * (`shielded`), a kick does not rescue them: only the first of an action's
 * held steps is taken, and a robot that could not stop there must not
 * count on kicking at exactly that moment. Returns the rollouts run. */
static int kick_checks(sslrl_skill *k, const sslrl_state *s, int n_live, int shielded)
{
    int n = 0;
    for (int i = 0; i < n_live; i++) {
        int a = k->idx[i];
        if (shielded && k->unsafe[i])
            continue;
        if (kick_candidate(k, &k->next[a], &k->cand_score[n]))
            k->cand[n++] = a;
    }
    const int checks = n < SSLRL_SKILL_KICK_CHECKS ? n : SSLRL_SKILL_KICK_CHECKS;
    const int kick = k->e.n_actions - SSLRL_N_OMEGAS;
    int runs = checks;
    for (int c = 0; c < checks; c++) {
        int best = c; /* selection of the c-th best aim, lowest action on ties */
        for (int j = c + 1; j < n; j++)
            if (k->cand_score[j] < k->cand_score[best] ||
                (k->cand_score[j] == k->cand_score[best] && k->cand[j] < k->cand[best]))
                best = j;
        int ta = k->cand[c];
        double ts = k->cand_score[c];
        k->cand[c] = k->cand[best];
        k->cand_score[c] = k->cand_score[best];
        k->cand[best] = ta;
        k->cand_score[best] = ts;
        int a = k->cand[c], n1, followed;
        sslrl_state after;
        sslrl_world_set_state(k->w, &k->next[a]);
        sslrl__experiment_step(&k->e, k->w, kick, &n1, &followed);
        sslrl_world_get_state(k->w, &after);
        if (after.outcome == SSLRL_OUTCOME_GOAL)
            k->q[a] = k->e.hold * sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
        if (k->e.hold > 1)
            runs += early_kick(k, s, a, kick);
    }
    return runs;
}

/* The SSL model's nine kick actions, the ball at the kicker: the kick's
 * step is the same for all nine (the body keeps its first heading), then
 * the kicked ball is followed to its outcome once, shared by all nine when
 * it never comes back within reach of the robot (whose place does not
 * depend on its turning); a rollout of its own for each otherwise. */
static int ssl_kicks(sslrl_skill *k, const sslrl_state *s, int n_moving)
{
    sslrl_state fin;
    const sslrl_command still = {0, 0, 0, 0};
    sslrl_world_set_state(k->w, s);
    sslrl_world_step(k->w, &k->cmd[n_moving]);
    int n1 = sslrl__world_last_substeps(k->w), m = 0;
    sslrl_world_get_state(k->w, &fin);
    sslrl__world_reset_gap(k->w);
    while (fin.kicked && fin.outcome == SSLRL_OUTCOME_NONE) {
        sslrl_world_step(k->w, &still);
        m += sslrl__world_last_substeps(k->w);
        sslrl_world_get_state(k->w, &fin);
    }
    if (!fin.kicked || sslrl__world_min_gap2(k->w) < k->reach2) {
        for (int j = 0; j < SSLRL_N_OMEGAS; j++)
            rollout(k, s, n_moving + j);
        return 1 + SSLRL_N_OMEGAS;
    }
    for (int j = 0; j < SSLRL_N_OMEGAS; j++) {
        int a = n_moving + j;
        sslrl_state mid = *s;
        sslrl_world_robot_motion(&k->p, s, &k->cmd[a], n1, mid.robot, mid.robot_vel);
        k->next[a] = fin;
        sslrl_world_robot_motion(&k->p, &mid, &still, m, k->next[a].robot, k->next[a].robot_vel);
    }
    return 1;
}

/* The paper model's nine kick actions from one followed kick. */
static int paper_kick(sslrl_skill *k, const sslrl_state *s, int n_moving)
{
    sslrl_state kicked;
    int n1, followed;
    sslrl_world_set_state(k->w, s);
    sslrl__experiment_step(&k->e, k->w, n_moving, &n1, &followed);
    sslrl_world_get_state(k->w, &kicked);
    for (int j = 0; j < SSLRL_N_OMEGAS; j++) {
        sslrl_state *nx = &k->next[n_moving + j];
        *nx = kicked;
        if (followed) {
            sslrl_world_robot_pose(s->robot, &k->cmd[n_moving + j], n1 * k->p.substep, nx->robot);
            nx->robot_vel[0] = nx->robot_vel[1] = nx->robot_vel[2] = 0.0;
        } else {
            sslrl__finish_robot(&k->p, nx, s, &k->cmd[n_moving + j], n1);
        }
    }
    return 1;
}

/* The SSL robot's safety shield (known dynamics, like the kick checks),
 * each live next state of actions a0..a1-1 on its own: level 1 when the
 * robot could not brake before leaving the field or entering a defense
 * area, after the action's held steps or after its first step (the one
 * really taken: so that braking stays possible at the next decision);
 * level 2 when it could, but the ball is left at rest deep in the defense
 * area (sslrl__ball_lost_in_defense); else 0. What the lookahead makes of
 * the levels depends on every action's (shield_of_all). */
static void shield_levels(sslrl_skill *k, const sslrl_state *s, int a0, int a1)
{
    const int ssl = k->p.robot_model == SSLRL_ROBOT_SSL;
    const int n_step = sslrl_world_substeps(k->w);
    int group = -1, first_bad = 0, last_bad = 0, have_last = 0;
    double last[4]; /* the robot place and velocity last_bad is for */
    for (int a = a0; a < a1; a++) {
        const sslrl_state *nx = &k->next[a];
        k->level[a] = 0;
        if (!ssl || nx->outcome != SSLRL_OUTCOME_NONE)
            continue;
        const double here[4] = {nx->robot[0], nx->robot[1], nx->robot_vel[0], nx->robot_vel[1]};
        int bad;
        /* the nine turning rates of one translation mostly share them */
        if (have_last && memcmp(last, here, sizeof last) == 0) {
            bad = last_bad;
        } else {
            bad = last_bad = sslrl__robot_cannot_stay(&k->p, here, here + 2);
            memcpy(last, here, sizeof last);
            have_last = 1;
        }
        if (!bad && k->e.hold > 1) {
            /* the first step's translation is the same for the nine turning
             * rates of one translation (actions ascend) */
            const int g = a / SSLRL_N_OMEGAS;
            if (g != group) {
                group = g;
                if (!k->first_ok[g]) {
                    double pv[4];
                    sslrl__ssl_translation(&k->p, s, &k->cmd[a], n_step, pv, pv + 2);
                    first_bad = sslrl__robot_cannot_stay(&k->p, pv, pv + 2);
                } else {
                    first_bad = sslrl__robot_cannot_stay(&k->p, k->first_pv[g], k->first_pv[g] + 2);
                }
            }
            bad = first_bad;
        }
        k->level[a] = bad ? 1 : !nx->kicked && sslrl__ball_lost_in_defense(&k->p, nx->ball) ? 2 : 0;
    }
}

/* The shield over all n_live live next states (k->idx) from their levels:
 * unsafe[i] for those the lookahead counts as failures, which it does
 * while any live next state is safe: those of level 1, and those of level
 * 2 while some live one has level 0. Returns the safe ones. */
static int shield_of_all(sslrl_skill *k, int n_live)
{
    int n_safe = 0, n_keep = 0;
    for (int i = 0; i < n_live; i++) {
        const int l = k->level[k->idx[i]];
        n_safe += l != 1;
        n_keep += l == 0;
    }
    for (int i = 0; i < n_live; i++) {
        const int l = k->level[k->idx[i]];
        k->unsafe[i] = (unsigned char)(l == 1 || (l == 2 && n_keep > 0));
    }
    return n_keep > 0 ? n_keep : n_safe;
}

/* Values of the live next states of actions act[0..n) by one batched
 * forward into k->v. Returns an SSLRL code. */
static int net_values(sslrl_skill *k, const int *act, int n)
{
    const int nf = k->e.n_features;
    for (int j = 0; j < n; j++)
        sslrl__experiment_features(&k->e, &k->p, &k->next[act[j]], &k->fc, &k->X[j * nf]);
    if (n > 0 && sslrl_mlp_forward_batch(k->m, k->X, n, k->y) != SSLRL_OK)
        return SSLRL_EINVAL;
    for (int j = 0; j < n; j++)
        k->v[act[j]] = k->y[j];
    return SSLRL_OK;
}

/* The calibration's reading of d->value at s (-1 each without one). */
static void describe_value(const sslrl_skill *k, const sslrl_state *s, sslrl_decision *d)
{
    if (k->calib.n == 0) {
        d->cost = d->goal_chance = d->time_to_end = -1;
        return;
    }
    sslrl_value_estimate v = sslrl_value_calibration_apply(&k->calib, d->value, s->time);
    d->cost = v.cost;
    d->goal_chance = v.goal;
    d->time_to_end = v.steps * k->p.decision_step;
}

/* The translation batches (SSLRL__MAX_PATHS translations each): part p of
 * n takes every n-th from the p-th (the translations towards the ball,
 * which run rollouts, lie side by side), and the last part the kick
 * actions. Batch b is the moving actions [b * batch, *end). */
enum { BATCH = SSLRL__MAX_PATHS * SSLRL_N_OMEGAS };

static int n_batches(const sslrl_skill *k)
{
    return (k->e.n_actions - SSLRL_N_OMEGAS + BATCH - 1) / BATCH;
}

static int batch_end(const sslrl_skill *k, int b)
{
    const int n_moving = k->e.n_actions - SSLRL_N_OMEGAS;
    return (b + 1) * BATCH < n_moving ? (b + 1) * BATCH : n_moving;
}

/* The shield's levels of actions a0..a1-1; those of their live next
 * states that it leaves alone on their own (level 0) appended to net_of
 * after its first n. Returns the new count. */
static int level_zero(sslrl_skill *k, const sslrl_state *s, int a0, int a1, int n)
{
    shield_levels(k, s, a0, a1);
    for (int a = a0; a < a1; a++)
        if (k->next[a].outcome == SSLRL_OUTCOME_NONE && k->level[a] == 0)
            k->net_of[n++] = a;
    return n;
}

/* A kick action's step kicks: the ball at the kicker, not yet kicked
 * (the step decides it once, at its start). */
static int kick_fires(const sslrl_skill *k, const sslrl_state *s)
{
    return !s->kicked && sslrl_world_ball_at_kicker(&k->p, s->robot, s->ball);
}

/* Steps 0-3 of a decision for the actions of part `part` of n (one part:
 * all of them), and the net's values of those of their live next states
 * the shield leaves alone on their own (level 0). */
int sslrl_skill_decide_part(sslrl_skill *k, const sslrl_state *s, int part, int n)
{
    if (!k)
        return SSLRL_EINVAL;
    k->part_ok = 0;
    if (!s || n < 1 || n > SSLRL_SKILL_MAX_PARTS || part < 0 || part >= n ||
        (n > 1 && !sslrl_skill_can_split(k)) || s->outcome != SSLRL_OUTCOME_NONE ||
        sslrl_world_set_state(k->w, s) != SSLRL_OK)
        return SSLRL_EINVAL;
    const sslrl_experiment *e = &k->e;
    const int n_act = e->n_actions, n_moving = n_act - SSLRL_N_OMEGAS;
    int rollouts = 0, n_run;

    /* 0. The SSL robot's turning at each rate over a whole step. */
    k->turn_n = -1;
    memset(k->first_ok, 0, sizeof k->first_ok);
    if (k->p.robot_model == SSLRL_ROBOT_SSL) {
        k->body_c = cos(s->robot[2]);
        k->body_s = sin(s->robot[2]);
        k->turn_n = sslrl__world_step_substeps(k->w);
        for (int j = 0; j < SSLRL_N_OMEGAS; j++)
            sslrl__ssl_turning(&k->p, s, e->omegas[j], k->turn_n, &k->turn_h[j], &k->turn_w[j]);
    }

    /* 1. The ball's own rollout, without the agent. */
    sslrl_state ghost;
    const sslrl_command still = {0, 0, 0, 0};
    sslrl__world_step_ghost_states(k->w, &still, k->ball_xy, k->ghost_at, &n_run);
    sslrl_world_get_state(k->w, &ghost);
    rollouts += part == 0; /* every part runs it; the decision counts it once */

    /* 2. The kick, when it reaches the ball: followed once for all nine
     * kick actions with a round body, once each with a flat front. */
    if (part == n - 1) {
        if (kick_fires(k, s)) {
            if (k->p.robot_model == SSLRL_ROBOT_SSL) {
                rollouts += ssl_kicks(k, s, n_moving);
            } else {
                rollouts += paper_kick(k, s, n_moving);
            }
        } else {
            paths(k, s, n_moving, 1);
            rollouts += translation(k, s, n_moving, 0, &ghost, n_run); /* turning in place */
        }
    }

    /* 3. Every translation: shares the ghost unless it may touch the ball;
     * their paths computed SSLRL__MAX_PATHS at a time. With each batch its
     * shield levels, and the live next states that need the net's values
     * whatever the other actions' levels (the kick actions' last). */
    const int nb = n_batches(k);
    int n_net = 0;
    for (int b = part; b < nb; b += n) {
        const int first = b * BATCH, end = batch_end(k, b), count = (end - first) / SSLRL_N_OMEGAS;
        paths(k, s, first, count);
        for (int t = 0; t < count; t++)
            rollouts += translation(k, s, first + t * SSLRL_N_OMEGAS, t, &ghost, n_run);
        n_net = level_zero(k, s, first, end, n_net);
    }
    if (part == n - 1)
        n_net = level_zero(k, s, n_moving, n_act, n_net);
    int rc = net_values(k, k->net_of, n_net);
    k->part = (sslrl__skill_part){*s, part, n, rollouts};
    k->part_ok = rc == SSLRL_OK;
    return rc;
}

/* Actions a0..a1-1 of part h into k. */
static void take(sslrl_skill *k, const sslrl_skill *h, int a0, int a1)
{
    const size_t n = (size_t)(a1 - a0);
    memcpy(&k->next[a0], &h->next[a0], n * sizeof k->next[0]);
    memcpy(&k->level[a0], &h->level[a0], n * sizeof k->level[0]);
    memcpy(&k->v[a0], &h->v[a0], n * sizeof k->v[0]);
}

/* Steps 4-6 of the decision prepared in parts[0..n) (part i of n on the
 * same state s by parts[i], of the same file as k; k itself may be one). */
int sslrl_skill_decide_join(sslrl_skill *k, const sslrl_state *s, sslrl_skill *const *parts, int n,
                            sslrl_decision *out)
{
    if (!k || !s || !out || !parts || n < 1 || n > SSLRL_SKILL_MAX_PARTS)
        return SSLRL_EINVAL;
    const sslrl_experiment *e = &k->e;
    const int n_act = e->n_actions, n_moving = n_act - SSLRL_N_OMEGAS;
    int rollouts = 0;
    const int nb = n_batches(k);
    for (int i = 0; i < n; i++) {
        const sslrl_skill *h = parts[i];
        if (!h || !h->part_ok || h->part.index != i || h->part.of != n ||
            !same_state(&h->part.s, s) || !siblings(k, h))
            return SSLRL_EINVAL;
        rollouts += h->part.rollouts;
        if (h == k)
            continue;
        for (int b = i; b < nb; b += n)
            take(k, h, b * BATCH, batch_end(k, b));
        if (i == n - 1)
            take(k, h, n_moving, n_act);
    }
    for (int i = 0; i < n; i++)
        parts[i]->part_ok = 0; /* each part joins one decision */

    /* 4. Costs: terminal next states by their outcome, states the shield
     * rules out as failures, the others by the net (whose values the parts
     * have, but for those the shield leaves alone only now). */
    int n_live = 0;
    for (int a = 0; a < n_act; a++) {
        if (k->next[a].outcome != SSLRL_OUTCOME_NONE)
            k->q[a] = sslrl_experiment_cost((sslrl_outcome)k->next[a].outcome);
        else
            k->idx[n_live++] = a;
    }
    const int n_safe = shield_of_all(k, n_live);
    int n_late = 0;
    for (int i = 0; i < n_live; i++)
        if ((n_safe == 0 || !k->unsafe[i]) && k->level[k->idx[i]] != 0)
            k->net_of[n_late++] = k->idx[i];
    if (net_values(k, k->net_of, n_late) != SSLRL_OK)
        return SSLRL_EINVAL;
    const double step_cost = e->hold * sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    for (int i = 0; i < n_live; i++) {
        const int a = k->idx[i];
        k->q[a] = n_safe == 0 || !k->unsafe[i] ? step_cost + k->gamma * k->v[a]
                                               : sslrl_experiment_cost(SSLRL_OUTCOME_ROBOT_OUT);
    }

    /* 5. Next states from which a kick would score are worth 0 after them. */
    rollouts += kick_checks(k, s, n_live, n_safe > 0 && n_safe < n_live);

    int best = 0;
    for (int a = 1; a < n_act; a++)
        if (k->q[a] < k->q[best])
            best = a;
    /* 6. A kick's ties go to the least turning: the nine kicks of a kick
     * followed to its end tie, and a real robot, whose kicker fires a frame
     * or two after the command, then kicks where it faced. (The kicks are
     * the last actions, so every action tied with a kick is a kick.) */
    if (best >= n_moving) {
        int calm = best;
        for (int a = best + 1; a < n_act; a++)
            if (k->q[a] == k->q[best] && fabs(k->cmd[a].omega) < fabs(k->cmd[calm].omega))
                calm = a;
        best = calm;
    }
    out->action = best;
    out->value = k->q[best];
    describe_value(k, s, out);
    out->command = k->cmd[best];
    /* a kick action kicks only from the ball at the kicker (the step's
     * rule, step 2); otherwise it only turns, and the command says so */
    out->command.kick = best >= n_moving && kick_fires(k, s);
    out->n_rollouts = rollouts;
    return SSLRL_OK;
}

int sslrl_skill_decide(sslrl_skill *k, const sslrl_state *s, sslrl_decision *out)
{
    if (!out)
        return SSLRL_EINVAL;
    int rc = sslrl_skill_decide_part(k, s, 0, 1);
    return rc == SSLRL_OK ? sslrl_skill_decide_join(k, s, &k, 1, out) : rc;
}

int sslrl_skill_can_split(const sslrl_skill *k)
{
    return k && sslrl__mlp_batch_exact(k->m);
}

int sslrl_skill_rollout(sslrl_skill *k, const sslrl_state *s, int a, sslrl_state *next)
{
    if (!k || !s || !next || a < 0 || a >= k->e.n_actions || sslrl_world_set_state(k->w, s) != SSLRL_OK)
        return SSLRL_EINVAL;
    int rc = sslrl_experiment_step(&k->e, k->w, a);
    if (rc == SSLRL_OK)
        sslrl_world_get_state(k->w, next);
    return rc;
}

int sslrl_skill_transition(sslrl_skill *k, const sslrl_state *s, int a, sslrl_state *next)
{
    if (!k || !s || !next || a < 0 || a >= k->e.n_actions)
        return SSLRL_EINVAL;
    if (k->e.hold == 1) { /* the lookahead's next state is the step itself */
        *next = k->next[a];
        return SSLRL_OK;
    }
    sslrl_state from = *s;
    sslrl__world_set_hold(k->w, 1);
    int rc = sslrl_world_set_state(k->w, &from);
    if (rc == SSLRL_OK)
        rc = sslrl_experiment_step(&k->e, k->w, a);
    if (rc == SSLRL_OK)
        sslrl_world_get_state(k->w, next);
    sslrl__world_set_hold(k->w, k->e.hold);
    return rc;
}

int sslrl_skill_play(sslrl_skill *k, uint64_t seed, double epsilon, sslrl_rng *rng,
                     sslrl_step_fn on_step, void *user, sslrl_state *final, int *steps)
{
    if (!k || !final || !steps || !(epsilon >= 0 && epsilon <= 1) || (epsilon > 0 && !rng))
        return SSLRL_EINVAL;
    sslrl_state s;
    int rc = sslrl_experiment_start(&k->e, &k->p, seed, &s);
    int n = 0;
    while (rc == SSLRL_OK && s.outcome == SSLRL_OUTCOME_NONE) {
        sslrl_decision d;
        rc = sslrl_skill_decide(k, &s, &d);
        if (rc != SSLRL_OK)
            break;
        int a = d.action;
        if (epsilon > 0 && sslrl_rng_uniform(rng) < epsilon)
            a = (int)sslrl_rng_below(rng, (uint32_t)k->e.n_actions);
        if (on_step)
            on_step(user, &s, &d, a);
        if (sslrl_skill_transition(k, &s, a, &s) != SSLRL_OK)
            break;
        n++;
    }
    *final = s;
    *steps = n;
    return rc;
}

/* ---- loading ------------------------------------------------------------- */

int sslrl_skill_set_calibration(sslrl_skill *k, const sslrl_value_calibration *c)
{
    if (!k || (c && sslrl_value_calibration_check(c, NULL, 0) != SSLRL_OK))
        return SSLRL_EINVAL;
    if (c)
        k->calib = *c;
    else
        k->calib.n = 0;
    return SSLRL_OK;
}

int sslrl_skill_load(const char *path, int expect_experiment, sslrl_skill **out,
                     sslrl_weights_meta *meta, char *err, size_t errlen)
{
    if (!out) {
        sslrl__say(err, errlen, "%s: no skill to fill", path ? path : "(null)");
        return SSLRL_EINVAL;
    }
    sslrl_mlp *m = NULL;
    sslrl_weights_meta md;
    int rc = sslrl_weights_load(path, expect_experiment, 1, &m, &md, err, errlen);
    if (rc != SSLRL_OK)
        return rc;
    sslrl_experiment e;
    sslrl_skill *k = NULL;
    if (sslrl_weights_experiment(&md, &e) != SSLRL_OK) {
        sslrl__say(err, errlen, "%s: experiment %d is not one of 1..6", path, md.experiment);
        rc = SSLRL_EFORMAT;
    } else if (sslrl_world_params_check(&md.world) != SSLRL_OK) {
        sslrl__say(err, errlen, "%s: impossible world parameters", path);
        rc = SSLRL_EFORMAT;
    } else if (!(md.train.gamma > 0 && md.train.gamma <= 1)) {
        sslrl__say(err, errlen, "%s: discount gamma %g is not in (0, 1]", path, md.train.gamma);
        rc = SSLRL_EFORMAT;
    } else if ((rc = sslrl_skill_create(&e, &md.world, m, md.train.gamma, &k)) != SSLRL_OK) {
        sslrl__say(err, errlen, "%s: cannot build the skill: %s", path, sslrl_strerror(rc));
    } else {
        k->calib = md.calib; /* checked by the loader */
    }
    sslrl_mlp_destroy(m);
    if (rc != SSLRL_OK)
        return rc;
    sslrl__say(err, errlen, "%s", "");
    *out = k;
    if (meta)
        *meta = md;
    return SSLRL_OK;
}
