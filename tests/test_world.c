/* The ODE world: field geometry, kicks, rolling, terminal causes, keepers,
 * determinism, save/restore and threads. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/rng.h"
#include "sslrl/world.h"
#include "world_internal.h" /* sslrl__world_ode_free_ball */

static sslrl_world_params P;

static int setup(void **st)
{
    (void)st;
    sslrl_world_params_default(&P, SSLRL_FIELD_PAPER);
    return 0;
}

static sslrl_state base_state(void)
{
    sslrl_state s;
    memset(&s, 0, sizeof s);
    s.touch_time = -1;
    s.ball[0] = 1.0;
    s.robot[0] = -1.0;
    return s;
}

static sslrl_world *make(const sslrl_state *s)
{
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&P, &w), SSLRL_OK);
    assert_int_equal(sslrl_world_set_state(w, s), SSLRL_OK);
    return w;
}

/* Steps with the command until terminal or n steps; returns the state. */
static sslrl_state run(sslrl_world *w, const sslrl_command *c, int n)
{
    sslrl_state s;
    for (int i = 0; i < n; i++) {
        assert_int_equal(sslrl_world_step(w, c), SSLRL_OK);
        sslrl_world_get_state(w, &s);
        if (s.outcome)
            break;
    }
    sslrl_world_get_state(w, &s);
    return s;
}

/* A robot whose kicker touches the ball, facing direction h. */
static sslrl_state at_kicker(double bx, double by, double h)
{
    sslrl_state s = base_state();
    double d = P.robot_radius + P.ball_radius + 0.002;
    s.ball[0] = bx;
    s.ball[1] = by;
    s.robot[0] = bx - d * cos(h);
    s.robot[1] = by - d * sin(h);
    s.robot[2] = h;
    return s;
}

static void test_presets(void **st)
{
    (void)st;
    sslrl_field f;
    assert_int_equal(sslrl_field_preset_get(SSLRL_FIELD_PAPER, &f), SSLRL_OK);
    assert_true(f.length == 6.05 && f.width == 4.05 && f.goal_width == 0.70);
    assert_int_equal(f.defense_shape, SSLRL_DEFENSE_ROUNDED);
    /* 2012 defense area: r = 0.8 around the posts' stretch of 0.35 m. */
    assert_true(sslrl_field_in_defense(&f, 3.025 - 0.79, 0.0));
    assert_false(sslrl_field_in_defense(&f, 3.025 - 0.81, 0.0));
    assert_true(sslrl_field_in_defense(&f, 3.025 - 0.79, 0.175)); /* straight part */
    assert_false(sslrl_field_in_defense(&f, 3.025 - 0.79, 0.40));  /* beyond: the arc */
    assert_true(sslrl_field_in_defense(&f, 3.025, 0.175 + 0.79));
    assert_false(sslrl_field_in_defense(&f, 3.025, 0.175 + 0.81));
    assert_false(sslrl_field_in_defense(&f, -3.0, 0.0)); /* only the attacked goal */
    assert_int_equal(sslrl_field_preset_get(SSLRL_FIELD_DIV_B, &f), SSLRL_OK);
    assert_true(f.length == 9.0 && f.width == 6.0 && f.goal_width == 1.0);
    assert_true(sslrl_field_in_defense(&f, 4.5 - 0.99, 0.99));
    assert_false(sslrl_field_in_defense(&f, 4.5 - 1.01, 0.0));
    assert_false(sslrl_field_in_defense(&f, 4.0, 1.01));
    assert_int_equal(sslrl_field_preset_get(SSLRL_FIELD_DIV_A, &f), SSLRL_OK);
    assert_true(f.length == 12.0 && f.width == 9.0 && f.goal_width == 1.8);
    assert_true(sslrl_field_in_defense(&f, 6.0 - 1.79, 1.79));
    assert_false(sslrl_field_in_defense(&f, 6.0 - 1.81, 0.0));
    assert_int_equal(sslrl_field_preset_get((sslrl_field_preset)7, &f), SSLRL_EINVAL);
    sslrl_field_preset pr;
    assert_int_equal(sslrl_field_preset_parse("DivB", &pr), SSLRL_OK);
    assert_int_equal(pr, SSLRL_FIELD_DIV_B);
    assert_int_equal(sslrl_field_preset_parse("divc", &pr), SSLRL_EINVAL);
}

static void test_defense_border(void **st)
{
    (void)st;
    const sslrl_field *f = &P.field;
    double bx, by;
    /* Straight ahead of the goal the border is 0.8 m out. */
    assert_int_equal(sslrl_field_defense_border(f, 0.0, 0.0, &bx, &by), SSLRL_OK);
    assert_true(fabs(bx - (3.025 - 0.8)) < 1e-9 && fabs(by) < 1e-12);
    /* On a diagonal the point is on the arc and on the ball-goal line. */
    assert_int_equal(sslrl_field_defense_border(f, 1.0, 1.5, &bx, &by), SSLRL_OK);
    double d = hypot(3.025 - bx, by - 0.175);
    assert_true(fabs(d - 0.8) < 1e-9);
    assert_true(fabs((by - 0.0) * (1.0 - 3.025) - (bx - 3.025) * 1.5) < 1e-9);
    assert_int_equal(sslrl_field_defense_border(f, 3.0, 0.0, &bx, &by), SSLRL_EINVAL);
    /* Division B's rectangle (2 m wide, 1 m deep): out through the back
     * line, or through a side, on the ball-goal line. */
    sslrl_field b;
    sslrl_field_preset_get(SSLRL_FIELD_DIV_B, &b);
    assert_int_equal(sslrl_field_defense_border(&b, 0.0, 0.0, &bx, &by), SSLRL_OK);
    assert_true(fabs(bx - 3.5) < 1e-12 && by == 0);
    assert_int_equal(sslrl_field_defense_border(&b, 4.0, 3.0, &bx, &by), SSLRL_OK);
    assert_true(fabs(by - 1.0) < 1e-12 && fabs(bx - (4.5 - 0.5 / 3)) < 1e-12);
    assert_int_equal(sslrl_field_defense_border(&b, 2.5, -1.0, &bx, &by), SSLRL_OK);
    assert_true(fabs(bx - 3.5) < 1e-12 && fabs(by + 0.5) < 1e-12);
    /* Behind the goal line: onto the line, within the area's extent along
     * it (1 m either side in Division B; radius + stretch / 2 on paper). */
    assert_int_equal(sslrl_field_defense_border(&b, 4.6, -1.2, &bx, &by), SSLRL_OK);
    assert_true(bx == 4.5 && by == -1.0);
    assert_int_equal(sslrl_field_defense_border(&b, 4.6, 0.3, &bx, &by), SSLRL_OK);
    assert_true(bx == 4.5 && by == 0.3);
    assert_int_equal(sslrl_field_defense_border(f, 3.1, 1.5, &bx, &by), SSLRL_OK);
    assert_true(bx == 3.025 && fabs(by - (0.8 + 0.175)) < 1e-12);
}

/* The rounded area's border point with the closed form's help is the plain
 * bisection's, bit for bit: points all over the field, and points a
 * hair outside the border (where the tested band matters). */
static void test_defense_border_fast_equals_bisection(void **st)
{
    (void)st;
    const sslrl_field *f = &P.field;
    assert_int_equal(f->defense_shape, SSLRL_DEFENSE_ROUNDED);
    sslrl_rng r;
    sslrl_rng_seed(&r, 5);
    int n = 0;
    for (int i = 0; i < 200000; i++) {
        double x, y;
        if (i % 2) {
            x = sslrl_rng_range(&r, -f->length / 2, f->length / 2);
            y = sslrl_rng_range(&r, -f->width / 2, f->width / 2);
        } else { /* just outside the border: a border point pushed out a little */
            double a = sslrl_rng_range(&r, -M_PI / 2, M_PI / 2), bx, by;
            double far_x = f->length / 2 - 3.0 * cos(a), far_y = 3.0 * sin(a);
            sslrl__defense_border_bisect(f, far_x, far_y, 0, &bx, &by);
            double e = pow(10.0, -sslrl_rng_range(&r, 3, 15));
            x = f->length / 2 + (bx - f->length / 2) * (1 + e);
            y = by * (1 + e);
        }
        if (sslrl_field_in_defense(f, x, y))
            continue;
        double fx, fy, sx, sy;
        assert_int_equal(sslrl_field_defense_border(f, x, y, &fx, &fy), SSLRL_OK);
        sslrl__defense_border_bisect(f, x, y, 0, &sx, &sy);
        if (memcmp(&fx, &sx, sizeof fx) != 0 || memcmp(&fy, &sy, sizeof fy) != 0)
            fail_msg("(%.17g, %.17g): border %.17g,%.17g against the bisection's %.17g,%.17g", x,
                     y, fx, fy, sx, sy);
        n++;
    }
    assert_true(n > 150000);
}

static void test_params_check(void **st)
{
    (void)st;
    sslrl_world_params p = P;
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_params_check(&p), SSLRL_OK);
    p.substep = 0.007; /* 50 ms is not a whole number of 7 ms substeps */
    assert_int_equal(sslrl_world_params_check(&p), SSLRL_EINVAL);
    assert_int_equal(sslrl_world_create(&p, &w), SSLRL_EINVAL);
    assert_null(w);
    p = P;
    p.ball_mass = NAN;
    assert_int_equal(sslrl_world_params_check(&p), SSLRL_EINVAL);
    p = P;
    p.field.goal_width = 5.0;
    assert_int_equal(sslrl_world_params_check(&p), SSLRL_EINVAL);
    assert_int_equal(sslrl_world_params_check(NULL), SSLRL_EINVAL);
    assert_int_equal(sslrl_world_create(&P, NULL), SSLRL_EINVAL);
    sslrl_world_destroy(NULL);
}

/* Every parameter out of its bounds is refused, with its name and the
 * bound in the reason; every preset passes; a world that passes can be
 * built (ODE never asserts on it). */
static void test_params_bounds(void **st)
{
    (void)st;
    char why[256];
    for (int preset = SSLRL_FIELD_PAPER; preset <= SSLRL_FIELD_DIV_A; preset++) {
        sslrl_world_params p;
        sslrl_world_params_default(&p, (sslrl_field_preset)preset);
        assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_OK);
        assert_string_equal(why, "");
    }
    for (int preset = SSLRL_FIELD_PAPER; preset <= SSLRL_FIELD_DIV_A; preset++) {
        sslrl_world_params p;
        sslrl_world_params_init(&p, (sslrl_field_preset)preset, SSLRL_ROBOT_SSL);
        assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_OK);
        p.kick_speed = 1e9;
        assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
        assert_non_null(strstr(why, "kick_speed = 1e+09 m/s: outside its bounds"));
        sslrl_world_params_init(&p, (sslrl_field_preset)preset, SSLRL_ROBOT_SSL);
        p.kick_speed = 7.0; /* over the 6.5 m/s rule */
        assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
        assert_non_null(strstr(why, "ball_max_speed"));
        sslrl_world_params_init(&p, (sslrl_field_preset)preset, SSLRL_ROBOT_SSL);
        p.kicker_distance = 0.095; /* in front of the body */
        assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
        assert_non_null(strstr(why, "kicker_distance"));
        sslrl_world_params_init(&p, (sslrl_field_preset)preset, SSLRL_ROBOT_SSL);
        p.robot_model = 5;
        assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
        assert_non_null(strstr(why, "robot_model"));
    }
    /* the paper model carries the ssl model's parameters unused */
    sslrl_world_params q = P;
    q.robot_accel = 1e9;
    assert_int_equal(sslrl_world_params_validate(&q, why, sizeof why), SSLRL_OK);
    q.robot_accel = NAN;
    assert_int_equal(sslrl_world_params_validate(&q, why, sizeof why), SSLRL_EINVAL);
#define M(m) {offsetof(sslrl_world_params, m), #m}
    static const struct { size_t off; const char *name; } fields[] = {
        M(field.length), M(field.width), M(field.goal_width), M(field.goal_depth),
        M(field.goal_wall), M(field.boundary), M(field.defense_radius),
        M(field.defense_stretch), M(ball_radius), M(ball_mass), M(ball_decel),
        M(ball_max_speed), M(robot_radius), M(robot_height), M(kicker_half_width),
        M(kick_reach), M(kick_force), M(kick_duration), M(substep), M(decision_step),
        M(wall_restitution), M(robot_restitution), M(keeper_max_speed), M(keeper_max_accel),
        M(keeper_reaction), M(episode_limit),
    };
#undef M
    const double bad[] = {NAN, INFINITY, -1e300, 1e300, -1.0, 1e-300};
    for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++) {
        for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
            sslrl_world_params p = P; /* paper: a rounded defense area */
            double v = bad[k];
            memcpy((char *)&p + fields[i].off, &v, sizeof v);
            if (sslrl_world_params_validate(&p, why, sizeof why) == SSLRL_OK) {
                /* only a zero-or-more parameter may take the tiny value */
                assert_true(v == 1e-300);
                assert_true(!strcmp(fields[i].name, "ball_decel") ||
                            !strcmp(fields[i].name, "kick_reach") ||
                            !strcmp(fields[i].name, "field.defense_stretch") ||
                            !strcmp(fields[i].name, "wall_restitution") ||
                            !strcmp(fields[i].name, "robot_restitution") ||
                            !strcmp(fields[i].name, "keeper_reaction"));
                continue;
            }
            assert_int_equal(sslrl_world_params_check(&p), SSLRL_EINVAL);
            if (!strstr(why, fields[i].name))
                fail_msg("%s = %g: the reason \"%s\" does not name it", fields[i].name, v, why);
            sslrl_world *w = NULL;
            assert_int_equal(sslrl_world_create(&p, &w), SSLRL_EINVAL);
            assert_null(w);
        }
    }
    /* the bound itself is in the reason */
    sslrl_world_params p = P;
    p.ball_mass = 1e-30;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_string_equal(why, "ball_mass = 1e-30 kg: outside its bounds [0.01, 1] kg");
    /* the unused shape's sizes are carried, but must be finite */
    p = P;
    p.field.defense_width = 1e9;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_OK);
    p.field.defense_width = NAN;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "field.defense_width"));
    p = P;
    p.field.defense_shape = (sslrl_defense_shape)3;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "field.defense_shape"));
    /* a tiny message buffer is terminated, never overrun */
    char tiny[5];
    p = P;
    p.ball_mass = 0;
    assert_int_equal(sslrl_world_params_validate(&p, tiny, sizeof tiny), SSLRL_EINVAL);
    assert_int_equal(strlen(tiny), 4);
    assert_int_equal(sslrl_world_params_validate(&p, NULL, 0), SSLRL_EINVAL);
    assert_int_equal(sslrl_world_params_validate(NULL, why, sizeof why), SSLRL_EINVAL);
}

/* Geometry that leaves no room to place an episode, and the other
 * relations between parameters. */
static void test_params_relations(void **st)
{
    (void)st;
    char why[256];
    sslrl_world_params p = P;
    p.field.defense_radius = 2.9; /* reaches past the halfway line's 0.5 m margin */
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "field.defense_radius = 2.9 m"));
    assert_non_null(strstr(why, "halfway line"));
    p = P;
    p.field.defense_stretch = 3.0; /* wider than the field */
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "narrower than field.width"));
    p = P;
    p.field.goal_width = 4.03; /* with its walls, wider than the 4.05 m field */
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "field.goal_width"));
    sslrl_world_params_default(&p, SSLRL_FIELD_DIV_B);
    p.field.defense_depth = 4.1;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "field.defense_depth"));
    p = P;
    p.kicker_half_width = 0.1; /* wider than the robot's radius */
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "kicker_half_width"));
    p = P;
    p.ball_radius = 0.1;
    p.field.goal_width = 0.15;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "ball_radius"));
    p = P;
    p.substep = 1e-4; /* 500 substeps per decision */
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "decision_step"));
    p = P;
    p.kick_duration = 0.08;
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "kick_duration"));
    p = P;
    p.decision_step = 0.001;
    p.substep = 0.001;
    p.kick_duration = 0.001;
    p.episode_limit = 500; /* 500000 decisions */
    assert_int_equal(sslrl_world_params_validate(&p, why, sizeof why), SSLRL_EINVAL);
    assert_non_null(strstr(why, "episode_limit"));
}

static void test_bad_state_and_command(void **st)
{
    (void)st;
    sslrl_state s = base_state();
    sslrl_world *w = make(&s);
    s.ball[2] = NAN;
    assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_EINVAL);
    s = base_state();
    s.robot[2] = INFINITY;
    assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_EINVAL);
    s = base_state();
    s.keeper_mode = 3;
    assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_EINVAL);
    sslrl_command c = {0, NAN, 0, 0};
    assert_int_equal(sslrl_world_step(w, &c), SSLRL_EINVAL);
    assert_int_equal(sslrl_world_step(w, NULL), SSLRL_EINVAL);
    sslrl_world_destroy(w);
}

static void test_kick_in_front(void **st)
{
    (void)st;
    const double h = 0.7;
    sslrl_state s = at_kicker(0.0, 0.0, h);
    sslrl_world *w = make(&s);
    sslrl_command kick = {0, 0, 0, 1};
    assert_int_equal(sslrl_world_step(w, &kick), SSLRL_OK);
    sslrl_world_get_state(w, &s);
    double sp = hypot(s.ball[2], s.ball[3]);
    /* 50 N for 5 ms on 46 g gives 5.435 m/s, less rolling over 50 ms. */
    double expect = P.kick_force * P.kick_duration / P.ball_mass;
    assert_true(sp <= P.ball_max_speed);
    assert_true(sp > expect - P.ball_decel * P.decision_step - 0.01);
    assert_true(sp < expect + 1e-6);
    assert_true(fabs(atan2(s.ball[3], s.ball[2]) - h) < 1e-6);
    assert_int_equal(s.kicked, 1);
    assert_true(s.touch_time == 0.0);
    sslrl_world_destroy(w);
}

static void test_kick_speed_capped(void **st)
{
    (void)st;
    /* A ball already rolling 1.5 m/s along the heading: the kick stops at 6.5. */
    sslrl_state s = at_kicker(0.0, 0.0, 0.0);
    s.ball[2] = 1.5;
    s.robot[0] += 0.0; /* the robot keeps touching for the first substep */
    sslrl_world *w = make(&s);
    sslrl_command kick = {0, 0, 0, 1};
    sslrl_world_step(w, &kick);
    sslrl_world_get_state(w, &s);
    double sp = hypot(s.ball[2], s.ball[3]);
    assert_true(sp <= P.ball_max_speed + 1e-9);
    assert_true(sp > P.ball_max_speed - 0.1);
    sslrl_world_destroy(w);
}

static void test_kick_behind_or_beside_does_nothing(void **st)
{
    (void)st;
    /* Ball touching the back of the robot. */
    sslrl_state s = at_kicker(0.0, 0.0, 0.0);
    s.robot[2] = M_PI;
    sslrl_world *w = make(&s);
    sslrl_command kick = {0, 0, 0, 1};
    sslrl_world_step(w, &kick);
    sslrl_state t;
    sslrl_world_get_state(w, &t);
    assert_true(t.ball[0] == s.ball[0] && t.ball[1] == s.ball[1]);
    assert_true(t.ball[2] == 0 && t.ball[3] == 0);
    assert_int_equal(t.kicked, 0);
    /* Ball touching the side of the robot. */
    s.robot[2] = M_PI / 2;
    sslrl_world_set_state(w, &s);
    sslrl_world_step(w, &kick);
    sslrl_world_get_state(w, &t);
    assert_true(t.ball[2] == 0 && t.ball[3] == 0);
    assert_int_equal(t.kicked, 0);
    /* Ball in front but 5 cm away. */
    s = at_kicker(0.0, 0.0, 0.0);
    s.robot[0] -= 0.05;
    sslrl_world_set_state(w, &s);
    sslrl_world_step(w, &kick);
    sslrl_world_get_state(w, &t);
    assert_true(t.ball[2] == 0 && t.ball[3] == 0);
    assert_int_equal(t.kicked, 0);
    sslrl_world_destroy(w);
}

static void test_rolling_ball_stops(void **st)
{
    (void)st;
    sslrl_state s = base_state();
    s.ball[0] = -2.0;
    s.ball[2] = 1.0;
    s.robot[0] = -2.5;
    s.robot[1] = 1.5;
    sslrl_world *w = make(&s);
    sslrl_command idle = {0, 0, 0, 0};
    double last = 1.0;
    int stopped_at = -1;
    for (int i = 0; i < 60; i++) {
        sslrl_world_step(w, &idle);
        sslrl_world_get_state(w, &s);
        double sp = hypot(s.ball[2], s.ball[3]);
        assert_true(sp <= last);
        if (sp == 0 && stopped_at < 0)
            stopped_at = i;
        last = sp;
    }
    /* v = 1 m/s at 0.5 m/s^2: stops after 2 s (40 steps), 1 m further on. */
    assert_true(stopped_at >= 38 && stopped_at <= 41);
    assert_true(fabs(s.ball[0] - (-1.0)) < 0.02);
    assert_int_equal(s.outcome, SSLRL_OUTCOME_NONE); /* not kicked: not "short" */
    sslrl_world_destroy(w);
}

static void test_push_moves_ball(void **st)
{
    (void)st;
    sslrl_state s = at_kicker(0.0, 0.0, 0.0);
    sslrl_world *w = make(&s);
    sslrl_command push = {0, 1.0, 0, 0};
    sslrl_world_step(w, &push);
    sslrl_world_get_state(w, &s);
    assert_true(s.ball[2] > 0.9); /* pushed ahead of the robot */
    assert_true(s.ball[0] > 0.03);
    assert_true(s.touch_time > 0.0 && s.touch_time < 0.01); /* contact after the 2 mm gap */
    assert_int_equal(s.kicked, 0);
    sslrl_world_destroy(w);
}

static void test_goal_and_wide(void **st)
{
    (void)st;
    double gx = P.field.length / 2;
    sslrl_state s = base_state();
    s.ball[0] = gx - 0.5;
    s.ball[2] = 3.0;
    sslrl_world *w = make(&s);
    sslrl_command idle = {0, 0, 0, 0};
    sslrl_state t = run(w, &idle, 20);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_GOAL);
    assert_true(t.ball[0] > gx && t.ball[0] < gx + 0.1);
    /* Past the post: crosses the goal line 0.5 m from the centre. */
    s.ball[1] = 0.5;
    sslrl_world_set_state(w, &s);
    t = run(w, &idle, 20);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_WIDE);
    /* Out over the touch line. */
    s = base_state();
    s.ball[1] = P.field.width / 2 - 0.2;
    s.ball[3] = 2.0;
    sslrl_world_set_state(w, &s);
    t = run(w, &idle, 20);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_OUT);
    /* A terminal state does not move. */
    sslrl_state u = run(w, &idle, 1);
    assert_memory_equal(&t, &u, sizeof t);
    sslrl_world_destroy(w);
}

static void test_post_bounces(void **st)
{
    (void)st;
    /* A ball rolling along the goal line's normal straight at a post
     * bounces back into the field instead of scoring. */
    double gx = P.field.length / 2, post = P.field.goal_width / 2 + P.field.goal_wall / 2;
    sslrl_state s = base_state();
    s.ball[0] = gx - 0.3;
    s.ball[1] = post;
    s.ball[2] = 2.0;
    sslrl_world *w = make(&s);
    sslrl_command idle = {0, 0, 0, 0};
    sslrl_state t = run(w, &idle, 6);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_NONE);
    assert_true(t.ball[2] < 0);
    sslrl_world_destroy(w);
}

static void test_short_kick(void **st)
{
    (void)st;
    sslrl_world_params weak = P;
    weak.kick_force = 2.0; /* 0.22 m/s: stops after 5 cm */
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&weak, &w), SSLRL_OK);
    sslrl_state s = at_kicker(0.0, 0.0, 0.0);
    sslrl_world_set_state(w, &s);
    sslrl_command kick = {0, 0, 0, 1}, idle = {0, 0, 0, 0};
    sslrl_world_step(w, &kick);
    sslrl_state t = run(w, &idle, 40);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_SHORT);
    assert_true(t.ball[2] == 0 && t.ball[3] == 0);
    sslrl_world_destroy(w);
}

static void test_robot_failures(void **st)
{
    (void)st;
    double gx = P.field.length / 2;
    sslrl_state s = base_state();
    s.robot[0] = gx - 0.85;
    s.ball[0] = 0.0;
    sslrl_world *w = make(&s);
    sslrl_command fwd = {0, 1.0, 0, 0};
    sslrl_state t = run(w, &fwd, 5);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_DEFENSE);
    s = base_state();
    s.robot[1] = P.field.width / 2 - 0.02;
    s.robot[2] = M_PI / 2;
    sslrl_world_set_state(w, &s);
    t = run(w, &fwd, 5);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_ROBOT_OUT);
    s = base_state();
    s.time = P.episode_limit - 0.1;
    sslrl_world_set_state(w, &s);
    sslrl_command idle = {0, 0, 0, 0};
    t = run(w, &idle, 1);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_NONE);
    t = run(w, &idle, 1);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_TIMEOUT);
    assert_true(fabs(t.time - P.episode_limit) < 1e-9);
    sslrl_world_destroy(w);
}

static void test_robot_motion_closed_form(void **st)
{
    (void)st;
    sslrl_state s = base_state();
    s.robot[2] = 0.3;
    sslrl_world *w = make(&s);
    sslrl_command c = {M_PI / 2, 2.0, M_PI, 0};
    sslrl_world_step(w, &c);
    sslrl_state t;
    sslrl_world_get_state(w, &t);
    /* Moves 0.1 m along heading + 90 degrees, turns pi * 0.05. */
    assert_true(fabs(t.robot[0] - (-1.0 + 0.1 * cos(0.3 + M_PI / 2))) < 1e-12);
    assert_true(fabs(t.robot[1] - 0.1 * sin(0.3 + M_PI / 2)) < 1e-12);
    assert_true(fabs(t.robot[2] - (0.3 + M_PI * 0.05)) < 1e-12);
    assert_true(fabs(t.robot_vel[0] - 2.0 * cos(0.3 + M_PI / 2)) < 1e-12);
    assert_true(t.robot_vel[2] == M_PI);
    assert_true(fabs(t.time - 0.05) < 1e-12);
    /* Heading wraps into [-pi, pi). */
    s.robot[2] = M_PI - 0.01;
    sslrl_world_set_state(w, &s);
    sslrl_world_step(w, &c);
    sslrl_world_get_state(w, &t);
    assert_true(t.robot[2] < 0 && fabs(t.robot[2] - (M_PI - 0.01 + M_PI * 0.05 - 2 * M_PI)) < 1e-12);
    sslrl_world_destroy(w);
}

/* ---- keepers ------------------------------------------------------------ */

static void test_confined_keeper_stays_on_line(void **st)
{
    (void)st;
    double gx = P.field.length / 2, gw = P.field.goal_width / 2;
    sslrl_experiment e;
    sslrl_experiment_get(3, &e);
    sslrl_command cmd;
    for (uint64_t seed = 0; seed < 40; seed++) {
        sslrl_state s;
        assert_int_equal(sslrl_experiment_start(&e, &P, seed, &s), SSLRL_OK);
        assert_true(s.keeper[0] == gx && fabs(s.keeper[1]) <= gw);
        /* Put the ball at the kicker, aimed at a random spot of the goal area. */
        double aim = atan2((double)(seed % 7) * 0.2 - 0.6 - s.ball[1], gx - s.ball[0]);
        sslrl_state k = at_kicker(s.ball[0], s.ball[1], aim);
        s.robot[0] = k.robot[0];
        s.robot[1] = k.robot[1];
        s.robot[2] = k.robot[2];
        sslrl_world *w = make(&s);
        double home = s.keeper[1];
        /* Waits while nobody touched the ball. */
        sslrl_command idle = {0, 0, 0, 0};
        sslrl_world_step(w, &idle);
        sslrl_world_get_state(w, &s);
        assert_true(s.keeper[1] == home);
        sslrl_experiment_action(&e, e.n_actions - 5, &cmd); /* kick, omega 0 */
        sslrl_world_step(w, &cmd);
        for (int i = 0; i < 60; i++) {
            sslrl_world_get_state(w, &s);
            assert_true(s.keeper[0] == gx);
            assert_true(fabs(s.keeper[1]) <= gw + 1e-12);
            assert_true(hypot(s.keeper[2], s.keeper[3]) <= P.keeper_max_speed + 1e-9);
            if (s.outcome)
                break;
            sslrl_world_step(w, &idle);
        }
        assert_int_not_equal(s.outcome, SSLRL_OUTCOME_NONE);
        sslrl_world_destroy(w);
    }
}

static void test_smarter_keeper_comes_out(void **st)
{
    (void)st;
    double gx = P.field.length / 2;
    sslrl_state s = base_state();
    s.keeper_mode = SSLRL_KEEPER_SMARTER;
    s.keeper[0] = gx;
    s.ball[0] = 1.0;
    s.ball[1] = 1.2;
    s.robot[0] = 0.0;
    s.robot[1] = -1.5;
    sslrl_world *w = make(&s);
    sslrl_command idle = {0, 0, 0, 0};
    for (int i = 0; i < 40; i++) {
        sslrl_world_step(w, &idle);
        sslrl_world_get_state(w, &s);
        assert_true(sslrl_field_in_defense(&P.field, s.keeper[0], s.keeper[1]));
    }
    double bx, by;
    sslrl_field_defense_border(&P.field, 1.0, 1.2, &bx, &by);
    assert_true(hypot(s.keeper[0] - bx, s.keeper[1] - by) < 0.01);
    assert_true(hypot(s.keeper[2], s.keeper[3]) < 0.05); /* it waits there */
    sslrl_world_destroy(w);
}

/* A smarter keeper that runs into its area's border stops going out, not
 * along it: it keeps the velocity along the border, as a robot does. */
static void test_smarter_keeper_slides_along_border(void **st)
{
    (void)st;
    const double front = P.field.length / 2 - P.field.defense_radius; /* the flat front */
    sslrl_state s = base_state();
    s.keeper_mode = SSLRL_KEEPER_SMARTER;
    s.keeper[0] = front;
    s.keeper[1] = 0;
    s.keeper[2] = -0.5; /* out of the area, */
    s.keeper[3] = 0.8;  /* and along its front */
    s.ball[0] = front - 1.5;
    s.ball[1] = 0.5;
    sslrl_world *w = make(&s);
    sslrl_command idle = {0, 0, 0, 0};
    sslrl_world_step(w, &idle);
    sslrl_world_get_state(w, &s);
    assert_true(sslrl_field_in_defense(&P.field, s.keeper[0], s.keeper[1]));
    print_message("keeper (%.4f, %.4f) moving (%.3f, %.3f)\n", s.keeper[0], s.keeper[1], s.keeper[2], s.keeper[3]);
    assert_true(s.keeper[0] >= front - 1e-9 && s.keeper[2] >= -1e-9);
    assert_true(s.keeper[1] > 0.02 && s.keeper[1] < P.field.defense_stretch / 2);
    assert_true(s.keeper[3] > 0.3);
    sslrl_world_destroy(w);
}

/* A smarter keeper behind the goal line (where grSim's robot can drift)
 * comes back onto the line and moves along it towards its target; it is
 * not held where it stands. */
static void test_smarter_keeper_behind_goal_line_moves(void **st)
{
    (void)st;
    const double gx = P.field.length / 2;
    sslrl_state s = base_state();
    s.keeper_mode = SSLRL_KEEPER_SMARTER;
    s.keeper[0] = gx + 0.07;
    s.keeper[1] = -0.6;
    s.ball[0] = gx - 1.5;
    s.ball[1] = 0.2; /* the border point on its line to the goal is near y = 0.1 */
    sslrl_world *w = make(&s);
    sslrl_command idle = {0, 0, 0, 0};
    for (int i = 0; i < 6; i++)
        sslrl_world_step(w, &idle);
    sslrl_world_get_state(w, &s);
    print_message("keeper (%.4f, %.4f) moving (%.3f, %.3f)\n", s.keeper[0], s.keeper[1], s.keeper[2], s.keeper[3]);
    assert_true(s.keeper[0] <= gx);
    assert_true(s.keeper[1] > -0.6 + 0.08 && s.keeper[3] > 0.5);
    sslrl_world_destroy(w);
}

/* The confined keeper chases a ball path that crosses the goal line
 * beside the post: the paper's keeper goes to the post, the SSL model's
 * stops with its body at it (grSim's posts stop its robot there). */
static void test_confined_keeper_stops_at_the_post(void **st)
{
    (void)st;
    for (int ssl = 0; ssl <= 1; ssl++) {
        sslrl_world_params q;
        sslrl_world_params_init(&q, SSLRL_FIELD_DIV_B, ssl ? SSLRL_ROBOT_SSL : SSLRL_ROBOT_PAPER);
        const double gx = q.field.length / 2, gw = q.field.goal_width / 2;
        sslrl_state s;
        memset(&s, 0, sizeof s);
        s.robot[0] = -1.0;
        s.keeper_mode = SSLRL_KEEPER_CONFINED;
        s.keeper[0] = s.keeper_home[0] = gx;
        s.keeper[1] = s.keeper_home[1] = 0;
        s.touch_time = 0; /* alerted */
        s.ball[0] = gx - 2.0;
        s.ball[1] = -0.4;
        s.ball[2] = 0.5;  /* slowly, towards the goal line at y = -0.4 - 0.4 = -0.8 */
        s.ball[3] = -0.1;
        for (int i = 0; i < 200; i++, s.time += q.substep)
            sslrl_world_keeper_move(&q, &s, q.substep);
        const double want = ssl ? gw - q.robot_radius : gw;
        print_message("%s keeper at y = %.4f\n", ssl ? "ssl" : "paper", s.keeper[1]);
        assert_true(fabs(s.keeper[1] + want) < 1e-9 && s.keeper[0] == gx);
        if (!ssl)
            continue;
        /* a goal narrower than the body: the SSL keeper keeps to its centre */
        q.field.goal_width = 0.15;
        s.keeper[1] = 0.05;
        s.keeper[3] = 0;
        for (int i = 0; i < 200; i++, s.time += q.substep)
            sslrl_world_keeper_move(&q, &s, q.substep);
        assert_true(s.keeper[1] == 0.0);
    }
}

/* sslrl_world_keeper_move() moves the keeper as the world's step does,
 * substep by substep (the ball at rest, far from it), for both keepers. */
static void test_keeper_move_is_the_steps(void **st)
{
    (void)st;
    for (int mode = SSLRL_KEEPER_CONFINED; mode <= SSLRL_KEEPER_SMARTER; mode++) {
        sslrl_state s = base_state();
        s.keeper_mode = mode;
        s.keeper[0] = P.field.length / 2 - 0.3;
        s.keeper[1] = -0.2;
        s.keeper_home[0] = P.field.length / 2;
        s.ball[1] = 0.9;
        sslrl_state k = s;
        sslrl_world *w = make(&s);
        sslrl_command idle = {0, 0, 0, 0};
        const int n = sslrl_world_substeps(w);
        for (int i = 0; i < 4; i++) {
            sslrl_world_step(w, &idle);
            for (int j = 0; j < n; j++, k.time += P.substep)
                sslrl_world_keeper_move(&P, &k, P.substep);
        }
        sslrl_world_get_state(w, &s);
        for (int i = 0; i < 4; i++)
            assert_true(fabs(k.keeper[i] - s.keeper[i]) < 1e-12);
        assert_true(hypot(k.keeper[2], k.keeper[3]) > 0.3); /* it did move */
        sslrl_world_destroy(w);
    }
    sslrl_state none = base_state(), was = none;
    sslrl_world_keeper_move(&P, &none, P.substep); /* no keeper: nothing */
    sslrl_world_keeper_move(NULL, &none, P.substep);
    sslrl_world_keeper_move(&P, NULL, P.substep);
    assert_memory_equal(&none, &was, sizeof none);
}

static void test_smarter_keeper_blocks_slow_shot(void **st)
{
    (void)st;
    sslrl_world_params slow = P;
    slow.kick_force = 25.0; /* 2.7 m/s */
    sslrl_world *w = NULL;
    assert_int_equal(sslrl_world_create(&slow, &w), SSLRL_OK);
    /* Ball 2 m out, straight at the goal centre; keeper already out. */
    sslrl_state s = at_kicker(1.0, 0.3, atan2(-0.3, 3.025 - 1.0));
    s.keeper_mode = SSLRL_KEEPER_SMARTER;
    sslrl_field_defense_border(&P.field, 1.0, 0.3, &s.keeper[0], &s.keeper[1]);
    sslrl_world_set_state(w, &s);
    sslrl_command kick = {0, 0, 0, 1}, idle = {0, 0, 0, 0};
    sslrl_world_step(w, &kick);
    sslrl_state t = run(w, &idle, 100);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_KEEPER);
    /* The same shot with the keeper in the far corner and no time to react
     * is a goal: the keeper, not the aim, stopped the first one. */
    s.keeper_mode = SSLRL_KEEPER_NONE;
    sslrl_world_set_state(w, &s);
    sslrl_world_step(w, &kick);
    t = run(w, &idle, 100);
    assert_int_equal(t.outcome, SSLRL_OUTCOME_GOAL);
    sslrl_world_destroy(w);
}

/* A simulated robot that follows velocity commands as grSim's does, with
 * a lag (a proportional velocity loop, 30 /s) and its own acceleration
 * limit: drives the smarter keeper from the goal centre towards its
 * waiting point for 4 s by cmd and returns how far it ever went past
 * that point along its way (m); *left its distance from it at the end. */
typedef void (*keeper_cmd_fn)(const sslrl_world_params *, const sslrl_state *, double, double[2]);
static double keeper_overshoot(const sslrl_world_params *kp, keeper_cmd_fn cmd, double *left)
{
    const double a_robot = 2.3, gain = 30, dt = 1.0 / 60;
    sslrl_state s = base_state();
    s.keeper_mode = SSLRL_KEEPER_SMARTER;
    s.keeper[0] = P.field.length / 2;
    s.ball[0] = 1.0;
    s.ball[1] = 1.2;
    double bx, by;
    sslrl_field_defense_border(&P.field, 1.0, 1.2, &bx, &by);
    const double ux = (bx - s.keeper[0]) / hypot(bx - s.keeper[0], by), uy = by / hypot(bx - s.keeper[0], by);
    double over = -1;
    for (int f = 0; f < 240; f++) {
        double v[2];
        cmd(kp, &s, dt, v);
        assert_true(hypot(v[0], v[1]) <= kp->keeper_max_speed + 1e-12);
        double dvx = gain * dt * (v[0] - s.keeper[2]), dvy = gain * dt * (v[1] - s.keeper[3]);
        double dv = hypot(dvx, dvy);
        if (dv > a_robot * dt) {
            dvx *= a_robot * dt / dv;
            dvy *= a_robot * dt / dv;
        }
        s.keeper[2] += dvx;
        s.keeper[3] += dvy;
        s.keeper[0] += s.keeper[2] * dt;
        s.keeper[1] += s.keeper[3] * dt;
        double past = (s.keeper[0] - bx) * ux + (s.keeper[1] - by) * uy;
        over = past > over ? past : over;
    }
    *left = hypot(s.keeper[0] - bx, s.keeper[1] - by);
    return over;
}

/* The command for a simulated keeper (sslrl-grsim's) is the velocity the
 * keeper wants, not its next accelerated velocity: a robot with a lagging
 * velocity loop, asked every frame only for that small change, brakes
 * late and runs far out of its area; asked for the wish (at the braking
 * the robot really has) it stops at the waiting point. The command
 * depends on where the keeper is, not on how fast it goes. */
static void test_keeper_command_stops_at_target(void **st)
{
    (void)st;
    sslrl_world_params kp = P;
    kp.keeper_max_accel = 2.3; /* the braking the robot really has */
    double left_new, left_old;
    double over_new = keeper_overshoot(&kp, sslrl_world_keeper_command, &left_new);
    double over_old = keeper_overshoot(&kp, sslrl_world_keeper_velocity, &left_old);
    assert_true(over_new < 0.05 && left_new < 0.005);
    assert_true(over_old > 0.15);
    /* the same place at another speed: the same command */
    const double dt = 1.0 / 60;
    sslrl_state s = base_state();
    s.keeper_mode = SSLRL_KEEPER_SMARTER;
    s.keeper[0] = P.field.length / 2 - 0.3;
    s.keeper[2] = -1.5;
    double v[2], w[2];
    sslrl_world_keeper_command(&kp, &s, dt, v);
    s.keeper[2] = 0.4;
    sslrl_world_keeper_command(&kp, &s, dt, w);
    assert_true(v[0] == w[0] && v[1] == w[1] && hypot(v[0], v[1]) > 0.5);
    /* no time, no state or no keeper: no command */
    sslrl_world_keeper_command(&kp, &s, 0, v);
    assert_true(v[0] == 0 && v[1] == 0);
    sslrl_world_keeper_command(&kp, NULL, dt, w);
    assert_true(w[0] == 0 && w[1] == 0);
    s.keeper_mode = SSLRL_KEEPER_NONE;
    w[0] = w[1] = 1;
    sslrl_world_keeper_command(&kp, &s, dt, w);
    assert_true(w[0] == 0 && w[1] == 0);
}

/* ---- determinism ------------------------------------------------------------ */

/* Plays the scripted baseline for one episode. */
static sslrl_state scripted(sslrl_world *w, const sslrl_experiment *e, uint64_t seed, int *steps)
{
    sslrl_state s;
    sslrl_experiment_start(e, &P, seed, &s);
    sslrl_world_set_state(w, &s);
    int i;
    for (i = 0; i < 200 && !s.outcome; i++) {
        sslrl_experiment_step(e, w, sslrl_experiment_scripted_action(e, &P, &s));
        sslrl_world_get_state(w, &s);
    }
    *steps = i;
    return s;
}

static void test_same_seed_same_episode(void **st)
{
    (void)st;
    sslrl_experiment e;
    sslrl_experiment_get(6, &e);
    sslrl_world *a = make(&(sslrl_state){.touch_time = -1});
    sslrl_world *b = make(&(sslrl_state){.touch_time = -1});
    for (uint64_t seed = 100; seed < 105; seed++) {
        int na, nb;
        sslrl_state sa = scripted(a, &e, seed, &na);
        sslrl_state sb = scripted(b, &e, seed, &nb);
        assert_int_equal(na, nb);
        assert_memory_equal(&sa, &sb, sizeof sa);
    }
    int n1, n2;
    sslrl_state s1 = scripted(a, &e, 1, &n1), s2 = scripted(a, &e, 2, &n2);
    assert_true(memcmp(&s1, &s2, sizeof s1) != 0);
    sslrl_world_destroy(a);
    sslrl_world_destroy(b);
}

/* The paper model's ball touching nothing is moved by a written-out copy
 * of ODE's step: the same bits as dWorldStep, step after step, over
 * random episodes of every experiment with random actions (kicks, pushes,
 * walls and keepers included). */
static void test_free_ball_equals_ode(void **st)
{
    (void)st;
    sslrl_world *a = make(&(sslrl_state){.touch_time = -1});
    sslrl_world *b = make(&(sslrl_state){.touch_time = -1});
    sslrl__world_ode_free_ball(b, 1);
    sslrl_rng r;
    sslrl_rng_seed(&r, 77);
    int steps = 0;
    for (int id = 1; id <= 6; id++) {
        sslrl_experiment e;
        sslrl_experiment_get(id, &e);
        for (int ep = 0; ep < 12; ep++) {
            sslrl_state s;
            assert_int_equal(sslrl_experiment_start(&e, &P, 500 + (uint64_t)ep, &s), SSLRL_OK);
            if (ep % 2) { /* at the ball, facing the goal: kicks and pushes */
                sslrl_state k = at_kicker(0.5, 0.2 * ep - 1.0, 0.1 * ep - 0.6);
                memcpy(k.keeper, s.keeper, sizeof k.keeper);
                memcpy(k.keeper_home, s.keeper_home, sizeof k.keeper_home);
                k.keeper_mode = s.keeper_mode;
                s = k;
            }
            assert_int_equal(sslrl_world_set_state(a, &s), SSLRL_OK);
            assert_int_equal(sslrl_world_set_state(b, &s), SSLRL_OK);
            for (int k = 0; k < 60 && s.outcome == SSLRL_OUTCOME_NONE; k++, steps++) {
                int act = (int)sslrl_rng_below(&r, (uint32_t)e.n_actions);
                assert_int_equal(sslrl_experiment_step(&e, a, act), SSLRL_OK);
                assert_int_equal(sslrl_experiment_step(&e, b, act), SSLRL_OK);
                sslrl_state sa, sb;
                sslrl_world_get_state(a, &sa);
                sslrl_world_get_state(b, &sb);
                if (memcmp(&sa, &sb, sizeof sa) != 0)
                    fail_msg("exp %d episode %d step %d: ball %.17g,%.17g moving %.17g,%.17g "
                             "(written out) vs %.17g,%.17g moving %.17g,%.17g (ODE)", id, ep, k,
                             sa.ball[0], sa.ball[1], sa.ball[2], sa.ball[3], sb.ball[0],
                             sb.ball[1], sb.ball[2], sb.ball[3]);
                s = sa;
            }
        }
    }
    assert_true(steps > 1000);
    sslrl_world_destroy(a);
    sslrl_world_destroy(b);
}

/* The SSL push rule (sslrl__world_ssl_pushes, which the lookahead uses to
 * share the ball's own rollout) against the step itself: a step of the
 * robot in which no substep's robot pushes the ghost's ball leaves the
 * ball exactly as the ghost does; one in which some substep's does
 * changes it. Random robots around the ball (from under the open body to
 * beyond its reach, any heading, moving at up to 2 m/s), random commands,
 * both SSL bodies. */
static void check_push_rule(double capture)
{
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    P.capture_distance = capture;
    sslrl_world *w = make(&(sslrl_state){.touch_time = -1});
    sslrl_rng r;
    sslrl_rng_seed(&r, 91);
    const int n = sslrl_world_substeps(w);
    sslrl_state ghost_at[SSLRL_MAX_SUBSTEPS], ghost, full;
    double ball_xy[2 * SSLRL_MAX_SUBSTEPS], xy[2 * (SSLRL_MAX_SUBSTEPS + 1)], vxy[2 * (SSLRL_MAX_SUBSTEPS + 1)];
    double *pxy = xy, *pvxy = vxy;
    int pushed = 0, free_steps = 0;
    for (int i = 0; i < 600; i++) {
        sslrl_state s = base_state();
        s.ball[0] = sslrl_rng_range(&r, -1, 1);
        s.ball[1] = sslrl_rng_range(&r, -1, 1);
        if (i % 3 == 0) { /* a rolling ball */
            s.ball[2] = sslrl_rng_range(&r, -1, 1);
            s.ball[3] = sslrl_rng_range(&r, -1, 1);
            s.ball_roll[0] = s.ball[2];
            s.ball_roll[1] = s.ball[3];
        }
        double d = sslrl_rng_range(&r, 0.05, 0.2), a = sslrl_rng_range(&r, -M_PI, M_PI);
        s.robot[0] = s.ball[0] - d * cos(a);
        s.robot[1] = s.ball[1] - d * sin(a);
        s.robot[2] = sslrl_rng_range(&r, -M_PI, M_PI);
        double v = sslrl_rng_range(&r, 0, 2), dir = sslrl_rng_range(&r, -M_PI, M_PI);
        s.robot_vel[0] = v * cos(dir);
        s.robot_vel[1] = v * sin(dir);
        const sslrl_command c = {sslrl_rng_range(&r, -M_PI, M_PI), sslrl_rng_range(&r, 0, 2),
                                 sslrl_rng_range(&r, -3, 3), 0};
        const sslrl_command still = {0, 0, 0, 0};
        int n_run;
        assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_OK);
        assert_int_equal(sslrl__world_step_ghost_states(w, &still, ball_xy, ghost_at, &n_run), SSLRL_OK);
        sslrl_world_get_state(w, &ghost);
        sslrl__robot_paths(&P, &s, &c, 1, n, &pxy, &pvxy);
        int pushes = 0;
        for (int k = 0; k < n_run && !pushes; k++)
            pushes = sslrl__world_ssl_pushes(w, ghost_at[k].ball, xy, vxy, k, cos(s.robot[2]), sin(s.robot[2]));
        assert_int_equal(sslrl_world_set_state(w, &s), SSLRL_OK);
        assert_int_equal(sslrl_world_step(w, &c), SSLRL_OK);
        sslrl_world_get_state(w, &full);
        const int same = memcmp(full.ball, ghost.ball, sizeof full.ball) == 0 &&
                         memcmp(full.ball_roll, ghost.ball_roll, sizeof full.ball_roll) == 0;
        if (pushes == same)
            fail_msg("capture %g, state %d: the rule says %s, the step %s the ball", capture, i,
                     pushes ? "push" : "no push", same ? "leaves" : "moves");
        pushed += pushes;
        free_steps += !pushes;
    }
    /* both cases, often */
    assert_true(pushed > 100);
    assert_true(free_steps > 100);
    sslrl_world_destroy(w);
}

static void test_ssl_push_rule_matches_the_step(void **st)
{
    (void)st;
    check_push_rule(sqrt(0.0945 * 0.0945 - 0.072 * 0.072)); /* the open body */
    check_push_rule(0);                                     /* the closed body */
}

/* Where a ball left alone comes to rest out of every robot's reach: deep
 * in the defense area (Division B: 1 m deep, 2 m wide, at x = 4.5). */
static void test_ball_lost_in_defense(void **st)
{
    (void)st;
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    const double fd = sslrl_world_front_distance(&p);
    const double deep[4] = {4.0, 0.0, 0, 0}, near_edge[4] = {3.5 + fd / 2, 0.0, 0, 0},
                 near_side[4] = {4.0, 1.0 - fd / 2, 0, 0}, outside[4] = {3.3, 0.0, 0, 0};
    assert_true(sslrl__ball_lost_in_defense(&p, deep));
    assert_false(sslrl__ball_lost_in_defense(&p, near_edge));
    assert_false(sslrl__ball_lost_in_defense(&p, near_side));
    assert_false(sslrl__ball_lost_in_defense(&p, outside));
    /* rolling: from outside to rest 0.5 m inside (v^2 / 2a = 0.7 m) */
    double v = sqrt(2 * p.ball_decel * 0.7), in[4] = {3.3, 0.0, v, 0};
    assert_true(sslrl__ball_lost_in_defense(&p, in));
    /* ... or on over the goal line: not lost, it ends the episode */
    double over[4] = {4.0, 0.0, 2 * v, 0};
    assert_false(sslrl__ball_lost_in_defense(&p, over));
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_PAPER);
    assert_false(sslrl__ball_lost_in_defense(&p, deep));
}

static void test_save_restore(void **st)
{
    (void)st;
    sslrl_experiment e;
    sslrl_experiment_get(5, &e);
    sslrl_state s;
    sslrl_experiment_start(&e, &P, 7, &s);
    sslrl_world *w = make(&s);
    sslrl_command c = {0.3, 1.0, M_PI / 4, 0};
    for (int i = 0; i < 5; i++)
        sslrl_world_step(w, &c);
    sslrl_state saved, after1, after2;
    sslrl_world_get_state(w, &saved);
    for (int i = 0; i < 10; i++)
        sslrl_world_step(w, &c);
    sslrl_world_get_state(w, &after1);
    sslrl_world_set_state(w, &saved);
    for (int i = 0; i < 10; i++)
        sslrl_world_step(w, &c);
    sslrl_world_get_state(w, &after2);
    assert_memory_equal(&after1, &after2, sizeof after1);
    assert_true(memcmp(&saved, &after1, sizeof saved) != 0);
}

struct thread_job {
    uint64_t seed;
    sslrl_state final;
    int steps;
};

static void *thread_main(void *arg)
{
    struct thread_job *j = arg;
    sslrl_experiment e;
    sslrl_experiment_get(4, &e);
    sslrl_world *w = NULL;
    sslrl_world_create(&P, &w);
    for (int rep = 0; rep < 3; rep++)
        j->final = scripted(w, &e, j->seed, &j->steps);
    sslrl_world_destroy(w);
    sslrl_world_thread_cleanup();
    return NULL;
}

static void test_two_threads(void **st)
{
    (void)st;
    struct thread_job jobs[2] = {{.seed = 11}, {.seed = 12}}, solo[2] = {{.seed = 11}, {.seed = 12}};
    pthread_t th[2];
    for (int i = 0; i < 2; i++)
        assert_int_equal(pthread_create(&th[i], NULL, thread_main, &jobs[i]), 0);
    for (int i = 0; i < 2; i++)
        pthread_join(th[i], NULL);
    for (int i = 0; i < 2; i++) {
        thread_main(&solo[i]);
        assert_int_equal(jobs[i].steps, solo[i].steps);
        assert_memory_equal(&jobs[i].final, &solo[i].final, sizeof(sslrl_state));
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_presets),
        cmocka_unit_test(test_defense_border),
        cmocka_unit_test(test_defense_border_fast_equals_bisection),
        cmocka_unit_test(test_params_check),
        cmocka_unit_test(test_params_bounds),
        cmocka_unit_test(test_params_relations),
        cmocka_unit_test(test_bad_state_and_command),
        cmocka_unit_test(test_kick_in_front),
        cmocka_unit_test(test_kick_speed_capped),
        cmocka_unit_test(test_kick_behind_or_beside_does_nothing),
        cmocka_unit_test(test_rolling_ball_stops),
        cmocka_unit_test(test_push_moves_ball),
        cmocka_unit_test(test_goal_and_wide),
        cmocka_unit_test(test_post_bounces),
        cmocka_unit_test(test_short_kick),
        cmocka_unit_test(test_robot_failures),
        cmocka_unit_test(test_robot_motion_closed_form),
        cmocka_unit_test(test_confined_keeper_stays_on_line),
        cmocka_unit_test(test_smarter_keeper_comes_out),
        cmocka_unit_test(test_smarter_keeper_slides_along_border),
        cmocka_unit_test(test_smarter_keeper_behind_goal_line_moves),
        cmocka_unit_test(test_keeper_move_is_the_steps),
        cmocka_unit_test(test_confined_keeper_stops_at_the_post),
        cmocka_unit_test(test_smarter_keeper_blocks_slow_shot),
        cmocka_unit_test(test_keeper_command_stops_at_target),
        cmocka_unit_test(test_same_seed_same_episode),
        cmocka_unit_test(test_ball_lost_in_defense),
        cmocka_unit_test(test_save_restore),
        cmocka_unit_test(test_free_ball_equals_ode),
        cmocka_unit_test_teardown(test_ssl_push_rule_matches_the_step, setup), /* back to the paper model */
        cmocka_unit_test(test_two_threads),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
