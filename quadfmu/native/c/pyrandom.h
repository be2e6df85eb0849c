/* CPython's random module in C, bit for bit: the Mersenne Twister MT19937 with Random(int)'s
 * init_by_array seeding, random() (genrand_res53) and gauss() (Box-Muller with the second value
 * cached in gauss_next). The core's noise (sensors.SensorModel, turbulence.noise_block) draws from
 * random.Random, so the C draws the same doubles from the same seeds. */
#ifndef QUAD_PYRANDOM_H
#define QUAD_PYRANDOM_H

#include <stdint.h>

#define QUAD_MT_N 624

typedef struct {
    uint32_t mt[QUAD_MT_N];
    int index;
    int has_gauss_next;
    double gauss_next;
} QuadRandom;

/* random.Random(seed) for a non-negative integer given as 64 bits */
void quad_random_seed(QuadRandom *r, uint64_t seed);
/* random.Random.random() */
double quad_random(QuadRandom *r);
/* random.Random.gauss(mu, sigma) */
double quad_gauss(QuadRandom *r, double mu, double sigma);

#endif
