/* ot_plan.h: a planned timing of the path: its clock's rate r at uniform knots of the path's own time.
 * Formats: rates Q2.14 (OT_PLAN_RATE_ONE = the nominal rate, the most a knot may hold), times in us. */
#ifndef OT_PLAN_H
#define OT_PLAN_H

#include "ot_protocol.h"
#include "ot_types.h"

/* Knot k holds r at path time k * knot_us; between knots r is linear, beyond the last it is held. */
typedef struct {
    uint32_t knot_us; /* OT_PLAN_MIN_KNOT_US..OT_PLAN_MAX_KNOT_US */
    uint32_t n;       /* 0: no plan; else 2..OT_PLAN_MAX_KNOTS */
    uint16_t rate[OT_PLAN_MAX_KNOTS];
} ot_plan_t;

/* No plan. */
void ot_plan_clear(ot_plan_t *p);

/* OT_OK for no plan or a plan whose spacing, count and every rate are within their ranges;
 * OT_ERR_RANGE otherwise. */
ot_err_t ot_plan_check(const ot_plan_t *p);

/* r at path time path_us in Q2.30: linear between the knots, the first knot's before 0 and the last's
 * after the end; OT_Q30_ONE for no plan. Scaling: the knot index is path_us / knot_us < 2^33 for any
 * int64 time, and the interpolation's product (rate difference < 2^17, times frac < 2^24) fits int64. */
q1_30_t ot_plan_rate_q30(const ot_plan_t *p, int64_t path_us);

/* CRC-32 (IEEE) of the rates as little-endian 16-bit words, as the bench computes it over plan_t. */
uint32_t ot_plan_crc32(const ot_plan_t *p);

#endif /* OT_PLAN_H */
