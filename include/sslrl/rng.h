/* sslrl/rng.h - the deterministic random generator of every sslrl handle.
 *
 * xoroshiro128+ seeded through splitmix64. A value type: each handle (or
 * each episode) keeps its own, so nothing in sslrl shares random state and
 * the same seed always gives the same sequence on every machine.
 */
#ifndef SSLRL_RNG_H
#define SSLRL_RNG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct sslrl_rng {
    uint64_t s[2];
} sslrl_rng;

/* Seeds the generator; any 64-bit seed (0 included) is valid. */
void sslrl_rng_seed(sslrl_rng *rng, uint64_t seed);
/* The next 64 random bits. */
uint64_t sslrl_rng_next(sslrl_rng *rng);
/* Uniform in [0, 1), 53 bits of precision. */
double sslrl_rng_uniform(sslrl_rng *rng);
/* Uniform in [lo, hi). */
double sslrl_rng_range(sslrl_rng *rng, double lo, double hi);
/* Uniform integer in [0, n); n must be > 0. */
uint32_t sslrl_rng_below(sslrl_rng *rng, uint32_t n);
/* Standard normal deviate (Box-Muller, no cached second value). */
double sslrl_rng_normal(sslrl_rng *rng);

#ifdef __cplusplus
}
#endif
#endif
