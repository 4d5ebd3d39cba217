/* ot_plan.c: the planned timing's table and its evaluation (ot_plan.h). */
#include "ot_plan.h"

void ot_plan_clear(ot_plan_t *p)
{
    if (p != 0) {
        p->knot_us = 0u;
        p->n = 0u;
    }
}

ot_err_t ot_plan_check(const ot_plan_t *p)
{
    if (p == 0) {
        return OT_ERR_ARG;
    }
    if (p->n == 0u) {
        return OT_OK;
    }
    if ((p->n < 2u) || (p->n > OT_PLAN_MAX_KNOTS) || (p->knot_us < (uint32_t)OT_PLAN_MIN_KNOT_US)
        || (p->knot_us > (uint32_t)OT_PLAN_MAX_KNOT_US)) {
        return OT_ERR_RANGE;
    }
    for (uint32_t k = 0; k < p->n; k++) {
        if (p->rate[k] > (uint16_t)OT_PLAN_RATE_ONE) {
            return OT_ERR_RANGE;
        }
    }
    return OT_OK;
}

q1_30_t ot_plan_rate_q30(const ot_plan_t *p, int64_t path_us)
{
    if ((p == 0) || (p->n < 2u) || (p->knot_us == 0u)) {
        return OT_Q30_ONE;
    }
    const int64_t knot = (int64_t)p->knot_us;
    int32_t q14;
    if (path_us <= 0) {
        q14 = (int32_t)p->rate[0];
    } else if ((path_us / knot) >= (int64_t)(p->n - 1u)) {
        q14 = (int32_t)p->rate[p->n - 1u];
    } else {
        const uint32_t k = (uint32_t)(path_us / knot);
        const int64_t frac = path_us - ((int64_t)k * knot); /* [0, knot) */
        const int64_t a = (int64_t)p->rate[k];
        const int64_t b = (int64_t)p->rate[k + 1u];
        /* rounded to nearest; the result lies between a and b */
        const int64_t num = ((b - a) * frac * 2) + ((b >= a) ? knot : -knot);
        q14 = (int32_t)(a + (num / (2 * knot)));
    }
    return (q1_30_t)((int64_t)q14 << 16);
}

uint32_t ot_plan_crc32(const ot_plan_t *p)
{
    uint32_t crc = 0xFFFFFFFFu;
    const uint32_t n = ((p == 0) || (p->n > OT_PLAN_MAX_KNOTS)) ? 0u : p->n;
    for (uint32_t k = 0; k < n; k++) {
        for (unsigned byte = 0; byte < 2u; byte++) {
            crc ^= (uint32_t)((p->rate[k] >> (8u * byte)) & 0xFFu);
            for (unsigned bit = 0; bit < 8u; bit++) {
                crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
            }
        }
    }
    return ~crc;
}
