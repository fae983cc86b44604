/* The sensor stage of docs/design.md §4: noise and the delayed contact signal (sensors.c). */
#ifndef SYNCOBS_SENSORS_H
#define SYNCOBS_SENSORS_H

#include <stdint.h>

#include "so_prefix.h"

typedef struct {
    uint64_t s[4];
    double spare;
    int32_t has_spare;
} so_rng;

#define SO_RNG_DOUBLES 6

void so_rng_seed(so_rng *rng, uint64_t seed);
double so_rng_uniform(so_rng *rng);
double so_rng_normal(so_rng *rng);
void so_rng_save(const so_rng *rng, double *out);
void so_rng_load(so_rng *rng, const double *in);

/* chi delayed by `delay` steps: history holds the last delay + 1 values of m contacts. */
typedef struct {
    int32_t delay, m, pos;
    double *history;
} so_delay_line;

/* Push the contact signal chi (m) of step k and replace it by the one `delay` steps earlier (0 before). */
void so_delay_line_push(so_delay_line *line, double *chi, int64_t k);

#endif
