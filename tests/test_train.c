/* sslrl-train and sslrl-eval as a user runs them: a short training run
 * learns, the same arguments give the same file, bad files are refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char dir[64];
static const char *bin;

static int setup(void **st)
{
    (void)st;
    const char *b = getenv("SSLRL_BUILD");
    static char path[512];
    snprintf(path, sizeof path, "%s/bin", b ? b : "build");
    bin = path;
    strcpy(dir, "/tmp/sslrl-train-test.XXXXXX");
    return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **st)
{
    (void)st;
    char cmd[256];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    return system(cmd) == 0 ? 0 : -1;
}

/* Runs a shell command; returns its exit status. */
static int run(const char *fmt, ...)
{
    char cmd[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    int rc = system(cmd);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

/* The integer field key ("goals", ...) of an sslrl-eval --json output
 * file, or -1. */
static int json_int(const char *path, const char *key)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return -1;
    char buf[4096];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    char pat[64];
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    const char *g = strstr(buf, pat);
    return g ? atoi(g + strlen(pat)) : -1;
}

static int goals_of(const char *path) { return json_int(path, "goals"); }

/* --reach: every stationary ball is reachable; of the moving ones, those
 * whose free path leaves the field before a robot from rest could touch
 * it are not (the counts of the first 100 test starts, which changes to the
 * start sampling, the ghost rollout or the reach rule move), and no policy
 * scores more. The SSL robot, accelerating, reaches fewer. */
static void test_reach_bound(void **st)
{
    (void)st;
    static const struct {
        const char *args;
        int reachable;
    } cases[] = {{"-e 1", 100}, {"-e 2", 92}, {"-e 2 --robot ssl --field divb", 88},
                 {"-e 5 --robot ssl --field divb", 88}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        assert_int_equal(run("%s/sslrl-eval -q --scripted %s -n 100 --reach --json > %s/reach.json", bin,
                             cases[i].args, dir), 0);
        char path[256];
        snprintf(path, sizeof path, "%s/reach.json", dir);
        assert_int_equal(json_int(path, "reachable"), cases[i].reachable);
        assert_true(goals_of(path) <= cases[i].reachable);
    }
    /* without --reach there is no count */
    assert_int_equal(run("%s/sslrl-eval -q --scripted -e 2 -n 5 --json > %s/plain.json", bin, dir), 0);
    char path[256];
    snprintf(path, sizeof path, "%s/plain.json", dir);
    assert_int_equal(json_int(path, "reachable"), -1);
    assert_true(goals_of(path) >= 0);
}

static const char *TINY = "-e 1 --gamma 1 --sample 3000 --replay 3000 --sweeps 1 --threads 2 --epochs 300 "
                          "--init-value 0.3 --tests 0 --epsilon 0.3 --epsilon-min 0.05 -q";

static void test_training_learns(void **st)
{
    (void)st;
    /* The untrained net (no Adam step) against six rounds of training.
     * Behaviour, not memory safety: the sanitized pass skips it (10x slower). */
    if (getenv("SSLRL_SANITIZED")) {
        skip();
    }
    assert_int_equal(run("%s/sslrl-train %s -n 1 --epochs 0 --seed 1 -o %s/untrained.sslrlw 2>/dev/null",
                         bin, TINY, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s -n 6 --seed 1 -o %s/trained.sslrlw 2>/dev/null", bin, TINY, dir), 0);
    assert_int_equal(run("%s/sslrl-eval --validation -n 30 --json -q %s/untrained.sslrlw > %s/u.json", bin, dir, dir), 0);
    assert_int_equal(run("%s/sslrl-eval --validation -n 30 --json -q %s/trained.sslrlw > %s/t.json", bin, dir, dir), 0);
    char u[128], t[128];
    snprintf(u, sizeof u, "%s/u.json", dir);
    snprintf(t, sizeof t, "%s/t.json", dir);
    int gu = goals_of(u), gt = goals_of(t);
    print_message("untrained %d/30 goals, trained %d/30 goals\n", gu, gt);
    assert_true(gu >= 0 && gt >= 0);
    assert_true(gt >= gu + 6);
}

static void test_same_seed_same_file(void **st)
{
    (void)st;
    const char *small = "-e 3 --sample 60 --replay 60 --sweeps 1 --threads 2 --epochs 20 --tests 1 -q -n 2";
    assert_int_equal(run("%s/sslrl-train %s --seed 3 -o %s/a.sslrlw --curve %s/a.csv 2>/dev/null", bin, small, dir, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 3 --threads 1 -o %s/b.sslrlw --curve %s/b.csv 2>/dev/null", bin,
                         small, dir, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 4 -o %s/c.sslrlw 2>/dev/null", bin, small, dir), 0);
    assert_int_equal(run("cmp -s %s/a.sslrlw %s/b.sslrlw", dir, dir), 0); /* threads change nothing */
    assert_int_not_equal(run("cmp -s %s/a.sslrlw %s/c.sslrlw", dir, dir), 0);
    /* The curve has a header and one line per round. */
    assert_int_equal(run("test $(wc -l < %s/a.csv) -eq 3 && head -1 %s/a.csv | grep -q '^episode,steps,outcome'",
                         dir, dir), 0);
}

/* Policy iteration (--mc): its greedy episodes are spread over the threads
 * and read back in episode order, so the thread count changes nothing (nor
 * does it for --search);
 * --select plays its validation episodes over the threads too. --lead is
 * recorded in the file (the 8 bytes before the checksum: 1.0). */
static void test_mc_same_file(void **st)
{
    (void)st;
    const char *mc = "-e 2 --gamma 1 --mc 4 --branches 1 --lambda 0.5 --replay 400 --epochs 5 --tests 0 "
                     "--select 4 --select-every 1 --lead 1 -q -n 2";
    assert_int_equal(run("%s/sslrl-train %s --seed 5 -o %s/m2.sslrlw 2>/dev/null", bin, mc, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 5 --threads 1 -o %s/m1.sslrlw 2>/dev/null", bin, mc, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 6 -o %s/m3.sslrlw 2>/dev/null", bin, mc, dir), 0);
    assert_int_equal(run("cmp -s %s/m1.sslrlw %s/m2.sslrlw", dir, dir), 0);
    assert_int_not_equal(run("cmp -s %s/m1.sslrlw %s/m3.sslrlw", dir, dir), 0);
    assert_int_equal(run("test \"$(tail -c 12 %s/m1.sslrlw | head -c 8 | od -An -tx1 | tr -d ' \\n')\" = "
                         "000000000000f03f", dir), 0);
    /* --search from Division B's shipped experiment-1 net (a step of 0.01
     * is sometimes kept, sometimes undone there; the paper model's nets
     * fail after any step, docs/RESULTS.md), and the integer costs that
     * decide add up the same at any thread count */
    const char *search = "-e 1 --gamma 1 --search 8 --sigma 0.01 --tests 0 --select 4 -n 6 "
                         "--init weights/divb-ssl/exp1.sslrlw --world weights/divb-ssl/exp1.sslrlw";
    assert_int_equal(run("%s/sslrl-train %s --seed 5 -o %s/s2.sslrlw 2>%s/s2.log", bin, search, dir, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 5 --threads 1 -o %s/s1.sslrlw 2>%s/s1.log", bin, search, dir,
                         dir), 0);
    assert_int_equal(run("grep -q ' kept ' %s/s1.log && grep -q ' undone ' %s/s1.log", dir, dir), 0);
    assert_int_equal(run("cmp -s %s/s1.sslrlw %s/s2.sslrlw", dir, dir), 0);
    assert_int_equal(run("grep '^ep' %s/s1.log | awk '{print $3, $4, $5}' > %s/s1.cut && "
                         "grep '^ep' %s/s2.log | awk '{print $3, $4, $5}' > %s/s2.cut && cmp -s %s/s1.cut %s/s2.cut",
                         dir, dir, dir, dir, dir, dir), 0);
    /* --improve from experiment 1's net in experiment 2's world (the
     * shipped experiment-2 net, itself trained by --improve, finds nothing
     * to reorder at these four states): the probes' rollouts are spread
     * over the threads and read back in episode order; its training moves
     * the net */
    const char *imp = "-e 2 --gamma 1 --improve 2 --probes 2 --candidates 4 --anchors 2 --epochs 5 --lr 1e-3 "
                      "--tests 0 -n 1 --init weights/divb-ssl/exp1.sslrlw --world weights/divb-ssl/exp2.sslrlw";
    assert_int_equal(run("%s/sslrl-train %s --seed 5 -o %s/i2.sslrlw 2>%s/i2.log", bin, imp, dir, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 5 --threads 1 -q -o %s/i1.sslrlw 2>/dev/null", bin, imp, dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --seed 6 -q -o %s/i3.sslrlw 2>/dev/null", bin, imp, dir), 0);
    assert_int_equal(run("cmp -s %s/i1.sslrlw %s/i2.sslrlw", dir, dir), 0);
    assert_int_not_equal(run("cmp -s %s/i1.sslrlw %s/i3.sslrlw", dir, dir), 0);
    assert_int_equal(run("grep -q '4 states probed, [1-4] reordered' %s/i2.log", dir), 0);
    assert_int_equal(run("%s/sslrl-train %s --epochs 0 --seed 5 -q -o %s/i0.sslrlw 2>/dev/null", bin, imp, dir), 0);
    assert_int_equal(run("%s/sslrl-eval -q -n 1 --calibration-csv %s/i0.csv %s/i0.sslrlw >/dev/null && "
                         "%s/sslrl-eval -q -n 1 --calibration-csv %s/i1.csv %s/i1.sslrlw >/dev/null",
                         bin, dir, dir, bin, dir, dir), 0);
    assert_int_not_equal(run("cmp -s %s/i0.csv %s/i1.csv", dir, dir), 0);
    /* trained in the world another file records: the same world bytes */
    assert_int_equal(run("%s/sslrl-train -e 2 -n 1 --epochs 0 --tests 0 -q --field divb --robot ssl -o %s/w.sslrlw "
                         "2>/dev/null", bin, dir), 0);
    assert_int_equal(run("%s/sslrl-train -e 1 -n 1 --epochs 0 --tests 0 -q --world %s/w.sslrlw -o %s/w1.sslrlw "
                         "2>/dev/null", bin, dir, dir), 0);
    assert_int_equal(run("cmp -s -n 360 -i 16 %s/w.sslrlw %s/w1.sslrlw", dir, dir), 0);
}

static void test_bad_arguments_and_files(void **st)
{
    (void)st;
    assert_int_equal(run("%s/sslrl-train -n 2 2>/dev/null", bin), 2);           /* no experiment */
    assert_int_equal(run("%s/sslrl-train -e 7 2>/dev/null", bin), 2);           /* no such experiment */
    assert_int_equal(run("%s/sslrl-train -e 1 --gamma 2 2>/dev/null", bin), 2); /* out of range */
    assert_int_equal(run("%s/sslrl-train -e 1 --hidden 3,x 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 --mc 2 --guide 0.5 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 --lambda 1.5 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 --search 5 --mc 2 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 --improve 2 --sample 10 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 --improve 2 --candidates 1 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 --improve 2 --fail-probes 33 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-train -e 1 -n 1 --lead 1 -q -o %s/x.sslrlw 2>%s/err.txt", bin, dir, dir), 2);
    assert_int_equal(run("grep -q 'moving-ball' %s/err.txt", dir), 0);
    assert_int_equal(run("%s/sslrl-train -e 1 -n 1 -q --world %s/none.sslrlw 2>%s/err.txt", bin, dir, dir), 1);
    assert_int_equal(run("grep -q 'none.sslrlw' %s/err.txt", dir), 0);
    assert_int_equal(run("%s/sslrl-train -e 1 -n 1 --epochs 1 -q -o /nonexistent/dir/x.sslrlw 2>/dev/null", bin), 1);
    assert_int_equal(run("%s/sslrl-eval 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-eval --scripted -e 1 --calibration-csv %s/c.csv 2>/dev/null", bin, dir), 2);
    assert_int_equal(run("%s/sslrl-eval --scripted -e 1 --as-seen 2>/dev/null", bin), 2);
    assert_int_equal(run("%s/sslrl-eval %s/missing.sslrlw 2>%s/err.txt", bin, dir, dir), 1);
    assert_int_equal(run("grep -q missing.sslrlw %s/err.txt", dir), 0);
    /* A file cut short, and a file of another experiment. */
    assert_int_equal(run("%s/sslrl-train -e 2 -n 1 --epochs 1 --tests 0 -q -o %s/e2.sslrlw 2>/dev/null", bin, dir), 0);
    assert_int_equal(run("head -c 100 %s/e2.sslrlw > %s/cut.sslrlw", dir, dir), 0);
    assert_int_equal(run("%s/sslrl-eval -n 1 %s/cut.sslrlw 2>%s/err.txt", bin, dir, dir), 1);
    assert_int_equal(run("grep -q truncated %s/err.txt", dir), 0);
    assert_int_equal(run("%s/sslrl-eval -e 1 -n 1 %s/e2.sslrlw 2>%s/err.txt", bin, dir, dir), 1);
    assert_int_equal(run("grep -q 'experiment 2' %s/err.txt", dir), 0);
}

/* --latency-ms: commands that act late change what the episodes come to,
 * and so does leading the decision's state by the latency; bad latencies
 * and a lead without one are usage errors. */
static void test_latency(void **st)
{
    (void)st;
    const char *w = "weights/divb-ssl/exp4.sslrlw";
    const char *runs[] = {"", "--latency-ms 15", "--latency-ms 15 --lead"};
    for (int i = 0; i < 3; i++)
        assert_int_equal(run("%s/sslrl-eval -q -n 4 %s --episodes-csv %s/lat%d.csv %s >/dev/null", bin,
                             runs[i], dir, i, w), 0);
    assert_int_not_equal(run("cmp -s %s/lat0.csv %s/lat1.csv", dir, dir), 0);
    assert_int_not_equal(run("cmp -s %s/lat1.csv %s/lat2.csv", dir, dir), 0);
    assert_int_equal(run("%s/sslrl-eval -n 1 --latency-ms 7 %s 2>%s/err.txt", bin, w, dir), 2);
    assert_int_equal(run("grep -q 'whole number' %s/err.txt", dir), 0);
    assert_int_equal(run("%s/sslrl-eval -n 1 --latency-ms 505 %s 2>/dev/null", bin, w), 2);
    assert_int_equal(run("%s/sslrl-eval -n 1 --lead %s 2>/dev/null", bin, w), 2);
    assert_int_equal(run("%s/sslrl-eval --scripted -e 1 --latency-ms 5 2>/dev/null", bin), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_training_learns),
        cmocka_unit_test(test_same_seed_same_file),
        cmocka_unit_test(test_mc_same_file),
        cmocka_unit_test(test_bad_arguments_and_files),
        cmocka_unit_test(test_reach_bound),
        cmocka_unit_test(test_latency),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
