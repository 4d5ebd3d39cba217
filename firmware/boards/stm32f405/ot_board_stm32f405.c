/* ot_board_stm32f405.c: ot_board.h on the STM32F405RG: the clock tree, TIM1 PWM and the direction
 * pins of the three H-bridges, the three encoder timers, the 1 kHz SysTick control tick, the
 * independent watchdog and the USART2 rings. Pins, clocks and priorities: README.md here. */
#include "ot_board.h"
#include "ot_board_config.h"
#include "ot_board_stm32f405.h"
#include "ot_stm32_io.h"
#include "ot_stm32_profile.h"
#include "stm32f405_regs.h"

/* Loop counts that bound each wait on a ready bit (an iteration is a few cycles at 16 MHz):
 * the HSE starts within 2 ms on a healthy crystal, far inside 200000 iterations. */
#define WAIT_HSE    200000u
#define WAIT_PLL    100000u
#define WAIT_SWITCH 100000u
#define WAIT_IWDG   100000u

#define HSE_HZ          8000000u
#define HSI_HZ          16000000u
#define PLL_M           8u   /* 8 MHz / 8 = 1 MHz into the VCO */
#define PLL_N           336u /* VCO 336 MHz */
#define PLL_Q           7u   /* 48 MHz for USB */
#define SYS_HZ          168000000u
#define FLASH_WS_168MHZ 5u /* RM0090 table 10: 5 wait states at 150..168 MHz and 2.7..3.6 V */

/* The IWDG runs from the ~32 kHz LSI: /32 gives ~1 kHz, so a reload of 50 is ~50 ms without a
 * kick: 50 missed control ticks. */
#define IWDG_PRESCALER_32 3u
#define IWDG_RELOAD       50u

/* Interrupt priorities (4 bits, all preemption, 0 most urgent). The fault exceptions have fixed
 * or highest priority above them; USART2 moves bytes only and preempts the law so no byte is lost
 * while a step runs; the control tick runs the law. */
#define PRIO_USART2  1u
#define PRIO_SYSTICK 2u
#define PRIO_SVCALL  15u

#define DIR_PINS_ALL OT_STM32_DIR_PINS_ALL

static struct {
    uint32_t clock_status;
    uint32_t sysclk_hz;
    uint32_t cycles_per_us;
    volatile uint32_t ms; /* SysTick interrupts since init */
    volatile ot_board_tick_fn fn;
    void *ctx;
    uint8_t iwdg_on;
} g;

uint32_t ot_stm32_clock_status(void)
{
    return g.clock_status;
}

uint32_t ot_stm32_sysclk_hz(void)
{
    return g.sysclk_hz;
}

static int wait_set(volatile const uint32_t *reg, uint32_t mask, uint32_t value, uint32_t loops)
{
    for (uint32_t n = 0; n < loops; n++) {
        if ((*reg & mask) == value) {
            return 1;
        }
    }
    return 0;
}

/* Back to the 16 MHz HSI with the buses undivided; harmless where the RCC is not modelled (its
 * registers read 0, which is HSI selected and nothing ready). */
static void clock_fall_back(uint32_t why)
{
    stm_rcc_t *const rcc = STM_RCC;
    rcc->CR |= RCC_CR_HSION;
    (void)wait_set(&rcc->CR, RCC_CR_HSIRDY, RCC_CR_HSIRDY, WAIT_HSE);
    rcc->CFGR &= ~RCC_CFGR_SW_MASK; /* SW = 0: the HSI */
    (void)wait_set(&rcc->CFGR, RCC_CFGR_SWS_MASK, 0u, WAIT_SWITCH);
    rcc->CFGR = 0u; /* still the HSI, and AHB, APB1, APB2 at /1: 16 MHz each */
    rcc->CR &= ~(RCC_CR_PLLON | RCC_CR_HSEON);
    g.clock_status = why;
    g.sysclk_hz = HSI_HZ;
}

static void clock_init(void)
{
    stm_rcc_t *const rcc = STM_RCC;
    stm_flash_t *const flash = STM_FLASH;
    rcc->CR |= RCC_CR_HSEON;
    if (!wait_set(&rcc->CR, RCC_CR_HSERDY, RCC_CR_HSERDY, WAIT_HSE)) {
        clock_fall_back(OT_STM32_CLOCK_HSE_TIMEOUT);
        return;
    }
    rcc->PLLCFGR = (PLL_M << RCC_PLLCFGR_PLLM_POS) | (PLL_N << RCC_PLLCFGR_PLLN_POS)
                   | RCC_PLLCFGR_PLLSRC /* PLLP = 0: /2 */ | (PLL_Q << RCC_PLLCFGR_PLLQ_POS);
    /* AHB 168 MHz, APB1 42 MHz (its timers 84 MHz), APB2 84 MHz (its timers 168 MHz). */
    rcc->CFGR = (RCC_CFGR_PPRE_DIV4 << RCC_CFGR_PPRE1_POS) | (RCC_CFGR_PPRE_DIV2 << RCC_CFGR_PPRE2_POS);
    rcc->CR |= RCC_CR_PLLON;
    if (!wait_set(&rcc->CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY, WAIT_PLL)) {
        clock_fall_back(OT_STM32_CLOCK_PLL_TIMEOUT);
        return;
    }
    flash->ACR =
        FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN | (FLASH_WS_168MHZ << FLASH_ACR_LATENCY_POS);
    rcc->CFGR = (rcc->CFGR & ~RCC_CFGR_SW_MASK) | (RCC_CFGR_SW_PLL << RCC_CFGR_SW_POS);
    if (!wait_set(&rcc->CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SW_PLL << RCC_CFGR_SWS_POS, WAIT_SWITCH)) {
        clock_fall_back(OT_STM32_CLOCK_SW_TIMEOUT);
        return;
    }
    g.clock_status = OT_STM32_CLOCK_PLL;
    g.sysclk_hz = SYS_HZ;
}

static void gpio_mode(stm_gpio_t *port, unsigned pin, uint32_t mode, uint32_t af, uint32_t pull)
{
    port->AFR[pin >> 3] = (port->AFR[pin >> 3] & ~(0xFu << ((pin & 7u) * 4u))) | (af << ((pin & 7u) * 4u));
    port->PUPDR = (port->PUPDR & ~(3u << (pin * 2u))) | (pull << (pin * 2u));
    port->OSPEEDR = (port->OSPEEDR & ~(3u << (pin * 2u))) | (GPIO_SPEED_HIGH << (pin * 2u));
    port->MODER = (port->MODER & ~(3u << (pin * 2u))) | (mode << (pin * 2u));
}

void ot_stm32_bridges_off_raw(void)
{
    stm_tim_t *const t = STM_TIM1;
    /* Force every PWM output low at once (OCxM takes effect without waiting for an update),
     * then both direction inputs of every bridge low in one write: all switches open. */
    t->CCMR1 = (TIM_CCMR_OCM_FORCE_LOW << TIM_CCMR_OCM_POS)
               | (TIM_CCMR_OCM_FORCE_LOW << (TIM_CCMR_OCM_POS + TIM_CCMR_CH2_SHIFT));
    t->CCMR2 = TIM_CCMR_OCM_FORCE_LOW << TIM_CCMR_OCM_POS;
    t->CCR1 = 0u;
    t->CCR2 = 0u;
    t->CCR3 = 0u;
    STM_GPIOC->BSRR = DIR_PINS_ALL << 16;
}

void ot_board_bridges_off(void)
{
    ot_stm32_bridges_off_raw();
}

static void pwm_init(void)
{
    stm_tim_t *const t = STM_TIM1;
    /* Direction pins low before they become outputs, then the bridges' PWM inputs. */
    STM_GPIOC->BSRR = DIR_PINS_ALL << 16;
    for (unsigned i = 0; i < 6u; i++) {
        gpio_mode(STM_GPIOC, i, GPIO_MODE_OUTPUT, 0u, GPIO_PULL_DOWN);
    }
    t->CR1 = TIM_CR1_ARPE; /* edge-aligned, up-counting */
    t->PSC = 0u;
    t->ARR = OT_BOARD_PWM_PERIOD - 1u; /* compare = period: 100 % */
    ot_stm32_bridges_off_raw();
    t->CCER = TIM_CCER_CC1E | TIM_CCER_CC2E | TIM_CCER_CC3E; /* active high */
    t->EGR = TIM_EGR_UG;
    t->BDTR = TIM_BDTR_MOE;
    t->CR1 = TIM_CR1_ARPE | TIM_CR1_CEN;
    gpio_mode(STM_GPIOA, 8u, GPIO_MODE_AF, 1u, GPIO_PULL_DOWN);  /* TIM1_CH1: bridge 0 */
    gpio_mode(STM_GPIOA, 9u, GPIO_MODE_AF, 1u, GPIO_PULL_DOWN);  /* TIM1_CH2: bridge 1 */
    gpio_mode(STM_GPIOA, 10u, GPIO_MODE_AF, 1u, GPIO_PULL_DOWN); /* TIM1_CH3: bridge 2 */
}

uint32_t ot_board_pwm_period(void)
{
    return OT_BOARD_PWM_PERIOD;
}

static void encoder_timer(stm_tim_t *t, uint32_t top)
{
    const uint32_t in = (TIM_CCMR_CCS_TI << TIM_CCMR_CCS_POS) | (3u << TIM_CCMR_ICF_POS); /* filter N=8 */
    t->CR1 = 0u;
    t->SMCR = TIM_SMCR_SMS_ENC3 << TIM_SMCR_SMS_POS; /* count on both edges of both channels */
    t->CCMR1 = in | (in << TIM_CCMR_CH2_SHIFT);
    t->CCER = 0u; /* non-inverted inputs */
    t->PSC = 0u;
    t->ARR = top;
    t->CNT = 0u;
    t->EGR = TIM_EGR_UG;
    t->CR1 = TIM_CR1_CEN;
}

static void encoders_init(void)
{
    gpio_mode(STM_GPIOA, 15u, GPIO_MODE_AF, 1u, GPIO_PULL_UP); /* TIM2_CH1: wheel 0 A */
    gpio_mode(STM_GPIOB, 3u, GPIO_MODE_AF, 1u, GPIO_PULL_UP);  /* TIM2_CH2: wheel 0 B */
    gpio_mode(STM_GPIOC, 6u, GPIO_MODE_AF, 2u, GPIO_PULL_UP);  /* TIM3_CH1: wheel 1 A */
    gpio_mode(STM_GPIOC, 7u, GPIO_MODE_AF, 2u, GPIO_PULL_UP);  /* TIM3_CH2: wheel 1 B */
    gpio_mode(STM_GPIOA, 0u, GPIO_MODE_AF, 2u, GPIO_PULL_UP);  /* TIM5_CH1: wheel 2 A */
    gpio_mode(STM_GPIOA, 1u, GPIO_MODE_AF, 2u, GPIO_PULL_UP);  /* TIM5_CH2: wheel 2 B */
    encoder_timer(STM_TIM2, 0xFFFFFFFFu);
    encoder_timer(STM_TIM3, 0xFFFFu);
    encoder_timer(STM_TIM5, 0xFFFFFFFFu);
}

static void iwdg_start(void)
{
    stm_iwdg_t *const w = STM_IWDG;
    w->KR = IWDG_KEY_START; /* starts the LSI too; nothing can stop it again */
    w->KR = IWDG_KEY_ACCESS;
    w->PR = IWDG_PRESCALER_32;
    w->RLR = IWDG_RELOAD;
    (void)wait_set(&w->SR, IWDG_SR_BUSY, 0u, WAIT_IWDG);
    w->KR = IWDG_KEY_RELOAD;
    g.iwdg_on = 1u;
}

ot_err_t ot_board_init(void)
{
    stm_rcc_t *const rcc = STM_RCC;
    g.fn = 0;
    clock_init();
    g.cycles_per_us = g.sysclk_hz / 1000000u;
    rcc->AHB1ENR |=
        RCC_AHB1ENR_GPIOAEN | RCC_AHB1ENR_GPIOBEN | RCC_AHB1ENR_GPIOCEN | RCC_AHB1ENR_CCMDATARAMEN;
    rcc->APB1ENR |= RCC_APB1ENR_TIM2EN | RCC_APB1ENR_TIM3EN | RCC_APB1ENR_TIM4EN | RCC_APB1ENR_TIM5EN
                    | RCC_APB1ENR_USART2EN;
    rcc->APB2ENR |= RCC_APB2ENR_TIM1EN;
    (void)rcc->APB2ENR; /* the enables take effect before the first peripheral access */
    pwm_init();
    encoders_init();
    ot_stm32_profile_init();
    ot_stm32_io_init();
    /* The priorities, all preemption bits (PRIGROUP 3 with 4 implemented bits). */
    STM_SCB->AIRCR = SCB_AIRCR_VECTKEY | (3u << SCB_AIRCR_PRIGROUP_POS);
    STM_SCB->SHPR[SCB_SHPR_SYSTICK] = (uint8_t)(PRIO_SYSTICK << (8u - STM_NVIC_PRIO_BITS));
    /* SVCall lowest: nothing uses it, and an SVC from an interrupt then cannot be taken and
     * escalates to a HardFault, which is how the PIL image's fault trigger faults on purpose. */
    STM_SCB->SHPR[SCB_SHPR_SVCALL] = (uint8_t)(PRIO_SVCALL << (8u - STM_NVIC_PRIO_BITS));
    STM_NVIC->IPR[STM_IRQ_USART2] = (uint8_t)(PRIO_USART2 << (8u - STM_NVIC_PRIO_BITS));
    /* SysTick at 1 kHz from the processor clock: the board's time from here on. */
    g.ms = 0u;
    STM_SYSTICK->LOAD = (g.sysclk_hz / 1000u) - 1u;
    STM_SYSTICK->VAL = 0u;
    STM_SYSTICK->CTRL = SYSTICK_CTRL_CLKSOURCE | SYSTICK_CTRL_TICKINT | SYSTICK_CTRL_ENABLE;
    return OT_OK;
}

/* Kept in the image (stm32f405_sections.ld), whatever refers to it: the bench reads it from the
 * ELF it boots. */
__attribute__((used)) const char ot_board_facts[] = OT_BOARD_FACTS;

const char *ot_board_name(void)
{
    return OT_BOARD_NAME;
}

uint64_t ot_stm32_clock_us(void)
{
    uint32_t ms, val;
    /* A millisecond that turns over between the two reads shows as a changed count: read again. */
    do {
        ms = g.ms;
        val = STM_SYSTICK->VAL;
    } while (ms != g.ms);
    const uint32_t into = (STM_SYSTICK->LOAD - val) / g.cycles_per_us;
    return ((uint64_t)ms * 1000u) + (uint64_t)((into < 1000u) ? into : 999u);
}

ot_err_t ot_board_tick_start(uint32_t period_us, ot_board_tick_fn fn, void *ctx)
{
    if ((fn == 0) || (period_us != 1000u)) {
        return OT_ERR_ARG; /* SysTick is the 1 kHz tick */
    }
    g.ctx = ctx;
    g.fn = fn;
    iwdg_start();
    return OT_OK;
}

void ot_board_tick_stop(void)
{
    /* The SysTick keeps the time; only the law stops. The watchdog goes on being kicked. */
    g.fn = 0;
}

void SysTick_Handler(void);
void SysTick_Handler(void)
{
    g.ms++;
    const ot_board_tick_fn fn = g.fn;
    if (fn != 0) {
        fn(g.ctx);
    }
    if (g.iwdg_on) {
        STM_IWDG->KR = IWDG_KEY_RELOAD; /* after the law: a step that hangs stops the kicks */
    }
}
