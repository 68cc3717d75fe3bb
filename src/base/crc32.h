// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320): the checksum of PNG chunks, zlib and
// the model / checkpoint files; computed by zlib. ref: zlib crc32(); PNG spec (ISO/IEC 15948) annex D.
// crc32(data, n, crc32(prev, m)) continues a running checksum.
#pragma once

#include <cstddef>
#include <cstdint>

namespace df {

std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t crc = 0);

}  // namespace df
