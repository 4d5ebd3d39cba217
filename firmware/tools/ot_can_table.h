/* ot_can_table.h: every DBC message and signal over the generated pack/unpack, by name, for the
 * test tool that compares the C codec with cantools. Formats: raw signal integers. */
#ifndef OT_CAN_TABLE_H
#define OT_CAN_TABLE_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    const char *name;
    size_t offset; /* in the message's generated struct */
    uint8_t size;  /* bytes of the struct field */
    uint8_t is_signed;
} ot_can_sig_desc_t;

typedef struct {
    const char *name;
    uint32_t frame_id;
    uint8_t length;
    size_t struct_size;
    int (*pack)(uint8_t *dst, const void *src, size_t size);
    int (*unpack)(void *dst, const uint8_t *src, size_t size);
    unsigned n_signals;
    const ot_can_sig_desc_t *signals;
} ot_can_msg_desc_t;

extern const ot_can_msg_desc_t ot_can_table[];
extern const unsigned ot_can_table_n;

#endif /* OT_CAN_TABLE_H */
