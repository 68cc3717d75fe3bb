// PNG encoding of a rendered Image. ref: RFC 2083 (PNG 1.2), RFC 1950 (zlib).
#include <zlib.h>

#include <string>

#include "base/crc32.h"
#include "base/error.h"
#include "render/render.h"

namespace df::render {

std::string encode_png_string(const Image& img) {
  if (img.width <= 0 || img.height <= 0 || img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3)
    throw usage_error("png: bad image ", img.width, "x", img.height);
  std::string out = "\x89PNG\r\n\x1a\n";
  auto be32 = [](std::string& s, std::uint32_t v) {
    for (int i = 3; i >= 0; --i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  };
  auto chunk = [&](const char* type, const std::string& data) {
    be32(out, static_cast<std::uint32_t>(data.size()));
    const size_t start = out.size();
    out.append(type, 4);
    out += data;
    be32(out, df::crc32(reinterpret_cast<const std::uint8_t*>(out.data() + start), out.size() - start));
  };
  std::string ihdr;
  be32(ihdr, static_cast<std::uint32_t>(img.width));
  be32(ihdr, static_cast<std::uint32_t>(img.height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit, RGB, deflate, filter 0, no interlace
  chunk("IHDR", ihdr);
  // Raw scanlines, each prefixed with filter type 0 (None). ref: RFC 2083 §6.
  std::string raw;
  const size_t row = static_cast<size_t>(img.width) * 3;
  raw.reserve((row + 1) * img.height);
  for (int y = 0; y < img.height; ++y) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(img.at(0, y)), row);
  }
  uLongf zlen = compressBound(static_cast<uLong>(raw.size()));
  std::string z(zlen, '\0');
  if (compress2(reinterpret_cast<Bytef*>(z.data()), &zlen, reinterpret_cast<const Bytef*>(raw.data()),
                static_cast<uLong>(raw.size()), 6) != Z_OK)
    throw internal_error("png: zlib compress2 failed");
  z.resize(zlen);
  chunk("IDAT", z);
  chunk("IEND", "");
  return out;
}

}  // namespace df::render
