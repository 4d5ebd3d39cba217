/* ot_stm32_profile.h: the control step's profile, kept by ot_board_mark in RAM for a debugger or
 * the QEMU bench to read: per stage the count, sum, maximum and a histogram of TIM4 counts.
 * Formats: TIM4 counts (the timer clock, PSC 0); no fixed-point formats. */
#ifndef OT_STM32_PROFILE_H
#define OT_STM32_PROFILE_H

#include <stdint.h>

#define OT_STM32_PROFILE_MAGIC     0x464F5250u /* "PROF" */
#define OT_STM32_PROFILE_STAGES    5u          /* odometry, trajectory, law, output, whole step */
#define OT_STM32_PROFILE_BINS      512u
#define OT_STM32_PROFILE_BIN_WIDTH 16u /* counts per histogram bin; the last bin holds the rest */

/* The layout the bench reads (host/omnitrack/hil/qemu_target.py): 32-bit little-endian words
 * in this order, then the 64-bit sums, then the histograms. */
typedef struct {
    uint32_t magic;
    uint32_t stages, bins, bin_width;
    uint32_t steps;    /* steps profiled */
    uint32_t overhead; /* counts a mark itself adds to a stage, measured at start-up, subtracted */
    uint32_t max[OT_STM32_PROFILE_STAGES];
    uint64_t sum[OT_STM32_PROFILE_STAGES];
    uint32_t hist[OT_STM32_PROFILE_STAGES][OT_STM32_PROFILE_BINS]; /* 32 bits: a day of steps */
} ot_stm32_profile_t;

extern ot_stm32_profile_t ot_stm32_profile;

/* Starts TIM4 free-running at its timer clock and measures a mark's own cost; from ot_board_init. */
void ot_stm32_profile_init(void);

#endif /* OT_STM32_PROFILE_H */
