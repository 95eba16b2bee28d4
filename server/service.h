/* server/service.h - the part of sslrl-server that is not networking:
 * loading weights into skills, turning a request into a library state,
 * and filling a reply from a decision.
 *
 * Nothing here touches LCM handles, signals or threads; every function is
 * a plain function of its arguments, so the main loop (main.c) stays a
 * thin shell around it.
 */
#ifndef SSLRL_SERVER_SERVICE_H
#define SSLRL_SERVER_SERVICE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sslrl/experiment.h"
#include "sslrl/skill.h"
#include "sslrl/world.h"
#include "sslrl_dmm.h"
#include "sslrl_skill_reply_t.h"
#include "sslrl_skill_request_t.h"

/* Reply status codes: the constants of lcm/skill_reply_t.lcm. */
enum {
    SRV_OK = SSLRL_SKILL_REPLY_T_STATUS_OK,
    SRV_SUPERSEDED = SSLRL_SKILL_REPLY_T_STATUS_SUPERSEDED,
    SRV_DEADLINE = SSLRL_SKILL_REPLY_T_STATUS_DEADLINE,
    SRV_LATE = SSLRL_SKILL_REPLY_T_STATUS_LATE,
    SRV_BAD_NUMBER = SSLRL_SKILL_REPLY_T_STATUS_BAD_NUMBER,
    SRV_OFF_FIELD = SSLRL_SKILL_REPLY_T_STATUS_OFF_FIELD,
    SRV_UNKNOWN_ROBOT = SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_ROBOT,
    SRV_UNKNOWN_SKILL = SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_SKILL,
    SRV_TERMINAL = SSLRL_SKILL_REPLY_T_STATUS_TERMINAL,
    SRV_BAD_REQUEST = SSLRL_SKILL_REPLY_T_STATUS_BAD_REQUEST,
    SRV_INTERNAL = SSLRL_SKILL_REPLY_T_STATUS_INTERNAL
};
#define SRV_N_STATUS SSLRL_DMM_N_STATUS /* names: sslrl_dmm_status_name() */

/* Physical limits beyond which a finite number is still refused
 * (SRV_BAD_NUMBER): nothing on an SSL field moves this fast. */
#define SRV_MAX_BALL_SPEED 20.0   /* m/s */
#define SRV_MAX_ROBOT_SPEED 10.0  /* m/s, agent and keeper */
#define SRV_MAX_OMEGA 60.0        /* rad/s */

/* ---- weights -------------------------------------------------------------- */

/* Every skill the server can run: for each experiment with weights, one
 * sslrl_skill per worker thread (a skill handle is single-threaded). */
typedef struct srv_skillset srv_skillset;

/* The world the server serves: a field preset and a robot model. Its
 * weights live in a directory's subdirectory named FIELD-ROBOT (e.g.
 * weights/divb-ssl/), or in the directory itself (the paper's field and
 * robot: weights/). */
typedef struct srv_world {
    sslrl_field field;
    int robot_model;     /* sslrl_robot_model */
    char name[32];       /* "divb-ssl" */
} srv_world;

/* Fills *w for a field preset and robot model. Returns SSLRL_OK or
 * SSLRL_EINVAL. */
int srv_world_make(sslrl_field_preset field, sslrl_robot_model robot, srv_world *w);

/* Loads the weights in paths[0..n_paths-1]. A path is a weights file or a
 * directory, which contributes every *.sslrlw file of its subdirectory
 * world->name if it has one, else of itself (sorted by name). A file named
 * expN.sslrlw must hold experiment N. Every file must have been trained on
 * the world's field and robot model (the server's --field and --robot),
 * and no two files may hold the same experiment. Builds n_workers skill
 * handles per experiment, each warmed up by one decision (its memory
 * resident before it serves). On failure returns a negative sslrl code, writes
 * nothing to *out and explains in err (which file, and why). Logs the
 * directory it serves and one line per loaded file to `log` (may be NULL). */
int srv_skillset_load(const char *const *paths, int n_paths, const srv_world *world,
                      int n_workers, FILE *log, srv_skillset **out, char *err, size_t errlen);
void srv_skillset_destroy(srv_skillset *set);

/* The skill of experiment e (1..6) for worker `worker`, or NULL if the set
 * has no weights for e. */
sslrl_skill *srv_skillset_skill(const srv_skillset *set, int e, int worker);
/* The world parameters experiment e runs on (NULL when not loaded). */
const sslrl_world_params *srv_skillset_params(const srv_skillset *set, int e);
/* Bit e-1 set for every loaded experiment e. */
int srv_skillset_mask(const srv_skillset *set);
/* How many files were loaded. */
int srv_skillset_count(const srv_skillset *set);

/* ---- requests and replies ------------------------------------------------ */

/* A request turned into everything a decision needs. */
typedef struct srv_job {
    int64_t seq, timestamp_us;
    int32_t robot_id;
    int8_t skill;
    sslrl_state state;   /* library frame: attacking +x */
} srv_job;

/* Validates a decoded request against the loaded skills and the field and
 * builds the library state (rotated by 180 degrees for attack_sign -1).
 * Returns SRV_OK and fills *job, or the status the request must be
 * answered with. Checks, in order: robot id, skill, consistency
 * (BAD_REQUEST), numbers (BAD_NUMBER), positions (OFF_FIELD), terminal
 * states (TERMINAL). Never allocates. */
int srv_request_to_job(const sslrl_skill_request_t *rq, const srv_skillset *set,
                       int max_robots, srv_job *job);

/* A reply with the request's echo fields, `status`, and no command. */
void srv_reply_init(sslrl_skill_reply_t *rp, int64_t seq, int64_t timestamp_us,
                    int32_t robot_id, int8_t skill, int status);
/* Puts the decision's command into the reply (robot frame), with the kick
 * speed of params p (sslrl_world_kick_speed). */
void srv_reply_set_decision(sslrl_skill_reply_t *rp, const sslrl_decision *d,
                            const sslrl_world_params *p);

#endif
