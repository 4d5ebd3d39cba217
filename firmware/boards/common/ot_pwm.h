/* ot_pwm.h: the mapping from the control law's duty to the board's PWM compare and direction.
 * Formats: duty Q11.20 (1.0 = full supply), compare in counts of the board's PWM period. */
#ifndef OT_PWM_H
#define OT_PWM_H

#include "ot_board.h"
#include "ot_types.h"

/* compare_i = round(|duty_i| * period), clipped to period: a limit lifted above 1.0 still stops
 * at 100 % on the timer; direction_i = sign(duty_i).
 * Scaling and overflow: |duty| < 2^31 and period <= 2^20, so the product fits in int64. */
void ot_pwm_map_q20(const q11_20_t duty[3], uint32_t period, ot_bridges_t *out);

#endif /* OT_PWM_H */
