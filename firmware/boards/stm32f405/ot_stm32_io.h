/* ot_stm32_io.h: the one part of the STM32F405 board that differs between its two images: where
 * the law's readings come from and where its bridge commands go. hw/ is the flashable image (the
 * encoder timers, TIM1 and the direction pins); pil/ is the processor-in-the-loop image (the
 * link's samples and bridge commands). Everything else is the same code. Formats: ot_board.h's. */
#ifndef OT_STM32_IO_H
#define OT_STM32_IO_H

#include <stdint.h>

/* The direction pins, GPIOC 0..5: INA, INB of bridge 0, 1, 2. */
#define OT_STM32_DIR_PIN_INA(i) (2u * (unsigned)(i))
#define OT_STM32_DIR_PIN_INB(i) ((2u * (unsigned)(i)) + 1u)
#define OT_STM32_DIR_PINS_ALL   0x3Fu

/* Called by ot_board_init once the timers are set up. */
void ot_stm32_io_init(void);

/* Called by the USART2 interrupt when a line of the link ends, and by bxCAN's when a frame is in:
 * the PIL image runs its tick at once, so a sample is answered as soon as it has arrived; the
 * flashable image ignores it. */
void ot_stm32_io_frame_received(void);

/* The SysTick clock in microseconds since ot_board_init (ot_board_stm32f405.c). */
uint64_t ot_stm32_clock_us(void);

#endif /* OT_STM32_IO_H */
