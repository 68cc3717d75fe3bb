#include "base/crc32.h"

#include <zlib.h>

#include <algorithm>
#include <limits>

namespace df {

std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t crc) {
  // zlib's crc32 takes a uInt length: long inputs go in pieces (the checksum continues).
  uLong c = crc;
  while (n > 0) {
    const std::size_t piece = std::min<std::size_t>(n, std::numeric_limits<uInt>::max());
    c = ::crc32(c, data, static_cast<uInt>(piece));
    data += piece;
    n -= piece;
  }
  return static_cast<std::uint32_t>(c);
}

}  // namespace df
