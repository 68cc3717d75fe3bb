// The amplitude of stage 1's key poses (docs/MODEL.md "Energy calibration"): the key speed a dance
// moves at, the scaling of its beat-to-beat motion, and the calibration that `generate` applies
// (model::EnergyCalibration, fitted by `danceformer calibrate` on the train split).
//
//   const double v = df::pipeline::key_speed_m_per_s(keys, key_times);   // m/s
//   const double g = df::pipeline::calibrate_energy(keys, key_times, gen.config().energy);
#pragma once

#include <vector>

#include "model/config.h"
#include "motion/clip.h"

namespace df::pipeline {

// Keys on each side whose Hann-weighted mean rotation is a key's local mean (scale_key_motion):
// about two bars, so that the scaling acts on the motion from beat to beat and leaves the
// posture a dance drifts through over a phrase.
inline constexpr int kEnergyHalfWindowKeys = 4;

// The mean over consecutive keys of the mean joint displacement between them divided by their
// time interval, the joints pelvis-relative with the heading removed (eval::heading_free_positions,
// dance_check.py's "beat" measure per second). m/s; 0 for fewer than two keys. times_s must
// increase and have one entry per key (internal_error otherwise).
double key_speed_m_per_s(const std::vector<motion::Pose>& keys, const std::vector<double>& times_s);

// Every non-root joint's local rotation moved away from (gain > 1) or towards (gain < 1) its
// local mean: q' = m exp(gain log(m^-1 q)), m the normalised Hann-weighted mean of the sign-aligned
// rotations of the kEnergyHalfWindowKeys keys on each side (the chordal L2 mean, which is close
// to the Riemannian one for nearby rotations; ref: Hartley et al. 2013, "Rotation averaging",
// §5.3). The root (translation, heading, tilt) is left as it is. gain 1 returns the keys.
std::vector<motion::Pose> scale_key_motion(const std::vector<motion::Pose>& keys, double gain);

// The gain `cal` asks for, applied to `keys` in place: the target key speed is
// exp(log_scale) * v^exponent for the keys' speed v; the gain in [1 / max_gain, max_gain] whose
// scaled keys move at it (bisection on log gain: the speed grows with the gain). Returns the gain
// (1 when `cal` is off or the keys do not move).
double calibrate_energy(std::vector<motion::Pose>& keys, const std::vector<double>& times_s,
                        const model::EnergyCalibration& cal);

}  // namespace df::pipeline
