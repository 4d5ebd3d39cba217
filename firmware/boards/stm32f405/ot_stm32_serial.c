/* ot_stm32_serial.c: USART2 (PA2 TX, PA3 RX, AF7) as a byte stream for a link: 8N1 at
 * OT_STM32_SERIAL_BAUD, a receive and a transmit ring in SRAM, both moved by the USART2
 * interrupt (priority above the control tick). No fixed-point formats. */
#include "ot_board_stm32f405.h"
#include "ot_stm32_io.h"
#include "stm32f405_regs.h"

/* Powers of two; one slot stays empty to tell full from empty. The transmit ring holds more
 * than ten milliseconds of the link's frames at the line rate (46 bytes a millisecond). */
#define RX_SIZE 512u
#define TX_SIZE 1024u

/* In SRAM with the rest of the state (stm32f405.ld), where a later DMA driver can reach them. */
static struct {
    volatile uint8_t rx[RX_SIZE];
    volatile uint8_t tx[TX_SIZE];
    volatile uint32_t rx_head, rx_tail; /* head written by the interrupt, tail by the reader */
    volatile uint32_t tx_head, tx_tail; /* head by the writer, tail by the interrupt */
    volatile uint32_t dropped;
} s;

static uint32_t apb1_hz(void)
{
    return ((ot_stm32_clock_status() & OT_STM32_CLOCK_PLL) != 0u) ? (ot_stm32_sysclk_hz() / 4u)
                                                                  : ot_stm32_sysclk_hz();
}

static void pin_af7(unsigned pin)
{
    stm_gpio_t *const a = STM_GPIOA;
    a->AFR[0] = (a->AFR[0] & ~(0xFu << (pin * 4u))) | (7u << (pin * 4u));
    a->PUPDR = (a->PUPDR & ~(3u << (pin * 2u))) | (GPIO_PULL_UP << (pin * 2u));
    a->MODER = (a->MODER & ~(3u << (pin * 2u))) | (GPIO_MODE_AF << (pin * 2u));
}

void ot_stm32_serial_init(void)
{
    stm_usart_t *const u = STM_USART2;
    s.rx_head = s.rx_tail = s.tx_head = s.tx_tail = 0u;
    s.dropped = 0u;
    pin_af7(2u);
    pin_af7(3u);
    u->CR1 = 0u;
    /* Oversampling by 16: BRR = f_APB1 / baud, rounded (mantissa and fraction in one number). */
    u->BRR = (apb1_hz() + (OT_STM32_SERIAL_BAUD / 2u)) / OT_STM32_SERIAL_BAUD;
    u->CR2 = 0u;
    u->CR3 = 0u;
    u->CR1 = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    STM_NVIC->ISER[STM_IRQ_USART2 / 32u] = 1u << (STM_IRQ_USART2 % 32u);
}

int ot_stm32_serial_getc(void)
{
    const uint32_t tail = s.rx_tail;
    if (tail == s.rx_head) {
        return -1;
    }
    const int c = s.rx[tail];
    s.rx_tail = (tail + 1u) & (RX_SIZE - 1u);
    return c;
}

/* Sends what the data register takes at once, with the USART2 interrupt held off so the ring has
 * one reader at a time. On the chip that is a byte or two (TXE clears until the shift register
 * frees it); on a model that sends at once and raises no TXE interrupt (QEMU's), it is the whole
 * ring, so the bytes go out there too. At most TX_SIZE bytes: bounded. */
static void kick_tx(void)
{
    stm_usart_t *const u = STM_USART2;
    STM_NVIC->ICER[STM_IRQ_USART2 / 32u] = 1u << (STM_IRQ_USART2 % 32u);
    __asm volatile("dsb\n isb" ::: "memory"); /* the mask is in effect before the ring is read */
    for (uint32_t k = 0; (k < TX_SIZE) && (s.tx_tail != s.tx_head) && ((u->SR & USART_SR_TXE) != 0u); k++) {
        u->DR = s.tx[s.tx_tail];
        s.tx_tail = (s.tx_tail + 1u) & (TX_SIZE - 1u);
    }
    STM_NVIC->ISER[STM_IRQ_USART2 / 32u] = 1u << (STM_IRQ_USART2 % 32u);
}

size_t ot_stm32_serial_write(const char *p, size_t n)
{
    const uint32_t head = s.tx_head;
    const uint32_t used = (head - s.tx_tail) & (TX_SIZE - 1u);
    if ((n == 0u) || (n > (TX_SIZE - 1u - used))) {
        return 0u;
    }
    for (size_t k = 0; k < n; k++) {
        s.tx[(head + k) & (TX_SIZE - 1u)] = (uint8_t)p[k];
    }
    s.tx_head = (head + (uint32_t)n) & (TX_SIZE - 1u);
    kick_tx();
    STM_USART2->CR1 |= USART_CR1_TXEIE; /* the interrupt sends the rest */
    return n;
}

/* The fault path's writer: interrupts may be off and RAM suspect, so it sends byte by byte on
 * TXE, every wait bounded (a byte takes 22 us at 460800 baud: far inside WAIT_TXE loops). The
 * ring's unsent bytes go first, so a line begun before the fault is finished, not cut. */
#define WAIT_TXE 100000u

static void put_polled(stm_usart_t *u, uint8_t byte)
{
    for (uint32_t k = 0; (k < WAIT_TXE) && ((u->SR & USART_SR_TXE) == 0u); k++) {}
    u->DR = byte;
}

void ot_stm32_serial_write_polled(const char *p, size_t n)
{
    stm_usart_t *const u = STM_USART2;
    STM_NVIC->ICER[STM_IRQ_USART2 / 32u] = 1u << (STM_IRQ_USART2 % 32u);
    u->CR1 &= ~USART_CR1_TXEIE;
    for (uint32_t k = 0; (k < TX_SIZE) && (s.tx_tail != s.tx_head); k++) {
        put_polled(u, s.tx[s.tx_tail & (TX_SIZE - 1u)]);
        s.tx_tail = (s.tx_tail + 1u) & (TX_SIZE - 1u);
    }
    for (size_t k = 0; k < n; k++) {
        put_polled(u, (uint8_t)p[k]);
    }
}

uint32_t ot_stm32_serial_dropped(void)
{
    return s.dropped;
}

void USART2_IRQHandler(void);
void USART2_IRQHandler(void)
{
    stm_usart_t *const u = STM_USART2;
    const uint32_t sr = u->SR;
    if ((sr & (USART_SR_RXNE | USART_SR_ORE)) != 0u) {
        const uint8_t byte = (uint8_t)u->DR; /* reading SR then DR clears RXNE and ORE */
        const uint32_t next = (s.rx_head + 1u) & (RX_SIZE - 1u);
        if ((sr & USART_SR_ORE) != 0u) {
            s.dropped++;
        }
        if (next == s.rx_tail) {
            s.dropped++;
        } else {
            s.rx[s.rx_head] = byte;
            s.rx_head = next;
        }
        if (byte == '\r') {
            ot_stm32_io_frame_received(); /* a frame's line is complete */
        }
    }
    if (((sr & USART_SR_TXE) != 0u) && ((u->CR1 & USART_CR1_TXEIE) != 0u)) {
        if (s.tx_tail == s.tx_head) {
            u->CR1 &= ~USART_CR1_TXEIE;
        } else {
            u->DR = s.tx[s.tx_tail];
            s.tx_tail = (s.tx_tail + 1u) & (TX_SIZE - 1u);
        }
    }
}
