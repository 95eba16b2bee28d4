/* sslrl-train: TD value iteration with state-value functions and an MLP
 * (the paper's Algorithm 5) for one of the six experiments. */
#include <getopt.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "tool_common.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sslrl-train -e N [options]\n"
            "Trains the value function of experiment N (1-6) with Algorithm 5 and writes a\n"
            "weights file. The same arguments always give the same file, bit for bit.\n"
            "  -e, --experiment N   experiment 1-6 (required)\n"
            "  -n, --episodes N     training episodes (default 100)\n"
            "  -s, --seed S         seed of the net, the episodes and the exploration (default 1)\n"
            "      --hidden A,B     hidden layer sizes (default 32,32)\n"
            "      --gamma G        discount (default 0.98)\n"
            "      --epsilon E      exploration rate of the first episode (default 0.1)\n"
            "      --epsilon-min E  exploration rate of the last episode (default 0.01)\n"
            "      --lr R           Adam step size (default 0.003)\n"
            "      --epochs K       full-batch Adam steps after each episode (default 200)\n"
            "      --l2 W           weight decay on the weights (default 0)\n"
            "      --replay M       also train on the last M examples of earlier episodes\n"
            "                       (default 0: only the episode just played, as the paper)\n"
            "      --tests T        greedy test episodes after each training episode for the\n"
            "                       learning curve (default 5, the paper's)\n"
            "      --init-value V   the untrained net's output (optimistic start; default 0.05,\n"
            "                       0 keeps the random initialisation)\n"
            "      --guide G        probability that an exploratory step follows the scripted\n"
            "                       baseline, falling linearly to 0 over --guide-episodes\n"
            "                       (default 0: plain epsilon-greedy, as the paper)\n"
            "      --guide-episodes N  episodes over which the guide fades (default 0)\n"
            "      --sweeps K       after each episode, K times: recompute the targets of every\n"
            "                       stored state with the current net, then train (fitted\n"
            "                       value iteration over the replay; default 0, as the paper)\n"
            "      --mc N           every round, N greedy episodes instead of the exploring one\n"
            "                       (approximate policy iteration): half from training starts,\n"
            "                       half from states drawn as --sample draws them; every state\n"
            "                       on their paths joins the training set with the cost that\n"
            "                       followed it, capped at 1 (in this deterministic world the\n"
            "                       current policy's own value). The sweeps then refresh only\n"
            "                       the --sample states (default 0)\n"
            "      --lambda L       --mc targets as lambda-returns over the lookahead's values\n"
            "                       along the path (1: the costs alone, 0: the lookahead's own\n"
            "                       values; default 1)\n"
            "      --branches B     --mc: from B states of each episode's path, one random\n"
            "                       action and the greedy policy after it (default 0)\n"
            "      --search K       direct policy search instead of value training: every round\n"
            "                       adds --sigma times a standard normal to every parameter and\n"
            "                       keeps the change if the greedy policy's total cost over K\n"
            "                       training episodes is no higher than the kept net's on the\n"
            "                       same K (new ones every round; default 0)\n"
            "      --sigma S        --search's step (default 0.001)\n"
            "      --improve N      rollout policy improvement instead of value targets: every\n"
            "                       round, N greedy episodes from training starts; at --probes\n"
            "                       of each one's states the lookahead's --candidates best\n"
            "                       actions are each taken and followed by the greedy policy to\n"
            "                       the end (their exact costs); where the lookahead ranks a\n"
            "                       costlier action within --margin of the cheapest or above it,\n"
            "                       their next states' targets move apart to the margin; the\n"
            "                       other candidates and --anchors random next states keep\n"
            "                       their values. The round trains on that set alone\n"
            "                       (default 0)\n"
            "      --candidates K   --improve: actions compared (2-32, default 8)\n"
            "      --probes P       --improve: states probed an episode (0-32, default 4)\n"
            "      --fail-probes F  --improve: states probed a failed episode (0-32, default P)\n"
            "      --min-gain G     --improve: reorder only where an action gains at least G\n"
            "                       over the lookahead's choice (default 0: any half step)\n"
            "      --anchors A      --improve: random next states kept a probe (0-64, default 16)\n"
            "      --margin M       --improve: the q gap to make (default 0.005)\n"
            "      --threads N      threads for the sweeps, --mc, --search, --improve and --select\n"
            "                       (default 2)\n"
            "      --sample N       add N states drawn around the ball (a third anywhere 0.11-2 m\n"
            "                       away, a third within 0.4 m, a third behind it roughly aimed)\n"
            "                       to the training set for good; the sweeps keep their targets\n"
            "                       current (fitted value iteration; default 0)\n"
            "      --select V       every --select-every rounds (default 3) play V validation\n"
            "                       episodes and write the net that scored most (default 0:\n"
            "                       the last net)\n"
            "      --init FILE      start from the net in FILE (another experiment's, same\n"
            "                       hidden layers; extra inputs start at zero weight) instead\n"
            "                       of a random one; --select then also judges it untrained\n"
            "      --curve FILE     write the learning curve as CSV\n"
            "      --field NAME     paper | divb | diva (default paper)\n"
            "      --robot NAME     robot model: paper | ssl (default paper)\n"
            "      --lead U         a moving ball's net inputs lead it at U m/s (the ball where\n"
            "                       a robot at U meets it; default 0: where it is, as the paper)\n"
            "      --world FILE     train in the world FILE records (every parameter of its\n"
            "                       field and robot model) instead of --field's and --robot's\n"
            "  -o, --out FILE       weights file (default weights/expN.sslrlw)\n"
            "  -q, --quiet          no per-episode progress\n"
            "The file records the world, the lead and the TD options above; not --mc, --branches,\n"
            "--lambda, --search, --sigma, --improve and its options or --world (keep the\n"
            "command). Under --improve the log's \"steps\" are the round's reordered states and\n"
            "\"cost\" their mean gain. Under --mc the log's\n"
            "and curve's \"steps\" are the round's states and its outcome \"mc\"; under --search\n"
            "\"steps\" is the candidate's cost in hundredths and the outcome \"kept\" or \"undone\".\n");
}

/* The training set: visited states, their net inputs and their targets. */
typedef struct {
    int nf;
    int n, cap;
    double *X, *t;
    sslrl_state *s;
    const sslrl_experiment *e;
    const sslrl_world_params *p;
} dataset;

/* Room for `need` examples. Returns 0 or -1 (out of memory; d as it was,
 * some arrays larger). */
static int ds_reserve(dataset *d, long need)
{
    if (need <= d->cap)
        return 0;
    int cap = d->cap ? d->cap : 1024;
    while (cap < need)
        cap *= 2;
    if (tool_resize(&d->X, sizeof(double) * (size_t)cap * (size_t)d->nf) ||
        tool_resize(&d->t, sizeof(double) * (size_t)cap) || tool_resize(&d->s, sizeof(sslrl_state) * (size_t)cap))
        return -1;
    d->cap = cap;
    return 0;
}

static int ds_push(dataset *d, const sslrl_state *s, double t)
{
    if (ds_reserve(d, (long)d->n + 1) != 0)
        return -1;
    sslrl_experiment_features(d->e, d->p, s, &d->X[(size_t)d->n * (size_t)d->nf]);
    d->s[d->n] = *s;
    d->t[d->n++] = t;
    return 0;
}

/* Appends src's examples (the same experiment) to d. Returns 0 or -1. */
static int ds_append(dataset *d, const dataset *src)
{
    if (ds_reserve(d, (long)d->n + src->n) != 0)
        return -1;
    size_t nf = (size_t)d->nf, n = (size_t)src->n;
    memcpy(&d->X[(size_t)d->n * nf], src->X, sizeof(double) * n * nf);
    memcpy(&d->t[d->n], src->t, sizeof(double) * n);
    memcpy(&d->s[d->n], src->s, sizeof(sslrl_state) * n);
    d->n += src->n;
    return 0;
}

/* Keeps the first `fixed` examples and the last m of the others. */
static void ds_keep_last(dataset *d, int fixed, int m)
{
    if (d->n - fixed <= m)
        return;
    int drop = d->n - fixed - m;
    size_t nf = (size_t)d->nf;
    memmove(&d->X[(size_t)fixed * nf], &d->X[(size_t)(fixed + drop) * nf], sizeof(double) * (size_t)m * nf);
    memmove(&d->t[fixed], &d->t[fixed + drop], sizeof(double) * (size_t)m);
    memmove(&d->s[fixed], &d->s[fixed + drop], sizeof(sslrl_state) * (size_t)m);
    d->n = fixed + m;
}

/* The i-th state of the fixed sample: an episode start whose robot is put
 * around the ball, in the ball-target frame, from one of three layers in
 * turn: anywhere 0.11-2 m from the ball facing anywhere; 0.11-0.4 m from
 * it facing anywhere; in the 0.35 m x 0.2 m box behind the ball facing
 * within 0.5 rad of the target. Moving-ball experiments also get a random
 * robot velocity at one of the experiment's speeds; a smarter keeper waits
 * where its policy takes it. */
static void sample_state(const sslrl_experiment *e, const sslrl_world_params *p, sslrl_rng *r, long i,
                         sslrl_state *s)
{
    const sslrl_field *f = &p->field;
    const double contact = sslrl_world_front_distance(p);
    for (;;) {
        sslrl_experiment_start(e, p, sslrl_rng_next(r) % TOOL_CURVE_SEED_BASE, s);
        if (e->keeper_mode == SSLRL_KEEPER_SMARTER)
            sslrl_field_defense_border(f, s->ball[0], s->ball[1], &s->keeper[0], &s->keeper[1]);
        double t[2];
        sslrl_experiment_target(e, p, s, t);
        double th = atan2(t[1] - s->ball[1], t[0] - s->ball[0]);
        double px, py, h;
        if (i % 3 == 2) {
            px = sslrl_rng_range(r, -0.35, -contact);
            py = sslrl_rng_range(r, -0.1, 0.1);
            h = sslrl_rng_range(r, -0.5, 0.5);
            if (px * px + py * py < contact * contact)
                continue;
        } else {
            double d = sslrl_rng_range(r, contact, i % 3 == 0 ? 2.0 : 0.4);
            double a = sslrl_rng_range(r, -M_PI, M_PI);
            px = d * cos(a);
            py = d * sin(a);
            h = sslrl_rng_range(r, -M_PI, M_PI);
        }
        double x = s->ball[0] + px * cos(th) - py * sin(th), y = s->ball[1] + px * sin(th) + py * cos(th);
        if (fabs(x) > f->length / 2 || fabs(y) > f->width / 2 || sslrl_field_in_defense(f, x, y))
            continue;
        s->robot[0] = x;
        s->robot[1] = y;
        s->robot[2] = atan2(sin(th + h), cos(th + h));
        if (e->moving_ball) {
            double v = e->speeds[sslrl_rng_below(r, (uint32_t)e->n_speeds)], dir = sslrl_rng_range(r, -M_PI, M_PI);
            s->robot_vel[0] = v * cos(dir);
            s->robot_vel[1] = v * sin(dir);
        }
        if (e->velocity_inputs && sslrl_rng_uniform(r) < 0.6) {
            /* The SSL robot's own velocity: behind the ball, coming in
             * along the aim line at up to 1 m/s; elsewhere anything up
             * to 1.5 m/s. The other states start at rest. */
            double v, dir;
            if (i % 3 == 2) {
                v = sslrl_rng_range(r, 0, 1.0);
                dir = th + sslrl_rng_range(r, -0.3, 0.3);
            } else {
                v = sslrl_rng_range(r, 0, 1.5);
                dir = sslrl_rng_range(r, -M_PI, M_PI);
            }
            s->robot_vel[0] = v * cos(dir);
            s->robot_vel[1] = v * sin(dir);
            s->robot_vel[2] = sslrl_rng_range(r, -2.0, 2.0);
        }
        return;
    }
}

/* One training episode of Algorithm 5: at every step the lookahead gives
 * v = min_a q_a, (s, v) joins the training set, and the agent takes the
 * best action, or with probability eps a random one, or with probability
 * guide the scripted baseline's. */
static int train_episode(sslrl_skill *k, dataset *d, uint64_t seed, double eps, double guide,
                         sslrl_rng *rng, sslrl_state *s, int *steps)
{
    const sslrl_experiment *e = d->e;
    int rc = sslrl_experiment_start(e, d->p, seed, s);
    *steps = 0;
    while (rc == SSLRL_OK && s->outcome == SSLRL_OUTCOME_NONE) {
        sslrl_decision dec;
        if ((rc = sslrl_skill_decide(k, s, &dec)) != SSLRL_OK)
            break;
        if (ds_push(d, s, dec.value) != 0)
            return SSLRL_ENOMEM;
        int a = dec.action;
        double u = sslrl_rng_uniform(rng);
        if (u < eps)
            a = (int)sslrl_rng_below(rng, (uint32_t)e->n_actions);
        else if (u < eps + guide)
            a = sslrl_experiment_scripted_action(e, d->p, s);
        sslrl_skill_transition(k, s, a, s);
        ++*steps;
    }
    return rc;
}

/* ---- work over the workers -------------------------------------------------------- */

enum { MAX_WORKERS = 16 }; /* --threads' limit */

/* Item i of a parallel loop, on worker w's skill. Returns an SSLRL code. */
typedef int (*item_fn)(void *ctx, sslrl_skill *k, int w, long i);

typedef struct {
    item_fn fn;
    void *ctx;
    sslrl_skill *k;
    int w;
    long from, to;
    int rc;
} work_job;

static void *work_main(void *arg)
{
    work_job *j = arg;
    for (long i = j->from; i < j->to && j->rc == SSLRL_OK; i++)
        j->rc = j->fn(j->ctx, j->k, j->w, i);
    sslrl_world_thread_cleanup();
    return NULL;
}

/* fn(ctx, worker, w, i) for i in [0, n), worker w taking the w-th
 * contiguous share, each worker's net a copy of `net`. The result never
 * depends on the number of workers when fn's results are read in worker
 * order. Returns SSLRL_OK or the first error. */
static int parallel_for(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, long n, item_fn fn,
                        void *ctx)
{
    pthread_t th[MAX_WORKERS];
    work_job jobs[MAX_WORKERS];
    int created[MAX_WORKERS] = {0};
    for (int w = 0; w < n_workers; w++) {
        sslrl_mlp_copy_params(sslrl_skill_mlp(workers[w]), net);
        jobs[w] = (work_job){fn, ctx, workers[w], w, n * w / n_workers, n * (w + 1) / n_workers, SSLRL_OK};
    }
    for (int w = 1; w < n_workers; w++)
        if (pthread_create(&th[w], NULL, work_main, &jobs[w]) == 0)
            created[w] = 1;
        else
            jobs[w].rc = SSLRL_ETHREAD;
    work_main(&jobs[0]);
    for (int w = 1; w < n_workers; w++)
        if (created[w])
            pthread_join(th[w], NULL);
    for (int w = 0; w < n_workers; w++)
        if (jobs[w].rc != SSLRL_OK)
            return jobs[w].rc;
    return SSLRL_OK;
}

/* A sweep: the targets of every stored state recomputed by the lookahead
 * with the current net (fitted value iteration). */
static int sweep_item(void *ctx, sslrl_skill *k, int w, long i)
{
    (void)w;
    dataset *d = ctx;
    sslrl_decision dec;
    int rc = sslrl_skill_decide(k, &d->s[i], &dec);
    d->t[i] = dec.value;
    return rc;
}

static int sweep(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, dataset *d, long n)
{
    return parallel_for(workers, n_workers, net, n, sweep_item, d);
}

/* ---- the greedy policy to the end ------------------------------------------------- */

/* Called at every state of a greedy path with its decision, before the step. */
typedef int (*visit_fn)(void *ctx, const sslrl_state *s, const sslrl_decision *d);

/* Plays the greedy policy from *s to the episode's end (*s ends terminal),
 * visit (may be NULL) seeing every state on the way; *steps counts the
 * decisions. Returns an SSLRL code. */
static int follow_greedy(sslrl_skill *k, sslrl_state *s, visit_fn visit, void *ctx, long *steps)
{
    int rc = SSLRL_OK;
    *steps = 0;
    while (rc == SSLRL_OK && s->outcome == SSLRL_OUTCOME_NONE) {
        sslrl_decision dec;
        if ((rc = sslrl_skill_decide(k, s, &dec)) == SSLRL_OK && (!visit || (rc = visit(ctx, s, &dec)) == SSLRL_OK))
            rc = sslrl_skill_transition(k, s, dec.action, s);
        ++*steps;
    }
    return rc;
}

/* ---- Monte-Carlo targets (--mc) --------------------------------------------------- */

/* A round of greedy episodes over the workers: --mc's, and --improve's. */
typedef struct {
    const sslrl_experiment *e;
    const sslrl_world_params *p;
    uint64_t seed;
    long round, per_round;
    double gamma, lambda;
    int branches;
    int candidates, anchors, probes, fail_probes; /* --improve: actions compared by rollouts,
                                         actions kept as they are, probed states an episode
                                         (a failed one) */
    double margin, min_gain;
    struct {
        long probed, reordered; /* states probed, and those whose targets moved */
        double gain;       /* their summed cost gain (the policy's over the best's) */
    } stats[MAX_WORKERS];  /* --improve: each worker's */
    dataset buf[MAX_WORKERS]; /* each worker's states; t: the lookahead's value, then the target */
} mc_round;

/* Plays the greedy policy from s to the end, every state into b with the
 * cost that followed it: the value the lookahead's q of the action taken
 * would have under an exact net (the terminal cost, plus a step's cost for
 * every decision after the state's, discounted), or with lambda < 1 the
 * lambda-return over the lookahead's values along the way. A target is at
 * most 1, the sigmoid's range: a failure after many steps is a failure. */
static int push_visited(void *ctx, const sslrl_state *s, const sslrl_decision *d)
{
    return ds_push(ctx, s, d->value) == 0 ? SSLRL_OK : SSLRL_ENOMEM;
}

static int play_greedy(sslrl_skill *k, const mc_round *m, dataset *b, sslrl_state s)
{
    const long first = b->n;
    long steps;
    int rc = follow_greedy(k, &s, push_visited, b, &steps);
    if (rc != SSLRL_OK)
        return rc;
    /* A state's step is one decision; the lookahead's q discounts once per
     * held action (hold decisions), so a decision discounts by gamma^(1/hold). */
    const double step = sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    const double discount = m->e->hold > 1 ? pow(m->gamma, 1.0 / m->e->hold) : m->gamma;
    double g = sslrl_experiment_cost((sslrl_outcome)s.outcome); /* the return after state q */
    for (long q = b->n - 1; q >= first; q--) {
        g = (1.0 - m->lambda) * b->t[q] + m->lambda * g;
        b->t[q] = g < 1.0 ? g : 1.0;
        g = step + discount * g;
    }
    return SSLRL_OK;
}

/* Episode i of the round: even ones from a training start, odd ones from a
 * drawn state (sample_state's layers in turn), each from a seed of its
 * own; played greedily to its end. Then m->branches times: a state of that
 * path, one uniformly random action from it, and the greedy policy from
 * there to the end, so that the set also holds the values of next states
 * the lookahead compares but the policy does not take. */
static int mc_item(void *ctx, sslrl_skill *k, int w, long i)
{
    mc_round *m = ctx;
    dataset *b = &m->buf[w];
    const uint64_t j = (uint64_t)(m->round * m->per_round + i);
    sslrl_rng r;
    sslrl_rng_seed(&r, tool_train_seed(m->seed ^ 0x4D43534Dull, j));
    sslrl_state s;
    int rc = SSLRL_OK;
    if (i % 2 == 0)
        rc = sslrl_experiment_start(m->e, m->p, tool_train_seed(m->seed ^ 0x4D435354ull, j), &s);
    else
        sample_state(m->e, m->p, &r, i / 2, &s);
    const long first = b->n;
    if (rc == SSLRL_OK)
        rc = play_greedy(k, m, b, s);
    const long len = b->n - first;
    for (int br = 0; br < m->branches && len > 0 && rc == SSLRL_OK; br++) {
        sslrl_state from = b->s[first + (long)sslrl_rng_below(&r, (uint32_t)len)], next;
        sslrl_decision dec;
        int a = (int)sslrl_rng_below(&r, (uint32_t)m->e->n_actions);
        if ((rc = sslrl_skill_decide(k, &from, &dec)) == SSLRL_OK &&
            (rc = sslrl_skill_transition(k, &from, a, &next)) == SSLRL_OK)
            rc = play_greedy(k, m, b, next);
    }
    return rc;
}

/* One round of --mc: n greedy episodes over the workers, their states and
 * targets appended to d in episode order. Returns an SSLRL code; *states
 * counts the states added. */
static int mc_play(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, mc_round *m, dataset *d,
                   long *states)
{
    for (int w = 0; w < n_workers; w++)
        m->buf[w].n = 0;
    int rc = parallel_for(workers, n_workers, net, m->per_round, mc_item, m);
    *states = 0;
    for (int w = 0; w < n_workers && rc == SSLRL_OK; w++) {
        rc = ds_append(d, &m->buf[w]) == 0 ? SSLRL_OK : SSLRL_ENOMEM;
        *states += m->buf[w].n;
    }
    return rc;
}

/* ---- rollout policy improvement (--improve) --------------------------------------- */

enum { MAX_CANDIDATES = 32, MAX_ANCHORS = 64, MAX_PROBES = 32 };

/* The cost of the greedy policy from s to the episode's end: a step's cost
 * a decision plus the terminal cost (0 decisions from a terminal state). */
static int greedy_cost(sslrl_skill *k, sslrl_state s, double *cost)
{
    long steps;
    int rc = follow_greedy(k, &s, NULL, NULL, &steps);
    double c = 0;
    for (long i = 0; i < steps; i++)
        c += sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    *cost = c + sslrl_experiment_cost((sslrl_outcome)s.outcome);
    return rc;
}

typedef struct {
    int a;
    double q;          /* the lookahead's q */
    double r;          /* the exact cost of the action, then the greedy policy */
    double v, target;  /* the net's value of the next state, and its target */
    int trainable;     /* q is the net's: a live next state the shield and the kick check left alone */
    sslrl_state next;
} candidate;

/* The net's value of a live next state, and whether the lookahead's q_a
 * is made of it (else the shield, the kick check or the terminal cost set q_a). */
static void net_value(sslrl_skill *k, const mc_round *m, candidate *c)
{
    c->trainable = 0;
    c->v = c->target = 0;
    if (c->next.outcome != SSLRL_OUTCOME_NONE)
        return;
    double x[SSLRL_MAX_FEATURES];
    sslrl_experiment_features(m->e, m->p, &c->next, x);
    sslrl_mlp_forward(sslrl_skill_mlp(k), x, &c->v);
    const double step = m->e->hold * sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    c->trainable = fabs(c->q - (step + m->gamma * c->v)) < 1e-9;
    c->target = c->v;
}

/* Targets that order the candidates as their exact costs do: when an
 * action costs less (by more than half a step) than others that the
 * lookahead ranks within the margin of it or above it, its next state's
 * target moves down and theirs up, to the margin's two sides of the middle
 * (only trainable ones move), if it gains at least m->min_gain over the
 * lookahead's choice. The others keep their values. Returns 1 when
 * something moved. */
static int order_targets(const mc_round *m, candidate *c, int n)
{
    const double tol = 0.5 * sslrl_experiment_cost(SSLRL_OUTCOME_NONE), mg = m->margin;
    const double step = m->e->hold * sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    int best = 0;
    for (int i = 1; i < n; i++)
        if (c[i].r < c[best].r - tol)
            best = i;
    if (c[0].r - c[best].r < m->min_gain)
        return 0;
    const double qs = c[best].q;
    double qb = INFINITY;
    int live_bad = 0;
    for (int i = 0; i < n; i++)
        if (c[i].r > c[best].r + tol && c[i].q < qs + mg) {
            qb = c[i].q < qb ? c[i].q : qb;
            live_bad |= c[i].trainable;
        }
    if (qb == INFINITY || (!c[best].trainable && !live_bad))
        return 0;
    const double mid = c[best].trainable && live_bad ? 0.5 * (qs + qb)
                       : c[best].trainable           ? qb - 0.5 * mg
                                                     : qs + 0.5 * mg;
    const double lo = (mid - 0.5 * mg - step) / m->gamma, hi = (mid + 0.5 * mg - step) / m->gamma;
    if (c[best].trainable && c[best].target > lo)
        c[best].target = lo;
    for (int i = 0; i < n; i++)
        if (c[i].trainable && c[i].r > c[best].r + tol && c[i].q < mid + 0.5 * mg && c[i].target < hi)
            c[i].target = hi;
    for (int i = 0; i < n; i++) /* inside the sigmoid's range */
        c[i].target = c[i].target < 1e-3 ? 1e-3 : c[i].target > 1 - 1e-3 ? 1 - 1e-3 : c[i].target;
    return 1;
}

/* A probed state: the lookahead's m->candidates best actions, each taken
 * once and followed by the greedy policy to the end; their next states join
 * the set with targets that order them as those exact costs do, and
 * m->anchors random actions' next states with their values as they are. */
static int probe(sslrl_skill *k, mc_round *m, int w, const sslrl_state *s, sslrl_rng *r)
{
    sslrl_decision dec;
    int rc = sslrl_skill_decide(k, s, &dec);
    if (rc != SSLRL_OK)
        return rc;
    const int n_act = m->e->n_actions;
    const double *q = sslrl_skill_q(k);
    const sslrl_state *nx = sslrl_skill_next_states(k);
    candidate c[MAX_CANDIDATES + MAX_ANCHORS];
    sslrl_state after[MAX_CANDIDATES];
    int n = 0;
    for (int a = 0; a < n_act; a++) { /* the best by q, in order (ties: the lower index) */
        if (n == m->candidates && q[a] >= c[n - 1].q)
            continue;
        int j = n < m->candidates ? n++ : n - 1;
        for (; j > 0 && c[j - 1].q > q[a]; j--)
            c[j] = c[j - 1];
        c[j] = (candidate){.a = a, .q = q[a], .next = nx[a]};
    }
    for (int i = 0; i < m->anchors; i++) {
        int a = (int)sslrl_rng_below(r, (uint32_t)n_act);
        c[n + i] = (candidate){.a = a, .q = q[a], .next = nx[a]};
    }
    /* the steps really taken, while the decision's next states are current */
    for (int i = 0; i < n && rc == SSLRL_OK; i++)
        rc = sslrl_skill_transition(k, s, c[i].a, &after[i]);
    for (int i = 0; i < n + m->anchors; i++)
        net_value(k, m, &c[i]);
    for (int i = 0; i < n && rc == SSLRL_OK; i++) {
        rc = greedy_cost(k, after[i], &c[i].r);
        c[i].r += sslrl_experiment_cost(SSLRL_OUTCOME_NONE);
    }
    if (rc != SSLRL_OK)
        return rc;
    m->stats[w].probed++;
    if (order_targets(m, c, n)) {
        m->stats[w].reordered++;
        double rmin = c[0].r;
        for (int i = 1; i < n; i++)
            rmin = c[i].r < rmin ? c[i].r : rmin;
        m->stats[w].gain += c[0].r - rmin;
    }
    for (int i = 0; i < n + m->anchors; i++)
        if (c[i].trainable && ds_push(&m->buf[w], &c[i].next, c[i].target) != 0)
            return SSLRL_ENOMEM;
    return SSLRL_OK;
}

/* Episode i of an --improve round: a greedy episode from a training start of
 * its own; m->probes of its states (m->fail_probes if it failed), drawn
 * uniformly (reservoir), probed. */
typedef struct {
    sslrl_state pick[MAX_PROBES];
    long seen;
    int want;
    sslrl_rng *r;
} reservoir;

static int keep_visited(void *ctx, const sslrl_state *s, const sslrl_decision *d)
{
    (void)d;
    reservoir *v = ctx;
    if (v->seen < v->want) {
        v->pick[v->seen] = *s;
    } else {
        uint32_t at = sslrl_rng_below(v->r, (uint32_t)(v->seen + 1));
        if (at < (uint32_t)v->want)
            v->pick[at] = *s;
    }
    v->seen++;
    return SSLRL_OK;
}

static int improve_item(void *ctx, sslrl_skill *k, int w, long i)
{
    mc_round *m = ctx;
    const uint64_t j = (uint64_t)(m->round * m->per_round + i);
    sslrl_rng r;
    sslrl_rng_seed(&r, tool_train_seed(m->seed ^ 0x494D5052ull, j));
    sslrl_state s;
    reservoir v = {.want = m->probes > m->fail_probes ? m->probes : m->fail_probes, .r = &r};
    sslrl_state *pick = v.pick;
    long steps;
    int rc = sslrl_experiment_start(m->e, m->p, tool_train_seed(m->seed ^ 0x494D5053ull, j), &s);
    if (rc == SSLRL_OK)
        rc = follow_greedy(k, &s, keep_visited, &v, &steps);
    const long seen = v.seen, want = v.want;
    /* shuffled, the reservoir's first picks are a uniform draw of their own */
    const long kept = seen < want ? seen : want;
    for (long p = kept - 1; p > 0; p--) {
        long q = (long)sslrl_rng_below(&r, (uint32_t)(p + 1));
        sslrl_state tmp = pick[p];
        pick[p] = pick[q];
        pick[q] = tmp;
    }
    const int n_probe = s.outcome == SSLRL_OUTCOME_GOAL ? m->probes : m->fail_probes;
    for (long p = 0; p < seen && p < n_probe && rc == SSLRL_OK; p++)
        rc = probe(k, m, w, &pick[p], &r);
    return rc;
}

/* One round of --improve over the workers: the set is the round's examples,
 * in episode order. */
static int improve_play(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, mc_round *m, dataset *d)
{
    memset(m->stats, 0, sizeof m->stats);
    for (int w = 0; w < n_workers; w++)
        m->buf[w].n = 0;
    int rc = parallel_for(workers, n_workers, net, m->per_round, improve_item, m);
    for (int w = 0; w < n_workers && rc == SSLRL_OK; w++)
        rc = ds_append(d, &m->buf[w]) == 0 ? SSLRL_OK : SSLRL_ENOMEM;
    return rc;
}

/* Starts net from the net in file `path` (transfer from another
 * experiment): the same hidden layers; the file's inputs map onto the first
 * inputs of net, any further inputs (velocities) start with zero weights
 * and the default normalisation. Returns 0, or -1 with a message. */
static int warm_start(sslrl_mlp *net, const char *path)
{
    sslrl_mlp *src = NULL;
    sslrl_weights_meta meta;
    char err[512];
    if (sslrl_weights_load(path, 0, 1, &src, &meta, err, sizeof err) != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: --init: %s\n", err);
        return -1;
    }
    int L = sslrl_mlp_n_layers(net), ni = sslrl_mlp_size(net, 0), si = sslrl_mlp_size(src, 0);
    int ok = sslrl_mlp_n_layers(src) == L && si <= ni;
    for (int l = 1; ok && l < L; l++)
        ok = sslrl_mlp_size(src, l) == sslrl_mlp_size(net, l);
    if (!ok) {
        fprintf(stderr, "sslrl-train: --init: %s has another shape (same hidden layers and at most %d inputs needed)\n",
                path, ni);
        sslrl_mlp_destroy(src);
        return -1;
    }
    double off[SSLRL_MAX_FEATURES], sc[SSLRL_MAX_FEATURES], soff[SSLRL_MAX_FEATURES], ssc[SSLRL_MAX_FEATURES];
    sslrl_mlp_get_normalisation(net, off, sc);
    sslrl_mlp_get_normalisation(src, soff, ssc);
    memcpy(off, soff, sizeof(double) * (size_t)si);
    memcpy(sc, ssc, sizeof(double) * (size_t)si);
    sslrl_mlp_set_normalisation(net, off, sc);
    double *d = sslrl_mlp_params(net);
    const double *q = sslrl_mlp_params_const(src);
    int h1 = sslrl_mlp_size(net, 1);
    for (int r = 0; r < h1; r++) /* the first layer, row by row */
        for (int c = 0; c < ni; c++)
            d[r * ni + c] = c < si ? q[r * si + c] : 0.0;
    size_t rest = sslrl_mlp_n_params(src) - (size_t)h1 * (size_t)si;
    memcpy(&d[h1 * ni], &q[h1 * si], sizeof(double) * rest);
    sslrl_mlp_destroy(src);
    return 0;
}

/* Greedy episodes over the workers, summed as integers (the same sum in
 * any order and at any thread count): episode i has seed first_seed + i
 * (validation) or tool_train_seed(salted seed, first + i) (--search's
 * training episodes), and counts 1 for a goal (goals) or its cost in
 * hundredths (a decision after the first 1, a failure 100). */
typedef struct {
    int cost;              /* 0: goals, 1: cost in hundredths */
    uint64_t first_seed;   /* validation */
    uint64_t seed;         /* --search: tool_train_seed(seed ^ salt, first + i) */
    long first;
    long sum[MAX_WORKERS];
} tally;

static int tally_item(void *ctx, sslrl_skill *k, int w, long i)
{
    tally *ty = ctx;
    uint64_t seed = ty->cost ? tool_train_seed(ty->seed ^ 0x53524348ull, (uint64_t)(ty->first + i))
                             : ty->first_seed + (uint64_t)i;
    sslrl_state f;
    int steps;
    int rc = sslrl_skill_play(k, seed, 0, NULL, NULL, NULL, &f, &steps);
    const int goal = f.outcome == SSLRL_OUTCOME_GOAL;
    ty->sum[w] += ty->cost ? (steps > 0 ? steps - 1 : 0) + (goal ? 0 : 100) : goal;
    return rc;
}

/* n episodes of *ty over the workers: the sum, or -1 on an error. */
static long tally_play(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, tally *ty, long n)
{
    if (parallel_for(workers, n_workers, net, n, tally_item, ty) != SSLRL_OK)
        return -1;
    long total = 0;
    for (int w = 0; w < n_workers; w++)
        total += ty->sum[w];
    return total;
}

/* Goals of the greedy policy on the first n validation episodes. */
static int validation_goals(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, long n)
{
    tally ty = {.first_seed = TOOL_VALIDATION_SEED_BASE};
    return (int)tally_play(workers, n_workers, net, &ty, n);
}

/* --search: the greedy policy's cost on round r's k training episodes. */
static long search_cost(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, uint64_t seed, long r,
                        long k)
{
    tally ty = {.cost = 1, .seed = seed, .first = r * k};
    return tally_play(workers, n_workers, net, &ty, k);
}

static int parse_hidden(const char *arg, int *sizes, int *n)
{
    const char *p = arg;
    *n = 0;
    while (p && *p) {
        char *end;
        long v = strtol(p, &end, 10);
        if (end == p || v < 1 || v > SSLRL_MLP_MAX_WIDTH || *n >= SSLRL_MLP_MAX_LAYERS - 2)
            return -1;
        sizes[(*n)++] = (int)v;
        p = *end == ',' ? end + 1 : end;
        if (*end && *end != ',')
            return -1;
    }
    return *n > 0 ? 0 : -1;
}

/* ---- the command line ------------------------------------------------------------ */

typedef struct options {
    long exp_id, episodes, epochs, replay, tests, guide_episodes, sweeps, threads, n_sample, mc, branches, search;
    long improve, candidates, anchors, probes, fail_probes;
    double margin, min_gain;
    long select_n, select_every;
    uint64_t seed;
    double gamma, eps0, eps1, lr, init_value, guide0, l2, lambda, lead, sigma;
    int hidden[SSLRL_MLP_MAX_LAYERS], n_hidden;
    const char *curve_path, *out_path, *init_path, *world_path;
    sslrl_field_preset preset;
    sslrl_robot_model robot;
    int quiet;
    char default_out[64];
} options;

/* Returns 0 to train, 1 after --help, 2 on a usage error (said why). */
static int parse_args(int argc, char **argv, options *o)
{
    enum { O_HIDDEN = 256, O_GAMMA, O_EPS, O_EPSMIN, O_LR, O_EPOCHS, O_REPLAY, O_TESTS, O_CURVE, O_FIELD, O_INIT, O_GUIDE, O_GUIDE_EPS, O_SWEEPS, O_THREADS, O_SAMPLE, O_L2, O_SELECT, O_SELECT_EVERY, O_INIT_FROM, O_ROBOT, O_MC, O_LAMBDA, O_WORLD, O_BRANCHES, O_LEAD, O_SEARCH, O_SIGMA, O_IMPROVE, O_CANDIDATES, O_ANCHORS, O_PROBES, O_MARGIN, O_FAIL_PROBES, O_MIN_GAIN };
    static const struct option longopts[] = {
        {"experiment", required_argument, 0, 'e'}, {"episodes", required_argument, 0, 'n'},
        {"seed", required_argument, 0, 's'},       {"hidden", required_argument, 0, O_HIDDEN},
        {"gamma", required_argument, 0, O_GAMMA},  {"epsilon", required_argument, 0, O_EPS},
        {"epsilon-min", required_argument, 0, O_EPSMIN}, {"lr", required_argument, 0, O_LR},
        {"epochs", required_argument, 0, O_EPOCHS}, {"replay", required_argument, 0, O_REPLAY},
        {"tests", required_argument, 0, O_TESTS},  {"curve", required_argument, 0, O_CURVE},
        {"field", required_argument, 0, O_FIELD}, {"robot", required_argument, 0, O_ROBOT}, {"world", required_argument, 0, O_WORLD}, {"lead", required_argument, 0, O_LEAD}, {"search", required_argument, 0, O_SEARCH}, {"sigma", required_argument, 0, O_SIGMA}, {"improve", required_argument, 0, O_IMPROVE}, {"candidates", required_argument, 0, O_CANDIDATES}, {"anchors", required_argument, 0, O_ANCHORS}, {"probes", required_argument, 0, O_PROBES}, {"margin", required_argument, 0, O_MARGIN}, {"fail-probes", required_argument, 0, O_FAIL_PROBES}, {"min-gain", required_argument, 0, O_MIN_GAIN},  {"init-value", required_argument, 0, O_INIT},
        {"guide", required_argument, 0, O_GUIDE},  {"guide-episodes", required_argument, 0, O_GUIDE_EPS},
        {"sweeps", required_argument, 0, O_SWEEPS}, {"mc", required_argument, 0, O_MC}, {"lambda", required_argument, 0, O_LAMBDA}, {"branches", required_argument, 0, O_BRANCHES}, {"threads", required_argument, 0, O_THREADS},
        {"sample", required_argument, 0, O_SAMPLE}, {"l2", required_argument, 0, O_L2},
        {"select", required_argument, 0, O_SELECT}, {"select-every", required_argument, 0, O_SELECT_EVERY},
        {"init", required_argument, 0, O_INIT_FROM},  {"out", required_argument, 0, 'o'},
        {"quiet", no_argument, 0, 'q'},            {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->episodes = 100;
    o->epochs = 200;
    o->tests = 5;
    o->seed = 1;
    o->gamma = 0.98;
    o->eps0 = 0.1;
    o->eps1 = 0.01;
    o->lr = 0.003;
    o->init_value = 0.05;
    o->threads = 2;
    o->select_every = 3;
    o->lambda = 1.0;
    o->sigma = 0.001;
    o->candidates = 8;
    o->anchors = 16;
    o->probes = 4;
    o->fail_probes = -1; /* --probes */
    o->margin = 0.005;
    o->n_hidden = 2;
    o->hidden[0] = o->hidden[1] = 32;
    const char *field_name = "paper", *robot_name = "paper";
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "e:n:s:o:qh", longopts, NULL)) != -1) {
        switch (c) {
        case 'e': bad |= tool_int("--experiment", optarg, 1, 6, &o->exp_id); break;
        case 'n': bad |= tool_int("--episodes", optarg, 1, 1000000, &o->episodes); break;
        case 's': bad |= tool_u64("--seed", optarg, &o->seed); break;
        case O_HIDDEN:
            if (parse_hidden(optarg, o->hidden, &o->n_hidden)) {
                fprintf(stderr, "--hidden: expected sizes like 32,32 (1-%d each, at most %d layers)\n",
                        SSLRL_MLP_MAX_WIDTH, SSLRL_MLP_MAX_LAYERS - 2);
                bad = 1;
            }
            break;
        case O_GAMMA: bad |= tool_double("--gamma", optarg, 1e-6, 1.0, &o->gamma); break;
        case O_EPS: bad |= tool_double("--epsilon", optarg, 0.0, 1.0, &o->eps0); break;
        case O_EPSMIN: bad |= tool_double("--epsilon-min", optarg, 0.0, 1.0, &o->eps1); break;
        case O_LR: bad |= tool_double("--lr", optarg, 1e-9, 10.0, &o->lr); break;
        case O_EPOCHS: bad |= tool_int("--epochs", optarg, 0, 1000000, &o->epochs); break;
        case O_REPLAY: bad |= tool_int("--replay", optarg, 0, 100000000, &o->replay); break;
        case O_TESTS: bad |= tool_int("--tests", optarg, 0, 1000, &o->tests); break;
        case O_CURVE: o->curve_path = optarg; break;
        case O_FIELD: field_name = optarg; break;
        case O_ROBOT: robot_name = optarg; break;
        case O_WORLD: o->world_path = optarg; break;
        case O_SEARCH: bad |= tool_int("--search", optarg, 0, 1000000, &o->search); break;
        case O_SIGMA: bad |= tool_double("--sigma", optarg, 1e-9, 1.0, &o->sigma); break;
        case O_IMPROVE: bad |= tool_int("--improve", optarg, 0, 100000, &o->improve); break;
        case O_CANDIDATES: bad |= tool_int("--candidates", optarg, 2, MAX_CANDIDATES, &o->candidates); break;
        case O_ANCHORS: bad |= tool_int("--anchors", optarg, 0, MAX_ANCHORS, &o->anchors); break;
        case O_PROBES: bad |= tool_int("--probes", optarg, 0, MAX_PROBES, &o->probes); break;
        case O_MARGIN: bad |= tool_double("--margin", optarg, 0.0, 1.0, &o->margin); break;
        case O_FAIL_PROBES: bad |= tool_int("--fail-probes", optarg, 0, MAX_PROBES, &o->fail_probes); break;
        case O_MIN_GAIN: bad |= tool_double("--min-gain", optarg, 0.0, 2.0, &o->min_gain); break;
        case O_LEAD: bad |= tool_double("--lead", optarg, 0.0, SSLRL_LEAD_SPEED_MAX, &o->lead); break;
        case O_GUIDE: bad |= tool_double("--guide", optarg, 0.0, 1.0, &o->guide0); break;
        case O_GUIDE_EPS: bad |= tool_int("--guide-episodes", optarg, 0, 1000000, &o->guide_episodes); break;
        case O_SWEEPS: bad |= tool_int("--sweeps", optarg, 0, 1000, &o->sweeps); break;
        case O_MC: bad |= tool_int("--mc", optarg, 0, 100000, &o->mc); break;
        case O_BRANCHES: bad |= tool_int("--branches", optarg, 0, 1000, &o->branches); break;
        case O_LAMBDA: bad |= tool_double("--lambda", optarg, 0.0, 1.0, &o->lambda); break;
        case O_THREADS: bad |= tool_int("--threads", optarg, 1, MAX_WORKERS, &o->threads); break;
        case O_INIT_FROM: o->init_path = optarg; break;
        case O_SELECT: bad |= tool_int("--select", optarg, 0, 100000, &o->select_n); break;
        case O_SELECT_EVERY: bad |= tool_int("--select-every", optarg, 1, 100000, &o->select_every); break;
        case O_L2: bad |= tool_double("--l2", optarg, 0.0, 1.0, &o->l2); break;
        case O_SAMPLE: bad |= tool_int("--sample", optarg, 0, 10000000, &o->n_sample); break;
        case O_INIT: bad |= tool_double("--init-value", optarg, 0.0, 0.999, &o->init_value); break;
        case 'o': o->out_path = optarg; break;
        case 'q': o->quiet = 1; break;
        case 'h': usage(stdout); return 1;
        default: bad = 1;
        }
    }
    if (bad || optind != argc || o->exp_id == 0) {
        if (!bad && o->exp_id == 0)
            fprintf(stderr, "sslrl-train: --experiment is required\n");
        usage(stderr);
        return 2;
    }
    if (o->search > 0 && (o->mc > 0 || o->n_sample > 0 || o->sweeps > 0)) {
        fprintf(stderr, "sslrl-train: --search trains no value: no --mc, --sample or --sweeps with it\n");
        return 2;
    }
    if (o->improve > 0 && (o->mc > 0 || o->search > 0 || o->n_sample > 0 || o->sweeps > 0 || o->guide0 > 0)) {
        fprintf(stderr, "sslrl-train: --improve trains on its own probes: no --mc, --search, --sample, "
                        "--sweeps or --guide with it\n");
        return 2;
    }
    if (o->mc > 0 && o->guide0 > 0) {
        fprintf(stderr, "sslrl-train: --mc replaces the exploring episode: no --guide with it\n");
        return 2;
    }
    sslrl_experiment probe;
    sslrl_experiment_get((int)o->exp_id, &probe);
    if (sslrl_experiment_set_lead(&probe, o->lead) != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: --lead %g: want 0, or %g-%g m/s for a moving-ball experiment (2, 5, 6)\n",
                o->lead, SSLRL_LEAD_SPEED_MIN, SSLRL_LEAD_SPEED_MAX);
        return 2;
    }
    if (o->fail_probes < 0)
        o->fail_probes = o->probes;
    if (o->n_sample > 0 && o->sweeps == 0)
        o->sweeps = 1; /* a fixed sample needs its targets refreshed */
    if (sslrl_field_preset_parse(field_name, &o->preset) != SSLRL_OK) {
        fprintf(stderr, "--field: unknown field '%s' (paper, divb, diva)\n", field_name);
        return 2;
    }
    if (sslrl_robot_model_parse(robot_name, &o->robot) != SSLRL_OK) {
        fprintf(stderr, "--robot: unknown robot model '%s' (paper, ssl)\n", robot_name);
        return 2;
    }
    if (!o->out_path) {
        snprintf(o->default_out, sizeof o->default_out, "weights/exp%ld.sslrlw", o->exp_id);
        o->out_path = o->default_out;
    }
    return 0;
}

/* ---- a training run ------------------------------------------------------------------ */

enum { WINDOW = 100 }; /* the running success rate is over this many test episodes */

typedef struct trainer {
    const options *o;
    sslrl_world_params p;
    sslrl_experiment e;
    sslrl_skill *k;        /* the agent; its net is the one trained */
    sslrl_mlp *net;        /* sslrl_skill_mlp(k) */
    sslrl_mlp *best;       /* --select: the net of the best validation so far */
    int best_goals;
    long best_round;
    sslrl_skill *workers[MAX_WORKERS];
    mc_round mc;           /* --mc: this round's greedy episodes */
    sslrl_mlp *incumbent;  /* --search: the net kept so far */
    FILE *curve;
    sslrl_mlp_train_opts opts;
    sslrl_rng rng;
    dataset ds;
    unsigned char window[WINDOW];
    int win_n, win_pos, win_goals;
    double t0;
} trainer;

/* A new net (or the --init one) for the run's experiment, as its skill. */
static int make_agent(trainer *t)
{
    const options *o = t->o;
    int sizes[SSLRL_MLP_MAX_LAYERS], n_sizes = 0;
    sizes[n_sizes++] = t->e.n_features;
    for (int i = 0; i < o->n_hidden; i++)
        sizes[n_sizes++] = o->hidden[i];
    sizes[n_sizes++] = 1;
    sslrl_mlp *net = NULL;
    int rc = sslrl_mlp_create(n_sizes, sizes, 1, o->seed, &net);
    if (rc == SSLRL_OK) {
        double off[SSLRL_MAX_FEATURES], sc[SSLRL_MAX_FEATURES];
        sslrl_experiment_normalisation(&t->e, off, sc);
        rc = sslrl_mlp_set_normalisation(net, off, sc);
    }
    if (rc == SSLRL_OK && o->init_value > 0 && !o->init_path) /* the output bias: V starts near init_value */
        sslrl_mlp_params(net)[sslrl_mlp_n_params(net) - 1] = log(o->init_value / (1 - o->init_value));
    if (rc == SSLRL_OK && o->init_path && warm_start(net, o->init_path) != 0) {
        sslrl_mlp_destroy(net);
        return -1;
    }
    if (rc == SSLRL_OK)
        rc = sslrl_skill_create(&t->e, &t->p, net, o->gamma, &t->k);
    sslrl_mlp_destroy(net);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: cannot set up: %s\n", sslrl_strerror(rc));
        return -1;
    }
    t->net = sslrl_skill_mlp(t->k);
    return 0;
}

/* The agent, the sweep workers, the curve file and the fixed sample.
 * Returns 0 or -1 (said why). */
static int setup(trainer *t)
{
    const options *o = t->o;
    if (o->world_path) {
        sslrl_weights_meta meta;
        char err[512];
        sslrl_mlp *m = NULL;
        if (sslrl_weights_load(o->world_path, 0, 1, &m, &meta, err, sizeof err) != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: --world: %s\n", err);
            return -1;
        }
        sslrl_mlp_destroy(m);
        t->p = meta.world;
    } else {
        sslrl_world_params_init(&t->p, o->preset, o->robot);
    }
    sslrl_experiment_for_world((int)o->exp_id, &t->p, &t->e);
    sslrl_experiment_set_lead(&t->e, o->lead); /* checked by parse_args() */
    if (make_agent(t) != 0)
        return -1;
    if (o->select_n > 0 && sslrl_mlp_clone(t->net, &t->best) != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: out of memory\n");
        return -1;
    }
    t->best_goals = -1;
    if (o->search > 0 && sslrl_mlp_clone(t->net, &t->incumbent) != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: out of memory\n");
        return -1;
    }
    for (long w = 0; w < o->threads; w++) {
        int rc = sslrl_skill_create(&t->e, &t->p, t->net, o->gamma, &t->workers[w]);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: cannot set up: %s\n", sslrl_strerror(rc));
            return -1;
        }
    }
    if (o->curve_path) {
        if (!(t->curve = fopen(o->curve_path, "w"))) {
            fprintf(stderr, "sslrl-train: cannot write %s: %s\n", o->curve_path, strerror(errno));
            return -1;
        }
        fprintf(t->curve, "episode,steps,outcome,cost,loss,test_goals,tests,running_rate,epsilon,elapsed_s\n");
    }
    sslrl_mlp_train_opts_default(&t->opts);
    t->opts.epochs = (int)o->epochs;
    t->opts.lr = o->lr;
    t->opts.l2 = o->l2;
    sslrl_rng_seed(&t->rng, o->seed ^ 0x5EED5EEDull);
    t->ds = (dataset){.nf = t->e.n_features, .e = &t->e, .p = &t->p};
    t->mc = (mc_round){.e = &t->e, .p = &t->p, .seed = o->seed, .per_round = o->mc, .gamma = o->gamma,
                     .lambda = o->lambda, .branches = (int)o->branches,
                     .candidates = (int)o->candidates, .anchors = (int)o->anchors, .probes = (int)o->probes,
                     .fail_probes = (int)o->fail_probes, .margin = o->margin, .min_gain = o->min_gain};
    if (o->improve > 0)
        t->mc.per_round = o->improve;
    for (int w = 0; w < MAX_WORKERS; w++) /* empty sets of the same experiment */
        t->mc.buf[w] = t->ds;
    t->t0 = tool_now();
    if (!o->quiet)
        fprintf(stderr, "sslrl-train: experiment %ld, %ld episodes, seed %llu, %d actions\n", o->exp_id,
                o->episodes, (unsigned long long)o->seed, t->e.n_actions);
    sslrl_rng srng;
    sslrl_rng_seed(&srng, o->seed ^ 0xA5A5A5A5ull);
    for (long i = 0; i < o->n_sample; i++) {
        sslrl_state st;
        sample_state(&t->e, &t->p, &srng, i, &st);
        if (ds_push(&t->ds, &st, 0.0) != 0) {
            fprintf(stderr, "sslrl-train: out of memory\n");
            return -1;
        }
    }
    /* A started net (--init) gives the fixed sample its first targets: the
     * first fit would otherwise pull it towards 0 on every sampled state
     * and undo the start before any sweep. (A new net keeps the 0 targets,
     * as the shipped from-scratch nets were trained.) */
    int rc;
    if (o->init_path && o->n_sample > 0 && (rc = sweep(t->workers, (int)o->threads, t->net, &t->ds, t->ds.n)) != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: sweep failed: %s\n", sslrl_strerror(rc));
        return -1;
    }
    return 0;
}

/* Trains the net on the training set (and sweeps). Returns 0 or -1. */
static int fit(trainer *t, double *loss)
{
    const options *o = t->o;
    *loss = 0;
    for (long sw = 0; sw <= o->sweeps && t->ds.n > 0 && o->epochs > 0; sw++) {
        int rc;
        if (sw > 0 && (rc = sweep(t->workers, (int)o->threads, t->net, &t->ds, o->mc > 0 ? o->n_sample : t->ds.n)) != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: sweep failed: %s\n", sslrl_strerror(rc));
            return -1;
        }
        if ((rc = sslrl_mlp_train(t->net, t->ds.X, t->ds.t, t->ds.n, &t->opts, loss)) != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: training failed: %s\n", sslrl_strerror(rc));
            return -1;
        }
    }
    return 0;
}

/* The learning curve's test episodes after round ep; returns the goals. */
static int curve_tests(trainer *t, long ep)
{
    int goals = 0;
    for (long i = 0; i < t->o->tests; i++) {
        sslrl_state tf;
        int ts;
        sslrl_skill_play(t->k, TOOL_CURVE_SEED_BASE + (uint64_t)(ep * t->o->tests + i), 0, NULL, NULL,
                         NULL, &tf, &ts);
        int g = tf.outcome == SSLRL_OUTCOME_GOAL;
        goals += g;
        if (t->win_n == WINDOW)
            t->win_goals -= t->window[t->win_pos];
        else
            t->win_n++;
        t->window[t->win_pos] = (unsigned char)g;
        t->win_goals += g;
        t->win_pos = (t->win_pos + 1) % WINDOW;
    }
    return goals;
}

/* --select: model selection on validation episodes (never the test seeds). */
static int select_round(trainer *t, long ep)
{
    const options *o = t->o;
    if (o->select_n <= 0 || ((ep + 1) % o->select_every != 0 && ep + 1 != o->episodes))
        return 0;
    int vg = validation_goals(t->workers, (int)o->threads, t->net, o->select_n);
    if (vg < 0) {
        fprintf(stderr, "sslrl-train: validation after round %ld failed\n", ep + 1);
        return -1;
    }
    if (vg >= t->best_goals) {
        t->best_goals = vg;
        t->best_round = ep + 1;
        sslrl_mlp_copy_params(t->best, t->net);
    }
    if (!o->quiet)
        fprintf(stderr, "  validation after round %ld: %d/%ld goals (best %d, round %ld)\n", ep + 1, vg,
                o->select_n, t->best_goals, t->best_round);
    return 0;
}

/* Round ep: one episode, training, the curve's tests, selection, the log
 * line. Round -1 (--init with --select) only judges the starting net.
 * Returns 0 or -1. */
static int train_round(trainer *t, long ep)
{
    const options *o = t->o;
    if (ep < 0) {
        if ((t->best_goals = validation_goals(t->workers, (int)o->threads, t->net, o->select_n)) < 0) {
            fprintf(stderr, "sslrl-train: validation of the starting net failed\n");
            return -1;
        }
        sslrl_mlp_copy_params(t->best, t->net);
        if (!o->quiet)
            fprintf(stderr, "  validation of the starting net: %d/%ld goals\n", t->best_goals, o->select_n);
        return 0;
    }
    double eps = o->episodes > 1 ? o->eps0 + (o->eps1 - o->eps0) * (double)ep / (double)(o->episodes - 1) : o->eps0;
    if (o->replay == 0)
        t->ds.n = (int)o->n_sample;
    long steps;
    const char *outcome;
    double cost;
    if (o->search > 0) { /* a step of the parameters, kept if it costs no more on the round's episodes */
        const long kept = search_cost(t->workers, (int)o->threads, t->net, o->seed, ep, o->search);
        if (kept < 0) {
            fprintf(stderr, "sslrl-train: round %ld failed\n", ep + 1);
            return -1;
        }
        sslrl_rng r;
        sslrl_rng_seed(&r, tool_train_seed(o->seed ^ 0x5349474Dull, (uint64_t)ep));
        double *prm = sslrl_mlp_params(t->net);
        for (size_t i = 0; i < sslrl_mlp_n_params(t->net); i++)
            prm[i] += o->sigma * sslrl_rng_normal(&r);
        steps = search_cost(t->workers, (int)o->threads, t->net, o->seed, ep, o->search);
        if (steps < 0) {
            fprintf(stderr, "sslrl-train: round %ld failed\n", ep + 1);
            return -1;
        }
        if (steps <= kept) {
            sslrl_mlp_copy_params(t->incumbent, t->net);
            outcome = "kept";
        } else {
            sslrl_mlp_copy_params(t->net, t->incumbent);
            outcome = "undone";
        }
        cost = (double)steps / (100.0 * (double)o->search);
    } else if (o->improve > 0) { /* the round's probes are the whole set */
        t->ds.n = 0;
        t->mc.round = ep;
        int rc = improve_play(t->workers, (int)o->threads, t->net, &t->mc, &t->ds);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: round %ld failed: %s\n", ep + 1, sslrl_strerror(rc));
            return -1;
        }
        long probed = 0, reordered = 0;
        double gain = 0;
        for (long w = 0; w < o->threads; w++) {
            probed += t->mc.stats[w].probed;
            reordered += t->mc.stats[w].reordered;
            gain += t->mc.stats[w].gain;
        }
        if (!o->quiet)
            fprintf(stderr, "  round %ld: %ld states probed, %ld reordered (mean gain %.3f), %d examples\n",
                    ep + 1, probed, reordered, reordered ? gain / (double)reordered : 0.0, t->ds.n);
        steps = reordered;
        cost = reordered ? gain / (double)reordered : 0.0;
        outcome = "improve";
    } else if (o->mc > 0) { /* the round's greedy episodes, their states at the end of the set */
        const int first = t->ds.n;
        t->mc.round = ep;
        int rc = mc_play(t->workers, (int)o->threads, t->net, &t->mc, &t->ds, &steps);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: round %ld failed: %s\n", ep + 1, sslrl_strerror(rc));
            return -1;
        }
        cost = 0;
        for (int i = first; i < t->ds.n; i++)
            cost += t->ds.t[i] / (double)steps;
        outcome = "mc";
    } else {
        sslrl_state fin;
        int n;
        double guide = o->guide_episodes > 0 && ep < o->guide_episodes
                           ? o->guide0 * (1.0 - (double)ep / (double)o->guide_episodes) : 0.0;
        int rc = train_episode(t->k, &t->ds, tool_train_seed(o->seed, (uint64_t)ep), eps, guide, &t->rng, &fin,
                               &n);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: episode %ld failed: %s\n", ep + 1, sslrl_strerror(rc));
            return -1;
        }
        steps = n;
        cost = 0.01 * (n - 1) + sslrl_experiment_cost((sslrl_outcome)fin.outcome);
        outcome = sslrl_outcome_name((sslrl_outcome)fin.outcome);
    }
    if (o->replay > 0)
        ds_keep_last(&t->ds, (int)o->n_sample, (int)o->replay);
    double loss = 0;
    if (o->search == 0 && fit(t, &loss) != 0)
        return -1;
    int goals = curve_tests(t, ep);
    double rate = t->win_n ? (double)t->win_goals / t->win_n : 0;
    if (select_round(t, ep) != 0)
        return -1;
    double el = tool_now() - t->t0;
    if (!o->quiet)
        fprintf(stderr, "ep %4ld/%ld  steps %3ld  %-9s  cost %.2f  loss %.2e  tests %d/%ld  running %5.1f%%  eps %.3f  %6.1f s\n",
                ep + 1, o->episodes, steps, outcome, cost, loss, goals, o->tests, 100 * rate, eps, el);
    if (t->curve)
        fprintf(t->curve, "%ld,%ld,%s,%.4f,%.6e,%d,%ld,%.4f,%.4f,%.2f\n", ep + 1, steps, outcome, cost, loss,
                goals, o->tests, rate, eps, el);
    return 0;
}

/* Writes the weights file (the best net with --select) with the run's
 * world and hyperparameters. Returns 0 or -1. */
static int save(trainer *t)
{
    const options *o = t->o;
    if (t->curve && fclose(t->curve) != 0) {
        t->curve = NULL;
        fprintf(stderr, "sslrl-train: cannot write %s\n", o->curve_path);
        return -1;
    }
    t->curve = NULL;
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    meta.experiment = (int)o->exp_id;
    meta.world = t->p;
    meta.lead_speed = t->e.lead_speed;
    meta.train = (sslrl_train_meta){.seed = o->seed, .episodes = (int)o->episodes,
                                    .epochs = (int)o->epochs, .gamma = o->gamma, .epsilon = o->eps0,
                                    .epsilon_min = o->eps1, .lr = o->lr, .replay = (int)o->replay,
                                    .sample = (int)o->n_sample, .sweeps = (int)o->sweeps,
                                    .guide_episodes = (int)o->guide_episodes, .tests = (int)o->tests,
                                    .l2 = o->l2, .init_value = o->init_value, .guide = o->guide0};
    if (o->select_n > 0)
        fprintf(stderr, "sslrl-train: keeping the net of round %ld (%d/%ld validation goals)\n", t->best_round,
                t->best_goals, o->select_n);
    int rc = sslrl_weights_save(o->out_path, o->select_n > 0 ? t->best : t->net, &meta);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: cannot write %s: %s\n", o->out_path, sslrl_strerror(rc));
        return -1;
    }
    fprintf(stderr, "sslrl-train: wrote %s after %ld episodes in %.1f s\n", o->out_path, o->episodes,
            tool_now() - t->t0);
    return 0;
}

static void teardown(trainer *t)
{
    if (t->curve)
        fclose(t->curve);
    free(t->ds.X);
    free(t->ds.t);
    free(t->ds.s);
    sslrl_mlp_destroy(t->best);
    sslrl_mlp_destroy(t->incumbent);
    for (int w = 0; w < MAX_WORKERS; w++) {
        free(t->mc.buf[w].X);
        free(t->mc.buf[w].s);
        free(t->mc.buf[w].t);
    }
    for (long w = 0; w < t->o->threads; w++)
        sslrl_skill_destroy(t->workers[w]);
    sslrl_skill_destroy(t->k);
}

int main(int argc, char **argv)
{
    static options o;
    static trainer t;
    int rc = parse_args(argc, argv, &o);
    if (rc)
        return rc == 1 ? 0 : 2;
    t.o = &o;
    rc = setup(&t) == 0 ? 0 : 1;
    for (long ep = o.init_path && o.select_n > 0 ? -1 : 0; rc == 0 && ep < o.episodes; ep++)
        rc = train_round(&t, ep) == 0 ? 0 : 1;
    if (rc == 0)
        rc = save(&t) == 0 ? 0 : 1;
    teardown(&t);
    return rc;
}
