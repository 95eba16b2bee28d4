/* xoroshiro128+ (Blackman, Vigna) seeded by splitmix64. */
#include "sslrl/rng.h"

#include <math.h>

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

void sslrl_rng_seed(sslrl_rng *rng, uint64_t seed)
{
    uint64_t x = seed;
    rng->s[0] = splitmix64(&x);
    rng->s[1] = splitmix64(&x);
    if (rng->s[0] == 0 && rng->s[1] == 0)
        rng->s[1] = 1;
}

uint64_t sslrl_rng_next(sslrl_rng *rng)
{
    uint64_t s0 = rng->s[0], s1 = rng->s[1];
    uint64_t r = s0 + s1;
    s1 ^= s0;
    rng->s[0] = rotl(s0, 24) ^ s1 ^ (s1 << 16);
    rng->s[1] = rotl(s1, 37);
    return r;
}

double sslrl_rng_uniform(sslrl_rng *rng)
{
    return (double)(sslrl_rng_next(rng) >> 11) * 0x1.0p-53;
}

double sslrl_rng_range(sslrl_rng *rng, double lo, double hi)
{
    return lo + (hi - lo) * sslrl_rng_uniform(rng);
}

uint32_t sslrl_rng_below(sslrl_rng *rng, uint32_t n)
{
    /* Lemire's multiply-shift; the tiny bias (< 2^-32) is irrelevant here. */
    return (uint32_t)(((sslrl_rng_next(rng) >> 32) * (uint64_t)n) >> 32);
}

double sslrl_rng_normal(sslrl_rng *rng)
{
    double u1 = 1.0 - sslrl_rng_uniform(rng); /* (0, 1] */
    double u2 = sslrl_rng_uniform(rng);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}
