/* ot_can_e2e.h: end-to-end protection of the control frames: CRC-8 SAE J1850 over the identifier
 * and the payload, a 4-bit alive counter, and the CRC-32 of a path upload. Formats: raw bytes. */
#ifndef OT_CAN_E2E_H
#define OT_CAN_E2E_H

#include <stdint.h>

#include "ot_can_frame.h"

/* CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final XOR 0xFF) over the identifier's
 * two bytes, little-endian, then data[0..n-1]: a frame moved to another identifier fails. */
uint8_t ot_can_crc8(uint16_t id, const uint8_t *data, unsigned n);

/* The same, first over a run's session identifier (four bytes, little-endian), as AUTOSAR's
 * E2E profiles fold in a data ID: a frame of another run fails the check. Session 0 adds
 * nothing: ot_can_crc8. */
uint8_t ot_can_crc8_session(uint32_t session, uint16_t id, const uint8_t *data, unsigned n);

/* The CRC byte is the frame's last one; the CRC covers every byte before it. */
void ot_can_e2e_seal(ot_can_frame_t *f);
int ot_can_e2e_intact(const ot_can_frame_t *f);
void ot_can_e2e_seal_session(ot_can_frame_t *f, uint32_t session);
int ot_can_e2e_intact_session(const ot_can_frame_t *f, uint32_t session);

/* A counter that moved on by 1..14 since the last accepted one; 0 (a repeat) or 15 (one lost in
 * each direction at once cannot be told from a replay) is stale. */
int ot_can_counter_fresh(uint8_t last, uint8_t now);

/* CRC-32 (IEEE 802.3, reflected, as zlib's crc32) continued over four little-endian bytes. */
uint32_t ot_can_crc32_word(uint32_t crc, uint32_t word);
#define OT_CAN_CRC32_INIT     0xFFFFFFFFu
#define OT_CAN_CRC32_FINAL(c) ((c) ^ 0xFFFFFFFFu)

#endif /* OT_CAN_E2E_H */
