// A picture of a retargeting, to look at (docs/DATA.md): for each chosen frame a column of three
// panels, all seen from the dancer's front (the pelvis's facing; the dancer's left is on the
// image's right, as when facing a person):
//   row 1  the observed Dance with Melody points and the upstream chains,
//   row 2  the retargeted SMPL skeleton,
//   row 3  a side view (from the dancer's left; forward is image right) of both overlaid.
// Colours: the dancer's left in blue, right in red, centre in green; in row 3 the observed points
// are white dots and the skeleton is coloured. Toes are drawn as larger dots.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "data/dwm.h"

namespace df::data {

// PNG bytes of an 8-bit RGB image (rgb.size() == 3 * width * height), zlib stored (uncompressed)
// blocks. ref: PNG spec (W3C, 2nd ed.) §5 (chunks, CRC-32), RFC 1950/1951 (zlib, stored blocks,
// Adler-32). Throws usage_error for a size mismatch.
std::string encode_png_rgb(int width, int height, const std::vector<std::uint8_t>& rgb);

// Renders the frames (indices into the sequence; out-of-range ones are clamped) and writes the
// PNG atomically. panel_px is the side of one square panel.
void write_retarget_preview(const std::filesystem::path& png, const DwmSequence& seq,
                            const RetargetResult& result, const std::vector<int>& frames,
                            int panel_px = 260);

}  // namespace df::data
