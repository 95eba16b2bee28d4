/* throwaway: one-step (50 ms) keeper prediction error in the closed loop */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "sslrl/experiment.h"
#include "sslrl/weights.h"
#include "sslrl/world.h"

typedef struct { unsigned long long seed; int frame, armed, kicked, action; double ball[4], robot[6], keeper[4], touch, value, mk[2]; } row;
static int cmpd(const void *a, const void *b) { double x = *(double *)a, y = *(double *)b; return x < y ? -1 : x > y; }
static double q(double *a, int n, double p) { qsort(a, n, sizeof *a, cmpd); return a[(int)(p * (n - 1))]; }
int main(int argc, char **argv) {
    int exp = atoi(argv[1]);
    sslrl_mlp *m; sslrl_weights_meta meta; char err[512];
    if (sslrl_weights_load(argv[2], 0, 1, &m, &meta, err, sizeof err)) { fprintf(stderr, "%s\n", err); return 1; }
    sslrl_world_params p = meta.world;
    sslrl_experiment e; sslrl_experiment_for_world(exp, &p, &e);
    sslrl_world *w; sslrl_world_create(&p, &w);
    static row R[400000]; int n = 0;
    for (int i = 3; i < argc; i++) {
        FILE *f = fopen(argv[i], "r"); char line[1024];
        fgets(line, sizeof line, f);
        while (fgets(line, sizeof line, f)) {
            row *r = &R[n];
            if (sscanf(line, "%llu,%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%d,%d,%lf,%lf,%lf",
                &r->seed, &r->frame, &r->ball[0], &r->ball[1], &r->robot[0], &r->robot[1], &r->robot[2], &r->keeper[0], &r->keeper[1],
                &r->armed, &r->ball[2], &r->ball[3], &r->robot[3], &r->robot[4], &r->robot[5], &r->keeper[2], &r->keeper[3], &r->touch,
                &r->kicked, &r->action, &r->value, &r->mk[0], &r->mk[1]) == 23) n++;
        }
        fclose(f);
    }
    static double ea[200000], en[200000], ep[200000], ev[200000]; int na = 0, nn = 0, np = 0;
    unsigned long long cur = 0; sslrl_state start;
    for (int i = 0; i + 3 < n; i++) {
        row *r = &R[i], *x = &R[i + 3];
        if (r->seed != cur) { sslrl_experiment_start(&e, &p, r->seed, &start); cur = r->seed; }
        if (r->action < 0 || r->kicked || x->seed != r->seed || x->frame != r->frame + 3) continue;
        sslrl_state s = start;
        memcpy(s.ball, r->ball, sizeof s.ball); s.ball_roll[0] = s.ball[2]; s.ball_roll[1] = s.ball[3];
        memcpy(s.robot, r->robot, 3 * sizeof(double)); memcpy(s.robot_vel, r->robot + 3, 3 * sizeof(double));
        memcpy(s.keeper, r->keeper, sizeof s.keeper);
        s.time = (r->frame - 1) / 60.0; s.touch_time = r->touch; s.kicked = 0; s.outcome = 0;
        sslrl_command c; sslrl_experiment_action(&e, r->action, &c);
        sslrl_world_set_state(w, &s);
        sslrl_world_step(w, &c);
        sslrl_state o; sslrl_world_get_state(w, &o);
        if (o.kicked) continue;
        double d = hypot(o.keeper[0] - x->keeper[0], o.keeper[1] - x->keeper[1]);
        double bd = hypot(r->ball[0] - r->robot[0], r->ball[1] - r->robot[1]);
        ea[na++] = d;
        if (bd < 0.125) en[nn++] = d;
        if (bd < 0.125) {
            double c1 = cos(x->robot[2]), s1 = sin(x->robot[2]);
            /* relative ball velocity (ball minus robot), robot frame, predicted and grSim */
            double pvx = o.ball[2] - o.robot_vel[0], pvy = o.ball[3] - o.robot_vel[1];
            double gvx = x->ball[2] - x->robot[3], gvy = x->ball[3] - x->robot[4];
            printf("CARRY pf %+.3f pl %+.3f gf %+.3f gl %+.3f bd %.3f plan %d\n", pvx*c1+pvy*s1, -pvx*s1+pvy*c1, gvx*c1+gvy*s1, -gvx*s1+gvy*c1,
                hypot(o.ball[0]-o.robot[0], o.ball[1]-o.robot[1]), r->value <= 0.1);
        }
        if (bd < 0.125 && r->value <= 0.1 && !sslrl_experiment_is_kick(&e, r->action) && x->action >= 0) {
            int kept = x->value <= r->value - 0.005;
            double dh = remainder(o.robot[2] - x->robot[2], 2 * M_PI);
            double rp = hypot(o.robot[0] - x->robot[0], o.robot[1] - x->robot[1]);
            double c1 = cos(x->robot[2]), s1 = sin(x->robot[2]);
            double gx = x->ball[0] - x->robot[0], gy = x->ball[1] - x->robot[1];
            double cp = cos(o.robot[2]), sp = sin(o.robot[2]);
            double px = o.ball[0] - o.robot[0], py = o.ball[1] - o.robot[1];
            double bf = (px * cp + py * sp) - (gx * c1 + gy * s1), bl = (-px * sp + py * cp) - (-gx * s1 + gy * c1);
            printf("PLAN %d val %.3f next %.3f head %+.4f robot %.1f ballf %+.1f balll %+.1f keeper %.1f omega %+.2f v %.2f w0 %+.3f\n", kept, r->value, x->value, dh, 1e3*rp, 1e3*bf, 1e3*bl, 1e3*d, c.omega, c.v, r->robot[5]);
            np++; }
    }
    printf("exp %d keeper one-step error (mm): all %d median %.1f p90 %.1f; ball at robot %d median %.1f p90 %.1f; plans at robot %d median %.1f p90 %.1f\n",
        exp, na, 1e3 * q(ea, na, .5), 1e3 * q(ea, na, .9), nn, 1e3 * q(en, nn, .5), 1e3 * q(en, nn, .9), np, 1e3 * q(ep, np, .5), 1e3 * q(ep, np, .9));
    return 0;
}
