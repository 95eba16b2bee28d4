/* tools/play.h - robots that play episodes of the six experiments through
 * sslrl-server over LCM, as a team's decision-making module (DMM) would:
 * the loop that sslrl-latency (the latency bench) and sslrl-dmm (the
 * simulated DMM of `make demo`) share. Requests and replies go through the
 * DMM client API (client/sslrl_dmm.h).
 *
 * The episodes are simulated with the library exactly as sslrl-eval does:
 * sslrl_experiment_start(e, params, seed, &s), then sslrl_experiment_step()
 * with the replied action until s.outcome != 0, on the world parameters
 * recorded in the weights files. A robot sends its next request on the
 * next tick of its period (or at once when the period is 0) after a
 * reply, and again after REPLY_TIMEOUT without one.
 *
 * A round trip is from sending the request to the reply's arrival: a
 * thread of its own receives the replies and stamps each as it arrives
 * (play_rx.h), and this loop then works through them, so the time it
 * spends on one reply is not charged to the round trips of the others.
 */
#ifndef SSLRL_TOOLS_PLAY_H
#define SSLRL_TOOLS_PLAY_H

#include <lcm/lcm.h>
#include <signal.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sslrl/experiment.h"
#include "sslrl/skill.h"
#include "sslrl/world.h"
#include "play_rx.h"
#include "sslrl_dmm.h"

#define PLAY_MAX_ROBOTS 16

/* What both programs are told on their command lines. */
typedef struct play_config {
    const char *request_url, *reply_url, *request_channel, *reply_channel;
    const char *weights_dir;   /* expN.sslrlw of every skill below */
    int skills[SSLRL_EXPERIMENT_MAX];
    int n_skills;
    int attack_sign;           /* the frame the requests are sent in */
    uint64_t seed_base;        /* episode i plays seed seed_base + i */
    double deadline_ms;        /* a round trip over this is a miss */
    int local_skills;          /* also build a local skill per experiment */
} play_config;

/* Fills the defaults: the server's URLs and channels, weights/, skills
 * 1-6, +1, SSLRL_TEST_SEED_BASE, 16 ms. */
void play_config_default(play_config *c);

/* The command-line options of play_config, the same in both programs:
 * getopt_long codes PLAY_OPT_* (a program numbers its own from
 * PLAY_OPT_END on), PLAY_LONGOPTS for its struct option table (needs
 * <getopt.h>), play_usage() for their lines of its --help. */
enum { PLAY_OPT_WEIGHTS = 256, PLAY_OPT_RQ_URL, PLAY_OPT_RP_URL, PLAY_OPT_URL, PLAY_OPT_RQ_CH,
       PLAY_OPT_RP_CH, PLAY_OPT_SKILLS, PLAY_OPT_SIGN, PLAY_OPT_DEADLINE, PLAY_OPT_SEED,
       PLAY_OPT_END };
#define PLAY_LONGOPTS                                                                         \
    {"weights", required_argument, 0, PLAY_OPT_WEIGHTS},                                      \
        {"request-url", required_argument, 0, PLAY_OPT_RQ_URL},                               \
        {"reply-url", required_argument, 0, PLAY_OPT_RP_URL},                                 \
        {"url", required_argument, 0, PLAY_OPT_URL},                                          \
        {"request-channel", required_argument, 0, PLAY_OPT_RQ_CH},                            \
        {"reply-channel", required_argument, 0, PLAY_OPT_RP_CH},                              \
        {"skills", required_argument, 0, PLAY_OPT_SKILLS},                                    \
        {"attack-sign", required_argument, 0, PLAY_OPT_SIGN},                                 \
        {"deadline-ms", required_argument, 0, PLAY_OPT_DEADLINE},                             \
        {"seed-base", required_argument, 0, PLAY_OPT_SEED}
/* Takes option `opt` with argument arg into c: 1 if it is one of
 * PLAY_OPT_*, -1 if its value is bad (said why), 0 if it is not one. */
int play_option(play_config *c, int opt, const char *arg);
void play_usage(FILE *out);

typedef struct play_skill {
    int loaded;
    sslrl_experiment e;
    sslrl_world_params p;      /* recorded in the weights file */
    sslrl_skill *local;        /* with local_skills */
} play_skill;

enum { PLAY_IDLE, PLAY_READY, PLAY_WAITING };

typedef struct play_robot {
    sslrl_dmm_robot dmm;       /* robot id, skill clock, sequence numbers */
    int phase;                 /* PLAY_* */
    int exp;                   /* experiment of the current episode */
    int64_t episode;           /* its index (seed = seed_base + episode) */
    int job;                   /* the program's own bookkeeping */
    int cycle;                 /* episodes this robot has started */
    sslrl_world *world[SSLRL_EXPERIMENT_MAX + 1];
    sslrl_state s;             /* the library frame (attacking +x) */
    int steps;
    uint64_t sent_ns;
    uint64_t next_tick_ns;
} play_robot;

typedef struct play_samples {
    double *v;
    size_t n, cap;
} play_samples;

typedef struct play play;

/* What a program does around the shared loop; `user` is its own. */
typedef struct play_hooks {
    /* Chooses robot r's next episode: sets r->exp and r->episode and
     * returns 1, or 0 when there is none. */
    int (*next_episode)(play *pl, play_robot *r);
    /* After r's start state is made (may change it), or NULL. */
    void (*place)(play *pl, play_robot *r);
    /* r's episode ended with an outcome (> 0), or -1 when refused. */
    void (*episode_done)(play *pl, play_robot *r, int outcome);
    /* Every reply to r's request, with its round trip, or NULL. */
    void (*on_reply)(play *pl, play_robot *r, const sslrl_skill_reply_t *rp, double rtt_us);
    /* A reply with a command for r's current state, before the episode
     * moves on; returns 1 to ask again for the same state instead. NULL:
     * always move on. */
    int (*on_command)(play *pl, play_robot *r, const sslrl_skill_reply_t *rp);
    void *user;
} play_hooks;

struct play {
    const play_config *cfg;
    play_hooks hooks;
    play_skill skills[SSLRL_EXPERIMENT_MAX + 1];
    play_rx *rx;               /* the replies, stamped on arrival by its own thread */
    lcm_t *tx;                 /* the requests, published by the loop's thread */
    play_robot robots[PLAY_MAX_ROBOTS];
    int n_worlds;              /* robots with worlds made */
    int n_robots;              /* robots playing now */
    uint64_t period_ns;        /* 0 = flat out */
    int burst;                 /* every robot on the same tick */
    int stop_sending;
    /* counters of the current run (play_reset_counters) */
    play_samples rtt, compute; /* microseconds */
    play_samples over;         /* rtt - compute of each reply with a command: what the
                                * round trip adds to the decision */
    int64_t sent, replies, by_status[SSLRL_DMM_N_STATUS], resent, lost, stray, misses;
    int64_t skipped_ticks, refused, episodes_done;
    int64_t dropped;           /* replies that found the receiver's queue full */
};

/* Set by SIGINT / SIGTERM once play_catch_signals() ran. */
extern volatile sig_atomic_t play_interrupted;
void play_catch_signals(void);

/* Loads the skills' weights files, makes max_robots robots their worlds and
 * opens LCM. Returns 0, or -1 with a message on stderr (tool: its name). */
int play_open(play *pl, const play_config *cfg, int max_robots, const play_hooks *hooks,
              const char *tool);
void play_close(play *pl);

/* The start state of r's episode: sslrl_experiment_start of r->exp with
 * seed seed_base + r->episode. Returns 0 or -1. */
int play_episode_start(play *pl, play_robot *r);

void play_reset_counters(play *pl);
/* n robots take their first episodes (spread over the period unless
 * burst). */
void play_start_robots(play *pl, int n);
/* Plays until until_ns, then lets the replies in flight arrive; or until no
 * robot has an episode left. Returns 0, or -1 when interrupted. */
int play_run(play *pl, uint64_t until_ns);

/* Prints a line about the dropped replies, if there were any. */
void play_report_dropped(const play *pl);

/* Sorts the samples; then play_quantile gives nearest-rank quantiles. */
void play_sort(play *pl);
double play_quantile(const play_samples *s, double q);

/* Parses "1-6", "1,3,5" ... into out (at most max values in [lo, hi]);
 * returns how many, or -1. */
int play_parse_list(const char *s, int lo, int hi, int *out, int max);
/* SCHED_FIFO at priority prio for the calling thread; 0 or -1 (said why). */
int play_rt_priority(int prio, const char *tool);

#endif
