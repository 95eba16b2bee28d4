/* grsim_wire.h - the subset of grSim's and SSL-Vision's protobuf messages
 * that sslrl's grSim tools use, encoded and decoded by hand (proto2 wire
 * format: varints, fixed32 floats, fixed64 doubles, length-delimited
 * submessages), and the UDP sockets that carry them.
 *
 * Decoded: SSL_WrapperPacket.detection (frame number, capture time, camera,
 * balls, yellow and blue robots). Encoded: grSim_Packet with commands
 * (one robot) and/or a replacement (ball and robots). Units are converted
 * at this boundary: vision gives millimetres, sslrl uses metres; grSim's
 * robot replacement takes its heading in degrees.
 */
#ifndef SSLRL_GRSIM_WIRE_H
#define SSLRL_GRSIM_WIRE_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#define GRSIM_MAX_BALLS 8
#define GRSIM_MAX_ROBOTS 16
#define GRSIM_VISION_GROUP "224.5.23.2"
#define GRSIM_VISION_PORT 10020
#define GRSIM_COMMAND_PORT 20011
#define GRSIM_FPS 60.0                /* every frame is 1/60 s of simulated time */
#define GRSIM_FRAMES_PER_DECISION 3   /* 3 x 1/60 s = one 50 ms decision */

typedef struct grsim_robot {
    int id;
    double x, y, heading; /* metres, radians */
} grsim_robot;

typedef struct grsim_detection {
    uint32_t frame;
    uint32_t camera;
    double t_capture;
    int n_balls;
    double balls[GRSIM_MAX_BALLS][2]; /* metres */
    double ball_conf[GRSIM_MAX_BALLS];
    int n_robots[2];                  /* [0] blue, [1] yellow */
    grsim_robot robots[2][GRSIM_MAX_ROBOTS];
} grsim_detection;

/* Decodes an SSL_WrapperPacket. Returns 1 with *out filled when it carries a
 * detection frame, 0 when it is well formed but has none (geometry only),
 * -1 when it is not a valid packet. Extra balls and robots beyond the
 * limits above are skipped. */
int grsim_decode_vision(const uint8_t *buf, size_t len, grsim_detection *out);

typedef struct grsim_command {
    int id;
    int yellow;
    double forward, left, angular; /* veltangent, velnormal (m/s), velangular (rad/s) */
    double kick_speed;             /* kickspeedx (m/s), 0 for none */
} grsim_command;

/* Encodes a grSim_Packet with one robot command. Returns the byte count, or
 * 0 if cap is too small. */
size_t grsim_encode_command(const grsim_command *c, double timestamp, uint8_t *buf, size_t cap);

typedef struct grsim_placement {
    int has_ball;
    double ball[4];     /* x, y, vx, vy */
    int n_robots;
    struct { int id, yellow, on; double x, y, heading; } robots[4];
} grsim_placement;

/* Encodes a grSim_Packet with a replacement. Returns the byte count, or 0. */
size_t grsim_encode_placement(const grsim_placement *p, uint8_t *buf, size_t cap);

/* ---- merged frames ------------------------------------------------------- */

/* One frame of the world as the four cameras saw it together. */
typedef struct grsim_frame {
    uint32_t frame;
    double t_capture;
    int has_ball;
    double ball[2];
    int has_robot[2][GRSIM_MAX_ROBOTS];
    grsim_robot robots[2][GRSIM_MAX_ROBOTS]; /* indexed by [team][id] */
} grsim_frame;

typedef struct grsim_merger {
    grsim_frame cur;
    double best_conf;
    int started;
    unsigned seen;     /* bit i: camera i has reported this frame */
    int n_cameras;     /* cameras per frame (grSim: 4); 0 means 4 */
} grsim_merger;

/* Adds one camera's detection. Returns 1 and fills *done when a frame is
 * complete: every camera has reported it, or a newer frame starts before
 * they did (the older one is then given as it is, and the newer one
 * begins). Balls: the most confident one; robots: the first camera that
 * saw them. */
int grsim_merge(grsim_merger *m, const grsim_detection *d, grsim_frame *done);

/* ---- sockets ---------------------------------------------------------------- */

/* A socket joined to grSim's vision multicast group on the loopback
 * interface, with a receive timeout of timeout_ms. Returns the descriptor,
 * or -1 with a message on stderr. */
int grsim_vision_open(const char *group, int port, int timeout_ms);
/* A UDP socket connected to grSim's command port on 127.0.0.1. */
int grsim_command_open(int port);

/* ---- a link to one grSim --------------------------------------------------- */

/* Vision in, commands and placements out. */
typedef struct grsim_link {
    int vision, cmd;
    grsim_merger merger;
    FILE *dump;      /* if set, the next dump_left raw vision packets are */
    int dump_left;   /* written to it, each after its u32 length */
} grsim_link;

/* Opens both sockets (vision with a receive timeout of timeout_ms).
 * Returns 0, or -1 with a message on stderr. */
int grsim_link_open(grsim_link *l, int timeout_ms);
void grsim_link_close(grsim_link *l);
/* Waits for the next complete vision frame. Returns 0, or -1 when vision
 * stays silent (grSim not running in this network namespace). */
int grsim_link_frame(grsim_link *l, grsim_frame *f);
/* Sends one robot's command / a placement. Returns 0 or -1. */
int grsim_link_command(grsim_link *l, const grsim_command *c);
int grsim_link_place(grsim_link *l, const grsim_placement *p);

/* The heading at which to turn a field-frame velocity into grSim's
 * robot-frame command for the next frame (fps frames a second): grSim
 * holds the command in the robot's frame while the robot turns, so the
 * frame's motion follows the heading half a frame on. The robot turns at
 * w (vision's rate) and moves towards the commanded omega by at most
 * alpha (rad/s^2). */
static inline double grsim_command_heading(double h, double w, double omega, double alpha, double fps)
{
    const double lim = alpha / fps, dw = omega - w;
    const double w_next = w + (dw > lim ? lim : dw < -lim ? -lim : dw);
    return h + 0.5 / fps * 0.5 * (w + w_next);
}

/* The velocity (vx vy in the field frame, omega) that a robot moving at
 * v0 has t seconds after it was commanded v, when its velocity moves
 * towards the command by at most accel (m/s^2, as a vector) and its
 * turning rate by at most alpha (rad/s^2): the SSL model's robot. Writes
 * it over v. */
static inline void grsim_ramp(const double v0[3], double accel, double alpha, double t, double v[3])
{
    const double dx = v[0] - v0[0], dy = v[1] - v0[1], dw = v[2] - v0[2];
    const double lim = accel * t, n = sqrt(dx * dx + dy * dy), wl = alpha * t;
    if (n > lim) {
        v[0] = v0[0] + dx * lim / n;
        v[1] = v0[1] + dy * lim / n;
    }
    if (dw > wl || dw < -wl)
        v[2] = v0[2] + (dw > 0 ? wl : -wl);
}

/* The velocity at the newest of three samples 1/fps apart (a, b, c, newest
 * first): exact under constant acceleration. */
static inline double grsim_velocity3(double a, double b, double c, double fps)
{
    return (3 * a - 4 * b + c) * fps / 2;
}

/* A kick asked for at kick_speed has fired once the ball moved faster than
 * half of that over one frame (before and after: its positions). */
static inline int grsim_kick_fired(const double before[2], const double after[2], double kick_speed)
{
    const double dx = after[0] - before[0], dy = after[1] - before[1];
    return sqrt(dx * dx + dy * dy) * GRSIM_FPS > 0.5 * kick_speed;
}

#endif
