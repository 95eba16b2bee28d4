/* The lookahead: its fast path against full per-action rollouts, its
 * argmin, its error paths, its use from two threads and one decision
 * split over several. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/rng.h"
#include "sslrl/skill.h"
#include "support_weights.h"
#include "world_internal.h" /* the shield's rules */

static sslrl_world_params P;

static int setup(void **st)
{
    (void)st;
    sslrl_world_params_default(&P, SSLRL_FIELD_PAPER);
    return 0;
}

/* A skill of experiment id with an untrained width-width net; lead: its
 * lead speed (0: none). */
static sslrl_skill *make_wide_skill(int id, uint64_t seed, double lead, int width)
{
    sslrl_experiment e;
    sslrl_experiment_for_world(id, &P, &e);
    assert_int_equal(sslrl_experiment_set_lead(&e, lead), SSLRL_OK);
    int sizes[4] = {e.n_features, width, width, 1};
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(4, sizes, 4, seed, &m), SSLRL_OK);
    sslrl_skill *k = NULL;
    assert_int_equal(sslrl_skill_create(&e, &P, m, 0.98, &k), SSLRL_OK);
    sslrl_mlp_destroy(m);
    return k;
}

/* ... a 16-16 net (its output layer runs on the Eigen forward) */
static sslrl_skill *make_led_skill(int id, uint64_t seed, double lead)
{
    return make_wide_skill(id, seed, lead, 16);
}

static sslrl_skill *make_skill(int id, uint64_t seed) { return make_led_skill(id, seed, 0); }

/* A random state; kind 0: anywhere, 1: touching the ball, 2: ball at the
 * kicker, 3: a few cm from the ball, 4: the ball between the wheels or
 * under the SSL body (the paper model: as 1). */
static sslrl_state random_state(const sslrl_experiment *e, sslrl_rng *r, int kind)
{
    sslrl_state s;
    sslrl_experiment_start(e, &P, sslrl_rng_next(r), &s);
    double contact = P.robot_radius + P.ball_radius;
    double a = sslrl_rng_range(r, -M_PI, M_PI), d = contact;
    if (kind == 1)
        d = contact + sslrl_rng_range(r, -0.002, 0.004);
    else if (kind == 2)
        d = P.robot_model == SSLRL_ROBOT_SSL
                ? sslrl_world_front_distance(&P) + sslrl_rng_range(r, -0.001, 0.008)
                : contact + sslrl_rng_range(r, 0.0, P.kick_reach);
    else if (kind == 3)
        d = contact + sslrl_rng_range(r, 0.0, 0.12);
    else if (kind == 4 && P.robot_model == SSLRL_ROBOT_SSL && P.capture_distance > 0)
        d = P.capture_distance + sslrl_rng_range(r, -0.002, 0.05);
    else if (kind == 4)
        d = contact + sslrl_rng_range(r, -0.002, 0.004);
    if (kind) {
        double x = s.ball[0] - d * cos(a), y = s.ball[1] - d * sin(a);
        if (fabs(x) < P.field.length / 2 && fabs(y) < P.field.width / 2 &&
            !sslrl_field_in_defense(&P.field, x, y)) {
            s.robot[0] = x;
            s.robot[1] = y;
            s.robot[2] = kind == 2 ? a + sslrl_rng_range(r, -0.3, 0.3) : s.robot[2];
        }
    }
    if (P.robot_model == SSLRL_ROBOT_SSL) { /* the SSL robot's own velocity */
        double v = sslrl_rng_range(r, 0, 2.0), dir = sslrl_rng_range(r, -M_PI, M_PI);
        s.robot_vel[0] = v * cos(dir);
        s.robot_vel[1] = v * sin(dir);
        s.robot_vel[2] = sslrl_rng_range(r, -3, 3);
        if (kind == 2 && sslrl_rng_uniform(r) < 0.5) /* a pushed ball, still sliding */
            s.ball_roll[0] = s.ball[2] + 0.3;
    }
    if (sslrl_rng_uniform(r) < 0.3) { /* later in the episode: keeper alerted */
        s.time = sslrl_rng_range(r, 0, 9.9);
        s.touch_time = sslrl_rng_uniform(r) < 0.5 ? -1 : s.time - 0.02;
    }
    return s;
}

static void check_against_rollouts(int id, int n_states, int stride)
{
    sslrl_skill *k = make_skill(id, 3);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    sslrl_rng r;
    sslrl_rng_seed(&r, 1000 + id);
    sslrl_state *fast = malloc(sizeof(sslrl_state) * SSLRL_MAX_ACTIONS);
    int compared = 0, touching = 0;
    for (int i = 0; i < n_states; i++) {
        sslrl_state s = random_state(e, &r, i % 5);
        sslrl_decision d;
        assert_int_equal(sslrl_skill_decide(k, &s, &d), SSLRL_OK);
        touching += d.n_rollouts > 1;
        memcpy(fast, sslrl_skill_next_states(k), sizeof(sslrl_state) * e->n_actions);
        int off = (int)sslrl_rng_below(&r, (uint32_t)stride);
        for (int a = off; a < e->n_actions; a += stride) {
            sslrl_state full;
            assert_int_equal(sslrl_skill_rollout(k, &s, a, &full), SSLRL_OK);
            if (memcmp(&full, &fast[a], sizeof full) != 0)
                fail_msg("exp %d state %d action %d: fast path differs from the rollout "
                         "(ball %.17g,%.17g vs %.17g,%.17g; outcome %d vs %d)",
                         id, i, a, fast[a].ball[0], fast[a].ball[1], full.ball[0], full.ball[1],
                         fast[a].outcome, full.outcome);
            compared++;
        }
        /* The kick actions always, at the kicker or not. */
        for (int a = e->n_actions - SSLRL_N_OMEGAS; a < e->n_actions; a++) {
            sslrl_state full;
            sslrl_skill_rollout(k, &s, a, &full);
            assert_memory_equal(&full, &fast[a], sizeof full);
        }
    }
    assert_true(compared > n_states * (e->n_actions / stride - 1));
    if (touching < n_states / 4)
        fail_msg("exp %d: only %d of %d states touching", id, touching, n_states);
    free(fast);
    sslrl_skill_destroy(k);
}

static void test_fast_path_equals_rollout_exp1(void **st) { (void)st; check_against_rollouts(1, 40, 3); }
static void test_fast_path_equals_rollout_exp2(void **st) { (void)st; check_against_rollouts(2, 40, 5); }
static void test_fast_path_equals_rollout_exp3(void **st) { (void)st; check_against_rollouts(3, 30, 9); }
static void test_fast_path_equals_rollout_exp4(void **st) { (void)st; check_against_rollouts(4, 30, 9); }
static void test_fast_path_equals_rollout_exp5(void **st) { (void)st; check_against_rollouts(5, 30, 9); }
static void test_fast_path_equals_rollout_exp6(void **st) { (void)st; check_against_rollouts(6, 30, 9); }

/* The same under the SSL robot model, on Division B. */
static void check_ssl(int id, int n_states, int stride)
{
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    check_against_rollouts(id, n_states, stride);
}
static int back_to_paper(void **st) { return setup(st); }
static void test_fast_path_ssl_exp1(void **st) { (void)st; check_ssl(1, 40, 3); }
/* The closed SSL body of weights format 2 (capture_distance 0), which the
 * shipped SSL nets plan with. */
static void test_fast_path_ssl_closed_exp3(void **st)
{
    (void)st;
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    P.capture_distance = 0;
    check_against_rollouts(3, 30, 9);
}
static void test_fast_path_ssl_exp2(void **st) { (void)st; check_ssl(2, 40, 5); }
static void test_fast_path_ssl_exp4(void **st) { (void)st; check_ssl(4, 30, 9); }
static void test_fast_path_ssl_exp5(void **st) { (void)st; check_ssl(5, 30, 9); }

/* How many live next states of the last decision the shield counted as
 * failures (q = 1 without a terminal outcome). */
static int n_ruled_out(const sslrl_skill *k)
{
    const double *q = sslrl_skill_q(k);
    const sslrl_state *nx = sslrl_skill_next_states(k);
    int n = 0;
    for (int a = 0; a < sslrl_skill_experiment(k)->n_actions; a++)
        n += nx[a].outcome == SSLRL_OUTCOME_NONE && q[a] == 1.0;
    return n;
}

/* The SSL robot's safety shield: started fast towards a touch line (but
 * still able to brake before it), a robot driven by an untrained net never
 * leaves the field nor enters a defense area, and the lookahead did count
 * some live next states as failures on the way (q = 1 without a terminal
 * outcome: those it could not have braked from). */
static void test_ssl_shield_keeps_robot_on_field(void **st)
{
    (void)st;
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    int shielded = 0;
    for (uint64_t seed = 1; seed <= 6; seed++) {
        sslrl_skill *k = make_skill(1, seed);
        sslrl_state s;
        assert_int_equal(sslrl_experiment_start(sslrl_skill_experiment(k), &P, seed, &s), SSLRL_OK);
        double side = seed % 2 ? 1.0 : -1.0, v = 1.5, room = v * v / (2 * P.robot_accel) + 0.05;
        s.robot[0] = -1.0 + 0.3 * (double)seed;
        s.robot[1] = side * (P.field.width / 2 - room);
        s.robot_vel[0] = 0.0;
        s.robot_vel[1] = side * v;
        for (int n = 0; n < 40 && s.outcome == SSLRL_OUTCOME_NONE; n++) {
            sslrl_decision d;
            assert_int_equal(sslrl_skill_decide(k, &s, &d), SSLRL_OK);
            shielded += n_ruled_out(k);
            assert_int_equal(sslrl_skill_transition(k, &s, d.action, &s), SSLRL_OK);
        }
        assert_int_not_equal(s.outcome, SSLRL_OUTCOME_ROBOT_OUT);
        assert_int_not_equal(s.outcome, SSLRL_OUTCOME_DEFENSE);
        sslrl_skill_destroy(k);
    }
    print_message("%d live next states counted as failures\n", shielded);
    assert_true(shielded > 0);
}

/* The shield comes before the kick checks: carrying the ball fast at a
 * defense area, a next state the robot could not brake from (at the end
 * of the action's held steps) counts as a failure even when a kick from it
 * would score, while the shield has any safe next state. (Only the first
 * held step is taken; the robot must not count on kicking at exactly that
 * moment.) Some of those kicks do score, so the rule is exercised. */
static void test_ssl_kick_does_not_rescue_shielded_state(void **st)
{
    (void)st;
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_skill *k = make_skill(1, 7);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    const int kick = e->n_actions - SSLRL_N_OMEGAS + SSLRL_N_OMEGAS / 2;
    sslrl_rng r;
    sslrl_rng_seed(&r, 91);
    int ruled_out = 0, would_score = 0;
    for (int i = 0; i < 12; i++) {
        sslrl_state s;
        assert_int_equal(sslrl_experiment_start(e, &P, 100 + (uint64_t)i, &s), SSLRL_OK);
        const double edge = P.field.length / 2 - P.field.defense_depth;
        s.ball[0] = edge - sslrl_rng_range(&r, 0.25, 0.6);
        s.ball[1] = sslrl_rng_range(&r, -0.2, 0.2);
        s.robot[0] = s.ball[0] - sslrl_world_front_distance(&P) - 0.002;
        s.robot[1] = s.ball[1];
        s.robot[2] = 0.0;
        s.robot_vel[0] = sslrl_rng_range(&r, 1.4, 2.0);
        s.robot_vel[1] = s.robot_vel[2] = 0.0;
        s.ball[2] = s.robot_vel[0];
        s.ball_roll[0] = s.ball[2];
        sslrl_decision d;
        assert_int_equal(sslrl_skill_decide(k, &s, &d), SSLRL_OK);
        const double *q = sslrl_skill_q(k);
        const sslrl_state *nx = sslrl_skill_next_states(k);
        if (n_ruled_out(k) == 0)
            continue;
        for (int a = 0; a < e->n_actions; a++) {
            if (nx[a].outcome != SSLRL_OUTCOME_NONE || nx[a].kicked ||
                !sslrl__robot_cannot_stay(&P, nx[a].robot, nx[a].robot_vel))
                continue;
            assert_true(q[a] == 1.0);
            ruled_out++;
            if (sslrl_world_ball_at_kicker(&P, nx[a].robot, nx[a].ball)) {
                sslrl_state from = nx[a], after;
                assert_int_equal(sslrl_skill_rollout(k, &from, kick, &after), SSLRL_OK);
                would_score += after.outcome == SSLRL_OUTCOME_GOAL;
            }
        }
    }
    print_message("%d next states ruled out, %d of them with a scoring kick\n", ruled_out, would_score);
    assert_true(would_score > 0);
    sslrl_skill_destroy(k);
}

/* The shield also rules out, while some next state keeps the robot safe
 * and the ball within reach, the next states that leave the ball at rest
 * deep in the defense area, where no robot outside it can reach it: here
 * the pushes of a ball that lies just outside the area. */
static void test_ssl_ball_left_in_defense_area_is_a_failure(void **st)
{
    (void)st;
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_skill *k = make_skill(1, 9);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    sslrl_rng r;
    sslrl_rng_seed(&r, 93);
    int ruled_out = 0;
    for (int i = 0; i < 16; i++) {
        sslrl_state s;
        assert_int_equal(sslrl_experiment_start(e, &P, 200 + (uint64_t)i, &s), SSLRL_OK);
        const double edge = P.field.length / 2 - P.field.defense_depth;
        /* the ball at rest just outside the area, the robot behind it */
        s.ball[0] = edge - sslrl_rng_range(&r, 0.03, 0.1);
        s.ball[1] = sslrl_rng_range(&r, -0.5, 0.5);
        double a = sslrl_rng_range(&r, -0.5, 0.5), d = sslrl_rng_range(&r, 0.1, 0.13);
        double v = sslrl_rng_range(&r, 0.3, 0.8);
        s.robot[0] = s.ball[0] - d * cos(a);
        s.robot[1] = s.ball[1] - d * sin(a);
        s.robot[2] = a;
        s.robot_vel[0] = v * cos(a);
        s.robot_vel[1] = v * sin(a);
        if (sslrl_field_in_defense(&P.field, s.robot[0], s.robot[1]))
            continue;
        sslrl_decision dec;
        assert_int_equal(sslrl_skill_decide(k, &s, &dec), SSLRL_OK);
        const double *q = sslrl_skill_q(k);
        const sslrl_state *nx = sslrl_skill_next_states(k);
        int reachable = 0;
        for (int b = 0; b < e->n_actions; b++)
            reachable |= nx[b].outcome == SSLRL_OUTCOME_NONE && q[b] < 1.0 &&
                         !sslrl__ball_lost_in_defense(&P, nx[b].ball);
        if (n_ruled_out(k) == 0 || !reachable)
            continue;
        for (int b = 0; b < e->n_actions; b++)
            if (nx[b].outcome == SSLRL_OUTCOME_NONE && !nx[b].kicked &&
                sslrl__ball_lost_in_defense(&P, nx[b].ball)) {
                assert_true(q[b] == 1.0);
                ruled_out++;
            }
    }
    print_message("%d next states ruled out for the ball\n", ruled_out);
    assert_true(ruled_out > 0);
    sslrl_skill_destroy(k);
}

/* Every q is the step's cost plus the discounted net value of the
 * features of its next state, each computed alone (no memo), the
 * terminal costs, or 0 after a kick check; the argmin takes the lowest
 * index. Experiment 3, and experiment 5 with a lead (its memo per robot
 * place). */
static void check_q_and_argmin(int id, double lead)
{
    sslrl_skill *k = make_led_skill(id, 5, lead);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    sslrl_rng r;
    sslrl_rng_seed(&r, 77);
    int kick_checked = 0;
    for (int i = 0; i < 40; i++) {
        sslrl_state s = random_state(e, &r, i % 5);
        if (i % 4 == 0) { /* one step short of a kick: behind the ball, aimed */
            double t[2], d = P.robot_radius + P.ball_radius + 0.03;
            sslrl_experiment_target(e, &P, &s, t);
            double h = atan2(t[1] - s.ball[1], t[0] - s.ball[0]);
            s.robot[0] = s.ball[0] - d * cos(h);
            s.robot[1] = s.ball[1] - d * sin(h);
            s.robot[2] = h;
            if (sslrl_field_in_defense(&P.field, s.robot[0], s.robot[1]))
                continue;
        }
        sslrl_decision d;
        assert_int_equal(sslrl_skill_decide(k, &s, &d), SSLRL_OK);
        const double *q = sslrl_skill_q(k);
        const sslrl_state *nx = sslrl_skill_next_states(k);
        for (int a = 0; a < e->n_actions; a++) {
            assert_true(q[a] >= d.value);
            if (q[a] == d.value && a < d.action) { /* lowest index on ties, but a kick turns least */
                sslrl_command ca, cb;
                sslrl_experiment_action(e, a, &ca);
                sslrl_experiment_action(e, d.action, &cb);
                assert_true(sslrl_experiment_is_kick(e, a) && sslrl_experiment_is_kick(e, d.action));
                assert_true(fabs(cb.omega) < fabs(ca.omega));
            }
            double expect;
            if (nx[a].outcome) {
                expect = sslrl_experiment_cost((sslrl_outcome)nx[a].outcome);
            } else {
                double x[SSLRL_MAX_FEATURES], v;
                sslrl_experiment_features(e, &P, &nx[a], x);
                sslrl_mlp_forward(sslrl_skill_mlp(k), x, &v);
                expect = 0.01 + 0.98 * v;
            }
            if (fabs(q[a] - expect) >= 1e-12) {
                /* Only a kick check may change a value: to 0 after the step. */
                assert_true(q[a] == 0.01 && !nx[a].outcome);
                sslrl_state after, from = nx[a];
                assert_int_equal(sslrl_skill_rollout(k, &from, e->n_actions - 1, &after), SSLRL_OK);
                assert_int_equal(after.outcome, SSLRL_OUTCOME_GOAL);
                kick_checked++;
            }
        }
        sslrl_command c;
        sslrl_experiment_action(e, d.action, &c);
        c.kick = sslrl_experiment_is_kick(e, d.action) && !s.kicked &&
                 sslrl_world_ball_at_kicker(&P, s.robot, s.ball);
        assert_memory_equal(&c, &d.command, sizeof c);
    }
    assert_true(kick_checked > 0);
    sslrl_skill_destroy(k);
}

static void test_q_and_argmin(void **st) { (void)st; check_q_and_argmin(3, 0); }
static void test_q_and_argmin_led(void **st) { (void)st; check_q_and_argmin(5, 1.0); }

static void test_scoring_kick_is_chosen(void **st)
{
    (void)st;
    /* At the kicker, 1 m from the goal, facing its centre: the kick scores
     * (cost 0), nothing else can, so the lookahead kicks. */
    sslrl_skill *k = make_skill(1, 9);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    sslrl_state s;
    sslrl_experiment_start(e, &P, 1, &s);
    double gx = P.field.length / 2, d = P.robot_radius + P.ball_radius + 0.002;
    s.ball[0] = gx - 1.0;
    s.ball[1] = 0.5;
    double h = atan2(-0.5, 1.0);
    s.robot[0] = s.ball[0] - d * cos(h);
    s.robot[1] = s.ball[1] - d * sin(h);
    s.robot[2] = h;
    sslrl_decision dec;
    assert_int_equal(sslrl_skill_decide(k, &s, &dec), SSLRL_OK);
    assert_true(sslrl_experiment_is_kick(e, dec.action));
    assert_true(dec.value == 0.0);
    assert_true(dec.command.kick == 1);
    assert_int_equal(sslrl_skill_next_states(k)[dec.action].outcome, SSLRL_OUTCOME_GOAL);
    /* Facing away from the goal, the kick misses: cost 1, not chosen. */
    s.robot[2] = h + M_PI / 2;
    s.robot[0] = s.ball[0] - d * cos(s.robot[2]);
    s.robot[1] = s.ball[1] - d * sin(s.robot[2]);
    assert_int_equal(sslrl_skill_decide(k, &s, &dec), SSLRL_OK);
    const double *q = sslrl_skill_q(k);
    assert_true(q[e->n_actions - 1] == 1.0);
    assert_false(sslrl_experiment_is_kick(e, dec.action));
    sslrl_skill_destroy(k);
}

/* A value calibration reads the value and never changes the decision:
 * the same action, value and next states with and without one; cost, goal
 * chance and time to the end are the map's at the state's time (-1 each
 * without a map); an impossible map is refused and the old one kept. */
/* A kick action kicks only from the ball at the kicker. Played on the
 * shipped Division B net of experiment 4 (2 test episodes), every
 * decision's command kicks exactly when its action is a kick, the ball is
 * at the kicker and not yet kicked; and the net does choose kick actions
 * away from the ball (they turn in place), whose command must not kick. */
typedef struct kick_count {
    const sslrl_experiment *e;
    sslrl_world_params p;
    int kicks, turns; /* kick actions at the kicker, and away from it */
} kick_count;

static void count_kick(void *user, const sslrl_state *s, const sslrl_decision *d, int a)
{
    kick_count *c = user;
    assert_int_equal(a, d->action);
    int at = !s->kicked && sslrl_world_ball_at_kicker(&c->p, s->robot, s->ball);
    int is_kick = sslrl_experiment_is_kick(c->e, d->action);
    assert_int_equal(d->command.kick, is_kick && at);
    c->kicks += is_kick && at;
    c->turns += is_kick && !at;
}

static void test_kick_command_only_at_the_kicker(void **st)
{
    (void)st;
    sslrl_skill *k = NULL;
    sslrl_weights_meta meta;
    char err[256];
    assert_int_equal(sslrl_skill_load("weights/divb-ssl/exp4.sslrlw", 4, &k, &meta, err, sizeof err), SSLRL_OK);
    kick_count c = {sslrl_skill_experiment(k), meta.world, 0, 0};
    const uint64_t episodes[2] = {0, 17}; /* 17 turns in place with kick actions */
    for (int i = 0; i < 2; i++) {
        sslrl_state fin;
        int steps;
        assert_int_equal(sslrl_skill_play(k, SSLRL_TEST_SEED_BASE + episodes[i], 0, NULL, count_kick, &c, &fin, &steps),
                         SSLRL_OK);
    }
    print_message("kick actions: %d at the kicker, %d away from it\n", c.kicks, c.turns);
    assert_true(c.kicks > 0 && c.turns > 0);
    sslrl_skill_destroy(k);
}

typedef struct early_plan {
    sslrl_skill *check; /* a second handle: the played one's arrays stay */
    int plans;          /* decisions counting on a kick inside the hold */
} early_plan;

/* A decision worth i steps' cost (0 < i < hold) counts on a kick after i
 * steps of its action: the world must hold it to that. */
static void check_early_kick(void *user, const sslrl_state *s, const sslrl_decision *d, int a)
{
    early_plan *c = user;
    const sslrl_experiment *e = sslrl_skill_experiment(c->check);
    const double step = sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    const int i = (int)lround(d->value / step);
    if (d->value <= 0 || i >= e->hold)
        return;
    assert_true(fabs(d->value - i * step) < 1e-12);
    sslrl_state at = *s, after;
    for (int j = 0; j < i; j++) {
        assert_int_equal(sslrl_skill_transition(c->check, &at, a, &at), SSLRL_OK);
        assert_int_equal(at.outcome, SSLRL_OUTCOME_NONE);
    }
    sslrl_decision kick;
    assert_int_equal(sslrl_skill_decide(c->check, &at, &kick), SSLRL_OK);
    assert_true(kick.value == 0 && kick.command.kick);
    assert_int_equal(sslrl_skill_transition(c->check, &at, kick.action, &after), SSLRL_OK);
    assert_int_equal(after.outcome, SSLRL_OUTCOME_GOAL);
    c->plans++;
}

static void test_early_kick_scores(void **st)
{
    (void)st;
    sslrl_skill *k = NULL;
    early_plan c = {NULL, 0};
    char err[256];
    assert_int_equal(sslrl_skill_load("weights/divb-ssl/exp4.sslrlw", 4, &k, NULL, err, sizeof err), SSLRL_OK);
    assert_int_equal(sslrl_skill_load("weights/divb-ssl/exp4.sslrlw", 4, &c.check, NULL, err, sizeof err),
                     SSLRL_OK);
    assert_true(sslrl_skill_experiment(k)->hold > 1);
    for (uint64_t i = 0; i < 5; i++) {
        sslrl_state fin;
        int steps;
        assert_int_equal(sslrl_skill_play(k, SSLRL_TEST_SEED_BASE + i, 0, NULL, check_early_kick, &c, &fin, &steps),
                         SSLRL_OK);
    }
    print_message("decisions counting on a kick inside the hold: %d\n", c.plans);
    assert_true(c.plans > 0);
    sslrl_skill_destroy(k);
    sslrl_skill_destroy(c.check);
}

static void test_calibration_reads_the_value(void **st)
{
    (void)st;
    sslrl_skill *plain = make_skill(3, 11), *cal = make_skill(3, 11);
    sslrl_value_calibration c;
    const double t[] = {0, 0, 0, 1, 1}, v[] = {0.0, 0.2, 0.9, 0.1, 0.5},
                 cost[] = {0.05, 0.4, 1.2, 0.3, 0.9}, goal[] = {1, 0.7, 0.05, 0.8, 0.3},
                 steps[] = {5, 40, 100, 10, 30};
    sslrl_test_calibration(&c, 5, 10, t, v, cost, goal, steps);
    assert_int_equal(sslrl_skill_set_calibration(cal, &c), SSLRL_OK);
    const sslrl_experiment *e = sslrl_skill_experiment(plain);
    sslrl_rng r;
    sslrl_rng_seed(&r, 5);
    int later = 0;
    for (int i = 0; i < 12; i++) {
        sslrl_state s = random_state(e, &r, i % 5);
        later += s.time >= 1;
        sslrl_decision a, b;
        assert_int_equal(sslrl_skill_decide(plain, &s, &a), SSLRL_OK);
        assert_int_equal(sslrl_skill_decide(cal, &s, &b), SSLRL_OK);
        assert_int_equal(a.action, b.action);
        assert_memory_equal(&a.value, &b.value, sizeof a.value);
        assert_memory_equal(sslrl_skill_next_states(plain), sslrl_skill_next_states(cal),
                            sizeof(sslrl_state) * (size_t)e->n_actions);
        assert_true(a.cost == -1 && a.goal_chance == -1 && a.time_to_end == -1);
        sslrl_value_estimate x = sslrl_value_calibration_apply(&c, b.value, s.time);
        assert_true(b.cost == x.cost && b.goal_chance == x.goal);
        assert_true(b.time_to_end == x.steps * P.decision_step);
        assert_true(b.cost > 0 && b.goal_chance > 0 && b.time_to_end > 0);
    }
    assert_true(later > 0);
    c.value[1] = 0.95; /* no longer increasing: refused, the old map stays */
    assert_int_equal(sslrl_skill_set_calibration(cal, &c), SSLRL_EINVAL);
    sslrl_state s = random_state(e, &r, 0);
    s.time = 0;
    sslrl_decision d;
    assert_int_equal(sslrl_skill_decide(cal, &s, &d), SSLRL_OK);
    c.value[1] = 0.2;
    assert_true(d.cost == sslrl_value_calibration_apply(&c, d.value, 0).cost);
    assert_int_equal(sslrl_skill_set_calibration(cal, NULL), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide(cal, &s, &d), SSLRL_OK);
    assert_true(d.cost == -1);
    assert_int_equal(sslrl_skill_set_calibration(NULL, &c), SSLRL_EINVAL);
    sslrl_skill_destroy(plain);
    sslrl_skill_destroy(cal);
}

static void test_errors(void **st)
{
    (void)st;
    sslrl_skill *k = make_skill(2, 1);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    sslrl_state s;
    sslrl_decision d;
    sslrl_experiment_start(e, &P, 1, &s);
    assert_int_equal(sslrl_skill_decide(k, NULL, &d), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide(k, &s, NULL), SSLRL_EINVAL);
    sslrl_state bad = s;
    bad.ball[3] = NAN;
    assert_int_equal(sslrl_skill_decide(k, &bad, &d), SSLRL_EINVAL);
    bad = s;
    bad.outcome = SSLRL_OUTCOME_GOAL;
    assert_int_equal(sslrl_skill_decide(k, &bad, &d), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_rollout(k, &s, -1, &bad), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide(k, &s, &d), SSLRL_OK); /* still works */
    /* A net for three inputs cannot serve a seven-variable experiment. */
    int sizes[3] = {3, 8, 1};
    sslrl_mlp *m = NULL;
    sslrl_mlp_create(3, sizes, 1, 1, &m);
    sslrl_skill *k2 = NULL;
    assert_int_equal(sslrl_skill_create(e, &P, m, 0.9, &k2), SSLRL_EMISMATCH);
    assert_null(k2);
    assert_int_equal(sslrl_skill_create(e, &P, m, 0.0, &k2), SSLRL_EINVAL);
    sslrl_mlp_destroy(m);
    /* A lead no file could carry: too slow, not finite, or on a ball at rest. */
    sslrl_experiment led = *e, still;
    int sizes2[3] = {e->n_features, 8, 1};
    sslrl_mlp_create(3, sizes2, 1, 1, &m);
    const double bad_lead[] = {0.01, NAN, -1};
    for (int i = 0; i < 3; i++) {
        led.lead_speed = bad_lead[i];
        assert_int_equal(sslrl_skill_create(&led, &P, m, 0.9, &k2), SSLRL_EINVAL);
    }
    led.lead_speed = 1.0;
    assert_int_equal(sslrl_skill_create(&led, &P, m, 0.9, &k2), SSLRL_OK);
    sslrl_skill_destroy(k2);
    sslrl_mlp_destroy(m);
    sslrl_experiment_for_world(1, &P, &still);
    still.lead_speed = 1.0;
    int sizes1[3] = {still.n_features, 8, 1};
    sslrl_mlp_create(3, sizes1, 1, 1, &m);
    assert_int_equal(sslrl_skill_create(&still, &P, m, 0.9, &k2), SSLRL_EINVAL);
    sslrl_mlp_destroy(m);
    sslrl_skill_destroy(k);
}

/* States for the split decision: the random ones, and robots racing at a
 * touch line (the shield rules some or all next states out) or pushing a
 * ball at a defense area (the ball lost there). */
static sslrl_state split_state(const sslrl_experiment *e, sslrl_rng *r, int i)
{
    sslrl_state s = random_state(e, r, i % 5);
    if (P.robot_model != SSLRL_ROBOT_SSL || i % 3 == 0)
        return s;
    const double v = sslrl_rng_range(r, 1.0, 2.0);
    if (i % 3 == 1) { /* at the line: room to brake from v, less some */
        const double room = i % 2 ? v * v / (2 * P.robot_accel) + sslrl_rng_range(r, -0.15, 0.05)
                                  : sslrl_rng_range(r, 0.0, 0.1);
        s.robot[1] = P.field.width / 2 - (room > 0.01 ? room : 0.01);
        s.robot_vel[0] = 0;
        s.robot_vel[1] = v;
    } else { /* carrying the ball at the defense area */
        const double edge = P.field.length / 2 - P.field.defense_depth;
        s.ball[0] = edge - sslrl_rng_range(r, 0.05, 0.4);
        s.ball[1] = sslrl_rng_range(r, -0.3, 0.3);
        s.robot[0] = s.ball[0] - sslrl_world_front_distance(&P) - 0.002;
        s.robot[1] = s.ball[1];
        s.robot[2] = 0;
        s.robot_vel[0] = v;
        s.robot_vel[1] = s.robot_vel[2] = 0;
        s.ball[2] = s.ball_roll[0] = v;
        s.ball[3] = s.ball_roll[1] = 0;
    }
    return s;
}

struct part_job {
    sslrl_skill *k;
    const sslrl_state *s;
    int part, n, rc;
};

static void *part_main(void *arg)
{
    struct part_job *j = arg;
    j->rc = sslrl_skill_decide_part(j->k, j->s, j->part, j->n);
    sslrl_world_thread_cleanup();
    return NULL;
}

/* A decision split into 2, 3 or 8 parts on handles of one skill (the
 * joining handle one of them or not, the parts on threads of their own or
 * one after another) is sslrl_skill_decide()'s, bit for bit: the action,
 * value and rollout count, every q and every next state. Every handle
 * decided another state before (the join must fill all of its arrays).
 * The nets are 32-32, the shipped shape, whose forward is the SIMD one
 * (sslrl_skill_can_split). */
static void check_parts(int id, int n_states)
{
    sslrl_skill *ref = make_wide_skill(id, 11, 0, 32), *h[SSLRL_SKILL_MAX_PARTS];
    for (int i = 0; i < SSLRL_SKILL_MAX_PARTS; i++)
        h[i] = make_wide_skill(id, 11, 0, 32);
    const sslrl_experiment *e = sslrl_skill_experiment(ref);
    const int n_act = e->n_actions;
    assert_true(sslrl_skill_can_split(ref));
    double *q0 = malloc(sizeof(double) * SSLRL_MAX_ACTIONS);
    sslrl_state *next0 = malloc(sizeof(sslrl_state) * SSLRL_MAX_ACTIONS), other;
    sslrl_rng r;
    sslrl_rng_seed(&r, 500 + id);
    int shielded = 0, all_out = 0;
    for (int i = 0; i < n_states; i++) {
        const sslrl_state s = split_state(e, &r, i);
        sslrl_decision d0, d1;
        assert_int_equal(sslrl_skill_decide(ref, &s, &d0), SSLRL_OK);
        memcpy(q0, sslrl_skill_q(ref), sizeof(double) * n_act);
        memcpy(next0, sslrl_skill_next_states(ref), sizeof(sslrl_state) * n_act);
        int live = 0, stuck = 0; /* stuck: could not brake on the field (the shield's level 1) */
        for (int a = 0; a < n_act; a++) {
            const sslrl_state *nx = &sslrl_skill_next_states(ref)[a];
            live += nx->outcome == SSLRL_OUTCOME_NONE;
            stuck += nx->outcome == SSLRL_OUTCOME_NONE &&
                     sslrl__robot_cannot_stay(&P, nx->robot, nx->robot_vel);
        }
        shielded += n_ruled_out(ref) > 0;
        all_out += live > 0 && stuck == live; /* then the net values them all */
        const int n = i % 3 == 0 ? 2 : i % 3 == 1 ? 3 : SSLRL_SKILL_MAX_PARTS;
        sslrl_skill *joiner = i % 2 ? h[0] : ref;
        sslrl_experiment_start(e, &P, 9000 + (uint64_t)i, &other); /* stale arrays everywhere */
        for (int p = 0; p < SSLRL_SKILL_MAX_PARTS; p++)
            assert_int_equal(sslrl_skill_decide(h[p], &other, &d1), SSLRL_OK);
        assert_int_equal(sslrl_skill_decide(ref, &other, &d1), SSLRL_OK);
        if (i % 4 == 0) {
            pthread_t th[SSLRL_SKILL_MAX_PARTS];
            struct part_job jobs[SSLRL_SKILL_MAX_PARTS];
            for (int p = 0; p < n; p++) {
                jobs[p] = (struct part_job){h[p], &s, p, n, -1};
                assert_int_equal(pthread_create(&th[p], NULL, part_main, &jobs[p]), 0);
            }
            for (int p = 0; p < n; p++) {
                pthread_join(th[p], NULL);
                assert_int_equal(jobs[p].rc, SSLRL_OK);
            }
        } else {
            for (int p = n - 1; p >= 0; p--)
                assert_int_equal(sslrl_skill_decide_part(h[p], &s, p, n), SSLRL_OK);
        }
        assert_int_equal(sslrl_skill_decide_join(joiner, &s, h, n, &d1), SSLRL_OK);
        assert_int_equal(d1.action, d0.action);
        assert_memory_equal(&d1.value, &d0.value, sizeof d0.value);
        assert_memory_equal(&d1.command, &d0.command, sizeof d0.command);
        assert_int_equal(d1.n_rollouts, d0.n_rollouts);
        assert_memory_equal(sslrl_skill_q(joiner), q0, sizeof(double) * n_act);
        for (int a = 0; a < n_act; a++)
            assert_memory_equal(&sslrl_skill_next_states(joiner)[a], &next0[a], sizeof(sslrl_state));
    }
    free(q0);
    free(next0);
    print_message("exp %d: %d of %d states with next states ruled out, %d with every one stuck\n", id, shielded,
                  n_states, all_out);
    if (P.robot_model == SSLRL_ROBOT_SSL)
        assert_true(shielded > 0 && all_out > 0);
    for (int i = 0; i < SSLRL_SKILL_MAX_PARTS; i++)
        sslrl_skill_destroy(h[i]);
    sslrl_skill_destroy(ref);
}

static void test_parts_paper(void **st)
{
    (void)st;
    check_parts(1, 12);
    check_parts(5, 12);
}

static void test_parts_ssl(void **st)
{
    (void)st;
    sslrl_world_params_init(&P, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    check_parts(2, 24);
    check_parts(4, 24);
}

/* A join refuses what it cannot join: a part missing, prepared on another
 * state or as another part, of another skill, or joined already. And a
 * net on the Eigen forward (16-16 nets: the output layer) does not split. */
static void test_parts_errors(void **st)
{
    (void)st;
    sslrl_skill *eig = make_skill(3, 2);
    sslrl_state s0;
    sslrl_experiment_start(sslrl_skill_experiment(eig), &P, 3, &s0);
    assert_false(sslrl_skill_can_split(eig));
    assert_false(sslrl_skill_can_split(NULL));
    assert_int_equal(sslrl_skill_decide_part(eig, &s0, 0, 2), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_part(eig, &s0, 0, 1), SSLRL_OK);
    sslrl_skill_destroy(eig);
    sslrl_skill *a = make_wide_skill(3, 2, 0, 32), *b = make_wide_skill(3, 2, 0, 32),
                *other = make_wide_skill(3, 9, 0, 32);
    sslrl_skill *parts[2] = {a, b};
    sslrl_state s, t;
    sslrl_decision d;
    sslrl_experiment_start(sslrl_skill_experiment(a), &P, 3, &s);
    t = s;
    t.ball[0] += 0.01;
    assert_int_equal(sslrl_skill_decide_part(a, &s, 2, 2), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_part(a, &s, 0, 0), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_part(a, &s, 0, SSLRL_SKILL_MAX_PARTS + 1), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_part(NULL, &s, 0, 1), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_part(a, NULL, 0, 1), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_part(a, &s, 0, 2), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_EINVAL); /* b: nothing */
    assert_int_equal(sslrl_skill_decide_part(b, &t, 1, 2), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_EINVAL); /* b: state t */
    assert_int_equal(sslrl_skill_decide_part(b, &s, 0, 2), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_EINVAL); /* b: part 0 */
    assert_int_equal(sslrl_skill_decide_part(b, &s, 1, 3), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_EINVAL); /* b: of 3 */
    parts[1] = other;
    assert_int_equal(sslrl_skill_decide_part(other, &s, 1, 2), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_EINVAL); /* another net */
    parts[1] = b;
    assert_int_equal(sslrl_skill_decide_part(b, &s, 1, 2), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, NULL), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_join(a, &s, NULL, 2, &d), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 3, &d), SSLRL_EINVAL);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_OK);
    assert_int_equal(sslrl_skill_decide_join(a, &s, parts, 2, &d), SSLRL_EINVAL); /* joined */
    sslrl_decision whole;
    assert_int_equal(sslrl_skill_decide(b, &s, &whole), SSLRL_OK);
    assert_int_equal(whole.action, d.action);
    sslrl_skill_destroy(a);
    sslrl_skill_destroy(b);
    sslrl_skill_destroy(other);
}

struct job {
    int id;
    int actions[60];
    double values[60];
};

static void *job_main(void *arg)
{
    struct job *j = arg;
    sslrl_skill *k = make_skill(j->id, 4);
    const sslrl_experiment *e = sslrl_skill_experiment(k);
    sslrl_state s;
    sslrl_experiment_start(e, &P, 5, &s);
    for (int i = 0; i < 60; i++) {
        sslrl_decision d;
        if (s.outcome) {
            sslrl_experiment_start(e, &P, 6 + (uint64_t)i, &s);
        }
        sslrl_skill_decide(k, &s, &d);
        j->actions[i] = d.action;
        j->values[i] = d.value;
        s = sslrl_skill_next_states(k)[d.action];
    }
    sslrl_skill_destroy(k);
    sslrl_world_thread_cleanup();
    return NULL;
}

static void test_two_threads(void **st)
{
    (void)st;
    struct job a[2] = {{.id = 4}, {.id = 5}}, b[2] = {{.id = 4}, {.id = 5}};
    pthread_t th[2];
    for (int i = 0; i < 2; i++)
        assert_int_equal(pthread_create(&th[i], NULL, job_main, &a[i]), 0);
    for (int i = 0; i < 2; i++)
        pthread_join(th[i], NULL);
    for (int i = 0; i < 2; i++) {
        job_main(&b[i]);
        assert_memory_equal(a[i].actions, b[i].actions, sizeof a[i].actions);
        assert_memory_equal(a[i].values, b[i].values, sizeof a[i].values);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fast_path_equals_rollout_exp1),
        cmocka_unit_test(test_fast_path_equals_rollout_exp2),
        cmocka_unit_test(test_fast_path_equals_rollout_exp3),
        cmocka_unit_test(test_fast_path_equals_rollout_exp4),
        cmocka_unit_test(test_fast_path_equals_rollout_exp5),
        cmocka_unit_test(test_fast_path_equals_rollout_exp6),
        cmocka_unit_test_teardown(test_fast_path_ssl_exp1, back_to_paper),
        cmocka_unit_test_teardown(test_fast_path_ssl_closed_exp3, back_to_paper),
        cmocka_unit_test_teardown(test_fast_path_ssl_exp2, back_to_paper),
        cmocka_unit_test_teardown(test_fast_path_ssl_exp4, back_to_paper),
        cmocka_unit_test_teardown(test_fast_path_ssl_exp5, back_to_paper),
        cmocka_unit_test_teardown(test_ssl_shield_keeps_robot_on_field, back_to_paper),
        cmocka_unit_test_teardown(test_ssl_kick_does_not_rescue_shielded_state, back_to_paper),
        cmocka_unit_test_teardown(test_ssl_ball_left_in_defense_area_is_a_failure, back_to_paper),
        cmocka_unit_test(test_q_and_argmin),
        cmocka_unit_test(test_q_and_argmin_led),
        cmocka_unit_test(test_scoring_kick_is_chosen),
        cmocka_unit_test(test_kick_command_only_at_the_kicker),
        cmocka_unit_test(test_early_kick_scores),
        cmocka_unit_test(test_calibration_reads_the_value),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_two_threads),
        cmocka_unit_test(test_parts_paper),
        cmocka_unit_test_teardown(test_parts_ssl, back_to_paper),
        cmocka_unit_test(test_parts_errors),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
