/* ot_slcan.h: the Lawicel serial-line CAN (SLCAN) framing of CANable-class adapters, parsed byte
 * by byte from a stream and formatted into lines. Formats: ASCII hex, 11-bit identifiers. */
#ifndef OT_SLCAN_H
#define OT_SLCAN_H

#include <stddef.h>
#include <stdint.h>

#include "ot_can_frame.h"

/* The longest line kept: an extended frame, 'T' + 8 + 1 + 16 hex digits. A longer line is
 * skipped up to its end and refused whole, so a flood cannot grow a buffer. */
#define OT_SLCAN_LINE_MAX       26u
/* Room for one formatted frame line: 't' + 3 + 1 + 16 + CR. */
#define OT_SLCAN_FRAME_TEXT_MAX 22u

typedef enum {
    OT_SLCAN_NONE = 0, /* the line is not complete yet */
    OT_SLCAN_FRAME,    /* *frame holds a standard data frame */
    OT_SLCAN_OPEN,     /* O or L: open the channel */
    OT_SLCAN_CLOSE,    /* C */
    OT_SLCAN_SETUP,    /* S0..S8, s...: bit rate (answered OK: the bus rate is fixed) */
    OT_SLCAN_VERSION,  /* V or v */
    OT_SLCAN_SERIAL,   /* N */
    OT_SLCAN_OK_OTHER, /* a command answered with OK and no effect (Z, F, X, W, M, m) */
    OT_SLCAN_EMPTY,    /* an empty line */
    OT_SLCAN_REFUSED   /* malformed, too long, extended, remote or FD: counted, never acted on */
} ot_slcan_event_t;

typedef enum {
    OT_SLCAN_WHY_NONE = 0,
    OT_SLCAN_WHY_TOO_LONG,
    OT_SLCAN_WHY_SYNTAX,     /* bad hex, bad length digit, wrong number of digits */
    OT_SLCAN_WHY_UNSUPPORTED /* extended, remote or FD frames, unknown commands */
} ot_slcan_why_t;

typedef struct {
    char line[OT_SLCAN_LINE_MAX];
    uint8_t n;
    uint8_t overlong;   /* the current line outgrew the buffer */
    ot_slcan_why_t why; /* of the last OT_SLCAN_REFUSED */
    uint32_t refused;   /* lines refused since init */
} ot_slcan_parser_t;

void ot_slcan_init(ot_slcan_parser_t *p);

/* One byte of the stream. A line ends at CR; LF and NUL are ignored between lines. Returns the
 * event of a completed line (frame filled for OT_SLCAN_FRAME), else OT_SLCAN_NONE. */
ot_slcan_event_t ot_slcan_feed(ot_slcan_parser_t *p, uint8_t byte, ot_can_frame_t *frame);

/* "tIIILDD..\r" for a standard frame; returns its length, or 0 if the frame cannot be sent
 * (identifier above 0x7FF, more than 8 bytes, or cap too small). */
size_t ot_slcan_format(const ot_can_frame_t *f, char *out, size_t cap);

#endif /* OT_SLCAN_H */
