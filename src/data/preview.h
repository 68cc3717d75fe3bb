// A picture of a retargeting, to look at (docs/DATA.md): for each chosen frame a column of three
// panels, all seen from the dancer's front (the pelvis's facing; the dancer's left is on the
// image's right, as when facing a person):
//   row 1  the observed Dance with Melody points and the upstream chains,
//   row 2  the retargeted SMPL skeleton,
//   row 3  a side view (from the dancer's left; forward is image right) of both overlaid.
// Colours: the dancer's left in blue, right in red, centre in green; in row 3 the observed points
// are white dots and the skeleton is coloured. Toes are drawn as larger dots. Drawn and encoded
// with the preview renderer's Image, dots, lines and PNG (render/render.h).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "data/dwm.h"

namespace df::data {

// Renders the frames (indices into the sequence; out-of-range ones are clamped) and writes the
// PNG atomically. panel_px is the side of one square panel.
void write_retarget_preview(const std::filesystem::path& png, const DwmSequence& seq,
                            const RetargetResult& result, const std::vector<int>& frames,
                            int panel_px = 260);

}  // namespace df::data
