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
            "      --threads N      threads for the sweeps (default 2)\n"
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
            "  -o, --out FILE       weights file (default weights/expN.sslrlw)\n"
            "  -q, --quiet          no per-episode progress\n");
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

static int ds_push(dataset *d, const sslrl_state *s, double t)
{
    if (d->n == d->cap) {
        int cap = d->cap ? 2 * d->cap : 1024;
        double *X = realloc(d->X, sizeof(double) * (size_t)cap * (size_t)d->nf);
        if (X)
            d->X = X;
        double *T = X ? realloc(d->t, sizeof(double) * (size_t)cap) : NULL;
        if (T)
            d->t = T;
        sslrl_state *S = T ? realloc(d->s, sizeof(sslrl_state) * (size_t)cap) : NULL;
        if (!S)
            return -1;
        d->s = S;
        d->cap = cap;
    }
    sslrl_experiment_features(d->e, d->p, s, &d->X[(size_t)d->n * (size_t)d->nf]);
    d->s[d->n] = *s;
    d->t[d->n++] = t;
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

/* A sweep: the targets of every stored state recomputed by the lookahead
 * with the current net (fitted value iteration), split over threads. */
typedef struct {
    sslrl_skill *k;
    dataset *d;
    int from, to, rc;
} sweep_job;

static void *sweep_main(void *arg)
{
    sweep_job *j = arg;
    for (int i = j->from; i < j->to && j->rc == SSLRL_OK; i++) {
        sslrl_decision dec;
        j->rc = sslrl_skill_decide(j->k, &j->d->s[i], &dec);
        j->d->t[i] = dec.value;
    }
    sslrl_world_thread_cleanup();
    return NULL;
}

static int sweep(sslrl_skill **workers, int n_workers, const sslrl_mlp *net, dataset *d)
{
    pthread_t th[16];
    sweep_job jobs[16];
    int started = 0;
    for (int w = 0; w < n_workers; w++) {
        sslrl_mlp_copy_params(sslrl_skill_mlp(workers[w]), net);
        jobs[w] = (sweep_job){workers[w], d, (int)((long)d->n * w / n_workers),
                              (int)((long)d->n * (w + 1) / n_workers), SSLRL_OK};
    }
    for (int w = 1; w < n_workers; w++)
        if (pthread_create(&th[w], NULL, sweep_main, &jobs[w]) == 0)
            started = w;
        else
            jobs[w].rc = SSLRL_ETHREAD;
    sweep_main(&jobs[0]);
    for (int w = 1; w <= started; w++)
        pthread_join(th[w], NULL);
    for (int w = 0; w < n_workers; w++)
        if (jobs[w].rc != SSLRL_OK)
            return jobs[w].rc;
    return SSLRL_OK;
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

/* Goals of the greedy policy on the first n validation episodes. */
static int validation_goals(sslrl_skill *k, long n)
{
    int goals = 0;
    for (long i = 0; i < n; i++) {
        sslrl_state f;
        int steps;
        sslrl_skill_play(k, TOOL_VALIDATION_SEED_BASE + (uint64_t)i, 0, NULL, NULL, NULL, &f, &steps);
        goals += f.outcome == SSLRL_OUTCOME_GOAL;
    }
    return goals;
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

int main(int argc, char **argv)
{
    long exp_id = 0, episodes = 100, epochs = 200, replay = 0, tests = 5;
    uint64_t seed = 1;
    double gamma = 0.98, eps0 = 0.1, eps1 = 0.01, lr = 0.003, init_value = 0.05, guide0 = 0, l2 = 0;
    long guide_episodes = 0, sweeps = 0, threads = 2, n_sample = 0, select_n = 0, select_every = 3;
    int hidden[SSLRL_MLP_MAX_LAYERS], n_hidden = 2;
    hidden[0] = hidden[1] = 32;
    const char *curve_path = NULL, *out_path = NULL, *field_name = "paper", *robot_name = "paper", *init_path = NULL;
    int quiet = 0;
    enum { O_HIDDEN = 256, O_GAMMA, O_EPS, O_EPSMIN, O_LR, O_EPOCHS, O_REPLAY, O_TESTS, O_CURVE, O_FIELD, O_INIT, O_GUIDE, O_GUIDE_EPS, O_SWEEPS, O_THREADS, O_SAMPLE, O_L2, O_SELECT, O_SELECT_EVERY, O_INIT_FROM, O_ROBOT };
    static const struct option longopts[] = {
        {"experiment", required_argument, 0, 'e'}, {"episodes", required_argument, 0, 'n'},
        {"seed", required_argument, 0, 's'},       {"hidden", required_argument, 0, O_HIDDEN},
        {"gamma", required_argument, 0, O_GAMMA},  {"epsilon", required_argument, 0, O_EPS},
        {"epsilon-min", required_argument, 0, O_EPSMIN}, {"lr", required_argument, 0, O_LR},
        {"epochs", required_argument, 0, O_EPOCHS}, {"replay", required_argument, 0, O_REPLAY},
        {"tests", required_argument, 0, O_TESTS},  {"curve", required_argument, 0, O_CURVE},
        {"field", required_argument, 0, O_FIELD}, {"robot", required_argument, 0, O_ROBOT},  {"init-value", required_argument, 0, O_INIT},
        {"guide", required_argument, 0, O_GUIDE},  {"guide-episodes", required_argument, 0, O_GUIDE_EPS},
        {"sweeps", required_argument, 0, O_SWEEPS}, {"threads", required_argument, 0, O_THREADS},
        {"sample", required_argument, 0, O_SAMPLE}, {"l2", required_argument, 0, O_L2},
        {"select", required_argument, 0, O_SELECT}, {"select-every", required_argument, 0, O_SELECT_EVERY},
        {"init", required_argument, 0, O_INIT_FROM},  {"out", required_argument, 0, 'o'},
        {"quiet", no_argument, 0, 'q'},            {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0}};
    int c, bad = 0;
    while ((c = getopt_long(argc, argv, "e:n:s:o:qh", longopts, NULL)) != -1) {
        switch (c) {
        case 'e': bad |= tool_int("--experiment", optarg, 1, 6, &exp_id); break;
        case 'n': bad |= tool_int("--episodes", optarg, 1, 1000000, &episodes); break;
        case 's': bad |= tool_u64("--seed", optarg, &seed); break;
        case O_HIDDEN:
            if (parse_hidden(optarg, hidden, &n_hidden)) {
                fprintf(stderr, "--hidden: expected sizes like 32,32 (1-%d each, at most %d layers)\n",
                        SSLRL_MLP_MAX_WIDTH, SSLRL_MLP_MAX_LAYERS - 2);
                bad = 1;
            }
            break;
        case O_GAMMA: bad |= tool_double("--gamma", optarg, 1e-6, 1.0, &gamma); break;
        case O_EPS: bad |= tool_double("--epsilon", optarg, 0.0, 1.0, &eps0); break;
        case O_EPSMIN: bad |= tool_double("--epsilon-min", optarg, 0.0, 1.0, &eps1); break;
        case O_LR: bad |= tool_double("--lr", optarg, 1e-9, 10.0, &lr); break;
        case O_EPOCHS: bad |= tool_int("--epochs", optarg, 0, 1000000, &epochs); break;
        case O_REPLAY: bad |= tool_int("--replay", optarg, 0, 100000000, &replay); break;
        case O_TESTS: bad |= tool_int("--tests", optarg, 0, 1000, &tests); break;
        case O_CURVE: curve_path = optarg; break;
        case O_FIELD: field_name = optarg; break;
        case O_ROBOT: robot_name = optarg; break;
        case O_GUIDE: bad |= tool_double("--guide", optarg, 0.0, 1.0, &guide0); break;
        case O_GUIDE_EPS: bad |= tool_int("--guide-episodes", optarg, 0, 1000000, &guide_episodes); break;
        case O_SWEEPS: bad |= tool_int("--sweeps", optarg, 0, 1000, &sweeps); break;
        case O_THREADS: bad |= tool_int("--threads", optarg, 1, 16, &threads); break;
        case O_INIT_FROM: init_path = optarg; break;
        case O_SELECT: bad |= tool_int("--select", optarg, 0, 100000, &select_n); break;
        case O_SELECT_EVERY: bad |= tool_int("--select-every", optarg, 1, 100000, &select_every); break;
        case O_L2: bad |= tool_double("--l2", optarg, 0.0, 1.0, &l2); break;
        case O_SAMPLE: bad |= tool_int("--sample", optarg, 0, 10000000, &n_sample); break;
        case O_INIT: bad |= tool_double("--init-value", optarg, 0.0, 0.999, &init_value); break;
        case 'o': out_path = optarg; break;
        case 'q': quiet = 1; break;
        case 'h': usage(stdout); return 0;
        default: bad = 1;
        }
    }
    if (bad || optind != argc || exp_id == 0) {
        if (!bad && exp_id == 0)
            fprintf(stderr, "sslrl-train: --experiment is required\n");
        usage(stderr);
        return 2;
    }
    if (n_sample > 0 && sweeps == 0)
        sweeps = 1; /* a fixed sample needs its targets refreshed */
    sslrl_field_preset preset;
    if (sslrl_field_preset_parse(field_name, &preset) != SSLRL_OK) {
        fprintf(stderr, "--field: unknown field '%s' (paper, divb, diva)\n", field_name);
        return 2;
    }
    sslrl_robot_model robot;
    if (sslrl_robot_model_parse(robot_name, &robot) != SSLRL_OK) {
        fprintf(stderr, "--robot: unknown robot model '%s' (paper, ssl)\n", robot_name);
        return 2;
    }
    char default_out[64];
    if (!out_path) {
        snprintf(default_out, sizeof default_out, "weights/exp%ld.sslrlw", exp_id);
        out_path = default_out;
    }

    sslrl_world_params p;
    sslrl_world_params_init(&p, preset, robot);
    sslrl_experiment e;
    sslrl_experiment_for_world((int)exp_id, &p, &e);
    int sizes[SSLRL_MLP_MAX_LAYERS], n_sizes = 0;
    sizes[n_sizes++] = e.n_features;
    for (int i = 0; i < n_hidden; i++)
        sizes[n_sizes++] = hidden[i];
    sizes[n_sizes++] = 1;
    sslrl_mlp *net = NULL;
    sslrl_skill *k = NULL;
    int rc = sslrl_mlp_create(n_sizes, sizes, 1, seed, &net);
    if (rc == SSLRL_OK) {
        double off[SSLRL_MAX_FEATURES], sc[SSLRL_MAX_FEATURES];
        sslrl_experiment_normalisation(&e, off, sc);
        rc = sslrl_mlp_set_normalisation(net, off, sc);
    }
    if (rc == SSLRL_OK && init_value > 0 && !init_path) /* the output bias: V starts near init_value */
        sslrl_mlp_params(net)[sslrl_mlp_n_params(net) - 1] = log(init_value / (1 - init_value));
    if (rc == SSLRL_OK && init_path && warm_start(net, init_path) != 0)
        return 1;
    if (rc == SSLRL_OK)
        rc = sslrl_skill_create(&e, &p, net, gamma, &k);
    sslrl_mlp_destroy(net);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: cannot set up: %s\n", sslrl_strerror(rc));
        return 1;
    }
    net = sslrl_skill_mlp(k);
    sslrl_mlp *best = NULL;
    if (select_n > 0 && sslrl_mlp_clone(net, &best) != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: out of memory\n");
        return 1;
    }
    int best_goals = -1;
    long best_round = 0;
    sslrl_skill *workers[16] = {0};
    for (long w = 0; w < threads && sweeps > 0; w++) {
        if ((rc = sslrl_skill_create(&e, &p, net, gamma, &workers[w])) != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: cannot set up: %s\n", sslrl_strerror(rc));
            return 1;
        }
    }
    FILE *curve = NULL;
    if (curve_path) {
        curve = fopen(curve_path, "w");
        if (!curve) {
            fprintf(stderr, "sslrl-train: cannot write %s: %s\n", curve_path, strerror(errno));
            return 1;
        }
        fprintf(curve, "episode,steps,outcome,cost,loss,test_goals,tests,running_rate,epsilon,elapsed_s\n");
    }
    sslrl_mlp_train_opts opts;
    sslrl_mlp_train_opts_default(&opts);
    opts.epochs = (int)epochs;
    opts.lr = lr;
    opts.l2 = l2;
    sslrl_rng rng;
    sslrl_rng_seed(&rng, seed ^ 0x5EED5EEDull);
    dataset ds = {.nf = e.n_features, .e = &e, .p = &p};
    enum { WINDOW = 100 };
    unsigned char window[WINDOW];
    int win_n = 0, win_pos = 0, win_goals = 0;
    double t0 = tool_now();
    if (!quiet)
        fprintf(stderr, "sslrl-train: experiment %ld, %ld episodes, seed %llu, %d actions\n", exp_id,
                episodes, (unsigned long long)seed, e.n_actions);
    if (n_sample > 0) {
        sslrl_rng srng;
        sslrl_rng_seed(&srng, seed ^ 0xA5A5A5A5ull);
        for (long i = 0; i < n_sample; i++) {
            sslrl_state st;
            sample_state(&e, &p, &srng, i, &st);
            if (ds_push(&ds, &st, 0.0) != 0) {
                fprintf(stderr, "sslrl-train: out of memory\n");
                return 1;
            }
        }
    }
    for (long ep = init_path && select_n > 0 ? -1 : 0; ep < episodes; ep++) {
        if (ep < 0) { /* round 0: the warm start as it is */
            best_goals = validation_goals(k, select_n);
            sslrl_mlp_copy_params(best, net);
            if (!quiet)
                fprintf(stderr, "  validation of the starting net: %d/%ld goals\n", best_goals, select_n);
            continue;
        }
        double eps = episodes > 1 ? eps0 + (eps1 - eps0) * (double)ep / (double)(episodes - 1) : eps0;
        if (replay == 0)
            ds.n = (int)n_sample;
        sslrl_state fin;
        int steps;
        double guide = guide_episodes > 0 && ep < guide_episodes
                           ? guide0 * (1.0 - (double)ep / (double)guide_episodes) : 0.0;
        rc = train_episode(k, &ds, tool_train_seed(seed, (uint64_t)ep), eps, guide, &rng, &fin, &steps);
        if (rc != SSLRL_OK) {
            fprintf(stderr, "sslrl-train: episode %ld failed: %s\n", ep + 1, sslrl_strerror(rc));
            return 1;
        }
        if (replay > 0)
            ds_keep_last(&ds, (int)n_sample, (int)replay);
        double loss = 0;
        for (long sw = 0; sw <= sweeps && ds.n > 0 && epochs > 0; sw++) {
            if (sw > 0 && (rc = sweep(workers, (int)threads, net, &ds)) != SSLRL_OK) {
                fprintf(stderr, "sslrl-train: sweep failed: %s\n", sslrl_strerror(rc));
                return 1;
            }
            if ((rc = sslrl_mlp_train(net, ds.X, ds.t, ds.n, &opts, &loss)) != SSLRL_OK) {
                fprintf(stderr, "sslrl-train: training failed: %s\n", sslrl_strerror(rc));
                return 1;
            }
        }
        int goals = 0;
        for (long i = 0; i < tests; i++) {
            sslrl_state tf;
            int ts;
            sslrl_skill_play(k, TOOL_CURVE_SEED_BASE + (uint64_t)(ep * tests + i), 0, NULL, NULL, NULL, &tf, &ts);
            int g = tf.outcome == SSLRL_OUTCOME_GOAL;
            goals += g;
            if (win_n == WINDOW)
                win_goals -= window[win_pos];
            else
                win_n++;
            window[win_pos] = (unsigned char)g;
            win_goals += g;
            win_pos = (win_pos + 1) % WINDOW;
        }
        double rate = win_n ? (double)win_goals / win_n : 0;
        if (select_n > 0 && ((ep + 1) % select_every == 0 || ep + 1 == episodes)) {
            /* Model selection on validation episodes (never the test seeds). */
            int vg = validation_goals(k, select_n);
            if (vg >= best_goals) {
                best_goals = vg;
                best_round = ep + 1;
                sslrl_mlp_copy_params(best, net);
            }
            if (!quiet)
                fprintf(stderr, "  validation after round %ld: %d/%ld goals (best %d, round %ld)\n", ep + 1, vg,
                        select_n, best_goals, best_round);
        }
        double cost = 0.01 * (steps - 1) + sslrl_experiment_cost((sslrl_outcome)fin.outcome);
        double el = tool_now() - t0;
        if (!quiet)
            fprintf(stderr, "ep %4ld/%ld  steps %3d  %-9s  cost %.2f  loss %.2e  tests %d/%ld  running %5.1f%%  eps %.3f  %6.1f s\n",
                    ep + 1, episodes, steps, sslrl_outcome_name((sslrl_outcome)fin.outcome), cost, loss,
                    goals, tests, 100 * rate, eps, el);
        if (curve)
            fprintf(curve, "%ld,%d,%s,%.4f,%.6e,%d,%ld,%.4f,%.4f,%.2f\n", ep + 1, steps,
                    sslrl_outcome_name((sslrl_outcome)fin.outcome), cost, loss, goals, tests, rate, eps, el);
    }
    if (curve && fclose(curve) != 0) {
        fprintf(stderr, "sslrl-train: cannot write %s\n", curve_path);
        return 1;
    }
    sslrl_weights_meta meta;
    memset(&meta, 0, sizeof meta);
    meta.experiment = (int)exp_id;
    meta.world = p;
    meta.train.seed = seed;
    meta.train.episodes = (int)episodes;
    meta.train.epochs = (int)epochs;
    meta.train.gamma = gamma;
    meta.train.epsilon = eps0;
    meta.train.epsilon_min = eps1;
    meta.train.lr = lr;
    meta.train.replay = (int)replay;
    meta.train.sample = (int)n_sample;
    meta.train.sweeps = (int)sweeps;
    meta.train.guide_episodes = (int)guide_episodes;
    meta.train.tests = (int)tests;
    meta.train.l2 = l2;
    meta.train.init_value = init_value;
    meta.train.guide = guide0;
    if (select_n > 0)
        fprintf(stderr, "sslrl-train: keeping the net of round %ld (%d/%ld validation goals)\n", best_round,
                best_goals, select_n);
    rc = sslrl_weights_save(out_path, select_n > 0 ? best : net, &meta);
    if (rc != SSLRL_OK) {
        fprintf(stderr, "sslrl-train: cannot write %s: %s\n", out_path, sslrl_strerror(rc));
        return 1;
    }
    fprintf(stderr, "sslrl-train: wrote %s after %ld episodes in %.1f s\n", out_path, episodes, tool_now() - t0);
    free(ds.X);
    free(ds.t);
    free(ds.s);
    sslrl_mlp_destroy(best);
    for (long w = 0; w < threads; w++)
        sslrl_skill_destroy(workers[w]);
    sslrl_skill_destroy(k);
    return 0;
}
