// Time alignment of a dance against its music (docs/DESIGN.md §6; ../shared/data/README.md: Dance with
// Melody's motion runs about 1.4 % fast at its stated 25 fps). The motion's own time t (frame k
// at k / fps) is mapped to song time
//     song_s = nominal_start_s + offset_s + scale * t
// and (scale, offset) are chosen on a grid to maximise the beat consistency of the kinematic
// beats against the music beats.
#pragma once

#include <vector>

#include "motion/math.h"
#include "motion/skeleton.h"

namespace df::data {

// Smoothing of the kinetic-velocity envelope before the minima are taken, seconds (Bailando's
// gaussian_filter sigma = 5 frames at 60 fps, defined in seconds so it holds at any fps).
// ref: ../shared/docs/METRICS.md §6 (Bailando utils/beat_align_score.py; the "Motius" seconds form).
inline constexpr double kKinematicSmoothingS = 5.0 / 60.0;
// BC's alignment kernel, seconds (3 frames at 60 fps). ref: ../shared/docs/METRICS.md §0 (paper Eq. 1).
inline constexpr double kBeatSigmaS = 0.05;

// The kinematic beats: times (s, frame k at k / fps) of the strict local minima of the mean
// joint speed v_k = mean_j |p_{k+1,j} - p_{k,j}| * fps (placed at (k + 0.5) / fps), after a
// Gaussian smoothing of sigma smoothing_s (reflect mode, truncated at 4 sigma).
// ref: ../shared/docs/METRICS.md §6, Bailando utils/beat_align_score.py (argrelextrema(v, np.less)).
// Fewer than 3 frames give no beats. fps must be > 0 (else usage_error).
std::vector<double> kinematic_beats(const std::vector<motion::PerJoint<motion::Vec3>>& positions,
                                    double fps, double smoothing_s = kKinematicSmoothingS);
// The two halves of kinematic_beats: the smoothed kinetic velocity (m/s, T - 1 values, value k
// between frames k and k + 1) and the times of its strict local minima.
std::vector<double> kinetic_velocity(const std::vector<motion::PerJoint<motion::Vec3>>& positions,
                                     double fps, double smoothing_s = kKinematicSmoothingS);
std::vector<double> velocity_minima(const std::vector<double>& velocity, double fps);

// How strongly the motion's kinetic velocity oscillates at the music's beat rate and its simple
// multiples (ratios 1/8, 1/6, 1/4, 1/3, 1/2, 1, 2 of the beat frequency: bars of 3 or 4 beats,
// also under a tempo octave error), when motion time t sits at song
// time nominal_start_s + scale * t: sum over ratios r of |sum_k v~_k exp(-2 pi i r B(u_k))|^2 /
// (N sum_k v~_k^2), v~ the mean-removed velocity, B(u) the fractional beat index of song time u
// (linear between tracked beats, extrapolated at the ends with the edge intervals). In [0, 7].
// A tempogram-style comb (ref: Grosche & Mueller 2011, Fourier tempogram), phase-free.
double beat_rate_energy(const std::vector<double>& velocity, double fps,
                        const std::vector<double>& music_beats_s, double nominal_start_s,
                        double scale);

// BC = (1/|B_m|) sum over music beats b of exp(-min_k (k - b)^2 / (2 sigma^2)), over the music
// beats inside [window_start_s, window_end_s] (all when the window is empty or inverted);
// 0 when there is no music beat in the window or no kinematic beat. Both lists sorted.
// ref: ../shared/docs/METRICS.md §0 (DanceFormer paper Eq. 1; Bailando's direction: music -> kinematic).
double beat_consistency(const std::vector<double>& music_beats_s,
                        const std::vector<double>& kinematic_beats_s, double sigma_s = kBeatSigmaS,
                        double window_start_s = 0, double window_end_s = -1);

struct AlignmentOptions {
  double min_scale = 0.97, max_scale = 1.03, scale_step = 0.0005;
  double max_offset_s = 0.5, offset_step_s = 0.005;  // offsets in [-max, +max]
  double sigma_s = kBeatSigmaS;

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const;
};

struct Alignment {
  double scale = 1;      // song seconds per motion second (> 1: the motion was too fast)
  double offset_s = 0;   // added to the nominal start
  double bc_before = 0;  // BC at scale 1, offset 0 (the upstream reading)
  double bc_after = 0;   // BC at the estimate
  double energy_before = 0, energy_after = 0;  // beat_rate_energy at scale 1 / the estimate
  // Song time of a motion time under this alignment.
  double song_time(double nominal_start_s, double motion_t_s) const {
    return nominal_start_s + offset_s + scale * motion_t_s;
  }
};

// Two steps, each a grid search: (1) the scale maximising beat_rate_energy (the tempo ratio:
// uses the whole velocity signal, not only its minima, so it is not swamped by BC's noise);
// (2) at that scale, the offset (within max_offset_s and within half the median music beat
// interval, BC being periodic in the beat) maximising BC of the velocity minima against the music beats
// the mapped motion covers. Ties (within 1e-9) prefer the value closest to 1 / 0.
// bc_before is BC at (1, 0). Throws df::usage_error for a bad grid (non-positive steps,
// min > max) or fps <= 0.
Alignment estimate_alignment(const std::vector<double>& music_beats_s,
                             const std::vector<double>& velocity, double fps,
                             double nominal_start_s, const AlignmentOptions& options = {});

}  // namespace df::data
