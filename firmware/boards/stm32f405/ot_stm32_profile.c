/* ot_stm32_profile.c: ot_board_mark on the STM32F405: TIM4 (16 bits, free-running at the timer
 * clock) times each stage of the control step. The clock is read first thing and again last
 * thing, so the bookkeeping between is not counted; what a mark costs besides (its call and
 * return) is measured once at start-up and subtracted. TIM4 rather than the DWT's cycle counter,
 * which QEMU does not model: the same code profiles the chip and the PIL image. */
#include "ot_board.h"
#include "ot_stm32_profile.h"
#include "stm32f405_regs.h"

ot_stm32_profile_t ot_stm32_profile;

static struct {
    uint16_t entry; /* the clock when the last mark was entered */
    uint16_t last;  /* the clock when the last mark returned */
    uint32_t acc;   /* the step so far */
    uint8_t open;   /* a step has begun and not ended */
} g;

static uint16_t clock_now(void)
{
    return (uint16_t)STM_TIM4->CNT;
}

static void add(unsigned stage, uint32_t counts)
{
    ot_stm32_profile_t *const p = &ot_stm32_profile;
    p->sum[stage] += counts;
    if (counts > p->max[stage]) {
        p->max[stage] = counts;
    }
    const uint32_t bin = counts / OT_STM32_PROFILE_BIN_WIDTH;
    uint32_t *const h = &p->hist[stage][(bin < OT_STM32_PROFILE_BINS) ? bin : (OT_STM32_PROFILE_BINS - 1u)];
    if (*h < UINT32_MAX) {
        (*h)++;
    }
}

void ot_board_mark(ot_board_mark_t at)
{
    const uint16_t now = clock_now();
    g.entry = now;
    ot_stm32_profile_t *const p = &ot_stm32_profile;
    if (at == OT_BOARD_MARK_BEGIN) {
        g.open = 1u;
        g.acc = 0u;
    } else if (g.open && (at < OT_BOARD_MARKS)) {
        const uint32_t raw = (uint16_t)(now - g.last);
        const uint32_t counts = (raw > p->overhead) ? (raw - p->overhead) : 0u;
        add((unsigned)at - 1u, counts);
        g.acc += counts;
        if (at == OT_BOARD_MARK_END) {
            add(OT_STM32_PROFILE_STAGES - 1u, g.acc);
            p->steps++;
            g.open = 0u;
        }
    }
    g.last = clock_now();
}

/* Two marks back to back, outside a step: the counts between them are a mark's own cost. */
__attribute__((noinline)) static uint32_t mark_cost(void)
{
    ot_board_mark(OT_BOARD_MARKS);
    const uint16_t returned = g.last;
    ot_board_mark(OT_BOARD_MARKS);
    return (uint16_t)(g.entry - returned);
}

void ot_stm32_profile_init(void)
{
    stm_tim_t *const t = STM_TIM4;
    t->CR1 = 0u;
    t->PSC = 0u;
    t->ARR = 0xFFFFu;
    t->EGR = TIM_EGR_UG;
    t->CR1 = TIM_CR1_CEN;
    ot_stm32_profile_t *const p = &ot_stm32_profile;
    *p = (ot_stm32_profile_t){ 0 };
    p->stages = OT_STM32_PROFILE_STAGES;
    p->bins = OT_STM32_PROFILE_BINS;
    p->bin_width = OT_STM32_PROFILE_BIN_WIDTH;
    uint32_t least = UINT32_MAX;
    for (unsigned k = 0; k < 8u; k++) {
        const uint32_t c = mark_cost();
        least = (c < least) ? c : least;
    }
    p->overhead = least;
    g.open = 0u;
    p->magic = OT_STM32_PROFILE_MAGIC;
}
