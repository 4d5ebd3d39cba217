/* ot_can_e2e.c: CRC-8 SAE J1850, the alive counter rule, and CRC-32, bit by bit: a few frames
 * a period do not need a table's 256 bytes. */
#include "ot_can_e2e.h"

static uint8_t crc8_byte(uint8_t crc, uint8_t b)
{
    crc ^= b;
    for (unsigned k = 0; k < 8u; k++) {
        crc = (uint8_t)(((crc & 0x80u) != 0u) ? ((uint8_t)(crc << 1) ^ 0x1Du) : (uint8_t)(crc << 1));
    }
    return crc;
}

uint8_t ot_can_crc8(uint16_t id, const uint8_t *data, unsigned n)
{
    return ot_can_crc8_session(0u, id, data, n);
}

uint8_t ot_can_crc8_session(uint32_t session, uint16_t id, const uint8_t *data, unsigned n)
{
    uint8_t crc = 0xFFu;
    if (session != 0u) {
        for (unsigned k = 0; k < 4u; k++) {
            crc = crc8_byte(crc, (uint8_t)((session >> (8u * k)) & 0xFFu));
        }
    }
    crc = crc8_byte(crc, (uint8_t)(id & 0xFFu));
    crc = crc8_byte(crc, (uint8_t)(id >> 8));
    for (unsigned i = 0; i < n; i++) {
        crc = crc8_byte(crc, data[i]);
    }
    return (uint8_t)(crc ^ 0xFFu);
}

void ot_can_e2e_seal(ot_can_frame_t *f)
{
    ot_can_e2e_seal_session(f, 0u);
}

int ot_can_e2e_intact(const ot_can_frame_t *f)
{
    return ot_can_e2e_intact_session(f, 0u);
}

void ot_can_e2e_seal_session(ot_can_frame_t *f, uint32_t session)
{
    if ((f->len >= 1u) && (f->len <= 8u)) {
        f->data[f->len - 1u] = ot_can_crc8_session(session, f->id, f->data, f->len - 1u);
    }
}

int ot_can_e2e_intact_session(const ot_can_frame_t *f, uint32_t session)
{
    return (f->len >= 1u) && (f->len <= 8u)
           && (f->data[f->len - 1u] == ot_can_crc8_session(session, f->id, f->data, f->len - 1u));
}

int ot_can_counter_fresh(uint8_t last, uint8_t now)
{
    const uint8_t delta = (uint8_t)((now - last) & 0x0Fu);
    return (delta >= 1u) && (delta <= 14u);
}

uint32_t ot_can_crc32_word(uint32_t crc, uint32_t word)
{
    for (unsigned byte = 0; byte < 4u; byte++) {
        crc ^= (word >> (8u * byte)) & 0xFFu;
        for (unsigned k = 0; k < 8u; k++) {
            crc = ((crc & 1u) != 0u) ? ((crc >> 1) ^ 0xEDB88320u) : (crc >> 1);
        }
    }
    return crc;
}
