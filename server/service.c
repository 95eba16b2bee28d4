/* Weights, request validation and replies of sslrl-server. */
#include "service.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "sslrl/error.h"
#include "sslrl/weights.h"

#define SRV_MAX_FILES 64

/* ---- weights -------------------------------------------------------------- */

struct srv_skillset {
    int n_workers;
    int count;
    int have[SSLRL_EXPERIMENT_MAX + 1];
    sslrl_world_params params[SSLRL_EXPERIMENT_MAX + 1];
    sslrl_skill **skills[SSLRL_EXPERIMENT_MAX + 1]; /* n_workers each */
};

static void set_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (!err || !errlen)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static int ends_with(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    return n >= m && strcmp(s + n - m, suffix) == 0;
}

/* Adds path (a file) or the *.sslrlw files of path (a directory) to
 * files[*n], each a malloc'ed string. */
int srv_world_make(sslrl_field_preset field, sslrl_robot_model robot, srv_world *w)
{
    static const char *fields[] = {"paper", "divb", "diva"};
    if (!w || (unsigned)field > 2 || sslrl_field_preset_get(field, &w->field) != SSLRL_OK ||
        (robot != SSLRL_ROBOT_PAPER && robot != SSLRL_ROBOT_SSL))
        return SSLRL_EINVAL;
    w->robot_model = robot;
    snprintf(w->name, sizeof w->name, "%s-%s", fields[field], sslrl_robot_model_name(robot));
    return SSLRL_OK;
}

/* The directory a weights directory serves for `world`: its subdirectory
 * world->name if there is one, else itself. */
static int world_dir(const char *path, const srv_world *world, char *out, size_t n)
{
    struct stat st;
    int len = snprintf(out, n, "%s%s%s", path, path[strlen(path) - 1] == '/' ? "" : "/", world->name);
    if (len > 0 && (size_t)len < n && stat(out, &st) == 0 && S_ISDIR(st.st_mode))
        return 1;
    snprintf(out, n, "%s", path);
    return 0;
}

static int collect(const char *given, const srv_world *world, char **files, int *n, FILE *log,
                   char *err, size_t errlen)
{
    struct stat st;
    char dir[4096];
    const char *path = given;
    if (given[0] && stat(given, &st) == 0 && S_ISDIR(st.st_mode)) {
        world_dir(given, world, dir, sizeof dir);
        path = dir;
        if (log)
            fprintf(log, "sslrl-server: serving %s (field and robot %s)\n", path, world->name);
    }
    if (stat(path, &st) != 0) {
        set_err(err, errlen, "%s: %s", path, strerror(errno));
        return SSLRL_EIO;
    }
    if (!S_ISDIR(st.st_mode)) {
        if (*n >= SRV_MAX_FILES) {
            set_err(err, errlen, "%s: more than %d weights files", path, SRV_MAX_FILES);
            return SSLRL_EINVAL;
        }
        if (!(files[*n] = strdup(path)))
            return SSLRL_ENOMEM;
        (*n)++;
        return SSLRL_OK;
    }
    DIR *d = opendir(path);
    if (!d) {
        set_err(err, errlen, "%s: %s", path, strerror(errno));
        return SSLRL_EIO;
    }
    int first = *n, rc = SSLRL_OK;
    struct dirent *de;
    while (rc == SSLRL_OK && (de = readdir(d)) != NULL) {
        if (de->d_name[0] == '.' || !ends_with(de->d_name, ".sslrlw"))
            continue;
        if (*n >= SRV_MAX_FILES) {
            set_err(err, errlen, "%s: more than %d weights files", path, SRV_MAX_FILES);
            rc = SSLRL_EINVAL;
            break;
        }
        size_t len = strlen(path) + strlen(de->d_name) + 2;
        char *f = malloc(len);
        if (!f) {
            rc = SSLRL_ENOMEM;
            break;
        }
        snprintf(f, len, "%s%s%s", path, ends_with(path, "/") ? "" : "/", de->d_name);
        files[(*n)++] = f;
    }
    closedir(d);
    if (rc == SSLRL_OK && *n == first) {
        set_err(err, errlen, "%s: no *.sslrlw weights files in this directory", path);
        rc = SSLRL_EIO;
    }
    qsort(files + first, (size_t)(*n - first), sizeof *files, cmp_str);
    return rc;
}

/* The N of a file named expN.sslrlw, or 0. */
static int experiment_of_name(const char *path)
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    if (strncmp(base, "exp", 3) != 0 || base[3] < '1' || base[3] > '6' ||
        strcmp(base + 4, ".sslrlw") != 0)
        return 0;
    return base[3] - '0';
}

static const char *field_name(const sslrl_field *f, char *buf, size_t n)
{
    static const char *names[] = {"paper", "divb", "diva"};
    for (int p = 0; p < 3; p++) {
        sslrl_field g;
        if (sslrl_field_preset_get((sslrl_field_preset)p, &g) == SSLRL_OK &&
            memcmp(&g, f, sizeof g) == 0) {
            snprintf(buf, n, "%s (%.3f x %.3f m)", names[p], g.length, g.width);
            return buf;
        }
    }
    snprintf(buf, n, "a custom %.3f x %.3f m field, goal %.3f m", f->length, f->width,
             f->goal_width);
    return buf;
}

static int same_field(const sslrl_field *a, const sslrl_field *b)
{
    return a->length == b->length && a->width == b->width && a->goal_width == b->goal_width &&
           a->goal_depth == b->goal_depth && a->goal_wall == b->goal_wall &&
           a->boundary == b->boundary && a->defense_shape == b->defense_shape &&
           a->defense_radius == b->defense_radius && a->defense_stretch == b->defense_stretch &&
           a->defense_width == b->defense_width && a->defense_depth == b->defense_depth;
}

/* One decision on the costliest kind of state (the ball at the kicker:
 * every translation is a contact rollout, the kicks are followed to their
 * end), so that every page the handle's decisions use is resident before
 * the set serves: after start, and after each reload, the server's memory
 * stays where it is (a handle's buffers are allocated when it is made, but
 * the kernel backs them only when a decision first writes them). */
static void warm_up(sslrl_skill *k, const sslrl_experiment *ex, const sslrl_world_params *p)
{
    sslrl_state s;
    if (sslrl_experiment_start(ex, p, 1, &s) != SSLRL_OK)
        return;
    double h = atan2(-s.ball[1], p->field.length / 2 - s.ball[0]);
    double d = (p->robot_model == SSLRL_ROBOT_SSL ? p->kicker_distance : p->robot_radius) +
               p->ball_radius + 0.002;
    s.robot[0] = s.ball[0] - d * cos(h);
    s.robot[1] = s.ball[1] - d * sin(h);
    s.robot[2] = h;
    sslrl_decision dd;
    (void)sslrl_skill_decide(k, &s, &dd);
}

static int load_one(srv_skillset *set, const char *path, const srv_world *world, FILE *log,
                    char *err, size_t errlen)
{
    char why[512] = "";
    sslrl_skill *first = NULL;
    sslrl_weights_meta meta;
    int expect = experiment_of_name(path);
    int rc = sslrl_skill_load(path, expect, &first, &meta, why, sizeof why);
    if (rc != SSLRL_OK) {
        if (why[0])
            set_err(err, errlen, "%s", why);
        else
            set_err(err, errlen, "%s: %s", path, sslrl_strerror(rc));
        return rc;
    }
    int e = meta.experiment;
    const sslrl_experiment *ex = sslrl_skill_experiment(first);
    const sslrl_mlp *m = sslrl_skill_mlp(first);
    char a[96], b[96];
    if (set->have[e]) {
        set_err(err, errlen, "%s: a second weights file for experiment %d", path, e);
        rc = SSLRL_EMISMATCH;
    } else if (!same_field(&meta.world.field, &world->field)) {
        set_err(err, errlen, "%s: trained on %s, but the server runs on %s (use --field)", path,
                field_name(&meta.world.field, a, sizeof a), field_name(&world->field, b, sizeof b));
        rc = SSLRL_EMISMATCH;
    } else if (meta.world.robot_model != world->robot_model) {
        set_err(err, errlen, "%s: trained for the %s robot model, but the server runs the %s one "
                "(use --robot)", path, sslrl_robot_model_name(meta.world.robot_model),
                sslrl_robot_model_name(world->robot_model));
        rc = SSLRL_EMISMATCH;
    }
    if (rc == SSLRL_OK) {
        set->skills[e] = calloc((size_t)set->n_workers, sizeof *set->skills[e]);
        if (!set->skills[e])
            rc = SSLRL_ENOMEM;
        else
            set->skills[e][0] = first;
        /* One handle per worker: the others are copies of the first. */
        for (int w = 1; rc == SSLRL_OK && w < set->n_workers; w++) {
            rc = sslrl_skill_create(ex, &meta.world, m, meta.train.gamma, &set->skills[e][w]);
            if (rc == SSLRL_OK)
                rc = sslrl_skill_set_calibration(set->skills[e][w], &meta.calib);
            if (rc != SSLRL_OK)
                set_err(err, errlen, "%s: cannot build the skill: %s", path, sslrl_strerror(rc));
        }
        for (int w = 0; rc == SSLRL_OK && w < set->n_workers; w++)
            warm_up(set->skills[e][w], ex, &meta.world);
        if (rc == SSLRL_OK) {
            set->have[e] = 1;
            set->params[e] = meta.world;
            set->count++;
            if (log) {
                fprintf(log, "sslrl-server: skill %d <- %s (%d actions, net", e, path,
                        ex->n_actions);
                for (int l = 0; l < sslrl_mlp_n_layers(m); l++)
                    fprintf(log, "%c%d", l ? '-' : ' ', sslrl_mlp_size(m, l));
                fprintf(log, ", gamma %g, %d training episodes, ", meta.train.gamma,
                        meta.train.episodes);
                if (meta.lead_speed > 0)
                    fprintf(log, "the ball led at %g m/s, ", meta.lead_speed);
                if (meta.calib.n)
                    fprintf(log, "value calibrated on %d episodes)\n", meta.calib.episodes);
                else
                    fprintf(log, "no value calibration)\n");
            }
        }
    }
    if (rc != SSLRL_OK && !(set->skills[e] && set->skills[e][0] == first))
        sslrl_skill_destroy(first);
    return rc;
}

int srv_skillset_load(const char *const *paths, int n_paths, const srv_world *world,
                      int n_workers, FILE *log, srv_skillset **out, char *err, size_t errlen)
{
    if (!paths || n_paths < 1 || !world || n_workers < 1 || !out) {
        set_err(err, errlen, "no weights given");
        return SSLRL_EINVAL;
    }
    char *files[SRV_MAX_FILES];
    int n = 0, rc = SSLRL_OK;
    for (int i = 0; rc == SSLRL_OK && i < n_paths; i++)
        rc = collect(paths[i], world, files, &n, log, err, errlen);
    srv_skillset *set = NULL;
    if (rc == SSLRL_OK) {
        set = calloc(1, sizeof *set);
        if (!set)
            rc = SSLRL_ENOMEM;
        else
            set->n_workers = n_workers;
    }
    for (int i = 0; rc == SSLRL_OK && i < n; i++)
        rc = load_one(set, files[i], world, log, err, errlen);
    for (int i = 0; i < n; i++)
        free(files[i]);
    if (rc != SSLRL_OK) {
        if (rc == SSLRL_ENOMEM)
            set_err(err, errlen, "out of memory loading weights");
        srv_skillset_destroy(set);
        return rc;
    }
    *out = set;
    return SSLRL_OK;
}

void srv_skillset_destroy(srv_skillset *set)
{
    if (!set)
        return;
    for (int e = SSLRL_EXPERIMENT_MIN; e <= SSLRL_EXPERIMENT_MAX; e++) {
        if (!set->skills[e])
            continue;
        for (int w = 0; w < set->n_workers; w++)
            sslrl_skill_destroy(set->skills[e][w]);
        free(set->skills[e]);
    }
    free(set);
}

sslrl_skill *srv_skillset_skill(const srv_skillset *set, int e, int worker)
{
    if (!set || e < SSLRL_EXPERIMENT_MIN || e > SSLRL_EXPERIMENT_MAX || !set->have[e] ||
        worker < 0 || worker >= set->n_workers)
        return NULL;
    return set->skills[e][worker];
}

const sslrl_world_params *srv_skillset_params(const srv_skillset *set, int e)
{
    if (!set || e < SSLRL_EXPERIMENT_MIN || e > SSLRL_EXPERIMENT_MAX || !set->have[e])
        return NULL;
    return &set->params[e];
}

int srv_skillset_mask(const srv_skillset *set)
{
    int mask = 0;
    for (int e = SSLRL_EXPERIMENT_MIN; set && e <= SSLRL_EXPERIMENT_MAX; e++)
        if (set->have[e])
            mask |= 1 << (e - 1);
    return mask;
}

int srv_skillset_count(const srv_skillset *set) { return set ? set->count : 0; }

/* ---- requests ------------------------------------------------------------- */

static int finite_all(const double *v, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

int srv_request_to_job(const sslrl_skill_request_t *rq, const srv_skillset *set,
                       int max_robots, srv_job *job)
{
    if (rq->robot_id < 0 || rq->robot_id >= max_robots)
        return SRV_UNKNOWN_ROBOT;
    const sslrl_world_params *p = srv_skillset_params(set, rq->skill);
    sslrl_skill *k = srv_skillset_skill(set, rq->skill, 0);
    if (!p || !k)
        return SRV_UNKNOWN_SKILL;
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    int keeper = e->keeper_mode != SSLRL_KEEPER_NONE;

    if (rq->attack_sign != 1 && rq->attack_sign != -1)
        return SRV_BAD_REQUEST;
    if (keeper && !rq->keeper_present)
        return SRV_BAD_REQUEST;

    /* Numbers, in the order of the message. */
    const double ball[4] = {rq->ball_x, rq->ball_y, rq->ball_vx, rq->ball_vy};
    const double robot[6] = {rq->robot_x,  rq->robot_y,  rq->robot_heading,
                             rq->robot_vx, rq->robot_vy, rq->robot_omega};
    const double kp[4] = {rq->keeper_x, rq->keeper_y, rq->keeper_vx, rq->keeper_vy};
    const double home[2] = {rq->keeper_home_x, rq->keeper_home_y};
    const double times[2] = {rq->skill_time, rq->touch_time};
    int use_home = keeper && rq->keeper_home_known;
    if (!finite_all(ball, 4) || !finite_all(robot, 6) || !finite_all(times, 2) ||
        (keeper && !finite_all(kp, 4)) || (use_home && !finite_all(home, 2)))
        return SRV_BAD_NUMBER;
    if (hypot(ball[2], ball[3]) > SRV_MAX_BALL_SPEED ||
        hypot(robot[3], robot[4]) > SRV_MAX_ROBOT_SPEED || fabs(robot[5]) > SRV_MAX_OMEGA ||
        (keeper && hypot(kp[2], kp[3]) > SRV_MAX_ROBOT_SPEED))
        return SRV_BAD_NUMBER;
    if (rq->skill_time < 0 || (rq->touch_time >= 0 && rq->touch_time > rq->skill_time))
        return SRV_BAD_REQUEST;

    /* The state as the DMM sees it, then in the library frame (attacking
     * +x): a -1 request is turned by 180 degrees, a +1 request is copied
     * untouched. */
    sslrl_state *s = &job->state;
    memset(s, 0, sizeof *s);
    memcpy(s->ball, ball, sizeof s->ball);
    memcpy(s->robot, robot, sizeof s->robot);
    memcpy(s->robot_vel, robot + 3, sizeof s->robot_vel);
    sslrl_state_assume_rolling(s); /* vision cannot see spin */
    if (keeper) {
        memcpy(s->keeper, kp, sizeof s->keeper);
        memcpy(s->keeper_home, use_home ? home : kp, sizeof s->keeper_home);
    }
    s->time = rq->skill_time;
    s->touch_time = rq->touch_time >= 0 ? rq->touch_time : -1.0;
    s->keeper_mode = e->keeper_mode;
    s->kicked = 0;
    s->outcome = SSLRL_OUTCOME_NONE;
    if (rq->attack_sign < 0)
        sslrl_state_mirror(s, s);

    /* The library's rules: the skill acts only while ball and robot are in
     * play, with the keeper (which may stand behind its goal line) inside
     * the walls; in the defense area or at the time limit it is over. */
    sslrl_outcome o;
    if (sslrl_state_check(p, s, &o) != SSLRL_OK)
        return SRV_OFF_FIELD;
    switch (o) {
    case SSLRL_OUTCOME_NONE: break;
    case SSLRL_OUTCOME_GOAL:
    case SSLRL_OUTCOME_WIDE:
    case SSLRL_OUTCOME_OUT:
    case SSLRL_OUTCOME_ROBOT_OUT: return SRV_OFF_FIELD;
    default: return SRV_TERMINAL;
    }

    job->seq = rq->seq;
    job->timestamp_us = rq->timestamp_us;
    job->robot_id = rq->robot_id;
    job->skill = rq->skill;
    return SRV_OK;
}

/* ---- replies -------------------------------------------------------------- */

void srv_reply_init(sslrl_skill_reply_t *rp, int64_t seq, int64_t timestamp_us,
                    int32_t robot_id, int8_t skill, int status)
{
    memset(rp, 0, sizeof *rp);
    rp->seq = seq;
    rp->timestamp_us = timestamp_us;
    rp->robot_id = robot_id;
    rp->skill = skill;
    rp->status = (int8_t)status;
    rp->action = -1;
    rp->kick = 0;
    rp->expected_cost = rp->goal_chance = rp->time_to_end = -1;
}

void srv_reply_set_decision(sslrl_skill_reply_t *rp, const sslrl_decision *d,
                            const sslrl_world_params *p)
{
    rp->vx = d->command.v * cos(d->command.theta);
    rp->vy = d->command.v * sin(d->command.theta);
    rp->omega = d->command.omega;
    rp->kick = d->command.kick ? 1 : 0;
    rp->kick_speed = d->command.kick ? sslrl_world_kick_speed(p) : 0.0;
    rp->action = d->action;
    rp->value = d->value;
    rp->expected_cost = d->cost;
    rp->goal_chance = d->goal_chance;
    rp->time_to_end = d->time_to_end;
}
