/* maglab_frame.h: the frames of maglab.rt.framing in C:
 *   COBS( kind:u8 | seq:u32 LE | length:u16 LE | payload[length] | crc:u16 BE ) 0x00
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected, no final XOR) over kind..payload.
 */
#ifndef MAGLAB_FRAME_H
#define MAGLAB_FRAME_H

#include <stdint.h>

#define MF_HEADER_BYTES 7
#define MF_CRC_BYTES 2
#define MF_MAX_PAYLOAD 48
#define MF_MAX_RAW (MF_HEADER_BYTES + MF_MAX_PAYLOAD + MF_CRC_BYTES)
#define MF_MAX_WIRE (MF_MAX_RAW + MF_MAX_RAW / 254 + 2)

typedef struct {
    uint8_t kind;
    uint32_t seq;
    uint16_t length;
    uint8_t payload[MF_MAX_PAYLOAD];
} mf_frame;

typedef struct {
    uint8_t buffer[MF_MAX_WIRE];
    uint16_t used;
    uint8_t overflow;
    uint16_t rejected;   /* frames that failed COBS, length or CRC, or overflowed the buffer (wraps) */
} mf_decoder;

uint16_t mf_crc16(const uint8_t *data, uint16_t length);
/* The wire bytes (COBS, then 0x00) of one frame into out (MF_MAX_WIRE bytes); their count, 0 if too long. */
uint16_t mf_encode(uint8_t kind, uint32_t seq, const uint8_t *payload, uint16_t length, uint8_t *out);
/* Decode one COBS block (without its 0x00): 1 and the frame if it is valid, else 0. */
int mf_decode(const uint8_t *data, uint16_t length, mf_frame *frame);
void mf_decoder_init(mf_decoder *decoder);
/* Feed one received byte: 1 when it completes a valid frame (then in *frame), else 0. */
int mf_decoder_push(mf_decoder *decoder, uint8_t byte, mf_frame *frame);

void mf_put_u16(uint8_t *p, uint16_t value);
void mf_put_u32(uint8_t *p, uint32_t value);
void mf_put_f32(uint8_t *p, double value);
uint32_t mf_get_u32(const uint8_t *p);
double mf_get_f32(const uint8_t *p);

#endif /* MAGLAB_FRAME_H */
