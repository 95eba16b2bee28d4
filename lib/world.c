/* The ODE model of the field: ball, agent, keeper, goals and walls. */
#include "sslrl/world.h"

#include <math.h>
#include <pthread.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ode/ode.h>

#include "sslrl/error.h"
#include "error_internal.h"
#include "world_internal.h"

#define MAX_WALLS 16
#define MAX_CONTACTS 4
#define TOUCH_MARGIN 1e-3 /* metres added to the contact distance when the
                             lookahead decides an action cannot touch */

/* The SSL model's fitted defaults (docs/MODEL.md: fitted to grSim traces). */
#define SSL_ROBOT_ACCEL 2.3
#define SSL_ROBOT_ALPHA 33.0
#define SSL_BALL_ROLL_DECEL 0.70
#define SSL_BALL_SLIDE_DECEL 13.97
#define SSL_BALL_SPIN_GAIN 2.333
#define SSL_BALL_DRAG 0.0
#define SSL_ROBOT_FRICTION 0.8
#define SSL_ROBOT_RESTITUTION 0.16
#define SSL_WHEEL_FRICTION 0.5

struct sslrl_world {
    sslrl_world_params p;
    dWorldID world;
    dJointGroupID contacts;
    dThreadingImplementationID threading;
    dBodyID ball, robot, keeper;
    dGeomID gball, grobot, gkeeper;
    dGeomID walls[MAX_WALLS];
    int n_walls;
    double reach;                   /* sslrl__body_reach() of the agent */
    double wheel_c[4], wheel_s[4];  /* the SSL wheels' directions in the body's frame */
    int n_sub;
    int n_step; /* substeps one sslrl_world_step() runs: n_sub, or a lookahead's hold */
    int last_n; /* substeps the last step ran */
    double min_gap2; /* smallest squared ball-agent distance seen (sslrl__world_reset_gap) */
    int ode_free_ball; /* 1: ODE steps the paper model's ball also without contacts */
    sslrl_state s;
};

/* ---- ODE's process and thread initialisation ---------------------------- */

static pthread_once_t ode_once = PTHREAD_ONCE_INIT;
static void ode_init(void) { dInitODE2(0); }
static _Thread_local int ode_thread_ready;

static void ode_thread(void)
{
    pthread_once(&ode_once, ode_init);
    if (!ode_thread_ready) {
        dAllocateODEDataForThread(dAllocateMaskAll);
        ode_thread_ready = 1;
    }
}

void sslrl_world_thread_cleanup(void)
{
    if (ode_thread_ready) {
        dCleanupODEAllDataForThread();
        ode_thread_ready = 0;
    }
}

/* ---- field geometry -------------------------------------------------------- */

int sslrl_field_preset_get(sslrl_field_preset preset, sslrl_field *f)
{
    if (!f)
        return SSLRL_EINVAL;
    memset(f, 0, sizeof *f);
    f->goal_depth = 0.18;
    f->goal_wall = 0.02;
    switch (preset) {
    case SSLRL_FIELD_PAPER:
        f->length = 6.05;
        f->width = 4.05;
        f->goal_width = 0.70;
        f->boundary = 0.25;
        f->defense_shape = SSLRL_DEFENSE_ROUNDED;
        f->defense_radius = 0.80;
        f->defense_stretch = 0.35;
        return SSLRL_OK;
    case SSLRL_FIELD_DIV_B:
        f->length = 9.0;
        f->width = 6.0;
        f->goal_width = 1.0;
        f->boundary = 0.30;
        f->defense_shape = SSLRL_DEFENSE_RECT;
        f->defense_width = 2.0;
        f->defense_depth = 1.0;
        return SSLRL_OK;
    case SSLRL_FIELD_DIV_A:
        f->length = 12.0;
        f->width = 9.0;
        f->goal_width = 1.8;
        f->boundary = 0.30;
        f->defense_shape = SSLRL_DEFENSE_RECT;
        f->defense_width = 3.6;
        f->defense_depth = 1.8;
        return SSLRL_OK;
    }
    return SSLRL_EINVAL;
}

int sslrl_field_preset_parse(const char *name, sslrl_field_preset *out)
{
    static const struct { const char *name; sslrl_field_preset p; } t[] = {
        {"paper", SSLRL_FIELD_PAPER}, {"divb", SSLRL_FIELD_DIV_B}, {"diva", SSLRL_FIELD_DIV_A},
    };
    if (!name || !out)
        return SSLRL_EINVAL;
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        if (strcasecmp(name, t[i].name) == 0) {
            *out = t[i].p;
            return SSLRL_OK;
        }
    }
    return SSLRL_EINVAL;
}

int sslrl_field_in_defense(const sslrl_field *f, double x, double y)
{
    double gx = f->length / 2;
    if (x > gx)
        return 0;
    if (f->defense_shape == SSLRL_DEFENSE_RECT)
        return gx - x <= f->defense_depth && fabs(y) <= f->defense_width / 2;
    /* Distance to the segment x = gx, |y| <= stretch/2. */
    double h = f->defense_stretch / 2;
    double dy = fabs(y) > h ? fabs(y) - h : 0.0;
    double dx = gx - x;
    return dx * dx + dy * dy <= f->defense_radius * f->defense_radius;
}

/* Midpoints closer than this (as a fraction of the segment) to the
 * closed-form border are tested (sslrl__defense_border_bisect). */
#define BORDER_BAND 1e-12

int sslrl_field_defense_border(const sslrl_field *f, double x, double y, double *bx, double *by)
{
    double gx = f->length / 2;
    if (sslrl_field_in_defense(f, x, y))
        return SSLRL_EINVAL;
    if (x > gx) {
        /* behind the goal line: the nearest point of the area's goal-line
         * edge, which reaches e either side of the goal centre */
        double e = f->defense_shape == SSLRL_DEFENSE_RECT ? f->defense_width / 2
                                                          : f->defense_stretch / 2 + f->defense_radius;
        *bx = gx;
        *by = y < -e ? -e : y > e ? e : y;
        return SSLRL_OK;
    }
    if (f->defense_shape == SSLRL_DEFENSE_RECT) {
        /* The segment leaves the rectangle at its back line or a side. */
        double t = 1.0;
        if (x < gx - f->defense_depth)
            t = f->defense_depth / (gx - x);
        if (fabs(y) > f->defense_width / 2 && f->defense_width / 2 / fabs(y) < t)
            t = f->defense_width / 2 / fabs(y);
        *bx = gx + t * (x - gx);
        *by = t * y;
        return SSLRL_OK;
    }
    sslrl__defense_border_bisect(f, x, y, BORDER_BAND, bx, by);
    return SSLRL_OK;
}

/* Where the segment from the goal centre towards (x, y) leaves the rounded
 * area, as a fraction t of the segment, in closed form; -1 when (x, y) is
 * not in front of the goal line (then nothing is known). */
static double rounded_border_t(const sslrl_field *f, double x, double y)
{
    const double a = f->length / 2 - x, b = fabs(y), h = f->defense_stretch / 2;
    const double r = f->defense_radius;
    if (!(a > 0))
        return -1.0;
    /* on the straight part while |t y| <= h: t a = r */
    if (b * r <= h * a)
        return r / a;
    /* on the quarter circle: (t a)^2 + (t b - h)^2 = r^2, the larger root */
    const double q = a * a + b * b, disc = b * b * h * h - q * (h * h - r * r);
    return disc >= 0 ? (b * h + sqrt(disc)) / q : -1.0;
}

void sslrl__defense_border_bisect(const sslrl_field *f, double x, double y, double band, double *bx,
                                  double *by)
{
    /* Bisection on the segment goal centre -> (x, y): inside at 0, outside
     * at 1. A midpoint more than `band` from the closed-form border t is
     * inside or outside without testing it: the border is known to far
     * better than that (rounding moves it by ~1e-16). So the first k
     * steps, all of whose midpoints lie outside the band, just bracket t
     * by the level-k dyadic interval holding the band; the rest test their
     * midpoints, until the interval is two neighbouring doubles (every
     * later step leaves it as it is). The same steps, and the same result,
     * as testing every midpoint (which band <= 0 does). */
    const double gx = f->length / 2;
    const double t = band > 0 ? rounded_border_t(f, x, y) : -1.0;
    double lo = 0.0, hi = 1.0;
    int i = 0;
    if (t - band > 0 && t + band < 1) {
        /* the band's ends as 60-bit binary fractions (exact: a power-of-two
         * scaling, then truncation); k leading bits in common */
        const double two60 = 1152921504606846976.0;
        const uint64_t u = (uint64_t)((t - band) * two60), v = (uint64_t)((t + band) * two60);
        const uint64_t d = u ^ v;
        i = d ? __builtin_clzll(d) - 4 : 60; /* 64 - 60 unused high bits */
        if (i > 50)
            i = 50;
        const uint64_t kept = u >> (60 - i) << (60 - i);
        lo = (double)kept / two60;
        hi = lo + 1.0 / (double)(UINT64_C(1) << i);
    }
    for (; i < 60; i++) {
        double mid = 0.5 * (lo + hi);
        if (band > 0 && (mid == lo || mid == hi))
            break;
        if (sslrl_field_in_defense(f, gx + mid * (x - gx), mid * y))
            lo = mid;
        else
            hi = mid;
    }
    *bx = gx + lo * (x - gx);
    *by = lo * y;
}

int sslrl_robot_model_parse(const char *name, sslrl_robot_model *out)
{
    if (!name || !out)
        return SSLRL_EINVAL;
    if (strcasecmp(name, "paper") == 0)
        *out = SSLRL_ROBOT_PAPER;
    else if (strcasecmp(name, "ssl") == 0)
        *out = SSLRL_ROBOT_SSL;
    else
        return SSLRL_EINVAL;
    return SSLRL_OK;
}

const char *sslrl_robot_model_name(int model)
{
    return model == SSLRL_ROBOT_PAPER ? "paper" : model == SSLRL_ROBOT_SSL ? "ssl" : "unknown";
}

void sslrl_world_params_init(sslrl_world_params *p, sslrl_field_preset preset, sslrl_robot_model model)
{
    sslrl_world_params_default(p, preset);
    if (model != SSLRL_ROBOT_SSL)
        return;
    /* grSim's Parsian robot and ball (docs/MODEL.md gives each source). */
    p->robot_model = SSLRL_ROBOT_SSL;
    p->robot_height = 0.147;
    p->ball_mass = 0.043;
    p->robot_accel = SSL_ROBOT_ACCEL;
    p->robot_alpha = SSL_ROBOT_ALPHA;
    p->kicker_distance = 0.0805;
    p->kick_zone = 0.0315;
    p->kick_speed = 6.0;
    p->kick_damp = 0.2;
    p->ball_decel = SSL_BALL_ROLL_DECEL;
    p->ball_slide_decel = SSL_BALL_SLIDE_DECEL;
    p->ball_spin_gain = SSL_BALL_SPIN_GAIN;
    p->ball_drag = SSL_BALL_DRAG;
    p->robot_friction = SSL_ROBOT_FRICTION;
    p->robot_restitution = SSL_ROBOT_RESTITUTION;
    /* The body under the ball's top (docs/MODEL.md): grSim's chassis
     * passes over the ball; its hidden sphere of radius CenterFromKicker
     * (0.073 m, centre 0.0935 m high) meets the ball's (0.0215 m, centre
     * 0.0215 m high) at this horizontal distance. */
    p->capture_distance = sqrt(0.0945 * 0.0945 - 0.072 * 0.072);
    p->wheel_front_angle = M_PI / 3;     /* Parsian Wheel1Angle 60, Wheel4Angle 300 */
    p->wheel_back_angle = 3 * M_PI / 4;  /* Wheel2Angle 135, Wheel3Angle 225 */
    p->wheel_half_chord = sqrt(0.027 * 0.027 - 0.0055 * 0.0055); /* WheelRadius 0.027 at 0.0215 m */
    p->wheel_thickness = 0.005;          /* WheelThickness */
    p->wheel_friction = SSL_WHEEL_FRICTION;
}

void sslrl_world_params_default(sslrl_world_params *p, sslrl_field_preset preset)
{
    memset(p, 0, sizeof *p);
    if (sslrl_field_preset_get(preset, &p->field) != SSLRL_OK)
        sslrl_field_preset_get(SSLRL_FIELD_PAPER, &p->field);
    p->ball_radius = 0.0215;
    p->ball_mass = 0.046;
    p->ball_decel = 0.5;
    p->ball_max_speed = 6.5;
    p->robot_radius = 0.09;
    p->robot_height = 0.15;
    p->kicker_half_width = 0.04;
    p->kick_reach = 0.01;
    p->kick_force = 50.0;
    p->kick_duration = 0.005;
    p->substep = 0.005;
    p->decision_step = 0.05;
    p->wall_restitution = 0.5;
    p->robot_restitution = 0.3;
    p->keeper_max_speed = 2.0;
    p->keeper_max_accel = 4.0;
    p->keeper_reaction = 0.05;
    p->episode_limit = 10.0;
}

/* The physical bounds of every parameter: one row each, checked in this
 * order by sslrl_world_params_validate(). A new member of
 * sslrl_world_params (or sslrl_field) gets a row here; the assertion below
 * counts them. Bounds are inclusive and wide: they admit any SSL field
 * (Division A is 12 x 9 m) and any robot or ball of the league, and keep
 * ODE away from masses, sizes and step counts it cannot handle. A row with
 * a defense shape applies only to that shape; on the other shape its value
 * is carried unused and need only be finite. */
typedef struct param_bound {
    size_t offset;    /* of a double in sslrl_world_params */
    const char *name; /* as docs/WEIGHTS.md and the error messages spell it */
    double lo, hi;
    const char *unit;
    int shape;        /* -1: any; else the sslrl_defense_shape it applies to */
    int model;        /* -1: any; else the sslrl_robot_model it applies to */
} param_bound;

#define PB(m, lo, hi, unit) {offsetof(sslrl_world_params, m), #m, lo, hi, unit, -1, -1}
#define PBS(m, lo, hi, unit, shape) {offsetof(sslrl_world_params, m), #m, lo, hi, unit, shape, -1}
#define PBM(m, lo, hi, unit, model) {offsetof(sslrl_world_params, m), #m, lo, hi, unit, -1, model}
static const param_bound param_bounds[] = {
    PB(field.length, 2.0, 30.0, "m"),
    PB(field.width, 1.5, 30.0, "m"),
    PB(field.goal_width, 0.1, 5.0, "m"),
    PB(field.goal_depth, 0.05, 1.0, "m"),
    PB(field.goal_wall, 0.005, 0.5, "m"),
    PB(field.boundary, 0.05, 2.0, "m"),
    PBS(field.defense_radius, 0.1, 5.0, "m", SSLRL_DEFENSE_ROUNDED),
    PBS(field.defense_stretch, 0.0, 5.0, "m", SSLRL_DEFENSE_ROUNDED),
    PBS(field.defense_width, 0.2, 10.0, "m", SSLRL_DEFENSE_RECT),
    PBS(field.defense_depth, 0.1, 5.0, "m", SSLRL_DEFENSE_RECT),
    PB(ball_radius, 0.01, 0.1, "m"),
    PB(ball_mass, 0.01, 1.0, "kg"),
    PB(ball_decel, 0.0, 20.0, "m/s^2"),
    PB(ball_max_speed, 0.5, 20.0, "m/s"),
    PB(robot_radius, 0.05, 0.3, "m"),
    PB(robot_height, 0.05, 0.3, "m"),
    PB(kicker_half_width, 0.001, 0.3, "m"),
    PB(kick_reach, 0.0, 0.1, "m"),
    PB(kick_force, 0.1, 1000.0, "N"),
    PB(kick_duration, 1e-4, 0.1, "s"),
    PB(substep, 1e-4, 0.05, "s"),
    PB(decision_step, 1e-3, 1.0, "s"),
    PB(wall_restitution, 0.0, 1.0, ""),
    PB(robot_restitution, 0.0, 1.0, ""),
    PB(keeper_max_speed, 0.01, 10.0, "m/s"),
    PB(keeper_max_accel, 0.01, 100.0, "m/s^2"),
    PB(keeper_reaction, 0.0, 5.0, "s"),
    PB(episode_limit, 0.05, 600.0, "s"),
    PBM(robot_accel, 0.1, 100.0, "m/s^2", SSLRL_ROBOT_SSL),
    PBM(robot_alpha, 0.1, 1000.0, "rad/s^2", SSLRL_ROBOT_SSL),
    PBM(kicker_distance, 0.01, 0.3, "m", SSLRL_ROBOT_SSL),
    PBM(kick_zone, 0.001, 0.1, "m", SSLRL_ROBOT_SSL),
    PBM(kick_speed, 0.1, 20.0, "m/s", SSLRL_ROBOT_SSL),
    PBM(kick_damp, 0.0, 1.0, "", SSLRL_ROBOT_SSL),
    PBM(ball_slide_decel, 0.01, 50.0, "m/s^2", SSLRL_ROBOT_SSL),
    PBM(ball_spin_gain, 0.1, 10.0, "", SSLRL_ROBOT_SSL),
    PBM(ball_drag, 0.0, 10.0, "1/s", SSLRL_ROBOT_SSL),
    PBM(robot_friction, 0.0, 5.0, "", SSLRL_ROBOT_SSL),
    PBM(capture_distance, 0.0, 0.3, "m", SSLRL_ROBOT_SSL),
    PBM(wheel_front_angle, 0.1, 3.0, "rad", SSLRL_ROBOT_SSL),
    PBM(wheel_back_angle, 0.1, 3.0, "rad", SSLRL_ROBOT_SSL),
    PBM(wheel_half_chord, 0.0, 0.1, "m", SSLRL_ROBOT_SSL),
    PBM(wheel_thickness, 0.001, 0.05, "m", SSLRL_ROBOT_SSL),
    PBM(wheel_friction, 0.0, 5.0, "", SSLRL_ROBOT_SSL),
};
#undef PB
#undef PBS
#undef PBM
#define N_BOUNDS (sizeof param_bounds / sizeof param_bounds[0])
_Static_assert(sizeof(sslrl_world_params) ==
                   N_BOUNDS * sizeof(double) + 2 * sizeof(double) /* defense_shape, robot_model */,
               "sslrl_world_params changed: give the new member a row in param_bounds");

#define MIN_ROOM 0.5 /* metres between the defense area and the halfway line */
#define MAX_DECISIONS 100000 /* decision steps in one episode */

static double param_get(const sslrl_world_params *p, const param_bound *b)
{
    double d;
    memcpy(&d, (const char *)p + b->offset, sizeof d);
    return d;
}

/* The relations between parameters, after every value is in its bounds. */
static int check_relations(const sslrl_world_params *p, char *why, size_t n)
{
    const sslrl_field *f = &p->field;
    const int rounded = f->defense_shape == SSLRL_DEFENSE_ROUNDED;
    /* how far the defense area reaches into the field, along x and along y */
    const double reach = rounded ? f->defense_radius : f->defense_depth;
    const double half = rounded ? f->defense_stretch / 2 + f->defense_radius : f->defense_width / 2;
    if (f->goal_width + 2 * f->goal_wall >= f->width) {
        sslrl__say(why, n, "field.goal_width = %g m: the goal and its walls (%g m) must be narrower "
            "than field.width = %g m", f->goal_width, f->goal_width + 2 * f->goal_wall, f->width);
        return SSLRL_EINVAL;
    }
    if (reach > f->length / 2 - MIN_ROOM) {
        sslrl__say(why, n, "field.%s = %g m: the defense area must end at least %g m before the "
            "halfway line (at most %g m on this field), or no episode can be placed",
            rounded ? "defense_radius" : "defense_depth", reach, MIN_ROOM,
            f->length / 2 - MIN_ROOM);
        return SSLRL_EINVAL;
    }
    if (half >= f->width / 2) {
        sslrl__say(why, n, "field.%s = %g m: the defense area (%g m wide) must be narrower than "
            "field.width = %g m", rounded ? "defense_radius" : "defense_width",
            rounded ? f->defense_radius : f->defense_width, 2 * half, f->width);
        return SSLRL_EINVAL;
    }
    if (2 * p->ball_radius >= f->goal_width) {
        sslrl__say(why, n, "ball_radius = %g m: the ball must fit in the goal (field.goal_width = %g m)",
            p->ball_radius, f->goal_width);
        return SSLRL_EINVAL;
    }
    if (p->kicker_half_width > p->robot_radius) {
        sslrl__say(why, n, "kicker_half_width = %g m: at most robot_radius = %g m",
            p->kicker_half_width, p->robot_radius);
        return SSLRL_EINVAL;
    }
    double steps = p->decision_step / p->substep;
    if (fabs(steps - floor(steps + 0.5)) > 1e-9 || steps < 1 - 1e-9 ||
        steps > SSLRL_MAX_SUBSTEPS + 1e-9) {
        sslrl__say(why, n, "decision_step = %g s: must be a whole number 1..%d of substep = %g s",
            p->decision_step, SSLRL_MAX_SUBSTEPS, p->substep);
        return SSLRL_EINVAL;
    }
    if (p->kick_duration > p->decision_step) {
        sslrl__say(why, n, "kick_duration = %g s: at most decision_step = %g s", p->kick_duration,
            p->decision_step);
        return SSLRL_EINVAL;
    }
    if (p->robot_model == SSLRL_ROBOT_SSL) {
        if (p->kicker_distance >= p->robot_radius) {
            sslrl__say(why, n, "kicker_distance = %g m: must be less than robot_radius = %g m",
                p->kicker_distance, p->robot_radius);
            return SSLRL_EINVAL;
        }
        double chord = sqrt(p->robot_radius * p->robot_radius -
                            p->kicker_distance * p->kicker_distance);
        if (p->kicker_half_width > chord) {
            sslrl__say(why, n, "kicker_half_width = %g m: the plate must fit the robot's body (at most "
                "%g m at kicker_distance = %g m)", p->kicker_half_width, chord,
                p->kicker_distance);
            return SSLRL_EINVAL;
        }
        if (p->kick_speed > p->ball_max_speed) {
            sslrl__say(why, n, "kick_speed = %g m/s: at most ball_max_speed = %g m/s", p->kick_speed,
                p->ball_max_speed);
            return SSLRL_EINVAL;
        }
        if (p->capture_distance >= p->kicker_distance + p->ball_radius) {
            sslrl__say(why, n, "capture_distance = %g m: must be less than kicker_distance + "
                "ball_radius = %g m (a ball under the body lies behind the plate)",
                p->capture_distance, p->kicker_distance + p->ball_radius);
            return SSLRL_EINVAL;
        }
        if (p->capture_distance > 0 && p->capture_distance < p->ball_radius) {
            sslrl__say(why, n, "capture_distance = %g m: 0 (the closed body) or at least ball_radius "
                "= %g m", p->capture_distance, p->ball_radius);
            return SSLRL_EINVAL;
        }
        if (p->robot_radius * cos(p->wheel_front_angle) > p->kicker_distance) {
            sslrl__say(why, n, "wheel_front_angle = %g rad: the front wheels must stand behind the "
                "kicker plate (robot_radius * cos(angle) at most kicker_distance = %g m)",
                p->wheel_front_angle, p->kicker_distance);
            return SSLRL_EINVAL;
        }
        if (p->wheel_front_angle >= p->wheel_back_angle || p->wheel_thickness >= p->robot_radius) {
            sslrl__say(why, n, "wheel_front_angle = %g rad, wheel_back_angle = %g rad, "
                "wheel_thickness = %g m: the front wheels must come before the back ones, and a "
                "wheel must be thinner than robot_radius = %g m", p->wheel_front_angle,
                p->wheel_back_angle, p->wheel_thickness, p->robot_radius);
            return SSLRL_EINVAL;
        }
    }
    double decisions = p->episode_limit / p->decision_step;
    if (decisions < 1 || decisions > MAX_DECISIONS) {
        sslrl__say(why, n, "episode_limit = %g s: must be 1..%d decision steps of %g s",
            p->episode_limit, MAX_DECISIONS, p->decision_step);
        return SSLRL_EINVAL;
    }
    return SSLRL_OK;
}

int sslrl__world_params_same(const sslrl_world_params *a, const sslrl_world_params *b)
{
    if (a->robot_model != b->robot_model || a->field.defense_shape != b->field.defense_shape)
        return 0;
    for (size_t i = 0; i < sizeof param_bounds / sizeof param_bounds[0]; i++)
        if (memcmp((const char *)a + param_bounds[i].offset, (const char *)b + param_bounds[i].offset,
                   sizeof(double)) != 0)
            return 0;
    return 1;
}

int sslrl_world_params_validate(const sslrl_world_params *p, char *why, size_t whylen)
{
    sslrl__say(why, whylen, "%s", "");
    if (!p) {
        sslrl__say(why, whylen, "no world parameters");
        return SSLRL_EINVAL;
    }
    const int shape = (int)p->field.defense_shape, model = p->robot_model;
    if (shape != SSLRL_DEFENSE_ROUNDED && shape != SSLRL_DEFENSE_RECT) {
        sslrl__say(why, whylen, "field.defense_shape = %d: not %d (rounded) or %d (rectangle)", shape,
            SSLRL_DEFENSE_ROUNDED, SSLRL_DEFENSE_RECT);
        return SSLRL_EINVAL;
    }
    if (model != SSLRL_ROBOT_PAPER && model != SSLRL_ROBOT_SSL) {
        sslrl__say(why, whylen, "robot_model = %d: not %d (paper) or %d (ssl)", model, SSLRL_ROBOT_PAPER,
            SSLRL_ROBOT_SSL);
        return SSLRL_EINVAL;
    }
    for (size_t i = 0; i < N_BOUNDS; i++) {
        const param_bound *b = &param_bounds[i];
        double v = param_get(p, b);
        int used = (b->shape < 0 || b->shape == shape) && (b->model < 0 || b->model == model);
        if (!isfinite(v) || (used && !(v >= b->lo && v <= b->hi))) {
            if (!isfinite(v) || !used)
                sslrl__say(why, whylen, "%s = %g: not a finite number", b->name, v);
            else
                sslrl__say(why, whylen, "%s = %g%s%s: outside its bounds [%g, %g]%s%s", b->name, v,
                    b->unit[0] ? " " : "", b->unit, b->lo, b->hi, b->unit[0] ? " " : "",
                    b->unit);
            return SSLRL_EINVAL;
        }
    }
    return check_relations(p, why, whylen);
}

int sslrl_world_params_check(const sslrl_world_params *p)
{
    return sslrl_world_params_validate(p, NULL, 0);
}

/* ---- small geometry helpers ----------------------------------------------- */

double sslrl_wrap_angle(double a)
{
    if (a >= -M_PI && a < M_PI)
        return a;
    a = fmod(a + M_PI, 2 * M_PI);
    if (a < 0)
        a += 2 * M_PI;
    return a - M_PI;
}

void sslrl__command_velocity(double heading, const sslrl_command *c, double vel[3])
{
    double dir = heading + c->theta;
    /* An exact +0 when standing still, whatever the heading. */
    vel[0] = c->v == 0 ? 0.0 : c->v * cos(dir);
    vel[1] = c->v == 0 ? 0.0 : c->v * sin(dir);
    vel[2] = c->omega;
}

void sslrl_world_robot_pose(const double robot[3], const sslrl_command *c, double t, double out[3])
{
    double vel[3];
    sslrl__command_velocity(robot[2], c, vel);
    out[0] = robot[0] + vel[0] * t;
    out[1] = robot[1] + vel[1] * t;
    out[2] = sslrl_wrap_angle(robot[2] + vel[2] * t);
}

int sslrl_world_ball_at_kicker(const sslrl_world_params *p, const double robot[3], const double ball[2])
{
    double dx = ball[0] - robot[0], dy = ball[1] - robot[1];
    double c = cos(robot[2]), s = sin(robot[2]);
    double fx = dx * c + dy * s, fy = -dx * s + dy * c;
    if (p->robot_model == SSLRL_ROBOT_SSL)
        return fabs(fx - p->kicker_distance) < p->kick_zone && fabs(fy) < p->kicker_half_width;
    double reach = p->robot_radius + p->ball_radius + p->kick_reach;
    return fx > 0 && fabs(fy) <= p->kicker_half_width && dx * dx + dy * dy <= reach * reach;
}

double sslrl_world_kick_speed(const sslrl_world_params *p)
{
    if (p->robot_model == SSLRL_ROBOT_SSL)
        return p->kick_speed;
    double v = p->kick_force * p->kick_duration / p->ball_mass;
    return v < p->ball_max_speed ? v : p->ball_max_speed;
}

/* The ball's terminal rules, the keeper's touch aside (a contact, known
 * only inside a step). */
static sslrl_outcome ball_rule(const sslrl_field *f, const sslrl_state *s)
{
    const double *b = s->ball;
    if (b[0] > f->length / 2)
        return fabs(b[1]) < f->goal_width / 2 ? SSLRL_OUTCOME_GOAL : SSLRL_OUTCOME_WIDE;
    if (b[0] < -f->length / 2 || fabs(b[1]) > f->width / 2)
        return SSLRL_OUTCOME_OUT;
    if (s->kicked && b[2] == 0 && b[3] == 0)
        return SSLRL_OUTCOME_SHORT;
    return SSLRL_OUTCOME_NONE;
}

/* The agent's terminal rules and the episode's time limit. */
static sslrl_outcome robot_rule(const sslrl_world_params *p, const sslrl_state *s)
{
    const sslrl_field *f = &p->field;
    if (fabs(s->robot[0]) > f->length / 2 || fabs(s->robot[1]) > f->width / 2)
        return SSLRL_OUTCOME_ROBOT_OUT;
    if (sslrl_field_in_defense(f, s->robot[0], s->robot[1]))
        return SSLRL_OUTCOME_DEFENSE;
    if (s->time >= p->episode_limit - 1e-9)
        return SSLRL_OUTCOME_TIMEOUT;
    return SSLRL_OUTCOME_NONE;
}

int sslrl__robot_cannot_stay(const sslrl_world_params *p, const double r[2], const double v[2])
{
    if (p->robot_model != SSLRL_ROBOT_SSL)
        return 0;
    const sslrl_field *f = &p->field;
    double k = sqrt(v[0] * v[0] + v[1] * v[1]) * 0.5 / p->robot_accel; /* stop at r + k v */
    double x = r[0] + k * v[0], y = r[1] + k * v[1];
    if (fabs(x) > f->length / 2 || fabs(y) > f->width / 2) /* the field is convex */
        return 1;
    enum { N = 8 }; /* the braking path against the defense areas, every 1/8 of it */
    for (int i = 1; k > 0 && i <= N; i++)
        if (sslrl_field_in_defense(f, r[0] + k * v[0] * i / N, r[1] + k * v[1] * i / N))
            return 1;
    return 0;
}

int sslrl__ball_lost_in_defense(const sslrl_world_params *p, const double b[4])
{
    if (p->robot_model != SSLRL_ROBOT_SSL)
        return 0;
    double v = sqrt(b[2] * b[2] + b[3] * b[3]);
    if (v > 0 && p->ball_decel <= 0)
        return 0; /* it never stops */
    double k = v > 0 ? v / (2 * p->ball_decel) : 0.0; /* rests at b + k v */
    double x = b[0] + k * b[2], y = b[1] + k * b[3], r = sslrl_world_front_distance(p);
    const sslrl_field *f = &p->field;
    return sslrl_field_in_defense(f, x, y) && sslrl_field_in_defense(f, x - r, y) &&
           sslrl_field_in_defense(f, x, y - r) && sslrl_field_in_defense(f, x, y + r);
}

double sslrl_world_front_distance(const sslrl_world_params *p)
{
    return (p->robot_model == SSLRL_ROBOT_SSL ? p->kicker_distance : p->robot_radius) + p->ball_radius;
}

/* One substep of the SSL robot: its velocity moves towards the commanded
 * one by at most robot_accel * dt (as a vector) and robot_alpha * dt; the
 * pose moves by the substep's mean velocity. Translation and turning are
 * independent: ssl_translate() and ssl_turn() are its two halves. */
static void ssl_translate(const sslrl_world_params *p, const double vdes[2], double pos[2], double vel[2])
{
    const double dt = p->substep;
    double dx = vdes[0] - vel[0], dy = vdes[1] - vel[1], d = sqrt(dx * dx + dy * dy);
    double lim = p->robot_accel * dt, nv[2];
    if (d > lim) {
        nv[0] = vel[0] + dx * (lim / d);
        nv[1] = vel[1] + dy * (lim / d);
    } else {
        nv[0] = vdes[0];
        nv[1] = vdes[1];
    }
    pos[0] += 0.5 * (vel[0] + nv[0]) * dt;
    pos[1] += 0.5 * (vel[1] + nv[1]) * dt;
    vel[0] = nv[0];
    vel[1] = nv[1];
}

static void ssl_turn(const sslrl_world_params *p, double wdes, double *h, double *w)
{
    const double dt = p->substep;
    double dw = wdes - *w, wl = p->robot_alpha * dt;
    double nw = dw > wl ? *w + wl : dw < -wl ? *w - wl : wdes;
    *h = sslrl_wrap_angle(*h + 0.5 * (*w + nw) * dt);
    *w = nw;
}

static void ssl_robot_substep(const sslrl_world_params *p, const double vdes[3], double pose[3],
                              double vel[3])
{
    ssl_translate(p, vdes, pose, vel);
    ssl_turn(p, vdes[2], &pose[2], &vel[2]);
}

void sslrl__ssl_translation(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                            int n, double pos[2], double vel[2])
{
    double vdes[3];
    sslrl__command_velocity(s->robot[2], c, vdes);
    pos[0] = s->robot[0];
    pos[1] = s->robot[1];
    vel[0] = s->robot_vel[0];
    vel[1] = s->robot_vel[1];
    for (int k = 0; k < n; k++)
        ssl_translate(p, vdes, pos, vel);
}

void sslrl__ssl_turning(const sslrl_world_params *p, const sslrl_state *s, double omega, int n,
                        double *h, double *w)
{
    *h = s->robot[2];
    *w = s->robot_vel[2];
    for (int k = 0; k < n; k++)
        ssl_turn(p, omega, h, w);
}

void sslrl_world_robot_motion(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                              int n, double pose[3], double vel[3])
{
    if (p->robot_model != SSLRL_ROBOT_SSL) {
        double start[3] = {s->robot[0], s->robot[1], s->robot[2]};
        sslrl_world_robot_pose(start, c, n * p->substep, pose);
        sslrl__command_velocity(start[2], c, vel);
        return;
    }
    double ps[3], vs[3];
    sslrl__ssl_translation(p, s, c, n, ps, vs);
    sslrl__ssl_turning(p, s, c->omega, n, &ps[2], &vs[2]);
    memcpy(pose, ps, sizeof ps);
    memcpy(vel, vs, sizeof vs);
}

void sslrl__robot_paths(const sslrl_world_params *p, const sslrl_state *s, const sslrl_command *c,
                        int count, int n, double *const *xy, double *const *vxy)
{
    double vdes[SSLRL__MAX_PATHS][3];
    for (int t = 0; t < count; t++)
        sslrl__command_velocity(s->robot[2], &c[t], vdes[t]);
    if (p->robot_model != SSLRL_ROBOT_SSL) {
        /* sslrl_world_robot_pose()'s places, its velocity computed once */
        for (int t = 0; t < count; t++)
            for (int i = 0; i <= n; i++) {
                const double dt = i * p->substep;
                xy[t][2 * i] = s->robot[0] + vdes[t][0] * dt;
                xy[t][2 * i + 1] = s->robot[1] + vdes[t][1] * dt;
                vxy[t][2 * i] = vdes[t][0];
                vxy[t][2 * i + 1] = vdes[t][1];
            }
        return;
    }
    /* The translation alone (the place does not depend on the turning),
     * the paths side by side: each substep's square root and division wait
     * for the last, so one path alone leaves the core idle. */
    double pos[SSLRL__MAX_PATHS][2], vel[SSLRL__MAX_PATHS][2];
    for (int t = 0; t < count; t++) {
        pos[t][0] = s->robot[0];
        pos[t][1] = s->robot[1];
        vel[t][0] = s->robot_vel[0];
        vel[t][1] = s->robot_vel[1];
    }
    for (int i = 0;; i++) {
        for (int t = 0; t < count; t++) {
            xy[t][2 * i] = pos[t][0];
            xy[t][2 * i + 1] = pos[t][1];
            vxy[t][2 * i] = vel[t][0];
            vxy[t][2 * i + 1] = vel[t][1];
        }
        if (i == n)
            break;
        for (int t = 0; t < count; t++)
            ssl_translate(p, vdes[t], pos[t], vel[t]);
    }
}

void sslrl__finish_robot(const sslrl_world_params *p, sslrl_state *s, const sslrl_state *from,
                         const sslrl_command *c, int n_run)
{
    sslrl_world_robot_motion(p, from, c, n_run, s->robot, s->robot_vel);
    sslrl__robot_checks(p, s);
}

void sslrl__robot_checks(const sslrl_world_params *p, sslrl_state *s)
{
    if (s->outcome == SSLRL_OUTCOME_NONE)
        s->outcome = robot_rule(p, s);
}

const char *sslrl_outcome_name(sslrl_outcome o)
{
    static const char *names[SSLRL_OUTCOME_COUNT] = {
        "none", "goal", "wide", "out", "keeper", "short", "robot_out", "defense", "timeout",
    };
    return (unsigned)o < SSLRL_OUTCOME_COUNT ? names[o] : "unknown";
}

/* ---- creation ----------------------------------------------------------------- */

static void add_wall(sslrl_world *w, double cx, double cy, double lx, double ly)
{
    double h = w->p.robot_height;
    dGeomID g = dCreateBox(0, lx, ly, h);
    dGeomSetPosition(g, cx, cy, h / 2);
    w->walls[w->n_walls++] = g;
}

static dBodyID make_robot(sslrl_world *w, dGeomID *geom)
{
    dBodyID b = dBodyCreate(w->world);
    dBodySetKinematic(b);
    *geom = dCreateCylinder(0, w->p.robot_radius, w->p.robot_height);
    dGeomSetBody(*geom, b);
    dBodySetPosition(b, 0, 0, w->p.robot_height / 2);
    return b;
}

int sslrl_world_create(const sslrl_world_params *p, sslrl_world **out)
{
    if (!out || sslrl_world_params_check(p) != SSLRL_OK)
        return SSLRL_EINVAL;
    sslrl_world *w = calloc(1, sizeof *w);
    if (!w)
        return SSLRL_ENOMEM;
    ode_thread();
    w->p = *p;
    w->n_sub = (int)floor(p->decision_step / p->substep + 0.5);
    w->n_step = w->n_sub;
    w->world = dWorldCreate();
    dWorldSetGravity(w->world, 0, 0, 0);
    dWorldSetAutoDisableFlag(w->world, 0);
    w->threading = dThreadingAllocateSelfThreadedImplementation();
    dWorldSetStepThreadingImplementation(w->world, dThreadingImplementationGetFunctions(w->threading),
                                         w->threading);
    w->contacts = dJointGroupCreate(0);

    dMass m;
    w->ball = dBodyCreate(w->world);
    dMassSetSphereTotal(&m, p->ball_mass, p->ball_radius);
    dBodySetMass(w->ball, &m);
    w->gball = dCreateSphere(0, p->ball_radius);
    dGeomSetBody(w->gball, w->ball);
    w->robot = make_robot(w, &w->grobot);
    w->keeper = make_robot(w, &w->gkeeper);
    w->reach = sslrl__body_reach(p);
    const double wheel[4] = {p->wheel_front_angle, -p->wheel_front_angle, p->wheel_back_angle,
                             -p->wheel_back_angle};
    for (int i = 0; i < 4; i++) {
        w->wheel_c[i] = cos(wheel[i]);
        w->wheel_s[i] = sin(wheel[i]);
    }

    /* Goals at both ends (posts are the front faces of the side walls),
     * then the boundary walls. */
    const sslrl_field *f = &p->field;
    double t = f->goal_wall, gx = f->length / 2, gw = f->goal_width / 2;
    for (int side = -1; side <= 1; side += 2) {
        add_wall(w, side * (gx + f->goal_depth + t / 2), 0, t, 2 * gw + 2 * t);
        add_wall(w, side * (gx + f->goal_depth / 2), gw + t / 2, f->goal_depth, t);
        add_wall(w, side * (gx + f->goal_depth / 2), -(gw + t / 2), f->goal_depth, t);
    }
    double bx = gx + f->boundary, by = f->width / 2 + f->boundary;
    add_wall(w, bx + t / 2, 0, t, 2 * by + 2 * t);
    add_wall(w, -(bx + t / 2), 0, t, 2 * by + 2 * t);
    add_wall(w, 0, by + t / 2, 2 * bx + 2 * t, t);
    add_wall(w, 0, -(by + t / 2), 2 * bx + 2 * t, t);

    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.ball[0] = 0.5;
    s.robot[0] = -0.5;
    s.touch_time = -1;
    sslrl_world_set_state(w, &s);
    *out = w;
    return SSLRL_OK;
}

void sslrl_world_destroy(sslrl_world *w)
{
    if (!w)
        return;
    ode_thread();
    for (int i = 0; i < w->n_walls; i++)
        dGeomDestroy(w->walls[i]);
    dGeomDestroy(w->gball);
    dGeomDestroy(w->grobot);
    dGeomDestroy(w->gkeeper);
    dJointGroupDestroy(w->contacts);
    dWorldSetStepThreadingImplementation(w->world, NULL, NULL);
    dThreadingFreeImplementation(w->threading);
    dWorldDestroy(w->world);
    free(w);
}

const sslrl_world_params *sslrl_world_params_of(const sslrl_world *w) { return &w->p; }
int sslrl_world_substeps(const sslrl_world *w) { return w->n_sub; }

int sslrl__world_set_hold(sslrl_world *w, int hold)
{
    if (hold < 1 || hold * w->n_sub > SSLRL_MAX_SUBSTEPS)
        return SSLRL_EINVAL;
    w->n_step = hold * w->n_sub;
    return SSLRL_OK;
}

int sslrl__world_step_substeps(const sslrl_world *w) { return w->n_step; }

/* ---- state -------------------------------------------------------------------- */

static int finite_n(const double *v, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* Every number finite and every code in range. */
static int state_ok(const sslrl_state *s)
{
    return s && finite_n(s->ball, 4) && finite_n(s->robot, 3) && finite_n(s->robot_vel, 3) &&
           finite_n(s->ball_roll, 2) && finite_n(s->keeper, 4) && finite_n(s->keeper_home, 2) && isfinite(s->time) &&
           isfinite(s->touch_time) && s->keeper_mode >= SSLRL_KEEPER_NONE &&
           s->keeper_mode <= SSLRL_KEEPER_SMARTER && s->outcome >= 0 &&
           s->outcome < SSLRL_OUTCOME_COUNT;
}

int sslrl_world_set_state(sslrl_world *w, const sslrl_state *s)
{
    if (!w || !state_ok(s))
        return SSLRL_EINVAL;
    w->s = *s;
    return SSLRL_OK;
}

void sslrl_world_get_state(const sslrl_world *w, sslrl_state *s) { *s = w->s; }

/* Inside the boundary walls (on them counts as inside). */
static int in_walls(const sslrl_field *f, double x, double y)
{
    return fabs(x) <= f->length / 2 + f->boundary && fabs(y) <= f->width / 2 + f->boundary;
}

int sslrl_state_check(const sslrl_world_params *p, const sslrl_state *s, sslrl_outcome *outcome)
{
    if (!p || !outcome || !state_ok(s) || s->time < 0 ||
        (s->touch_time >= 0 && s->touch_time > s->time))
        return SSLRL_EINVAL;
    const sslrl_field *f = &p->field;
    if (s->keeper_mode != SSLRL_KEEPER_NONE &&
        (!in_walls(f, s->keeper[0], s->keeper[1]) ||
         !in_walls(f, s->keeper_home[0], s->keeper_home[1])))
        return SSLRL_EINVAL;
    sslrl_outcome o = ball_rule(f, s);
    *outcome = o != SSLRL_OUTCOME_NONE ? o : robot_rule(p, s);
    return SSLRL_OK;
}

void sslrl_state_assume_rolling(sslrl_state *s)
{
    s->ball_roll[0] = s->ball[2];
    s->ball_roll[1] = s->ball[3];
}

void sslrl_state_mirror(const sslrl_state *in, sslrl_state *out)
{
    sslrl_state s = *in;
    for (int i = 0; i < 4; i++) {
        s.ball[i] = -s.ball[i];
        s.keeper[i] = -s.keeper[i];
    }
    s.robot[0] = -s.robot[0];
    s.robot[1] = -s.robot[1];
    s.robot[2] = sslrl_wrap_angle(s.robot[2] + M_PI);
    s.robot_vel[0] = -s.robot_vel[0];
    s.robot_vel[1] = -s.robot_vel[1];
    s.keeper_home[0] = -s.keeper_home[0];
    s.keeper_home[1] = -s.keeper_home[1];
    s.ball_roll[0] = -s.ball_roll[0];
    s.ball_roll[1] = -s.ball_roll[1];
    *out = s;
}

/* ---- the keeper ------------------------------------------------------------------ */

/* How far from the goal's centre line the confined keeper's centre can go:
 * to the posts in the paper's model (its keeper as the paper has it); in
 * the SSL model its body stops at them (grSim's goal posts stop its robot
 * 0.09 m from them). */
static double confined_reach(const sslrl_world_params *p)
{
    const double gw = p->field.goal_width / 2;
    if (p->robot_model != SSLRL_ROBOT_SSL)
        return gw;
    return gw > p->robot_radius ? gw - p->robot_radius : 0.0; /* a goal narrower than the body: its centre */
}

/* Where the keeper wants to be now. */
static void keeper_target(const sslrl_world_params *p, const sslrl_state *s, double tgt[2])
{
    const sslrl_field *f = &p->field;
    double gx = f->length / 2, reach = confined_reach(p);
    const double *b = s->ball;
    int react = s->touch_time >= 0 && s->time >= s->touch_time + p->keeper_reaction - 1e-12;
    if (s->keeper_mode == SSLRL_KEEPER_CONFINED) {
        double y = s->keeper_home[1];
        if (react) {
            y = b[1];
            if (b[2] > 1e-9 && b[0] < gx)
                y = b[1] + b[3] * (gx - b[0]) / b[2];
        }
        tgt[0] = s->keeper_home[0];
        tgt[1] = y < -reach ? -reach : y > reach ? reach : y;
        return;
    }
    /* Smarter keeper. Before the touch: the border point on the ball-goal
     * line. After: the point of the ball's path closest to the keeper. */
    double px = b[0], py = b[1];
    double sp2 = b[2] * b[2] + b[3] * b[3];
    if (react && sp2 > 1e-12) {
        double u = ((s->keeper[0] - b[0]) * b[2] + (s->keeper[1] - b[1]) * b[3]) / sp2;
        if (u < 0)
            u = 0;
        px = b[0] + u * b[2];
        py = b[1] + u * b[3];
        if (sslrl_field_in_defense(f, px, py)) {
            tgt[0] = px;
            tgt[1] = py;
            return;
        }
    }
    if (sslrl_field_defense_border(f, px, py, &tgt[0], &tgt[1]) != SSLRL_OK) {
        tgt[0] = px; /* the ball itself is in the area: go for it */
        tgt[1] = py;
    }
}

/* The velocity the keeper wants over the next dt: towards its target at
 * the braking profile's speed (it can stop there at keeper_max_accel),
 * within keeper_max_speed and no further than the target in dt. */
static void keeper_wish(const sslrl_world_params *p, const sslrl_state *s, double dt, double vdes[2])
{
    double tgt[2];
    keeper_target(p, s, tgt);
    const double *k = s->keeper;
    double dx = tgt[0] - k[0], dy = tgt[1] - k[1];
    double d = sqrt(dx * dx + dy * dy);
    vdes[0] = vdes[1] = 0;
    if (d > 1e-6) {
        double sp = sqrt(2 * p->keeper_max_accel * d);
        if (sp > p->keeper_max_speed)
            sp = p->keeper_max_speed;
        if (sp * dt > d)
            sp = d / dt;
        vdes[0] = sp * dx / d;
        vdes[1] = sp * dy / d;
    }
}

/* One substep of keeper motion: accelerate towards the target with a
 * braking profile, within the speed and acceleration limits. */
static void keeper_move(const sslrl_world_params *p, sslrl_state *s, double dt)
{
    double vdes[2];
    keeper_wish(p, s, dt, vdes);
    double *k = s->keeper;
    double ax = vdes[0] - k[2], ay = vdes[1] - k[3];
    double a = sqrt(ax * ax + ay * ay), amax = p->keeper_max_accel * dt;
    if (a > amax) {
        ax *= amax / a;
        ay *= amax / a;
    }
    k[2] += ax;
    k[3] += ay;
    if (s->keeper_mode == SSLRL_KEEPER_CONFINED)
        k[2] = 0;
}

/* The keeper queries' common start: (0, 0) into vel, and whether there
 * is a keeper to ask about. */
static int keeper_query(const sslrl_world_params *p, const sslrl_state *s, double dt, double vel[2])
{
    vel[0] = vel[1] = 0;
    return p && s && s->keeper_mode != SSLRL_KEEPER_NONE && dt > 0;
}

void sslrl_world_keeper_velocity(const sslrl_world_params *p, const sslrl_state *s, double dt,
                                 double vel[2])
{
    if (!keeper_query(p, s, dt, vel))
        return;
    sslrl_state k = *s;
    keeper_move(p, &k, dt);
    vel[0] = k.keeper[2];
    vel[1] = k.keeper[3];
}

void sslrl_world_keeper_command(const sslrl_world_params *p, const sslrl_state *s, double dt,
                                double vel[2])
{
    if (keeper_query(p, s, dt, vel))
        keeper_wish(p, s, dt, vel);
}

/* Moves the keeper by its velocity; a keeper that would leave its ground
 * (the goal mouth for the confined one, the defense area for the smarter
 * one) stops at its edge instead: the confined one stops, the smarter one
 * loses only the part of its velocity that points out of the area and
 * slides on along the border, as a robot would. */
static void keeper_advance(const sslrl_world_params *p, sslrl_state *s, double dt)
{
    double *k = s->keeper, reach = confined_reach(p);
    double x = k[0] + k[2] * dt, y = k[1] + k[3] * dt;
    if (s->keeper_mode == SSLRL_KEEPER_SMARTER && !sslrl_field_in_defense(&p->field, x, y)) {
        double bx, by;
        sslrl_field_defense_border(&p->field, x, y, &bx, &by);
        /* keep the velocity along the border, lose the part across it */
        double nx = x - bx, ny = y - by, nn = sqrt(nx * nx + ny * ny);
        if (nn > 1e-12) {
            nx /= nn;
            ny /= nn;
            double vn = k[2] * nx + k[3] * ny;
            if (vn > 0) {
                k[2] -= vn * nx;
                k[3] -= vn * ny;
            }
        } else {
            k[2] = k[3] = 0;
        }
        x = bx;
        y = by;
    } else if (s->keeper_mode == SSLRL_KEEPER_CONFINED && fabs(y) > reach) {
        y = y > 0 ? reach : -reach;
        k[3] = 0;
    }
    k[0] = x;
    k[1] = y;
}

void sslrl_world_keeper_move(const sslrl_world_params *p, sslrl_state *s, double dt)
{
    double unused[2];
    if (!keeper_query(p, s, dt, unused))
        return;
    keeper_move(p, s, dt);
    keeper_advance(p, s, dt);
}

/* ---- stepping -------------------------------------------------------------------------- */

static int collide_ball(sslrl_world *w, dGeomID other, dBodyID body, double bounce)
{
    dContact c[MAX_CONTACTS];
    int n = dCollide(w->gball, other, MAX_CONTACTS, &c[0].geom, sizeof(dContact));
    for (int i = 0; i < n; i++) {
        c[i].surface.mode = dContactBounce;
        c[i].surface.mu = 0;
        c[i].surface.bounce = bounce;
        c[i].surface.bounce_vel = 0.01;
        dJointID j = dJointCreateContact(w->world, w->contacts, &c[i]);
        dJointAttach(j, w->ball, body);
    }
    return n;
}

static void place_kinematic(dBodyID b, double x, double y, double z, double vx, double vy)
{
    dBodySetPosition(b, x, y, z);
    dBodySetLinearVel(b, vx, vy, 0);
    dBodySetAngularVel(b, 0, 0, 0);
}

/* Places the ball's body at the state's ball for a collision test or a
 * step, unless *set says it is there already. */
static void place_ball(sslrl_world *w, int *set)
{
    if (*set)
        return;
    dBodySetPosition(w->ball, w->s.ball[0], w->s.ball[1], w->p.ball_radius);
    dBodySetLinearVel(w->ball, w->s.ball[2], w->s.ball[3], 0);
    *set = 1;
}

/* The SSL robot at substep k of a path (sslrl__robot_paths()): its place
 * at the substep's start and its mean velocity over the substep. */
static void path_substep(const double *xy, const double *vxy, int k, double at[2], double rv[2])
{
    const double *v = &vxy[2 * k];
    at[0] = xy[2 * k];
    at[1] = xy[2 * k + 1];
    rv[0] = 0.5 * (v[0] + v[2]);
    rv[1] = 0.5 * (v[1] + v[3]);
}

/* Ball terminal checks after a substep. */
static void ball_checks(const sslrl_world_params *p, sslrl_state *s, int hit_keeper)
{
    sslrl_outcome o = hit_keeper ? SSLRL_OUTCOME_KEEPER : ball_rule(&p->field, s);
    if (o != SSLRL_OUTCOME_NONE)
        s->outcome = o;
}

/* One touch of the ball (a circle of radius r in the ground plane, its
 * centre at (bx, by) in the robot's frame) with a box of the SSL body
 * centred at (cx, cy), its own x axis along (ca, sa), half sides hx, hy:
 * the outward normal (robot frame) and depth. Returns 1 if they overlap. */
static int touch_box(double bx, double by, double r, double cx, double cy, double ca, double sa,
                     double hx, double hy, double n[2], double *depth)
{
    double u = (bx - cx) * ca + (by - cy) * sa, v = -(bx - cx) * sa + (by - cy) * ca;
    double nu, nv;
    if (fabs(u) <= hx && fabs(v) <= hy) { /* the centre inside: out the nearer side */
        if (hx - fabs(u) <= hy - fabs(v)) {
            nu = u >= 0 ? 1 : -1;
            nv = 0;
            *depth = r + hx - fabs(u);
        } else {
            nu = 0;
            nv = v >= 0 ? 1 : -1;
            *depth = r + hy - fabs(v);
        }
    } else {
        double eu = u - fmax(-hx, fmin(hx, u)), ev = v - fmax(-hy, fmin(hy, v));
        double d = sqrt(eu * eu + ev * ev);
        if (d >= r)
            return 0;
        nu = eu / d;
        nv = ev / d;
        *depth = r - d;
    }
    n[0] = nu * ca - nv * sa;
    n[1] = nu * sa + nv * ca;
    return 1;
}

/* An ODE contact of the ball with the SSL agent's body: outward normal
 * (nx, ny) in the field frame, depth, friction mu. */
static void add_robot_contact(sslrl_world *w, double nx, double ny, double depth, double mu)
{
    const sslrl_world_params *p = &w->p;
    const double *ball = w->s.ball, r = p->ball_radius;
    dContact ct;
    memset(&ct, 0, sizeof ct);
    ct.geom.pos[0] = ball[0] - nx * r;
    ct.geom.pos[1] = ball[1] - ny * r;
    ct.geom.pos[2] = r;
    ct.geom.normal[0] = nx;
    ct.geom.normal[1] = ny;
    ct.geom.depth = depth;
    ct.geom.g1 = w->gball;
    ct.geom.g2 = w->grobot;
    ct.surface.mode = dContactBounce | dContactApprox1;
    ct.surface.mu = mu;
    ct.surface.bounce = p->robot_restitution;
    ct.surface.bounce_vel = 0.01;
    dJointID j = dJointCreateContact(w->world, w->contacts, &ct);
    dJointAttach(j, w->ball, w->robot);
}

/* The closed SSL body (capture_distance 0, the SSL body of weights format
 * 2): a cylinder of robot_radius cut flat at kicker_distance. Fills the
 * outward normal (field frame) and depth; returns 1 if the ball overlaps. */
static int closed_body_touch(const sslrl_world_params *p, double dx, double dy, double c,
                             double sn, double n[2], double *depth)
{
    double d2 = dx * dx + dy * dy, R = p->robot_radius, reach = R + p->ball_radius;
    if (d2 >= reach * reach || d2 <= 0)
        return 0;
    double d = sqrt(d2);
    double lx = dx * c + dy * sn, ly = -dx * sn + dy * c, F = p->kicker_distance;
    if (R * lx <= F * d) { /* the round part */
        n[0] = dx / d;
        n[1] = dy / d;
        *depth = reach - d;
        return 1;
    }
    /* the flat front, or one of its corners */
    double half = sqrt(R * R - F * F), nx, ny, dist;
    if (lx >= F && fabs(ly) <= half) {
        nx = 1;
        ny = 0;
        dist = lx - F;
    } else {
        double cy = ly >= 0 ? half : -half, ex = lx - F, ey = ly - cy;
        dist = sqrt(ex * ex + ey * ey);
        if (dist <= 0)
            return 0;
        nx = ex / dist;
        ny = ey / dist;
    }
    if (dist >= p->ball_radius)
        return 0;
    n[0] = nx * c - ny * sn;
    n[1] = nx * sn + ny * c;
    *depth = p->ball_radius - dist;
    return 1;
}

/* The open SSL body, grSim's as a ball meets it (docs/MODEL.md): the
 * chassis passes over the ball; what it meets is the kicker plate (its
 * front face at kicker_distance; the box reaches back to the centre: a
 * simplification, grSim's plate is 5 mm thick, so a ball under the body
 * 60-90 degrees off the heading stops up to 4 mm further out here), four
 * wheels (thin boxes whose outer faces stand at
 * robot_radius) and, between the wheels, the underside, where a ball stops
 * at capture_distance from the centre. Fills up to 6 touches (outward
 * normals in the field frame, depths, frictions); returns how many. */
static int open_body_touches(const sslrl_world *w, double dx, double dy, double c, double sn,
                             double n[6][2], double depth[6], double mu[6])
{
    const sslrl_world_params *p = &w->p;
    const double r = p->ball_radius;
    if (dx * dx + dy * dy >= w->reach * w->reach)
        return 0;
    double bx = dx * c + dy * sn, by = -dx * sn + dy * c, ln[6][2];
    int k = 0;
    double F = p->kicker_distance;
    if (touch_box(bx, by, r, F / 2, 0, 1, 0, F / 2, p->kicker_half_width, ln[k], &depth[k]))
        mu[k++] = p->robot_friction;
    const double wc = p->robot_radius - p->wheel_thickness / 2;
    for (int i = 0; i < 4; i++) {
        double ca = w->wheel_c[i], sa = w->wheel_s[i];
        if (touch_box(bx, by, r, wc * ca, wc * sa, ca, sa, p->wheel_thickness / 2,
                      p->wheel_half_chord, ln[k], &depth[k]))
            mu[k++] = p->wheel_friction;
    }
    double d = sqrt(bx * bx + by * by);
    if (d < p->capture_distance && d > 0) {
        ln[k][0] = bx / d;
        ln[k][1] = by / d;
        depth[k] = p->capture_distance - d;
        mu[k++] = p->wheel_friction;
    }
    for (int i = 0; i < k; i++) {
        n[i][0] = ln[i][0] * c - ln[i][1] * sn;
        n[i][1] = ln[i][0] * sn + ln[i][1] * c;
    }
    return k;
}

/* Is the ball close enough to (x, y) that a body of this reach (centre
 * distance, sslrl__body_reach()) there may touch it? */
static int near_body(double reach, const double *ball, double x, double y)
{
    double dx = ball[0] - x, dy = ball[1] - y, r = reach + 0.05;
    return dx * dx + dy * dy < r * r;
}

/* The parts of the SSL agent's body that push the ball (x, y, vx, vy)
 * over one substep, the body standing at `at` with its heading's cosine
 * and sine (c, sn) and moving at the translation velocity rv: those the
 * ball overlaps and is not already leaving (a separating contact pushes
 * nothing). The heading is the decision step's first (the body's
 * orientation is sampled once a step, like the kick, so turning within a
 * step moves no ball and every turning rate of a translation shares one
 * rollout). Fills their outward normals (field frame), depths and
 * frictions; returns how many. */
static int ssl_pushes(const sslrl_world *w, const double ball[4], const double at[2], double c,
                      double sn, const double rv[2], double n[6][2], double depth[6], double mu[6])
{
    const sslrl_world_params *p = &w->p;
    if (!near_body(w->reach, ball, at[0], at[1]))
        return 0;
    double dx = ball[0] - at[0], dy = ball[1] - at[1];
    mu[0] = p->robot_friction;
    int k = p->capture_distance > 0 ? open_body_touches(w, dx, dy, c, sn, n, depth, mu)
                                    : closed_body_touch(p, dx, dy, c, sn, n[0], &depth[0]);
    int made = 0;
    for (int i = 0; i < k; i++) {
        if ((ball[2] - rv[0]) * n[i][0] + (ball[3] - rv[1]) * n[i][1] > 0)
            continue;
        n[made][0] = n[i][0];
        n[made][1] = n[i][1];
        depth[made] = depth[i];
        mu[made++] = mu[i];
    }
    return made;
}

int sslrl__world_ssl_pushes(const sslrl_world *w, const double ball[4], const double *xy,
                            const double *vxy, int k, double c, double sn)
{
    double at[2], rv[2], n[6][2], depth[6], mu[6];
    path_substep(xy, vxy, k, at, rv);
    return ssl_pushes(w, ball, at, c, sn, rv, n, depth, mu) > 0;
}

/* The SSL agent's contact with the ball: an ODE contact for every part of
 * the body that pushes it (ssl_pushes()); returns how many. */
static int ssl_robot_contact(sslrl_world *w, const double at[2], double c, double sn,
                             const double rv[2])
{
    double n[6][2], depth[6], mu[6];
    int made = ssl_pushes(w, w->s.ball, at, c, sn, rv, n, depth, mu);
    if (made > 0)
        place_kinematic(w->robot, at[0], at[1], w->p.robot_height / 2, rv[0], rv[1]);
    for (int i = 0; i < made; i++)
        add_robot_contact(w, n[i][0], n[i][1], depth[i], mu[i]);
    return made;
}

/* The SSL ball's own velocity change over one substep (ground friction and
 * drag, contacts aside), and the new rolling velocity of its spin. A
 * sliding ball (velocity apart from its rolling velocity) slows by
 * ball_slide_decel while its spin catches up ball_spin_gain times as
 * fast; a rolling one slows by ball_decel; both lose ball_drag * speed. */
static void ssl_ball_friction(const sslrl_world_params *p, const sslrl_state *s, double dv[2],
                              double roll[2])
{
    const double dt = p->substep, *v = &s->ball[2], *u = s->ball_roll;
    double sx = v[0] - u[0], sy = v[1] - u[1], slip = sqrt(sx * sx + sy * sy);
    double sp = sqrt(v[0] * v[0] + v[1] * v[1]);
    double g = p->ball_spin_gain, as = p->ball_slide_decel * dt;
    if (slip > 1e-9) {
        if (slip <= (1 + g) * as) { /* rolls before the substep ends */
            roll[0] = (g * v[0] + u[0]) / (1 + g);
            roll[1] = (g * v[1] + u[1]) / (1 + g);
            dv[0] = roll[0] - v[0];
            dv[1] = roll[1] - v[1];
        } else {
            dv[0] = -as * sx / slip - p->ball_drag * dt * v[0];
            dv[1] = -as * sy / slip - p->ball_drag * dt * v[1];
            roll[0] = u[0] + g * as * sx / slip;
            roll[1] = u[1] + g * as * sy / slip;
        }
        return;
    }
    double dec = (p->ball_decel + p->ball_drag * sp) * dt;
    if (sp <= dec) {
        dv[0] = -v[0];
        dv[1] = -v[1];
    } else {
        dv[0] = -dec * v[0] / sp;
        dv[1] = -dec * v[1] / sp;
    }
    roll[0] = v[0] + dv[0];
    roll[1] = v[1] + dv[1];
}

/* The paper model's ball force for one substep: constant rolling
 * deceleration, or a stop when the ball would turn back. */
static void paper_ball_friction(sslrl_world *w, int kicking)
{
    const sslrl_world_params *p = &w->p;
    const double *b = w->s.ball;
    double sp = sqrt(b[2] * b[2] + b[3] * b[3]);
    if (sp <= 0)
        return;
    if (sp <= p->ball_decel * p->substep && !kicking) {
        dBodySetLinearVel(w->ball, 0, 0, 0);
    } else {
        double fr = p->ball_mass * p->ball_decel / sp;
        dBodyAddForce(w->ball, -fr * b[2], -fr * b[3], 0);
    }
}

/* The SSL kick: grSim's, the ball's velocity set at once to kick_speed
 * along the heading, less kick_damp of its own speed along it; its
 * sideways speed and its spin stay. */
static void ssl_kick(const sslrl_world_params *p, sslrl_state *s, double heading)
{
    double dx = cos(heading), dy = sin(heading);
    double vn = s->ball[2] * dx + s->ball[3] * dy, vt = -s->ball[2] * dy + s->ball[3] * dx;
    double along = p->kick_speed - p->kick_damp * vn;
    s->ball[2] = along * dx - vt * dy;
    s->ball[3] = along * dy + vt * dx;
}

/* Where a step resumes: at substep k0 of the step begun in *from, w->s
 * the state at that substep's start; the SSL robot's path over the whole
 * step (places and velocities at each substep's start and after the
 * last, from sslrl__robot_paths(); its turning is not needed: contacts
 * take the step's first heading). */
typedef struct resume_at {
    const sslrl_state *from;
    int k0;
    const double *xy, *vxy;
} resume_at;

/* Runs the substeps of one decision; returns how many ran (counting the
 * k0 skipped when resuming). with_robot = 0 leaves the agent out of the
 * ball's collisions (the ghost rollout). Writes the ball's position and
 * (states, may be NULL) the whole state at each substep's start.
 * w->min_gap2 keeps the smallest squared ball-agent distance at a
 * substep's start. A resumed step has no kick. */
static int run_substeps(sslrl_world *w, const sslrl_command *c, int with_robot, double *ball_xy,
                        sslrl_state *states, const resume_at *at0)
{
    const sslrl_world_params *p = &w->p;
    sslrl_state *s = &w->s;
    const double dt = p->substep;
    const int ssl = p->robot_model == SSLRL_ROBOT_SSL;
    const sslrl_state from = at0 ? *at0->from : *s;
    double vel[3], pose[3] = {from.robot[0], from.robot[1], from.robot[2]};
    double rvel[3] = {from.robot_vel[0], from.robot_vel[1], from.robot_vel[2]};
    sslrl__command_velocity(from.robot[2], c, vel);
    /* the SSL body's contacts keep the step's first heading */
    const double body_c = ssl ? cos(from.robot[2]) : 0, body_s = ssl ? sin(from.robot[2]) : 0;

    /* The kick: decided once, at the start of the step. */
    int kick_sub = 0;
    double kick_fx = 0, kick_fy = 0;
    if (!at0 && with_robot && c->kick && !s->kicked &&
        sslrl_world_ball_at_kicker(p, from.robot, s->ball)) {
        if (ssl) {
            ssl_kick(p, s, from.robot[2]);
        } else {
            int n_kick = (int)ceil(p->kick_duration / dt - 1e-9);
            double dv = p->kick_force * p->kick_duration / p->ball_mass;
            double hx = cos(from.robot[2]), hy = sin(from.robot[2]);
            double u = s->ball[2] * hx + s->ball[3] * hy;
            double v2 = s->ball[2] * s->ball[2] + s->ball[3] * s->ball[3];
            double vm = p->ball_max_speed;
            double disc = u * u - v2 + vm * vm;
            double dv_max = disc > 0 ? -u + sqrt(disc) : 0;
            if (dv > dv_max)
                dv = dv_max > 0 ? dv_max : 0;
            double force = dv * p->ball_mass / (n_kick * dt);
            kick_fx = force * hx;
            kick_fy = force * hy;
            kick_sub = n_kick;
        }
        s->kicked = 1;
        if (s->touch_time < 0)
            s->touch_time = s->time;
    }

    int k;
    for (k = at0 ? at0->k0 : 0; k < w->n_step && s->outcome == SSLRL_OUTCOME_NONE; k++) {
        if (ball_xy) {
            ball_xy[2 * k] = s->ball[0];
            ball_xy[2 * k + 1] = s->ball[1];
        }
        if (states)
            states[k] = *s;
        /* The robot over this substep: where it starts, how fast it goes. */
        double rv[3] = {vel[0], vel[1], vel[2]}, at[3];
        if (ssl && at0) {
            path_substep(at0->xy, at0->vxy, k, at, rv);
        } else if (ssl) {
            memcpy(at, pose, sizeof at);
            double nv[3] = {rvel[0], rvel[1], rvel[2]};
            ssl_robot_substep(p, vel, pose, nv);
            for (int i = 0; i < 3; i++)
                rv[i] = 0.5 * (rvel[i] + nv[i]);
            memcpy(rvel, nv, sizeof rvel);
        } else {
            sslrl_world_robot_pose(from.robot, c, k * dt, at);
            rv[0] = vel[0];
            rv[1] = vel[1];
        }
        int has_keeper = s->keeper_mode != SSLRL_KEEPER_NONE;
        if (has_keeper)
            keeper_move(p, s, dt);
        /* ODE's bodies are placed where ODE meets them: in a collision test
         * or a step (the paper model's ball always: its free step below
         * reads it back). */
        int ball_set = 0;
        if (!ssl)
            place_ball(w, &ball_set);

        /* Contacts. Only a ball near a goal line can reach a wall or post
         * before the state turns terminal, and only one near a body can
         * touch it: elsewhere ODE would find no contact. */
        int n_contacts = 0;
        if (fabs(s->ball[0]) > p->field.length / 2 - 0.1 || fabs(s->ball[1]) > p->field.width / 2 - 0.1) {
            place_ball(w, &ball_set);
            for (int i = 0; i < w->n_walls; i++)
                n_contacts += collide_ball(w, w->walls[i], NULL, p->wall_restitution);
        }
        int hit_robot = 0;
        double gx = s->ball[0] - at[0], gy = s->ball[1] - at[1];
        if (gx * gx + gy * gy < w->min_gap2)
            w->min_gap2 = gx * gx + gy * gy;
        if (with_robot && near_body(w->reach, s->ball, at[0], at[1])) {
            if (ssl) {
                hit_robot = ssl_robot_contact(w, at, body_c, body_s, rv);
            } else {
                place_kinematic(w->robot, at[0], at[1], p->robot_height / 2, rv[0], rv[1]);
                hit_robot = collide_ball(w, w->grobot, w->robot, p->robot_restitution);
            }
        }
        int hit_keeper = 0;
        if (has_keeper && near_body(p->robot_radius + p->ball_radius, s->ball, s->keeper[0], s->keeper[1])) {
            place_ball(w, &ball_set);
            place_kinematic(w->keeper, s->keeper[0], s->keeper[1], p->robot_height / 2, s->keeper[2],
                            s->keeper[3]);
            hit_keeper = collide_ball(w, w->gkeeper, w->keeper, p->robot_restitution);
        }
        n_contacts += hit_robot + hit_keeper;
        if (n_contacts > 0)
            place_ball(w, &ball_set);
        if (hit_robot && s->touch_time < 0)
            s->touch_time = s->time;

        if (ssl) {
            double dv[2], roll[2];
            ssl_ball_friction(p, s, dv, roll);
            s->ball_roll[0] = roll[0];
            s->ball_roll[1] = roll[1];
            if (n_contacts == 0) {
                /* No contact: the free motion ODE would integrate. */
                s->ball[2] += dv[0];
                s->ball[3] += dv[1];
                s->ball[0] += s->ball[2] * dt;
                s->ball[1] += s->ball[3] * dt;
            } else {
                dBodyAddForce(w->ball, p->ball_mass * dv[0] / dt, p->ball_mass * dv[1] / dt, 0);
            }
        } else {
            paper_ball_friction(w, k < kick_sub);
            if (k < kick_sub)
                dBodyAddForce(w->ball, kick_fx, kick_fy, 0);
        }

        if (!ssl && n_contacts == 0 && !w->ode_free_ball) {
            /* No contact: the step ODE's dWorldStep takes for a lone body
             * without gravity, joints or turning (v += (h / m) F, x += h v),
             * the same bits (tests/test_world.c compares the two). */
            const dReal *bv = dBodyGetLinearVel(w->ball), *bf = dBodyGetForce(w->ball);
            const double h_inv_m = dt * (1.0 / p->ball_mass);
            s->ball[2] = bv[0] + h_inv_m * bf[0];
            s->ball[3] = bv[1] + h_inv_m * bf[1];
            s->ball[0] += dt * s->ball[2];
            s->ball[1] += dt * s->ball[3];
            dBodySetForce(w->ball, 0, 0, 0);
        } else if (!ssl || n_contacts > 0) {
            /* a kinematic body the ball does not touch need not be stepped
             * (ODE would only move it; every substep places it again) */
            hit_robot ? dBodyEnable(w->robot) : dBodyDisable(w->robot);
            hit_keeper ? dBodyEnable(w->keeper) : dBodyDisable(w->keeper);
            dWorldStep(w->world, dt);
            dJointGroupEmpty(w->contacts);
            const dReal *bp = dBodyGetPosition(w->ball);
            const dReal *bv = dBodyGetLinearVel(w->ball);
            s->ball[0] = bp[0];
            s->ball[1] = bp[1];
            s->ball[2] = bv[0];
            s->ball[3] = bv[1];
            dBodySetQuaternion(w->ball, (dQuaternion){1, 0, 0, 0});
            dBodySetAngularVel(w->ball, 0, 0, 0);
            dBodySetForce(w->ball, 0, 0, 0);
            dBodySetTorque(w->ball, 0, 0, 0);
        }
        if (has_keeper)
            keeper_advance(p, s, dt);
        s->time += dt;
        ball_checks(p, s, hit_keeper);
    }
    return k;
}

int sslrl_world_step(sslrl_world *w, const sslrl_command *c)
{
    if (!w || !c || !isfinite(c->theta) || !isfinite(c->v) || !isfinite(c->omega))
        return SSLRL_EINVAL;
    w->last_n = 0;
    if (w->s.outcome != SSLRL_OUTCOME_NONE)
        return SSLRL_OK;
    ode_thread();
    const sslrl_state from = w->s;
    w->last_n = run_substeps(w, c, 1, NULL, NULL, NULL);
    sslrl__finish_robot(&w->p, &w->s, &from, c, w->last_n);
    return SSLRL_OK;
}

int sslrl__world_step_resume(sslrl_world *w, const sslrl_state *from, const sslrl_command *c, int k0,
                             const sslrl_state *at, const double *xy, const double *vxy)
{
    if (!w || !from || !c || !at || !xy || !vxy || c->kick || k0 < 0 || k0 >= w->n_step ||
        at->outcome != SSLRL_OUTCOME_NONE || from->outcome != SSLRL_OUTCOME_NONE)
        return SSLRL_EINVAL;
    ode_thread();
    const resume_at r = {from, k0, xy, vxy};
    w->s = *at;
    const int n = w->last_n = run_substeps(w, c, 1, NULL, NULL, &r);
    if (w->p.robot_model != SSLRL_ROBOT_SSL) {
        sslrl__finish_robot(&w->p, &w->s, from, c, n);
        return SSLRL_OK;
    }
    /* sslrl__finish_robot()'s motion: the translation is the path's */
    sslrl_state *s = &w->s;
    s->robot[0] = xy[2 * n];
    s->robot[1] = xy[2 * n + 1];
    s->robot_vel[0] = vxy[2 * n];
    s->robot_vel[1] = vxy[2 * n + 1];
    sslrl__ssl_turning(&w->p, from, c->omega, n, &s->robot[2], &s->robot_vel[2]);
    sslrl__robot_checks(&w->p, s);
    return SSLRL_OK;
}

void sslrl__world_reset_gap(sslrl_world *w) { w->min_gap2 = INFINITY; }
void sslrl__world_ode_free_ball(sslrl_world *w, int on) { w->ode_free_ball = on; }
double sslrl__world_min_gap2(const sslrl_world *w) { return w->min_gap2; }

int sslrl_world_step_ghost(sslrl_world *w, const sslrl_command *c, double *ball_xy, int *n_run)
{
    return sslrl__world_step_ghost_states(w, c, ball_xy, NULL, n_run);
}

int sslrl__world_step_ghost_states(sslrl_world *w, const sslrl_command *c, double *ball_xy,
                                   sslrl_state *states, int *n_run)
{
    if (!w || !c || !ball_xy || !n_run || !isfinite(c->theta) || !isfinite(c->v) ||
        !isfinite(c->omega))
        return SSLRL_EINVAL;
    memset(ball_xy, 0, sizeof(double) * 2 * (size_t)w->n_step);
    *n_run = 0;
    if (w->s.outcome != SSLRL_OUTCOME_NONE)
        return SSLRL_OK;
    ode_thread();
    sslrl_command still = *c;
    still.kick = 0;
    *n_run = run_substeps(w, &still, 0, ball_xy, states, NULL);
    return SSLRL_OK;
}

double sslrl__body_reach(const sslrl_world_params *p)
{
    double e = p->robot_radius;
    if (p->robot_model == SSLRL_ROBOT_SSL && p->capture_distance > 0) {
        e = fmax(e, hypot(p->robot_radius, p->wheel_half_chord));
        e = fmax(e, hypot(p->kicker_distance, p->kicker_half_width));
    }
    return e + p->ball_radius;
}

double sslrl__touch_distance(const sslrl_world_params *p)
{
    return sslrl__body_reach(p) + TOUCH_MARGIN;
}

int sslrl__world_last_substeps(const sslrl_world *w) { return w->last_n; }
