/* maglab_frame.c: COBS + CRC-16/CCITT-FALSE frames (see maglab_frame.h). */
#include <string.h>

#include "maglab_frame.h"

uint16_t mf_crc16(const uint8_t *data, uint16_t length)
{
    uint16_t crc = 0xFFFFu;
    uint16_t i;
    uint8_t bit;
    for (i = 0; i < length; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (bit = 0; bit < 8; ++bit) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

static uint16_t cobs_encode(const uint8_t *in, uint16_t n, uint8_t *out)
{
    uint16_t code_at = 0, o = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; ++i) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

static int cobs_decode(const uint8_t *in, uint16_t n, uint8_t *out, uint16_t capacity, uint16_t *out_n)
{
    uint16_t i = 0, o = 0;
    uint8_t code, j;
    while (i < n) {
        code = in[i++];
        if (code == 0) {
            return 0;
        }
        for (j = 1; j < code; ++j) {
            if (i >= n || o >= capacity || in[i] == 0) {
                return 0;
            }
            out[o++] = in[i++];
        }
        if (code != 0xFF && i < n) {
            if (o >= capacity) {
                return 0;
            }
            out[o++] = 0;
        }
    }
    *out_n = o;
    return 1;
}

uint16_t mf_encode(uint8_t kind, uint32_t seq, const uint8_t *payload, uint16_t length, uint8_t *out)
{
    uint8_t raw[MF_MAX_RAW];
    uint16_t crc, n;
    if (length > MF_MAX_PAYLOAD) {
        return 0;
    }
    raw[0] = kind;
    mf_put_u32(raw + 1, seq);
    raw[5] = (uint8_t)(length & 0xFFu);
    raw[6] = (uint8_t)(length >> 8);
    if (length) {
        memcpy(raw + MF_HEADER_BYTES, payload, length);
    }
    crc = mf_crc16(raw, (uint16_t)(MF_HEADER_BYTES + length));
    raw[MF_HEADER_BYTES + length] = (uint8_t)(crc >> 8);
    raw[MF_HEADER_BYTES + length + 1] = (uint8_t)(crc & 0xFFu);
    n = cobs_encode(raw, (uint16_t)(MF_HEADER_BYTES + length + MF_CRC_BYTES), out);
    out[n] = 0;
    return (uint16_t)(n + 1);
}

int mf_decode(const uint8_t *data, uint16_t length, mf_frame *frame)
{
    uint8_t raw[MF_MAX_RAW];
    uint16_t n, announced, crc;
    if (length == 0 || !cobs_decode(data, length, raw, MF_MAX_RAW, &n) || n < MF_HEADER_BYTES + MF_CRC_BYTES) {
        return 0;
    }
    announced = (uint16_t)(raw[5] | ((uint16_t)raw[6] << 8));
    if (announced > MF_MAX_PAYLOAD || n != MF_HEADER_BYTES + announced + MF_CRC_BYTES) {
        return 0;
    }
    crc = (uint16_t)(((uint16_t)raw[n - 2] << 8) | raw[n - 1]);
    if (crc != mf_crc16(raw, (uint16_t)(n - MF_CRC_BYTES))) {
        return 0;
    }
    frame->kind = raw[0];
    frame->seq = mf_get_u32(raw + 1);
    frame->length = announced;
    if (announced) {
        memcpy(frame->payload, raw + MF_HEADER_BYTES, announced);
    }
    return 1;
}

void mf_decoder_init(mf_decoder *decoder)
{
    decoder->used = 0;
    decoder->overflow = 0;
    decoder->rejected = 0;
}

int mf_decoder_push(mf_decoder *decoder, uint8_t byte, mf_frame *frame)
{
    int ok = 0;
    if (byte != 0) {
        if (decoder->used < MF_MAX_WIRE) {
            decoder->buffer[decoder->used++] = byte;
        } else {
            decoder->overflow = 1;
        }
        return 0;
    }
    if (decoder->overflow) {
        decoder->rejected++;
    } else if (decoder->used > 0) {
        ok = mf_decode(decoder->buffer, decoder->used, frame);
        if (!ok) {
            decoder->rejected++;
        }
    }
    decoder->used = 0;
    decoder->overflow = 0;
    return ok;
}

void mf_put_u16(uint8_t *p, uint16_t value)
{
    p[0] = (uint8_t)(value & 0xFFu);
    p[1] = (uint8_t)(value >> 8);
}

void mf_put_u32(uint8_t *p, uint32_t value)
{
    p[0] = (uint8_t)(value & 0xFFu);
    p[1] = (uint8_t)((value >> 8) & 0xFFu);
    p[2] = (uint8_t)((value >> 16) & 0xFFu);
    p[3] = (uint8_t)(value >> 24);
}

uint32_t mf_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* IEEE 754 binary32, little-endian on the wire (the float's own bytes, on either byte order). */
void mf_put_f32(uint8_t *p, double value)
{
    float f = (float)value;
    uint32_t bits;
    memcpy(&bits, &f, sizeof bits);
    mf_put_u32(p, bits);
}

double mf_get_f32(const uint8_t *p)
{
    uint32_t bits = mf_get_u32(p);
    float f;
    memcpy(&f, &bits, sizeof f);
    return (double)f;
}
