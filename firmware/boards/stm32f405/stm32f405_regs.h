/* stm32f405_regs.h: the STM32F405RG registers this board uses, written from the reference manual
 * RM0090 (memory map, RCC, FLASH, GPIO, TIM1, TIM2..5, USART, bxCAN, IWDG) and the Cortex-M4 generic
 * user guide (SysTick, SCB, NVIC). Only what the board touches; every offset is checked below.
 * Formats: 32-bit memory-mapped registers; bit positions as numbers, masks built from them. */
#ifndef STM32F405_REGS_H
#define STM32F405_REGS_H

#include <stddef.h>
#include <stdint.h>

#define REG32 volatile uint32_t

/* --- memory map (RM0090 section 2.3) ------------------------------------------------------ */
#define STM_TIM2_BASE    0x40000000u /* APB1 */
#define STM_TIM3_BASE    0x40000400u
#define STM_TIM4_BASE    0x40000800u
#define STM_TIM5_BASE    0x40000C00u
#define STM_IWDG_BASE    0x40003000u
#define STM_USART2_BASE  0x40004400u
#define STM_CAN1_BASE    0x40006400u
#define STM_TIM1_BASE    0x40010000u /* APB2 */
#define STM_GPIOA_BASE   0x40020000u /* AHB1 */
#define STM_GPIOB_BASE   0x40020400u
#define STM_GPIOC_BASE   0x40020800u
#define STM_RCC_BASE     0x40023800u
#define STM_FLASH_BASE   0x40023C00u
#define STM_SYSTICK_BASE 0xE000E010u /* Cortex-M4 private peripheral bus */
#define STM_NVIC_BASE    0xE000E100u
#define STM_SCB_BASE     0xE000ED00u

/* --- RCC (RM0090 section 7.3) ---------------------------------------------------------------- */
typedef struct {
    REG32 CR;         /* 0x00 */
    REG32 PLLCFGR;    /* 0x04 */
    REG32 CFGR;       /* 0x08 */
    REG32 CIR;        /* 0x0C */
    REG32 AHB1RSTR;   /* 0x10 */
    REG32 AHB2RSTR;   /* 0x14 */
    REG32 AHB3RSTR;   /* 0x18 */
    REG32 rsv0;       /* 0x1C */
    REG32 APB1RSTR;   /* 0x20 */
    REG32 APB2RSTR;   /* 0x24 */
    REG32 rsv1[2];    /* 0x28 */
    REG32 AHB1ENR;    /* 0x30 */
    REG32 AHB2ENR;    /* 0x34 */
    REG32 AHB3ENR;    /* 0x38 */
    REG32 rsv2;       /* 0x3C */
    REG32 APB1ENR;    /* 0x40 */
    REG32 APB2ENR;    /* 0x44 */
    REG32 rsv3[2];    /* 0x48 */
    REG32 AHB1LPENR;  /* 0x50 */
    REG32 AHB2LPENR;  /* 0x54 */
    REG32 AHB3LPENR;  /* 0x58 */
    REG32 rsv4;       /* 0x5C */
    REG32 APB1LPENR;  /* 0x60 */
    REG32 APB2LPENR;  /* 0x64 */
    REG32 rsv5[2];    /* 0x68 */
    REG32 BDCR;       /* 0x70 */
    REG32 CSR;        /* 0x74 */
    REG32 rsv6[2];    /* 0x78 */
    REG32 SSCGR;      /* 0x80 */
    REG32 PLLI2SCFGR; /* 0x84 */
} stm_rcc_t;

#define RCC_CR_HSION             (1u << 0)
#define RCC_CR_HSIRDY            (1u << 1)
#define RCC_CR_HSEON             (1u << 16)
#define RCC_CR_HSERDY            (1u << 17)
#define RCC_CR_HSEBYP            (1u << 18)
#define RCC_CR_PLLON             (1u << 24)
#define RCC_CR_PLLRDY            (1u << 25)
#define RCC_PLLCFGR_PLLM_POS     0u         /* 6 bits, 2..63 */
#define RCC_PLLCFGR_PLLN_POS     6u         /* 9 bits, 50..432 */
#define RCC_PLLCFGR_PLLP_POS     16u        /* 2 bits: 0 -> /2, 1 -> /4, 2 -> /6, 3 -> /8 */
#define RCC_PLLCFGR_PLLSRC       (1u << 22) /* 1: HSE */
#define RCC_PLLCFGR_PLLQ_POS     24u        /* 4 bits, 2..15 */
#define RCC_CFGR_SW_POS          0u         /* 2 bits: 0 HSI, 1 HSE, 2 PLL */
#define RCC_CFGR_SW_MASK         (3u << RCC_CFGR_SW_POS)
#define RCC_CFGR_SWS_POS         2u
#define RCC_CFGR_SWS_MASK        (3u << RCC_CFGR_SWS_POS)
#define RCC_CFGR_HPRE_POS        4u  /* 4 bits: 0xxx -> /1 */
#define RCC_CFGR_PPRE1_POS       10u /* 3 bits: 100 -> /2, 101 -> /4 */
#define RCC_CFGR_PPRE2_POS       13u
#define RCC_CFGR_PPRE_DIV2       4u
#define RCC_CFGR_PPRE_DIV4       5u
#define RCC_CFGR_SW_HSI          0u
#define RCC_CFGR_SW_PLL          2u
#define RCC_AHB1ENR_GPIOAEN      (1u << 0)
#define RCC_AHB1ENR_GPIOBEN      (1u << 1)
#define RCC_AHB1ENR_GPIOCEN      (1u << 2)
#define RCC_AHB1ENR_CCMDATARAMEN (1u << 20)
#define RCC_APB1ENR_TIM2EN       (1u << 0)
#define RCC_APB1ENR_TIM3EN       (1u << 1)
#define RCC_APB1ENR_TIM4EN       (1u << 2)
#define RCC_APB1ENR_TIM5EN       (1u << 3)
#define RCC_APB1ENR_USART2EN     (1u << 17)
#define RCC_APB1ENR_CAN1EN       (1u << 25)
#define RCC_APB2ENR_TIM1EN       (1u << 0)
#define RCC_CSR_LSION            (1u << 0)

/* --- FLASH interface (RM0090 section 3.9) ---------------------------------------------------- */
typedef struct {
    REG32 ACR;     /* 0x00 */
    REG32 KEYR;    /* 0x04 */
    REG32 OPTKEYR; /* 0x08 */
    REG32 SR;      /* 0x0C */
    REG32 CR;      /* 0x10 */
    REG32 OPTCR;   /* 0x14 */
} stm_flash_t;

#define FLASH_ACR_LATENCY_POS  0u /* 3 bits: wait states */
#define FLASH_ACR_LATENCY_MASK (7u << FLASH_ACR_LATENCY_POS)
#define FLASH_ACR_PRFTEN       (1u << 8)
#define FLASH_ACR_ICEN         (1u << 9)
#define FLASH_ACR_DCEN         (1u << 10)

/* --- GPIO (RM0090 section 8.4) --------------------------------------------------------------- */
typedef struct {
    REG32 MODER;   /* 0x00: 2 bits a pin: 0 input, 1 output, 2 alternate, 3 analog */
    REG32 OTYPER;  /* 0x04 */
    REG32 OSPEEDR; /* 0x08 */
    REG32 PUPDR;   /* 0x0C: 2 bits a pin: 0 none, 1 pull-up, 2 pull-down */
    REG32 IDR;     /* 0x10 */
    REG32 ODR;     /* 0x14 */
    REG32 BSRR;    /* 0x18: bits 0..15 set, 16..31 reset */
    REG32 LCKR;    /* 0x1C */
    REG32 AFR[2];  /* 0x20 AFRL (pins 0..7), 0x24 AFRH (pins 8..15): 4 bits a pin */
} stm_gpio_t;

#define GPIO_MODE_INPUT  0u
#define GPIO_MODE_OUTPUT 1u
#define GPIO_MODE_AF     2u
#define GPIO_PULL_UP     1u
#define GPIO_PULL_DOWN   2u
#define GPIO_SPEED_HIGH  2u

/* --- advanced and general-purpose timers (RM0090 sections 17.4, 18.4) ------------------------ */
typedef struct {
    REG32 CR1;   /* 0x00 */
    REG32 CR2;   /* 0x04 */
    REG32 SMCR;  /* 0x08 */
    REG32 DIER;  /* 0x0C */
    REG32 SR;    /* 0x10 */
    REG32 EGR;   /* 0x14 */
    REG32 CCMR1; /* 0x18 */
    REG32 CCMR2; /* 0x1C */
    REG32 CCER;  /* 0x20 */
    REG32 CNT;   /* 0x24: 32 bits on TIM2 and TIM5, 16 on the others */
    REG32 PSC;   /* 0x28 */
    REG32 ARR;   /* 0x2C */
    REG32 RCR;   /* 0x30: TIM1 and TIM8 only */
    REG32 CCR1;  /* 0x34 */
    REG32 CCR2;  /* 0x38 */
    REG32 CCR3;  /* 0x3C */
    REG32 CCR4;  /* 0x40 */
    REG32 BDTR;  /* 0x44: TIM1 and TIM8 only */
    REG32 DCR;   /* 0x48 */
    REG32 DMAR;  /* 0x4C */
} stm_tim_t;

#define TIM_CR1_CEN            (1u << 0)
#define TIM_CR1_ARPE           (1u << 7)
#define TIM_SMCR_SMS_POS       0u /* 3 bits: 011 encoder mode 3 (both edges of TI1 and TI2) */
#define TIM_SMCR_SMS_ENC3      3u
#define TIM_EGR_UG             (1u << 0)
/* CCMR1/CCMR2: channel 1 (3) in bits 0..7, channel 2 (4) in bits 8..15 */
#define TIM_CCMR_CCS_POS       0u /* 2 bits: 00 output, 01 input on its own TI */
#define TIM_CCMR_CCS_TI        1u
#define TIM_CCMR_OCPE          (1u << 3)
#define TIM_CCMR_OCM_POS       4u /* 3 bits: 100 force inactive, 110 PWM mode 1 */
#define TIM_CCMR_OCM_FORCE_LOW 4u
#define TIM_CCMR_OCM_PWM1      6u
#define TIM_CCMR_OCM_MASK      (7u << TIM_CCMR_OCM_POS)
#define TIM_CCMR_ICF_POS       4u /* 4 bits: input filter */
#define TIM_CCMR_CH2_SHIFT     8u
#define TIM_CCER_CC1E          (1u << 0)
#define TIM_CCER_CC2E          (1u << 4)
#define TIM_CCER_CC3E          (1u << 8)
#define TIM_BDTR_MOE           (1u << 15)

/* --- USART (RM0090 section 30.6) ------------------------------------------------------------- */
typedef struct {
    REG32 SR;   /* 0x00 */
    REG32 DR;   /* 0x04 */
    REG32 BRR;  /* 0x08 */
    REG32 CR1;  /* 0x0C */
    REG32 CR2;  /* 0x10 */
    REG32 CR3;  /* 0x14 */
    REG32 GTPR; /* 0x18 */
} stm_usart_t;

#define USART_SR_ORE     (1u << 3)
#define USART_SR_RXNE    (1u << 5)
#define USART_SR_TXE     (1u << 7)
#define USART_CR1_RE     (1u << 2)
#define USART_CR1_TE     (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_TXEIE  (1u << 7)
#define USART_CR1_UE     (1u << 13)

/* --- bxCAN (RM0090 section 32.9); the filter registers exist in CAN1 only ------------------------ */
typedef struct {
    REG32 TIR;  /* 0x00: STID bits 31..21, IDE bit 2, RTR bit 1, TXRQ bit 0 */
    REG32 TDTR; /* 0x04: DLC bits 3..0 */
    REG32 TDLR; /* 0x08: data bytes 0..3, byte 0 in bits 7..0 */
    REG32 TDHR; /* 0x0C: data bytes 4..7 */
} stm_can_tx_mailbox_t;

typedef struct {
    REG32 RIR;  /* 0x00: STID bits 31..21, IDE bit 2, RTR bit 1 */
    REG32 RDTR; /* 0x04: DLC bits 3..0 (as received: 0..15), filter match index bits 15..8 */
    REG32 RDLR; /* 0x08 */
    REG32 RDHR; /* 0x0C */
} stm_can_rx_mailbox_t;

typedef struct {
    REG32 FR1; /* 0x00: 16-bit scale: two identifiers, the first in bits 15..0 */
    REG32 FR2; /* 0x04: two more */
} stm_can_filter_t;

typedef struct {
    REG32 MCR;                  /* 0x000 */
    REG32 MSR;                  /* 0x004 */
    REG32 TSR;                  /* 0x008 */
    REG32 RF0R;                 /* 0x00C */
    REG32 RF1R;                 /* 0x010 */
    REG32 IER;                  /* 0x014 */
    REG32 ESR;                  /* 0x018 */
    REG32 BTR;                  /* 0x01C */
    REG32 rsv0[88];             /* 0x020 */
    stm_can_tx_mailbox_t TX[3]; /* 0x180, 0x190, 0x1A0 */
    stm_can_rx_mailbox_t RX[2]; /* 0x1B0 FIFO 0, 0x1C0 FIFO 1 */
    REG32 rsv1[12];             /* 0x1D0 */
    REG32 FMR;                  /* 0x200 */
    REG32 FM1R;                 /* 0x204: a bit a bank: 1 identifier list */
    REG32 rsv2;                 /* 0x208 */
    REG32 FS1R;                 /* 0x20C: a bit a bank: 0 two 16-bit filters */
    REG32 rsv3;                 /* 0x210 */
    REG32 FFA1R;                /* 0x214: a bit a bank: 0 FIFO 0 */
    REG32 rsv4;                 /* 0x218 */
    REG32 FA1R;                 /* 0x21C: a bit a bank: 1 active */
    REG32 rsv5[8];              /* 0x220 */
    stm_can_filter_t FB[28];    /* 0x240: banks 0..27, 8 bytes each */
} stm_can_t;

#define CAN_MCR_INRQ      (1u << 0)
#define CAN_MCR_SLEEP     (1u << 1)
#define CAN_MCR_TXFP      (1u << 2) /* 1: mailboxes sent in request order, not by identifier */
#define CAN_MCR_RFLM      (1u << 3)
#define CAN_MCR_NART      (1u << 4)
#define CAN_MCR_AWUM      (1u << 5)
#define CAN_MCR_ABOM      (1u << 6) /* leave bus-off by hardware after 128 x 11 recessive bits */
#define CAN_MCR_TTCM      (1u << 7)
#define CAN_MCR_RESET     (1u << 15)
#define CAN_MCR_DBF       (1u << 16)
#define CAN_MSR_INAK      (1u << 0)
#define CAN_MSR_SLAK      (1u << 1)
#define CAN_TSR_RQCP0     (1u << 0)
#define CAN_TSR_RQCP1     (1u << 8)
#define CAN_TSR_RQCP2     (1u << 16)
#define CAN_TSR_CODE_POS  24u /* 2 bits: the next free mailbox */
#define CAN_TSR_TME0      (1u << 26)
#define CAN_TSR_TME_ALL   (7u << 26)
#define CAN_RF0R_FMP_MASK 3u /* messages pending in FIFO 0 */
#define CAN_RF0R_FULL     (1u << 3)
#define CAN_RF0R_FOVR     (1u << 4)
#define CAN_RF0R_RFOM     (1u << 5)
#define CAN_IER_TMEIE     (1u << 0)
#define CAN_IER_FMPIE0    (1u << 1)
#define CAN_IER_FOVIE0    (1u << 3)
#define CAN_ESR_BOFF      (1u << 2)
#define CAN_ESR_TEC_POS   16u
#define CAN_ESR_REC_POS   24u
#define CAN_BTR_BRP_POS   0u          /* 10 bits: prescaler - 1 */
#define CAN_BTR_TS1_POS   16u         /* 4 bits: BS1 - 1 */
#define CAN_BTR_TS2_POS   20u         /* 3 bits: BS2 - 1 */
#define CAN_BTR_SJW_POS   24u         /* 2 bits: SJW - 1 */
#define CAN_BTR_TIMING    0x037F03FFu /* the bits above */
#define CAN_ID_STID_POS   21u         /* TIR, RIR */
#define CAN_ID_IDE        (1u << 2)
#define CAN_ID_RTR        (1u << 1)
#define CAN_TIR_TXRQ      (1u << 0)
#define CAN_FMR_FINIT     (1u << 0)
#define CAN_FILTER16_STID 5u  /* a 16-bit filter: STID in bits 15..5, RTR 4, IDE 3 */
#define CAN_FILTER_BANKS  14u /* CAN1's share at reset (CAN2SB = 14) */

/* --- independent watchdog (RM0090 section 21.4) ---------------------------------------------- */
typedef struct {
    REG32 KR;  /* 0x00 */
    REG32 PR;  /* 0x04: 3 bits, prescaler 4 << PR */
    REG32 RLR; /* 0x08: 12 bits */
    REG32 SR;  /* 0x0C: PVU bit 0, RVU bit 1 */
} stm_iwdg_t;

#define IWDG_KEY_START  0xCCCCu
#define IWDG_KEY_RELOAD 0xAAAAu
#define IWDG_KEY_ACCESS 0x5555u
#define IWDG_SR_BUSY    3u

/* --- Cortex-M4 SysTick, NVIC and system control block ---------------------------------------- */
typedef struct {
    REG32 CTRL;  /* 0x00 */
    REG32 LOAD;  /* 0x04: 24 bits */
    REG32 VAL;   /* 0x08 */
    REG32 CALIB; /* 0x0C */
} stm_systick_t;

#define SYSTICK_CTRL_ENABLE    (1u << 0)
#define SYSTICK_CTRL_TICKINT   (1u << 1)
#define SYSTICK_CTRL_CLKSOURCE (1u << 2) /* 1: the processor clock */
#define SYSTICK_CTRL_COUNTFLAG (1u << 16)

typedef struct {
    REG32 ISER[8];             /* 0x000 */
    REG32 rsv0[24];            /* 0x020 */
    REG32 ICER[8];             /* 0x080 */
    REG32 rsv1[24];            /* 0x0A0 */
    REG32 ISPR[8];             /* 0x100 */
    REG32 rsv2[24];            /* 0x120 */
    REG32 ICPR[8];             /* 0x180 */
    REG32 rsv3[24];            /* 0x1A0 */
    REG32 IABR[8];             /* 0x200 */
    REG32 rsv4[56];            /* 0x220 */
    volatile uint8_t IPR[240]; /* 0x300: one byte an interrupt, priority in the top 4 bits */
} stm_nvic_t;

typedef struct {
    REG32 CPUID;               /* 0x00 */
    REG32 ICSR;                /* 0x04 */
    REG32 VTOR;                /* 0x08 */
    REG32 AIRCR;               /* 0x0C */
    REG32 SCR;                 /* 0x10 */
    REG32 CCR;                 /* 0x14 */
    volatile uint8_t SHPR[12]; /* 0x18: priorities of exceptions 4..15 */
    REG32 SHCSR;               /* 0x24 */
    REG32 CFSR;                /* 0x28 */
    REG32 HFSR;                /* 0x2C */
    REG32 DFSR;                /* 0x30 */
    REG32 MMFAR;               /* 0x34 */
    REG32 BFAR;                /* 0x38 */
} stm_scb_t;

#define SCB_AIRCR_VECTKEY      (0x05FAu << 16)
#define SCB_AIRCR_PRIGROUP_POS 8u
#define SCB_AIRCR_SYSRESETREQ  (1u << 2)
#define SCB_CCR_DIV_0_TRP      (1u << 4)
#define SCB_CCR_UNALIGN_TRP    (1u << 3)
#define SCB_SHCSR_MEMFAULTENA  (1u << 16)
#define SCB_SHCSR_BUSFAULTENA  (1u << 17)
#define SCB_SHCSR_USGFAULTENA  (1u << 18)
#define SCB_SHPR_SYSTICK       11u        /* SHPR index of exception 15 */
#define SCB_SHPR_SVCALL        7u         /* SHPR index of exception 11 */
#define SCB_ICSR_PENDSTSET     (1u << 26) /* pends the SysTick exception */
#define STM_NVIC_PRIO_BITS     4u         /* the STM32F4 implements 16 levels */

/* Interrupt numbers of the STM32F405 vector table (RM0090 table 61). */
#define STM_IRQ_CAN1_TX  19u
#define STM_IRQ_CAN1_RX0 20u
#define STM_IRQ_USART2   38u
#define STM_IRQ_COUNT    82u

#define STM_RCC     ((stm_rcc_t *)STM_RCC_BASE)
#define STM_FLASH   ((stm_flash_t *)STM_FLASH_BASE)
#define STM_GPIOA   ((stm_gpio_t *)STM_GPIOA_BASE)
#define STM_GPIOB   ((stm_gpio_t *)STM_GPIOB_BASE)
#define STM_GPIOC   ((stm_gpio_t *)STM_GPIOC_BASE)
#define STM_TIM1    ((stm_tim_t *)STM_TIM1_BASE)
#define STM_TIM2    ((stm_tim_t *)STM_TIM2_BASE)
#define STM_TIM3    ((stm_tim_t *)STM_TIM3_BASE)
#define STM_TIM4    ((stm_tim_t *)STM_TIM4_BASE)
#define STM_TIM5    ((stm_tim_t *)STM_TIM5_BASE)
#define STM_USART2  ((stm_usart_t *)STM_USART2_BASE)
#define STM_CAN1    ((stm_can_t *)STM_CAN1_BASE)
#define STM_IWDG    ((stm_iwdg_t *)STM_IWDG_BASE)
#define STM_SYSTICK ((stm_systick_t *)STM_SYSTICK_BASE)
#define STM_NVIC    ((stm_nvic_t *)STM_NVIC_BASE)
#define STM_SCB     ((stm_scb_t *)STM_SCB_BASE)

/* Every register offset, against the reference manual's register maps. */
#define STM_AT(type, field, off) _Static_assert(offsetof(type, field) == (off), #type "." #field)
STM_AT(stm_rcc_t, CR, 0x00u);
STM_AT(stm_rcc_t, PLLCFGR, 0x04u);
STM_AT(stm_rcc_t, CFGR, 0x08u);
STM_AT(stm_rcc_t, CIR, 0x0Cu);
STM_AT(stm_rcc_t, AHB1RSTR, 0x10u);
STM_AT(stm_rcc_t, AHB2RSTR, 0x14u);
STM_AT(stm_rcc_t, AHB3RSTR, 0x18u);
STM_AT(stm_rcc_t, APB1RSTR, 0x20u);
STM_AT(stm_rcc_t, APB2RSTR, 0x24u);
STM_AT(stm_rcc_t, AHB1ENR, 0x30u);
STM_AT(stm_rcc_t, AHB2ENR, 0x34u);
STM_AT(stm_rcc_t, AHB3ENR, 0x38u);
STM_AT(stm_rcc_t, APB1ENR, 0x40u);
STM_AT(stm_rcc_t, APB2ENR, 0x44u);
STM_AT(stm_rcc_t, AHB1LPENR, 0x50u);
STM_AT(stm_rcc_t, AHB2LPENR, 0x54u);
STM_AT(stm_rcc_t, AHB3LPENR, 0x58u);
STM_AT(stm_rcc_t, APB1LPENR, 0x60u);
STM_AT(stm_rcc_t, APB2LPENR, 0x64u);
STM_AT(stm_rcc_t, BDCR, 0x70u);
STM_AT(stm_rcc_t, CSR, 0x74u);
STM_AT(stm_rcc_t, SSCGR, 0x80u);
STM_AT(stm_rcc_t, PLLI2SCFGR, 0x84u);
STM_AT(stm_flash_t, ACR, 0x00u);
STM_AT(stm_flash_t, KEYR, 0x04u);
STM_AT(stm_flash_t, OPTKEYR, 0x08u);
STM_AT(stm_flash_t, SR, 0x0Cu);
STM_AT(stm_flash_t, CR, 0x10u);
STM_AT(stm_flash_t, OPTCR, 0x14u);
STM_AT(stm_gpio_t, MODER, 0x00u);
STM_AT(stm_gpio_t, OTYPER, 0x04u);
STM_AT(stm_gpio_t, OSPEEDR, 0x08u);
STM_AT(stm_gpio_t, PUPDR, 0x0Cu);
STM_AT(stm_gpio_t, IDR, 0x10u);
STM_AT(stm_gpio_t, ODR, 0x14u);
STM_AT(stm_gpio_t, BSRR, 0x18u);
STM_AT(stm_gpio_t, LCKR, 0x1Cu);
STM_AT(stm_gpio_t, AFR, 0x20u);
STM_AT(stm_tim_t, CR1, 0x00u);
STM_AT(stm_tim_t, CR2, 0x04u);
STM_AT(stm_tim_t, SMCR, 0x08u);
STM_AT(stm_tim_t, DIER, 0x0Cu);
STM_AT(stm_tim_t, SR, 0x10u);
STM_AT(stm_tim_t, EGR, 0x14u);
STM_AT(stm_tim_t, CCMR1, 0x18u);
STM_AT(stm_tim_t, CCMR2, 0x1Cu);
STM_AT(stm_tim_t, CCER, 0x20u);
STM_AT(stm_tim_t, CNT, 0x24u);
STM_AT(stm_tim_t, PSC, 0x28u);
STM_AT(stm_tim_t, ARR, 0x2Cu);
STM_AT(stm_tim_t, RCR, 0x30u);
STM_AT(stm_tim_t, CCR1, 0x34u);
STM_AT(stm_tim_t, CCR2, 0x38u);
STM_AT(stm_tim_t, CCR3, 0x3Cu);
STM_AT(stm_tim_t, CCR4, 0x40u);
STM_AT(stm_tim_t, BDTR, 0x44u);
STM_AT(stm_tim_t, DCR, 0x48u);
STM_AT(stm_tim_t, DMAR, 0x4Cu);
STM_AT(stm_usart_t, SR, 0x00u);
STM_AT(stm_usart_t, DR, 0x04u);
STM_AT(stm_usart_t, BRR, 0x08u);
STM_AT(stm_usart_t, CR1, 0x0Cu);
STM_AT(stm_usart_t, CR2, 0x10u);
STM_AT(stm_usart_t, CR3, 0x14u);
STM_AT(stm_usart_t, GTPR, 0x18u);
STM_AT(stm_can_tx_mailbox_t, TIR, 0x00u);
STM_AT(stm_can_tx_mailbox_t, TDTR, 0x04u);
STM_AT(stm_can_tx_mailbox_t, TDLR, 0x08u);
STM_AT(stm_can_tx_mailbox_t, TDHR, 0x0Cu);
STM_AT(stm_can_rx_mailbox_t, RIR, 0x00u);
STM_AT(stm_can_rx_mailbox_t, RDTR, 0x04u);
STM_AT(stm_can_rx_mailbox_t, RDLR, 0x08u);
STM_AT(stm_can_rx_mailbox_t, RDHR, 0x0Cu);
STM_AT(stm_can_filter_t, FR1, 0x00u);
STM_AT(stm_can_filter_t, FR2, 0x04u);
STM_AT(stm_can_t, MCR, 0x000u);
STM_AT(stm_can_t, MSR, 0x004u);
STM_AT(stm_can_t, TSR, 0x008u);
STM_AT(stm_can_t, RF0R, 0x00Cu);
STM_AT(stm_can_t, RF1R, 0x010u);
STM_AT(stm_can_t, IER, 0x014u);
STM_AT(stm_can_t, ESR, 0x018u);
STM_AT(stm_can_t, BTR, 0x01Cu);
STM_AT(stm_can_t, TX, 0x180u);
STM_AT(stm_can_t, TX[1].TIR, 0x190u);
STM_AT(stm_can_t, TX[2].TDHR, 0x1ACu);
STM_AT(stm_can_t, RX, 0x1B0u);
STM_AT(stm_can_t, RX[1].RIR, 0x1C0u);
STM_AT(stm_can_t, RX[1].RDHR, 0x1CCu);
STM_AT(stm_can_t, FMR, 0x200u);
STM_AT(stm_can_t, FM1R, 0x204u);
STM_AT(stm_can_t, FS1R, 0x20Cu);
STM_AT(stm_can_t, FFA1R, 0x214u);
STM_AT(stm_can_t, FA1R, 0x21Cu);
STM_AT(stm_can_t, FB, 0x240u);
STM_AT(stm_can_t, FB[27].FR2, 0x31Cu);
_Static_assert(sizeof(stm_can_t) == 0x320u, "stm_can_t ends after filter bank 27");
STM_AT(stm_iwdg_t, KR, 0x00u);
STM_AT(stm_iwdg_t, PR, 0x04u);
STM_AT(stm_iwdg_t, RLR, 0x08u);
STM_AT(stm_iwdg_t, SR, 0x0Cu);
STM_AT(stm_systick_t, CTRL, 0x00u);
STM_AT(stm_systick_t, LOAD, 0x04u);
STM_AT(stm_systick_t, VAL, 0x08u);
STM_AT(stm_systick_t, CALIB, 0x0Cu);
STM_AT(stm_nvic_t, ISER, 0x000u);
STM_AT(stm_nvic_t, ICER, 0x080u);
STM_AT(stm_nvic_t, ISPR, 0x100u);
STM_AT(stm_nvic_t, ICPR, 0x180u);
STM_AT(stm_nvic_t, IABR, 0x200u);
STM_AT(stm_nvic_t, IPR, 0x300u);
STM_AT(stm_scb_t, CPUID, 0x00u);
STM_AT(stm_scb_t, ICSR, 0x04u);
STM_AT(stm_scb_t, VTOR, 0x08u);
STM_AT(stm_scb_t, AIRCR, 0x0Cu);
STM_AT(stm_scb_t, SCR, 0x10u);
STM_AT(stm_scb_t, CCR, 0x14u);
STM_AT(stm_scb_t, SHPR, 0x18u);
STM_AT(stm_scb_t, SHCSR, 0x24u);
STM_AT(stm_scb_t, CFSR, 0x28u);
STM_AT(stm_scb_t, HFSR, 0x2Cu);
STM_AT(stm_scb_t, DFSR, 0x30u);
STM_AT(stm_scb_t, MMFAR, 0x34u);
STM_AT(stm_scb_t, BFAR, 0x38u);
#undef STM_AT

#endif /* STM32F405_REGS_H */
