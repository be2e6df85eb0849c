/* CPython's Modules/_randommodule.c (MT19937 by Matsumoto and Nishimura) and Lib/random.py's
 * gauss, transcribed: see pyrandom.h. */
#include <math.h>
#include "pyrandom.h"

#define M 397
#define MATRIX_A 0x9908b0dfU
#define UPPER_MASK 0x80000000U
#define LOWER_MASK 0x7fffffffU

static void init_genrand(QuadRandom *r, uint32_t s)
{
    uint32_t *mt = r->mt;
    mt[0] = s;
    for (int i = 1; i < QUAD_MT_N; ++i) mt[i] = 1812433253U * (mt[i - 1] ^ (mt[i - 1] >> 30)) + (uint32_t)i;
    r->index = QUAD_MT_N;
}

static void init_by_array(QuadRandom *r, const uint32_t *key, int length)
{
    uint32_t *mt = r->mt;
    int i = 1, j = 0;
    init_genrand(r, 19650218U);
    for (int k = QUAD_MT_N > length ? QUAD_MT_N : length; k; --k) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1664525U)) + key[j] + (uint32_t)j;
        ++i; ++j;
        if (i >= QUAD_MT_N) { mt[0] = mt[QUAD_MT_N - 1]; i = 1; }
        if (j >= length) j = 0;
    }
    for (int k = QUAD_MT_N - 1; k; --k) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1566083941U)) - (uint32_t)i;
        ++i;
        if (i >= QUAD_MT_N) { mt[0] = mt[QUAD_MT_N - 1]; i = 1; }
    }
    mt[0] = 0x80000000U;
}

void quad_random_seed(QuadRandom *r, uint64_t seed)
{
    /* Random(n) keys on |n| in 32-bit words, least significant first, as few as hold it (one for 0) */
    uint32_t key[2] = {(uint32_t)(seed & 0xffffffffU), (uint32_t)(seed >> 32)};
    init_by_array(r, key, key[1] ? 2 : 1);
    r->has_gauss_next = 0;
    r->gauss_next = 0.0;
}

static uint32_t genrand_uint32(QuadRandom *r)
{
    static const uint32_t mag01[2] = {0x0U, MATRIX_A};
    uint32_t y, *mt = r->mt;
    if (r->index >= QUAD_MT_N) {
        int kk;
        for (kk = 0; kk < QUAD_MT_N - M; ++kk) {
            y = (mt[kk] & UPPER_MASK) | (mt[kk + 1] & LOWER_MASK);
            mt[kk] = mt[kk + M] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        for (; kk < QUAD_MT_N - 1; ++kk) {
            y = (mt[kk] & UPPER_MASK) | (mt[kk + 1] & LOWER_MASK);
            mt[kk] = mt[kk + (M - QUAD_MT_N)] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        y = (mt[QUAD_MT_N - 1] & UPPER_MASK) | (mt[0] & LOWER_MASK);
        mt[QUAD_MT_N - 1] = mt[M - 1] ^ (y >> 1) ^ mag01[y & 0x1U];
        r->index = 0;
    }
    y = mt[r->index++];
    y ^= (y >> 11);
    y ^= (y << 7) & 0x9d2c5680U;
    y ^= (y << 15) & 0xefc60000U;
    y ^= (y >> 18);
    return y;
}

double quad_random(QuadRandom *r)
{
    const uint32_t a = genrand_uint32(r) >> 5, b = genrand_uint32(r) >> 6;
    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

double quad_gauss(QuadRandom *r, double mu, double sigma)
{
    double z;
    if (r->has_gauss_next) {
        z = r->gauss_next;
        r->has_gauss_next = 0;
    } else {
        const double two_pi = 2.0 * 3.141592653589793;
        const double x2pi = quad_random(r) * two_pi;
        const double g2rad = sqrt(-2.0 * log(1.0 - quad_random(r)));
        z = cos(x2pi) * g2rad;
        r->gauss_next = sin(x2pi) * g2rad;
        r->has_gauss_next = 1;
    }
    return mu + z * sigma;
}
