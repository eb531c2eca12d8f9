/* Internals shared by the dxl sources; not part of the public interface (dxl.h). */
#ifndef DXL_PRIVATE_H
#define DXL_PRIVATE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "dxl.h"

/* CRC-16 tables of polynomial 0x8005 (dxl_crc.c): one byte, and one byte
 * followed by a zero byte (slicing-by-2). */
extern const uint16_t dxl_crc_table[256];
extern const uint16_t dxl_crc_table2[256];

/* One byte of the e-manual's update_crc. The accumulator is 32 bits wide so no
 * masking is needed per byte: bits above 15 never shift back down into the
 * low 16, which alone are the CRC; callers truncate once at the end. */
static inline uint32_t dxl_crc_step(uint32_t crc, uint8_t byte)
{
    return (crc << 8) ^ dxl_crc_table[((crc >> 8) ^ byte) & 0xFFu];
}

/* @p n bytes of @p d into @p crc, two a step (slicing-by-2, dxl_crc.c).
 * Returns the CRC in the low 16 bits (upper bits may be set, as
 * dxl_crc_step's); one function for every loop, to keep the flash small. */
uint32_t dxl_crc_run(uint32_t crc, const uint8_t *d, size_t n);

/* The CRC of the header's fixed start FF FF FD 00 from DXL_CRC_INIT: a packet
 * whose first four bytes have been checked continues from here at its ID
 * (tests/c/test_dxl.cpp, DxlCrc.AfterHeaderConstantIsTheCrcOfTheFixedHeaderStart). */
#define DXL_CRC_AFTER_HEADER 0x0E28u
#define DXL_HEADER_START_SIZE 4u

/* Largest length field the parser takes: what fits its buffer, and at most a
 * 64 KiB packet so sizes fit dxl_packet_t's 16-bit fields. */
static inline size_t dxl_parser_max_length(const dxl_parser_t *p)
{
    const size_t fits = p->cap - DXL_HEADER_SIZE;
    return (fits < 0xFFFFu - DXL_HEADER_SIZE) ? fits : 0xFFFFu - DXL_HEADER_SIZE;
}

/* True when @p r (@p n bytes of INST..PARAM as they go on the wire) holds an
 * FD after FF FF: a stuffing byte or a pattern lacking one, so not a plain
 * region (FD is rare in them, so only the FDs are visited; dxl_encode.c). */
bool dxl_has_stuffing_pattern(const uint8_t *r, size_t n);

/* dxl_encode_sync_read() of arguments already checked (dxl_sync_read_init()
 * checked the IDs once; dst is not NULL and the range is valid). */
/* The plain sync read request of arguments already checked in dst (which has
 * DXL_SYNC_READ_SIZE_PLAIN(n_ids) bytes), but its CRC: header, address,
 * length, IDs. */
void dxl_encode_sync_read_layout(uint8_t *dst, uint16_t address, uint16_t length, const uint8_t *ids, size_t n_ids);

dxl_encoded_t dxl_encode_sync_read_checked(uint8_t *dst, size_t dst_cap, uint16_t address, uint16_t length,
                                           const uint8_t *ids, size_t n_ids);

#endif /* DXL_PRIVATE_H */
