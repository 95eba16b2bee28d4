/* The protobuf subset of grSim and SSL-Vision, by hand; UDP sockets. */
#include "grsim_wire.h"

#include <arpa/inet.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

/* ---- reading ----------------------------------------------------------------- */

typedef struct {
    const uint8_t *p, *end;
    int bad;
} rd;

static uint64_t rd_varint(rd *r)
{
    uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
        if (r->p >= r->end) {
            r->bad = 1;
            return 0;
        }
        uint8_t b = *r->p++;
        v |= (uint64_t)(b & 0x7f) << shift;
        if (!(b & 0x80))
            return v;
    }
    r->bad = 1;
    return 0;
}

static uint64_t rd_fixed(rd *r, int n)
{
    if (r->end - r->p < n) {
        r->bad = 1;
        return 0;
    }
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; i--)
        v = (v << 8) | r->p[i];
    r->p += n;
    return v;
}

static double rd_float(rd *r)
{
    uint32_t u = (uint32_t)rd_fixed(r, 4);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static double rd_double(rd *r)
{
    uint64_t u = rd_fixed(r, 8);
    double d;
    memcpy(&d, &u, 8);
    return d;
}

/* Reads a field key; returns 0 at the end of the message. */
static int rd_key(rd *r, uint32_t *field, int *type)
{
    if (r->p >= r->end || r->bad)
        return 0;
    uint64_t k = rd_varint(r);
    *field = (uint32_t)(k >> 3);
    *type = (int)(k & 7);
    if (*field == 0)
        r->bad = 1;
    return !r->bad;
}

/* A length-delimited field's body as a sub-reader. */
static rd rd_sub(rd *r)
{
    uint64_t n = rd_varint(r);
    rd s = {r->p, r->p, 1};
    if (r->bad || n > (uint64_t)(r->end - r->p)) {
        r->bad = 1;
        return s;
    }
    s.end = r->p + n;
    s.bad = 0;
    r->p += n;
    return s;
}

static void rd_skip(rd *r, int type)
{
    switch (type) {
    case 0: rd_varint(r); break;
    case 1: rd_fixed(r, 8); break;
    case 2: rd_sub(r); break;
    case 5: rd_fixed(r, 4); break;
    default: r->bad = 1;
    }
}

static int decode_ball(rd r, double xy[2], double *conf)
{
    uint32_t f;
    int t;
    *conf = 0;
    while (rd_key(&r, &f, &t)) {
        if (f == 1 && t == 5)
            *conf = rd_float(&r);
        else if (f == 3 && t == 5)
            xy[0] = rd_float(&r) / 1000.0;
        else if (f == 4 && t == 5)
            xy[1] = rd_float(&r) / 1000.0;
        else
            rd_skip(&r, t);
    }
    return r.bad ? -1 : 0;
}

static int decode_robot(rd r, grsim_robot *out)
{
    uint32_t f;
    int t;
    memset(out, 0, sizeof *out);
    out->id = -1;
    while (rd_key(&r, &f, &t)) {
        if (f == 2 && t == 0)
            out->id = (int)rd_varint(&r);
        else if (f == 3 && t == 5)
            out->x = rd_float(&r) / 1000.0;
        else if (f == 4 && t == 5)
            out->y = rd_float(&r) / 1000.0;
        else if (f == 5 && t == 5)
            out->heading = rd_float(&r);
        else
            rd_skip(&r, t);
    }
    return r.bad ? -1 : 0;
}

static int decode_detection(rd r, grsim_detection *d)
{
    uint32_t f;
    int t;
    memset(d, 0, sizeof *d);
    while (rd_key(&r, &f, &t)) {
        if (f == 1 && t == 0) {
            d->frame = (uint32_t)rd_varint(&r);
        } else if (f == 2 && t == 1) {
            d->t_capture = rd_double(&r);
        } else if (f == 4 && t == 0) {
            d->camera = (uint32_t)rd_varint(&r);
        } else if (f == 5 && t == 2) {
            double xy[2] = {0, 0}, conf;
            if (decode_ball(rd_sub(&r), xy, &conf) < 0)
                return -1;
            if (d->n_balls < GRSIM_MAX_BALLS) {
                d->balls[d->n_balls][0] = xy[0];
                d->balls[d->n_balls][1] = xy[1];
                d->ball_conf[d->n_balls++] = conf;
            }
        } else if ((f == 6 || f == 7) && t == 2) {
            int team = f == 6 ? 1 : 0; /* 6: yellow, 7: blue */
            grsim_robot rb;
            if (decode_robot(rd_sub(&r), &rb) < 0)
                return -1;
            if (d->n_robots[team] < GRSIM_MAX_ROBOTS && rb.id >= 0)
                d->robots[team][d->n_robots[team]++] = rb;
        } else {
            rd_skip(&r, t);
        }
    }
    return r.bad ? -1 : 0;
}

int grsim_decode_vision(const uint8_t *buf, size_t len, grsim_detection *out)
{
    rd r = {buf, buf + len, 0};
    uint32_t f;
    int t, found = 0;
    if (!buf)
        return -1;
    while (rd_key(&r, &f, &t)) {
        if (f == 1 && t == 2) {
            if (decode_detection(rd_sub(&r), out) < 0)
                return -1;
            found = 1;
        } else {
            rd_skip(&r, t);
        }
    }
    return r.bad ? -1 : found;
}

/* ---- writing ------------------------------------------------------------------- */

typedef struct {
    uint8_t *p, *end;
    int full;
} wr;

static void wr_bytes(wr *w, const void *src, size_t n)
{
    if ((size_t)(w->end - w->p) < n) {
        w->full = 1;
        return;
    }
    memcpy(w->p, src, n);
    w->p += n;
}

static void wr_varint(wr *w, uint64_t v)
{
    uint8_t b[10];
    int n = 0;
    do {
        b[n] = (uint8_t)(v & 0x7f);
        v >>= 7;
        if (v)
            b[n] |= 0x80;
        n++;
    } while (v);
    wr_bytes(w, b, (size_t)n);
}

static void wr_key(wr *w, uint32_t field, int type) { wr_varint(w, (uint64_t)field << 3 | (uint64_t)type); }

static void wr_le(wr *w, uint64_t v, int n)
{
    uint8_t b[8];
    for (int i = 0; i < n; i++)
        b[i] = (uint8_t)(v >> (8 * i));
    wr_bytes(w, b, (size_t)n);
}

static void wr_float(wr *w, uint32_t field, double v)
{
    float f = (float)v;
    uint32_t u;
    memcpy(&u, &f, 4);
    wr_key(w, field, 5);
    wr_le(w, u, 4);
}

static void wr_double(wr *w, uint32_t field, double v)
{
    uint64_t u;
    memcpy(&u, &v, 8);
    wr_key(w, field, 1);
    wr_le(w, u, 8);
}

static void wr_uint(wr *w, uint32_t field, uint64_t v)
{
    wr_key(w, field, 0);
    wr_varint(w, v);
}

/* Submessages: the body is written into a scratch buffer first, so the
 * length prefix is known. */
#define SUB_CAP 512
static void wr_sub(wr *w, uint32_t field, const uint8_t *body, size_t n, int body_full)
{
    if (body_full) {
        w->full = 1;
        return;
    }
    wr_key(w, field, 2);
    wr_varint(w, n);
    wr_bytes(w, body, n);
}

size_t grsim_encode_command(const grsim_command *c, double timestamp, uint8_t *buf, size_t cap)
{
    uint8_t rc[SUB_CAP], cmds[SUB_CAP];
    wr r = {rc, rc + sizeof rc, 0};
    wr_uint(&r, 1, (uint64_t)c->id);
    wr_float(&r, 2, c->kick_speed);
    wr_float(&r, 3, 0);
    wr_float(&r, 4, c->forward);
    wr_float(&r, 5, c->left);
    wr_float(&r, 6, c->angular);
    wr_uint(&r, 7, 0);
    wr_uint(&r, 8, 0);
    wr m = {cmds, cmds + sizeof cmds, 0};
    wr_double(&m, 1, timestamp);
    wr_uint(&m, 2, c->yellow ? 1 : 0);
    wr_sub(&m, 3, rc, (size_t)(r.p - rc), r.full);
    wr out = {buf, buf + cap, 0};
    wr_sub(&out, 1, cmds, (size_t)(m.p - cmds), m.full);
    return out.full ? 0 : (size_t)(out.p - buf);
}

size_t grsim_encode_placement(const grsim_placement *p, uint8_t *buf, size_t cap)
{
    uint8_t rep[SUB_CAP], sub[SUB_CAP];
    wr r = {rep, rep + sizeof rep, 0};
    if (p->has_ball) {
        wr b = {sub, sub + sizeof sub, 0};
        for (int i = 0; i < 4; i++)
            wr_double(&b, (uint32_t)i + 1, p->ball[i]);
        wr_sub(&r, 1, sub, (size_t)(b.p - sub), b.full);
    }
    for (int i = 0; i < p->n_robots && i < 4; i++) {
        wr b = {sub, sub + sizeof sub, 0};
        wr_double(&b, 1, p->robots[i].x);
        wr_double(&b, 2, p->robots[i].y);
        wr_double(&b, 3, p->robots[i].heading * 180.0 / M_PI);
        wr_uint(&b, 4, (uint64_t)p->robots[i].id);
        wr_uint(&b, 5, p->robots[i].yellow ? 1 : 0);
        wr_uint(&b, 6, p->robots[i].on ? 1 : 0);
        wr_sub(&r, 2, sub, (size_t)(b.p - sub), b.full);
    }
    wr out = {buf, buf + cap, 0};
    wr_sub(&out, 2, rep, (size_t)(r.p - rep), r.full);
    return out.full ? 0 : (size_t)(out.p - buf);
}

/* ---- merging cameras --------------------------------------------------------------- */

static void merge_start(grsim_merger *m, const grsim_detection *d)
{
    memset(&m->cur, 0, sizeof m->cur);
    m->cur.frame = d->frame;
    m->cur.t_capture = d->t_capture;
    m->best_conf = -1;
    m->seen = 0;
    m->started = 1;
}

int grsim_merge(grsim_merger *m, const grsim_detection *d, grsim_frame *done)
{
    int finished = 0;
    int n_cam = m->n_cameras > 0 && m->n_cameras <= 16 ? m->n_cameras : 4;
    if (!m->started || d->frame != m->cur.frame) {
        if (m->started && m->seen) {
            *done = m->cur; /* a frame some camera never completed */
            finished = 1;
        }
        merge_start(m, d);
    }
    for (int i = 0; i < d->n_balls; i++) {
        if (d->ball_conf[i] > m->best_conf) {
            m->best_conf = d->ball_conf[i];
            m->cur.has_ball = 1;
            m->cur.ball[0] = d->balls[i][0];
            m->cur.ball[1] = d->balls[i][1];
        }
    }
    for (int team = 0; team < 2; team++) {
        for (int i = 0; i < d->n_robots[team]; i++) {
            const grsim_robot *rb = &d->robots[team][i];
            if (rb->id < 0 || rb->id >= GRSIM_MAX_ROBOTS || m->cur.has_robot[team][rb->id])
                continue;
            m->cur.has_robot[team][rb->id] = 1;
            m->cur.robots[team][rb->id] = *rb;
        }
    }
    if (d->camera < 16)
        m->seen |= 1u << d->camera;
    if (!finished && m->seen == (1u << n_cam) - 1) {
        *done = m->cur;
        m->seen = 0;
        m->started = 0; /* the next packet begins a new frame */
        finished = 1;
    }
    return finished;
}

/* ---- sockets ------------------------------------------------------------------------- */

int grsim_vision_open(const char *group, int port, int timeout_ms)
{
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        perror("grsim: vision socket");
        return -1;
    }
    int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    struct ip_mreq mr;
    memset(&mr, 0, sizeof mr);
    if (inet_pton(AF_INET, group, &mr.imr_multiaddr) != 1) {
        fprintf(stderr, "grsim: '%s' is not an IPv4 multicast group\n", group);
        close(fd);
        return -1;
    }
    mr.imr_interface.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(fd, (struct sockaddr *)&a, sizeof a) < 0 ||
        setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mr, sizeof mr) < 0) {
        perror("grsim: joining the vision group");
        close(fd);
        return -1;
    }
    struct timeval tv = {timeout_ms / 1000, (timeout_ms % 1000) * 1000};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    int big = 1 << 20;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &big, sizeof big);
    return fd;
}

int grsim_command_open(int port)
{
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        perror("grsim: command socket");
        return -1;
    }
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, (struct sockaddr *)&a, sizeof a) < 0) {
        perror("grsim: command socket");
        close(fd);
        return -1;
    }
    return fd;
}

/* ---- the link ------------------------------------------------------------------------- */

int grsim_link_open(grsim_link *l, int timeout_ms)
{
    memset(l, 0, sizeof *l);
    l->vision = grsim_vision_open(GRSIM_VISION_GROUP, GRSIM_VISION_PORT, timeout_ms);
    l->cmd = l->vision >= 0 ? grsim_command_open(GRSIM_COMMAND_PORT) : -1;
    if (l->cmd < 0) {
        if (l->vision >= 0)
            close(l->vision);
        return -1;
    }
    return 0;
}

void grsim_link_close(grsim_link *l)
{
    if (l->vision >= 0)
        close(l->vision);
    if (l->cmd >= 0)
        close(l->cmd);
    l->vision = l->cmd = -1;
}

int grsim_link_frame(grsim_link *l, grsim_frame *f)
{
    uint8_t buf[65536];
    for (int tries = 0; tries < 400; tries++) {
        ssize_t n = recv(l->vision, buf, sizeof buf, 0);
        if (n < 0)
            return -1;
        grsim_detection d;
        if (grsim_decode_vision(buf, (size_t)n, &d) != 1)
            continue;
        if (l->dump && l->dump_left > 0) {
            uint32_t len = (uint32_t)n;
            fwrite(&len, 4, 1, l->dump);
            fwrite(buf, 1, (size_t)n, l->dump);
            l->dump_left--;
        }
        if (grsim_merge(&l->merger, &d, f))
            return 0;
    }
    return -1;
}

int grsim_link_command(grsim_link *l, const grsim_command *c)
{
    uint8_t buf[256];
    size_t n = grsim_encode_command(c, 0, buf, sizeof buf);
    return n && send(l->cmd, buf, n, 0) == (ssize_t)n ? 0 : -1;
}

int grsim_link_place(grsim_link *l, const grsim_placement *p)
{
    uint8_t buf[1024];
    size_t n = grsim_encode_placement(p, buf, sizeof buf);
    return n && send(l->cmd, buf, n, 0) == (ssize_t)n ? 0 : -1;
}
