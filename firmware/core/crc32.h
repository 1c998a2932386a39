/* CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320, init and final xor 0xFFFFFFFF),
 * the same CRC as zlib.crc32 on the host, used to check every table at boot. */
#ifndef FLEXARM_CRC32_H
#define FLEXARM_CRC32_H

#include <stddef.h>
#include <stdint.h>

/* CRC of `len` bytes at `data`, continuing from `crc` (start with 0). */
uint32_t fa_crc32(uint32_t crc, const void *data, size_t len);

#endif
