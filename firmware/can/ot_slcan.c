/* ot_slcan.c: the SLCAN parser and formatter. */
#include "ot_slcan.h"

void ot_slcan_init(ot_slcan_parser_t *p)
{
    p->n = 0;
    p->overlong = 0;
    p->why = OT_SLCAN_WHY_NONE;
    p->refused = 0;
}

static int hex_value(char c)
{
    if ((c >= '0') && (c <= '9')) {
        return c - '0';
    }
    if ((c >= 'A') && (c <= 'F')) {
        return c - 'A' + 10;
    }
    if ((c >= 'a') && (c <= 'f')) {
        return c - 'a' + 10;
    }
    return -1;
}

static ot_slcan_event_t refuse(ot_slcan_parser_t *p, ot_slcan_why_t why)
{
    p->why = why;
    if (p->refused < UINT32_MAX) {
        p->refused++;
    }
    return OT_SLCAN_REFUSED;
}

static ot_slcan_event_t parse_frame(ot_slcan_parser_t *p, ot_can_frame_t *frame)
{
    /* t iii l dd*l: exactly 5 + 2 l characters */
    if (p->n < 5u) {
        return refuse(p, OT_SLCAN_WHY_SYNTAX);
    }
    unsigned id = 0;
    for (unsigned i = 1; i <= 3u; i++) {
        const int v = hex_value(p->line[i]);
        if (v < 0) {
            return refuse(p, OT_SLCAN_WHY_SYNTAX);
        }
        id = (id << 4) | (unsigned)v;
    }
    const char len_digit = p->line[4];
    if ((len_digit < '0') || (len_digit > '8') || (id > OT_CAN_ID_MAX)) {
        return refuse(p, OT_SLCAN_WHY_SYNTAX);
    }
    const unsigned len = (unsigned)(len_digit - '0');
    if (p->n != 5u + 2u * len) {
        return refuse(p, OT_SLCAN_WHY_SYNTAX);
    }
    for (unsigned k = 0; k < len; k++) {
        const int hi = hex_value(p->line[5u + 2u * k]);
        const int lo = hex_value(p->line[6u + 2u * k]);
        if ((hi < 0) || (lo < 0)) {
            return refuse(p, OT_SLCAN_WHY_SYNTAX);
        }
        frame->data[k] = (uint8_t)((hi << 4) | lo);
    }
    for (unsigned k = len; k < 8u; k++) {
        frame->data[k] = 0u;
    }
    frame->id = (uint16_t)id;
    frame->len = (uint8_t)len;
    return OT_SLCAN_FRAME;
}

static ot_slcan_event_t parse_line(ot_slcan_parser_t *p, ot_can_frame_t *frame)
{
    if (p->n == 0u) {
        return OT_SLCAN_EMPTY;
    }
    switch (p->line[0]) {
    case 't':
        return parse_frame(p, frame);
    case 'O':
    case 'L':
        return (p->n == 1u) ? OT_SLCAN_OPEN : refuse(p, OT_SLCAN_WHY_SYNTAX);
    case 'C':
        return (p->n == 1u) ? OT_SLCAN_CLOSE : refuse(p, OT_SLCAN_WHY_SYNTAX);
    case 'S':
        return ((p->n == 2u) && (p->line[1] >= '0') && (p->line[1] <= '8')) ? OT_SLCAN_SETUP
                                                                            : refuse(p, OT_SLCAN_WHY_SYNTAX);
    case 's':
        return (p->n == 5u) ? OT_SLCAN_SETUP : refuse(p, OT_SLCAN_WHY_SYNTAX);
    case 'V':
    case 'v':
        return (p->n == 1u) ? OT_SLCAN_VERSION : refuse(p, OT_SLCAN_WHY_SYNTAX);
    case 'N':
        return (p->n == 1u) ? OT_SLCAN_SERIAL : refuse(p, OT_SLCAN_WHY_SYNTAX);
    case 'Z':
    case 'F':
    case 'X':
    case 'W':
    case 'M':
    case 'm':
        return OT_SLCAN_OK_OTHER;
    default:
        return refuse(p, OT_SLCAN_WHY_UNSUPPORTED); /* T, r, R, d, D, b, B and the unknown */
    }
}

ot_slcan_event_t ot_slcan_feed(ot_slcan_parser_t *p, uint8_t byte, ot_can_frame_t *frame)
{
    if (byte == (uint8_t)'\r') {
        ot_slcan_event_t ev;
        if (p->overlong) {
            ev = refuse(p, OT_SLCAN_WHY_TOO_LONG);
        } else {
            ev = parse_line(p, frame);
        }
        p->n = 0;
        p->overlong = 0;
        return ev;
    }
    if ((byte == (uint8_t)'\n') || (byte == 0u)) {
        return OT_SLCAN_NONE;
    }
    if (p->n < OT_SLCAN_LINE_MAX) {
        p->line[p->n++] = (char)byte;
    } else {
        p->overlong = 1;
    }
    return OT_SLCAN_NONE;
}

size_t ot_slcan_format(const ot_can_frame_t *f, char *out, size_t cap)
{
    static const char hex[] = "0123456789ABCDEF";
    const size_t need = 5u + 2u * (size_t)f->len + 1u;
    if ((f->id > OT_CAN_ID_MAX) || (f->len > 8u) || (cap < need)) {
        return 0;
    }
    out[0] = 't';
    out[1] = hex[(f->id >> 8) & 0xFu];
    out[2] = hex[(f->id >> 4) & 0xFu];
    out[3] = hex[f->id & 0xFu];
    out[4] = (char)('0' + f->len);
    for (unsigned k = 0; k < f->len; k++) {
        out[5u + 2u * k] = hex[f->data[k] >> 4];
        out[6u + 2u * k] = hex[f->data[k] & 0xFu];
    }
    out[need - 1u] = '\r';
    return need;
}
