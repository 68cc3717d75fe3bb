// The amplitude of stage 1's key poses (docs/MODEL.md "Energy calibration"): the key speed a dance
// moves at, over the song and around each key, the scaling of its beat-to-beat motion, and the
// calibration that `generate` applies (model::EnergyCalibration, fitted by `danceformer
// calibrate` on the train split).
//
//   const double v = df::pipeline::key_speed_m_per_s(keys, key_times);   // m/s
//   const df::pipeline::EnergyGains g = df::pipeline::calibrate_energy(keys, key_times, gen.config().energy);
#pragma once

#include <vector>

#include "model/config.h"
#include "motion/clip.h"

namespace df::pipeline {

// Keys on each side of a key that make its neighbourhood: about two bars, so that the scaling
// acts on the motion from beat to beat (around the local mean rotation) and the local speed is
// that of a phrase, not of one step.
inline constexpr int kEnergyHalfWindowKeys = 4;

// The speed of each interval between consecutive keys: the mean joint displacement between them
// divided by their time interval, the joints pelvis-relative with the heading removed
// (eval::heading_free_positions; dance_check.py's "beat" measure per second). m/s, one value per
// interval (none for fewer than two keys). times_s must increase and have one entry per key
// (internal_error otherwise).
std::vector<double> interval_speeds_m_per_s(const std::vector<motion::Pose>& keys, const std::vector<double>& times_s);
// The song's key speed: the mean of the interval speeds (0 for fewer than two keys). m/s.
double key_speed_m_per_s(const std::vector<motion::Pose>& keys, const std::vector<double>& times_s);
double key_speed_m_per_s(const std::vector<double>& interval_speeds);
// The local key speed at each key: the Hann-weighted mean of the interval speeds within
// kEnergyHalfWindowKeys keys on each side (one value per key; the window cut at the ends). m/s.
std::vector<double> local_key_speeds_m_per_s(const std::vector<double>& interval_speeds, int num_keys);

// Every non-root joint's local rotation at key k moved away from (gain > 1) or towards (gain < 1)
// its local mean: q' = m exp(gain_k log(m^-1 q)), m the normalised Hann-weighted mean of the
// sign-aligned rotations of the kEnergyHalfWindowKeys keys on each side (the chordal L2 mean,
// close to the Riemannian one for nearby rotations; ref: Hartley et al. 2013, "Rotation
// averaging", §5.3). The root (translation, heading, tilt) is left as it is, and so are the knees
// at gains above 1 (their hinge ends at straight: they are calmed but not amplified); a scaled deviation stops at 135 degrees (near the half turn
// the log map wraps). Gains of 1 return the keys. gains: one per key (internal_error otherwise),
// or one gain for all.
std::vector<motion::Pose> scale_key_motion(const std::vector<motion::Pose>& keys, const std::vector<double>& gains);
std::vector<motion::Pose> scale_key_motion(const std::vector<motion::Pose>& keys, double gain);

// What calibrate_energy did: the gains' mean, smallest and largest (all 1 when it did nothing).
struct EnergyGains {
  double mean = 1, min = 1, max = 1;
};

// The calibration `cal` asks for, applied to `keys` in place. The song's target key speed is
// T = exp(log_scale) v^exponent for the keys' key speed v; the target around key k is
// T (v_k / v)^local_exponent for its local key speed v_k, all scaled so that their mean is T; each
// key's gain (held to [1 / max_gain, max_gain]) is found by fixed-point iteration so that the
// scaled keys' local speeds meet the targets (the speed grows with the gain but less than in
// proportion, and neighbouring gains interact). Nothing changes when `cal` is off or the keys do
// not move. hold_first / hold_last: the first / last key is a hold (steps.h Holds): it and its
// gap are left out (neither measured nor scaled). internal_error when the sizes differ.
//
// energy_scale (`generate --energy`, in [kMinEnergyScale, kMaxEnergyScale]): the user's scale
// of the targets, T and every local target times energy_scale, and the gain bounds
// [1 / max_gain, max_gain] widened by the factor max(energy_scale, 1 / energy_scale), so that a
// scale of 2 asks for twice the calibrated key speed and can get it. A model without a
// calibration then targets its own key speeds times energy_scale (exponents 1, largest gain
// 2 max(energy_scale, 1 / energy_scale)). 1 (the default): the calibration as fitted.
// The range: a quarter of the motion is near a statue, four times it past any dancer of the
// data (the calibrated gains already reach 2); the scaled deviations stop at 135 degrees anyway.
inline constexpr double kMinEnergyScale = 0.25, kMaxEnergyScale = 4;
EnergyGains calibrate_energy(std::vector<motion::Pose>& keys, const std::vector<double>& times_s,
                             const model::EnergyCalibration& cal, bool hold_first = false, bool hold_last = false,
                             double energy_scale = 1);

}  // namespace df::pipeline
