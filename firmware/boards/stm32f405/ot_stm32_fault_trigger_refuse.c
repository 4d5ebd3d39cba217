/* ot_stm32_fault_trigger_refuse.c: the flashable image's answer to a FAULT_TRIGGER frame: a board
 * that drives motors does not fault on request. It returns 0, and the link counts the frame as
 * refused. Weak, so the processor-in-the-loop variant's definition replaces it. No formats. */
#include "ot_board_stm32f405.h"

__attribute__((weak)) int ot_stm32_fault_trigger(uint32_t kind)
{
    (void)kind;
    return 0;
}
