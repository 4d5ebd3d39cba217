/* ot_pwm.c: duty to PWM compare and direction, shared by every board. */
#include "ot_pwm.h"

#include "ot_fixed.h"

void ot_pwm_map_q20(const q11_20_t duty[3], uint32_t period, ot_bridges_t *out)
{
    for (unsigned i = 0; i < 3u; i++) {
        const q11_20_t d = duty[i];
        const int64_t mag = (d < 0) ? -(int64_t)d : (int64_t)d;
        uint64_t cmp = (uint64_t)ot_rshift_round_i64(mag * (int64_t)period, 20u);
        if (cmp > period) {
            cmp = period;
        }
        out->compare[i] = (uint32_t)cmp;
        out->direction[i] = (int8_t)((d > 0) ? 1 : ((d < 0) ? -1 : 0));
    }
}
