/* ot_stm32_startup.c: the STM32F405 vector table, the reset handler (paints the stack, copies
 * .data, zeroes .bss, then main) and the fault handlers, which switch the bridges off before
 * anything else, record what they saw and spin until the watchdog resets the chip.
 * Symbols from stm32f405.ld. No fixed-point formats. */
#include <stdint.h>

#include "ot_board_stm32f405.h"
#include "stm32f405_regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack;
int main(void);

void Reset_Handler(void);
void Default_Handler(void);
void NMI_Handler(void);
void HardFault_Handler(void);
void MemManage_Handler(void);
void BusFault_Handler(void);
void UsageFault_Handler(void);
void SysTick_Handler(void);
void USART2_IRQHandler(void);
void CAN1_TX_IRQHandler(void);
void CAN1_RX0_IRQHandler(void);
void ot_stm32_fault(const uint32_t *frame, uint32_t kind);

/* Kept over a reset: the section is not zeroed (stm32f405.ld). */
ot_stm32_fault_t ot_stm32_last_fault __attribute__((section(".noinit")));

typedef void (*vector_t)(void);

/* The table the core reads at reset from 0x08000000 (aliased at 0): the initial main stack
 * pointer, then the exception and interrupt handlers; unused ones go to Default_Handler. */
__attribute__((section(".isr_vector"), used)) const vector_t ot_stm32_vectors[16u + STM_IRQ_COUNT] = {
    [0] = (vector_t)(uintptr_t)&_estack,
    [1] = Reset_Handler,
    [2] = NMI_Handler,
    [3] = HardFault_Handler,
    [4] = MemManage_Handler,
    [5] = BusFault_Handler,
    [6] = UsageFault_Handler,
    [7 ... 10] = 0,
    [11] = Default_Handler, /* SVCall */
    [12] = Default_Handler, /* debug monitor */
    [13] = 0,
    [14] = Default_Handler, /* PendSV */
    [15] = SysTick_Handler,
    [16 ...(16 + STM_IRQ_CAN1_TX - 1)] = Default_Handler,
    [16 + STM_IRQ_CAN1_TX] = CAN1_TX_IRQHandler,
    [16 + STM_IRQ_CAN1_RX0] = CAN1_RX0_IRQHandler,
    [(16 + STM_IRQ_CAN1_RX0 + 1)...(16 + STM_IRQ_USART2 - 1)] = Default_Handler,
    [16 + STM_IRQ_USART2] = USART2_IRQHandler,
    [(16 + STM_IRQ_USART2 + 1)...(16 + STM_IRQ_COUNT - 1)] = Default_Handler,
};

/* The linker script's bounds are addresses, not objects: sizes are taken as numbers. */
static uint32_t words_between(const uint32_t *start, const uint32_t *end)
{
    return (uint32_t)(((uintptr_t)end - (uintptr_t)start) / sizeof(uint32_t));
}

static void copy_words(uint32_t *dst, const uint32_t *src, uint32_t n)
{
    for (uint32_t k = 0; k < n; k++) {
        dst[k] = src[k];
    }
}

static void zero_words(uint32_t *dst, uint32_t n)
{
    for (uint32_t k = 0; k < n; k++) {
        dst[k] = 0u;
    }
}

/* Every stack word below the reset handler's own frame gets this value, so a debugger or the PIL
 * bench finds the stack's high-water mark as the lowest word that no longer holds it. */
#define STACK_PAINT 0x5A5A5A5Au

__attribute__((noinline)) static void paint_stack(void)
{
    uint32_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    const uintptr_t top = (uintptr_t)sp - 64u; /* clear of this frame and the caller's */
    for (uintptr_t at = (uintptr_t)&_sstack; at < top; at += sizeof(uint32_t)) {
        *(volatile uint32_t *)at = STACK_PAINT;
    }
}

void Reset_Handler(void)
{
    /* The bridges' timer is still in its reset state here (outputs disabled). */
    paint_stack();
    copy_words((uint32_t *)(uintptr_t)&_sdata, &_sidata, words_between(&_sdata, &_edata));
    zero_words((uint32_t *)(uintptr_t)&_sbss, words_between(&_sbss, &_ebss));
    stm_scb_t *const scb = STM_SCB;
    scb->VTOR = 0x08000000u;
    /* MemManage, BusFault and UsageFault get their own handlers; a division by zero traps. */
    scb->SHCSR |= SCB_SHCSR_MEMFAULTENA | SCB_SHCSR_BUSFAULTENA | SCB_SHCSR_USGFAULTENA;
    scb->CCR |= SCB_CCR_DIV_0_TRP;
    (void)main();
    ot_stm32_bridges_off_raw();
    for (;;) {}
}

/* The fault's first action: the bridges off, from registers alone. Then the record, the link's
 * last words (the bridges off and the record, at once, for a bench that is listening), and a
 * spin that no longer kicks the watchdog, which resets the chip (the fault handlers preempt the
 * tick). */
void ot_stm32_fault(const uint32_t *frame, uint32_t kind)
{
    ot_stm32_bridges_off_raw();
    ot_stm32_last_fault.kind = kind;
    ot_stm32_last_fault.cfsr = STM_SCB->CFSR;
    ot_stm32_last_fault.hfsr = STM_SCB->HFSR;
    const uintptr_t at = (uintptr_t)frame;
    const int in_ram = (at >= 0x20000000u) && (at < 0x2001FFE0u);
    ot_stm32_last_fault.pc = in_ram ? frame[6] : 0u; /* the stacked PC */
    ot_stm32_last_fault.magic = OT_STM32_FAULT_MAGIC;
    ot_stm32_fault_report(&ot_stm32_last_fault);
    for (;;) {}
}

/* Each fault entry takes the faulting frame's address, then moves the main stack pointer back to
 * its top: a fault from a stack overflow still has a stack to run the C handler on. */
#define FAULT_ENTRY(name, kind)                                                                              \
    __attribute__((naked)) void name(void)                                                                   \
    {                                                                                                        \
        __asm volatile("mrs r0, msp\n"                                                                       \
                       "ldr r1, =_estack\n"                                                                  \
                       "msr msp, r1\n"                                                                       \
                       "movs r1, #" #kind "\n"                                                               \
                       "b ot_stm32_fault\n");                                                                \
    }
FAULT_ENTRY(HardFault_Handler, 3)
FAULT_ENTRY(MemManage_Handler, 4)
FAULT_ENTRY(BusFault_Handler, 5)
FAULT_ENTRY(UsageFault_Handler, 6)

void NMI_Handler(void)
{
    ot_stm32_bridges_off_raw();
    for (;;) {}
}

void Default_Handler(void)
{
    ot_stm32_bridges_off_raw();
    for (;;) {}
}
