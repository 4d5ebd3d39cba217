/* ot_gains_widths.h: the compiled robot's fractional widths as constants, for the modules that
 * shift by them. Formats: OT_X_FRAC is the fractional bits of the generated array OT_X. */
#ifndef OT_GAINS_WIDTHS_H
#define OT_GAINS_WIDTHS_H

/* For ot_gains_compiled the law and the odometry shift by immediates, and the roundings'
 * branches on the width go at compile time. The generated header's arrays come with its
 * macros; they are unused where this header is included (the core reads ot_gains_compiled's)
 * and are left out of the object. */
#include "ot_gains.h" /* OT_GAINS_HEADER */

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-const-variable"
#include OT_GAINS_HEADER
#pragma GCC diagnostic pop

#endif /* OT_GAINS_WIDTHS_H */
