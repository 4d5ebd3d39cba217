/* ot_stm32_can.c: bxCAN1 on PB8 (CAN1_RX) and PB9 (CAN1_TX), AF9, at 1 Mbit/s: identifier-list
 * filters that pass only the frames the link names, frames in by the FIFO 0 interrupt into a ring,
 * frames out through the three mailboxes in the order written, with a short queue in front that
 * the transmit interrupt drains; bus-off left by the hardware. Every wait on the peripheral is
 * bounded; one that does not answer (QEMU's netduinoplus2 models no bxCAN) leaves the driver
 * absent. No fixed-point formats. */
#include "ot_board_stm32f405.h"
#include "ot_stm32_io.h"
#include "stm32f405_regs.h"

/* Polls of a status bit before the controller counts as absent: at least 2 ms at 168 MHz (a poll
 * is a few cycles on APB1). bxCAN enters initialisation once the frame on the bus has passed and
 * leaves it after 11 recessive bits: 150 us at 1 Mbit/s. */
#define WAIT_CAN 100000u

/* Bit timing (RM0090 32.7.7): a bit is 1 (sync) + BS1 + BS2 time quanta, a quantum being
 * prescaler / f_APB1; the bit is sampled at the end of BS1. SJW 1 quantum.
 *   APB1 42 MHz (the PLL):  14 quanta a bit, prescaler 42 MHz / (14 x 1 Mbit/s) = 3 (71.4 ns),
 *                           BS1 11, BS2 2: sample point 12/14 = 85.7 %.
 *   APB1 16 MHz (the HSI fallback of ot_stm32_clock_status): 14 quanta do not divide 16 MHz;
 *                           16 quanta, prescaler 16 MHz / (16 x 1 Mbit/s) = 1 (62.5 ns),
 *                           BS1 13, BS2 2: sample point 14/16 = 87.5 %.
 * The prescaler is derived from the clock the board ended up on; a clock with neither exact
 * division leaves the controller off. */
typedef struct {
    uint8_t tq; /* quanta a bit */
    uint8_t bs1, bs2;
} segments_t;
static const segments_t SEGMENTS[] = { { 14u, 11u, 2u }, { 16u, 13u, 2u } };

/* Interrupt priority: with USART2's, above the control tick (ot_board_stm32f405.c): a frame is
 * taken from the 3-deep FIFO within microseconds, whatever the law is doing. */
#define PRIO_CAN 1u

/* Powers of two; one slot stays empty to tell full from empty. Frames of this node arrive at
 * most every 63 us at 1 Mbit/s (a 2-byte frame), 16 a tick: the ring holds two ticks of them.
 * The transmit queue holds more than a tick's frames (bridges, five telemetry frames, a
 * heartbeat, a fault record). */
#define RX_SIZE 32u
#define TX_SIZE 16u

typedef struct {
    uint16_t id;
    uint8_t len;
    uint8_t data[8];
} slot_t;

/* In SRAM with the USART rings. */
static struct {
    volatile slot_t rx[RX_SIZE];
    volatile slot_t tx[TX_SIZE];
    volatile uint32_t rx_head, rx_tail; /* head written by the interrupt, tail by the reader */
    volatile uint32_t tx_head, tx_tail; /* head by the writer, tail by whoever fills mailboxes */
    volatile uint32_t rx_frames, rx_dropped, rx_refused;
    uint32_t tx_frames, tx_dropped, bus_off;
    uint8_t was_bus_off;
    uint8_t present;
} s;

static uint32_t apb1_hz(void)
{
    return ((ot_stm32_clock_status() & OT_STM32_CLOCK_PLL) != 0u) ? (ot_stm32_sysclk_hz() / 4u)
                                                                  : ot_stm32_sysclk_hz();
}

/* BTR for 1 Mbit/s from `hz`, or 0 when no segment table divides it exactly. */
static uint32_t bit_timing(uint32_t hz)
{
    for (unsigned k = 0; k < sizeof SEGMENTS / sizeof SEGMENTS[0]; k++) {
        const uint32_t per_bit = OT_STM32_CAN_BITRATE * SEGMENTS[k].tq;
        const uint32_t prescaler = hz / per_bit;
        if ((prescaler >= 1u) && (prescaler <= 1024u) && ((prescaler * per_bit) == hz)) {
            /* SJW 1 quantum: its field (SJW - 1) is 0 */
            return ((prescaler - 1u) << CAN_BTR_BRP_POS) | ((SEGMENTS[k].bs1 - 1u) << CAN_BTR_TS1_POS)
                   | ((SEGMENTS[k].bs2 - 1u) << CAN_BTR_TS2_POS);
        }
    }
    return 0u;
}

static int wait_msr(uint32_t mask, uint32_t value)
{
    for (uint32_t n = 0; n < WAIT_CAN; n++) {
        if ((STM_CAN1->MSR & mask) == value) {
            return 1;
        }
    }
    return 0;
}

static void pins(void)
{
    stm_gpio_t *const b = STM_GPIOB;
    for (unsigned pin = 8u; pin <= 9u; pin++) {
        const unsigned af = (pin - 8u) * 4u; /* AFRH: pins 8..15 */
        b->AFR[1] = (b->AFR[1] & ~(0xFu << af)) | (9u << af);
        b->OSPEEDR = (b->OSPEEDR & ~(3u << (pin * 2u))) | (GPIO_SPEED_HIGH << (pin * 2u));
        /* RX pulled up: recessive while no transceiver drives it */
        b->PUPDR = (b->PUPDR & ~(3u << (pin * 2u))) | (((pin == 8u) ? GPIO_PULL_UP : 0u) << (pin * 2u));
        b->MODER = (b->MODER & ~(3u << (pin * 2u))) | (GPIO_MODE_AF << (pin * 2u));
    }
}

/* Identifier-list mode, 16-bit scale, FIFO 0: four identifiers a bank, each matched exactly with
 * RTR = 0 and IDE = 0, so a remote or an extended frame never passes. The last bank's spare
 * slots repeat the last identifier. */
static void filters(const uint16_t *ids, unsigned n)
{
    stm_can_t *const c = STM_CAN1;
    const unsigned banks = (n + 3u) / 4u;
    const uint32_t mask = (1u << banks) - 1u;
    c->FMR |= CAN_FMR_FINIT;
    c->FA1R &= ~((1u << CAN_FILTER_BANKS) - 1u);
    for (unsigned b = 0; b < banks; b++) {
        uint32_t slot[4];
        for (unsigned k = 0; k < 4u; k++) {
            const unsigned i = (4u * b) + k;
            slot[k] = (uint32_t)ids[(i < n) ? i : (n - 1u)] << CAN_FILTER16_STID;
        }
        c->FB[b].FR1 = slot[0] | (slot[1] << 16);
        c->FB[b].FR2 = slot[2] | (slot[3] << 16);
    }
    c->FM1R |= mask;
    c->FS1R &= ~mask;
    c->FFA1R &= ~mask;
    c->FA1R |= mask;
    c->FMR &= ~CAN_FMR_FINIT;
}

static void absent(void)
{
    stm_can_t *const c = STM_CAN1;
    STM_NVIC->ICER[0] = (1u << STM_IRQ_CAN1_TX) | (1u << STM_IRQ_CAN1_RX0);
    c->IER = 0u;
    c->MCR = CAN_MCR_RESET; /* back to sleep, its TX pin recessive */
    s.present = 0u;
}

int ot_stm32_can_init(const uint16_t *ids, unsigned n)
{
    stm_can_t *const c = STM_CAN1;
    s.present = 0u;
    s.rx_head = s.rx_tail = s.tx_head = s.tx_tail = 0u;
    s.rx_frames = s.rx_dropped = s.rx_refused = 0u;
    s.tx_frames = s.tx_dropped = s.bus_off = 0u;
    s.was_bus_off = 0u;
    const uint32_t btr = bit_timing(apb1_hz());
    if ((ids == 0) || (n == 0u) || (n > OT_STM32_CAN_IDS_MAX) || (btr == 0u)) {
        return 0;
    }
    for (unsigned k = 0; k < n; k++) {
        if (ids[k] > 0x7FFu) {
            return 0;
        }
    }
    STM_RCC->AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
    STM_RCC->APB1ENR |= RCC_APB1ENR_CAN1EN;
    (void)STM_RCC->APB1ENR; /* the enable takes effect before the first access */
    pins();
    /* Out of sleep into initialisation: INAK set and SLAK clear. */
    c->MCR = CAN_MCR_INRQ | CAN_MCR_DBF;
    if (!wait_msr(CAN_MSR_INAK | CAN_MSR_SLAK, CAN_MSR_INAK)) {
        absent();
        return 0;
    }
    /* Automatic retransmission, bus-off left by the hardware, mailboxes in request order (so
     * a step's telemetry arrives in the order sent), a full FIFO keeps its oldest frames. */
    c->MCR = CAN_MCR_INRQ | CAN_MCR_DBF | CAN_MCR_ABOM | CAN_MCR_TXFP | CAN_MCR_RFLM;
    c->BTR = btr; /* normal mode: no loop-back, not silent */
    if ((c->BTR & CAN_BTR_TIMING) != btr) {
        absent(); /* it did not take the timing: not a bxCAN that answers */
        return 0;
    }
    filters(ids, n);
    c->IER = CAN_IER_FMPIE0 | CAN_IER_FOVIE0 | CAN_IER_TMEIE;
    STM_NVIC->IPR[STM_IRQ_CAN1_TX] = (uint8_t)(PRIO_CAN << (8u - STM_NVIC_PRIO_BITS));
    STM_NVIC->IPR[STM_IRQ_CAN1_RX0] = (uint8_t)(PRIO_CAN << (8u - STM_NVIC_PRIO_BITS));
    /* Leave initialisation: INAK clears after 11 recessive bits on RX. */
    c->MCR &= ~CAN_MCR_INRQ;
    if (!wait_msr(CAN_MSR_INAK, 0u)) {
        absent(); /* RX held dominant: no bus to join */
        return 0;
    }
    s.present = 1u;
    STM_NVIC->ISER[0] = (1u << STM_IRQ_CAN1_TX) | (1u << STM_IRQ_CAN1_RX0);
    return 1;
}

int ot_stm32_can_present(void)
{
    return s.present;
}

int ot_stm32_can_read(ot_stm32_can_frame_t *f)
{
    const uint32_t tail = s.rx_tail;
    if (!s.present || (tail == s.rx_head)) {
        return 0;
    }
    f->id = s.rx[tail].id;
    f->len = s.rx[tail].len;
    for (unsigned k = 0; k < 8u; k++) {
        f->data[k] = s.rx[tail].data[k];
    }
    s.rx_tail = (tail + 1u) & (RX_SIZE - 1u);
    return 1;
}

static uint32_t bytes_le(volatile const uint8_t *d)
{
    return (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
}

/* Queued frames into free mailboxes, oldest first; one mover at a time (the transmit interrupt,
 * or the writer with it held off). At most three frames: bounded. */
static void fill_mailboxes(void)
{
    stm_can_t *const c = STM_CAN1;
    for (unsigned k = 0; (k < 3u) && (s.tx_tail != s.tx_head); k++) {
        const uint32_t tsr = c->TSR;
        if ((tsr & CAN_TSR_TME_ALL) == 0u) {
            break;
        }
        stm_can_tx_mailbox_t *const box = &c->TX[(tsr >> CAN_TSR_CODE_POS) & 3u];
        volatile const slot_t *const f = &s.tx[s.tx_tail];
        box->TDTR = f->len;
        box->TDLR = bytes_le(&f->data[0]);
        box->TDHR = bytes_le(&f->data[4]);
        box->TIR = ((uint32_t)f->id << CAN_ID_STID_POS) | CAN_TIR_TXRQ; /* standard data frame */
        s.tx_tail = (s.tx_tail + 1u) & (TX_SIZE - 1u);
    }
}

int ot_stm32_can_write(const ot_stm32_can_frame_t *f)
{
    const uint32_t head = s.tx_head;
    const uint32_t used = (head - s.tx_tail) & (TX_SIZE - 1u);
    if (!s.present) {
        return 0;
    }
    if ((f->id > 0x7FFu) || (f->len > 8u) || (used == (TX_SIZE - 1u))) {
        s.tx_dropped++;
        return 0;
    }
    s.tx[head].id = f->id;
    s.tx[head].len = f->len;
    for (unsigned k = 0; k < 8u; k++) {
        s.tx[head].data[k] = (k < f->len) ? f->data[k] : 0u;
    }
    s.tx_head = (head + 1u) & (TX_SIZE - 1u);
    s.tx_frames++;
    STM_NVIC->ICER[0] = 1u << STM_IRQ_CAN1_TX;
    __asm volatile("dsb\n isb" ::: "memory"); /* the mask is in effect before the queue is read */
    fill_mailboxes();
    STM_NVIC->ISER[0] = 1u << STM_IRQ_CAN1_TX;
    return 1;
}

void ot_stm32_can_poll(ot_stm32_can_stats_t *out)
{
    uint32_t esr = 0u;
    if (s.present) {
        esr = STM_CAN1->ESR;
        const uint8_t off = ((esr & CAN_ESR_BOFF) != 0u) ? 1u : 0u;
        if (off && !s.was_bus_off) {
            s.bus_off++; /* a bus-off lasts at least 128 x 11 bits, 1.4 ms: a 1 kHz poll sees it */
        }
        s.was_bus_off = off;
    }
    out->rx_frames = s.rx_frames;
    out->rx_dropped = s.rx_dropped;
    out->rx_refused = s.rx_refused;
    out->tx_frames = s.tx_frames;
    out->tx_dropped = s.tx_dropped;
    out->bus_off = s.bus_off;
    out->tec = (uint8_t)(esr >> CAN_ESR_TEC_POS);
    out->rec = (uint8_t)(esr >> CAN_ESR_REC_POS);
}

void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    stm_can_t *const c = STM_CAN1;
    for (unsigned k = 0; (k < 3u) && ((c->RF0R & CAN_RF0R_FMP_MASK) != 0u); k++) {
        const uint32_t rir = c->RX[0].RIR;
        const uint32_t rdtr = c->RX[0].RDTR;
        const uint32_t lo = c->RX[0].RDLR;
        const uint32_t hi = c->RX[0].RDHR;
        c->RF0R = CAN_RF0R_RFOM; /* release the mailbox: the next frame moves up */
        const uint32_t next = (s.rx_head + 1u) & (RX_SIZE - 1u);
        if ((rir & (CAN_ID_IDE | CAN_ID_RTR)) != 0u) {
            s.rx_refused++;
        } else if (next == s.rx_tail) {
            s.rx_dropped++;
        } else {
            volatile slot_t *const f = &s.rx[s.rx_head];
            f->id = (uint16_t)(rir >> CAN_ID_STID_POS);
            f->len = (uint8_t)(rdtr & 0xFu);
            for (unsigned b = 0; b < 4u; b++) {
                f->data[b] = (uint8_t)(lo >> (8u * b));
                f->data[4u + b] = (uint8_t)(hi >> (8u * b));
            }
            s.rx_head = next;
            s.rx_frames++;
            ot_stm32_io_frame_received(); /* a frame is in */
        }
    }
    if ((c->RF0R & CAN_RF0R_FOVR) != 0u) {
        c->RF0R = CAN_RF0R_FOVR; /* written 1: cleared */
        s.rx_dropped++;
    }
}

void CAN1_TX_IRQHandler(void);
void CAN1_TX_IRQHandler(void)
{
    /* A mailbox finished (sent, or aborted): clear the request-completed flags that raised this,
     * then refill from the queue. */
    STM_CAN1->TSR = CAN_TSR_RQCP0 | CAN_TSR_RQCP1 | CAN_TSR_RQCP2;
    fill_mailboxes();
}
