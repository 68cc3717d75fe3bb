#include "cleanup/cleanup.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "base/parallel.h"
#include "cleanup/ik.h"
#include "motion/skeleton.h"

namespace df::cleanup {

using motion::MotionClip;
using motion::PerJoint;
using motion::Quat;
using motion::Vec3;

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr Leg kLegs[2] = {kLeftLeg, kRightLeg};

// fn(i) for every item i of [0, n) (a frame, a contact) on up to `workers` threads, each item's
// work independent of the others' (so the result is the same for any number of workers); ranges
// of at least `min_per_worker` items, below which a thread costs more than it saves.
constexpr int kMinFramesPerWorker = 512;
template <class Fn>
void for_frames(int n, int workers, const Fn& fn, int min_per_worker = kMinFramesPerWorker) {
  const int w = std::clamp(n / min_per_worker, 1, std::max(1, workers));
  in_parallel(static_cast<std::size_t>(n), w, [&](std::size_t begin, std::size_t end, int) {
    for (auto t = static_cast<int>(begin); t < static_cast<int>(end); ++t) fn(t);
  });
}

// The frames' joint positions (forward kinematics).
void positions(const MotionClip& c, int workers, std::vector<PerJoint<Vec3>>& p) {
  p.resize(c.frames.size());
  for_frames(c.num_frames(), workers,
             [&](int t) { p[t] = motion::forward_kinematics(motion::smpl_skeleton(), c.frames[t]).positions_m; });
}

double lowest_foot_point(const PerJoint<Vec3>& p, int foot) {
  return std::min(p[kLegs[foot].ankle].y, p[kLegs[foot].foot].y);
}

// Gaussian smoothing (sigma in frames), edges clamped.
std::vector<double> gaussian(const std::vector<double>& x, double sigma) {
  if (sigma <= 0 || x.size() < 2) return x;
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<double> w(2 * r + 1);
  double sum = 0;
  for (int k = -r; k <= r; ++k) sum += w[k + r] = std::exp(-0.5 * k * k / (sigma * sigma));
  for (auto& v : w) v /= sum;
  const int n = static_cast<int>(x.size());
  std::vector<double> y(x.size(), 0.0);
  for (int i = 0; i < n; ++i)
    for (int k = -r; k <= r; ++k) y[i] += w[k + r] * x[std::clamp(i + k, 0, n - 1)];
  return y;
}

// Smooths x while keeping it >= bound: alternate Gaussian smoothing and the bound (a few rounds).
std::vector<double> smooth_above(std::vector<double> x, const std::vector<double>& bound, double sigma) {
  for (size_t i = 0; i < x.size(); ++i) x[i] = std::max(x[i], bound[i]);
  for (int round = 0; round < 6; ++round) {
    x = gaussian(x, sigma);
    for (size_t i = 0; i < x.size(); ++i) x[i] = std::max(x[i], bound[i]);
  }
  return x;
}

// C2 blend (Perlin's smootherstep, 6u^5 - 15u^4 + 10u^3): no acceleration jump at its ends.
// Raises x (never lowers it) until |x(t+1) - x(t)| <= step everywhere: a forward pass limits the
// falls, a backward pass the rises (each keeps what the other ensured).
void rate_limit_up(std::vector<double>& x, double step) {
  for (size_t t = 1; t < x.size(); ++t) x[t] = std::max(x[t], x[t - 1] - step);
  for (size_t t = x.size() - 1; t-- > 0;) x[t] = std::max(x[t], x[t + 1] - step);
}

double smoothstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (u * (6 * u - 15) + 10);
}

// Values within the limits are kept exactly except within a few widths of a limit.
double soft_clamp(double x, double lo, double hi, double w) {
  // Smooth saturation: softplus on each side, shifted so that it is the identity far inside.
  auto sp = [w](double z) { return z > 30 * w ? z : w * std::log1p(std::exp(z / w)); };
  double y = lo + sp(x - lo);
  y = hi - sp(hi - y);
  return y;
}

// ---- 1. Knees. ----
int limit_knees(MotionClip& c, const CleanupOptions& o) {
  int limited = 0;
  const double lo = o.knee_min_flexion_deg * kDeg, hi = o.knee_max_flexion_deg * kDeg;
  const double w = o.knee_soft_width_deg * kDeg, max_swing = o.knee_max_swing_deg * kDeg;
  // The flexion of the previous frame, per leg, before limiting, on the branch chosen for it.
  double previous[2] = {0, 0};
  bool have_previous = false;
  for (auto& f : c.frames) {
    bool any = false;
    for (int side = 0; side < 2; ++side) {
      const Leg& leg = kLegs[side];
      Quat& q = f.local_rotations[leg.knee];
      KneeAngles k = knee_angles(q);
      // Outside the limits the angle's branch is ambiguous near +-180 degrees (a knee bent
      // 180 degrees backwards is also 180 forwards): keep the branch continuous with the previous
      // frame, so that such a knee is limited to the same side in every frame instead of flipping
      // between straight and folded. Continuity is kept within half a turn beyond either limit
      // ([lo - 180, hi + 180] degrees), so a knee that keeps turning does not wind up: past that
      // it takes the nearer limit again. The first frame takes the angle in (-180, 180].
      if (have_previous && (k.flexion_rad < lo || k.flexion_rad > hi)) {
        const double unwrapped = previous[side] + std::remainder(k.flexion_rad - previous[side], 2 * M_PI);
        if (unwrapped >= lo - M_PI && unwrapped <= hi + M_PI) k.flexion_rad = unwrapped;
      }
      previous[side] = k.flexion_rad;
      Quat s = k.swing.w < 0 ? motion::negated(k.swing) : k.swing;
      const double swing = 2 * std::acos(std::clamp(s.w, -1.0, 1.0));
      if (k.flexion_rad < lo || k.flexion_rad > hi || swing > max_swing) any = true;
      // Only touch what is near or past a limit, so that the rest stays bit-exact.
      const bool near_flex = k.flexion_rad < lo + 10 * w || k.flexion_rad > hi - 10 * w;
      const bool near_swing = swing > max_swing - 10 * w;
      if (!near_flex && !near_swing) continue;
      const double flex = near_flex ? soft_clamp(k.flexion_rad, lo, hi, w) : k.flexion_rad;
      if (near_swing && swing > 1e-12) {
        const double limited_swing = soft_clamp(swing, -1.0, max_swing, w);
        s = motion::slerp(Quat::identity(), s, limited_swing / swing);
      }
      q = knee_rotation(flex, s);
    }
    have_previous = true;
    limited += any;
  }
  return limited;
}

// ---- 2. Grounding. ----
struct GroundResult {
  std::vector<double> offset;
  int jumps = 0;
};

GroundResult ground_offsets(const MotionClip& c, const std::vector<PerJoint<Vec3>>& p, const CleanupOptions& o) {
  // Worked on the pelvis height above the lower foot, H = pelvis - lowest foot point, which does
  // not depend on the root's own height (a root 100 m below the floor, or one jumping between
  // frames, gives the same H): the result's pelvis height Y is H smoothed from above (Y >= H: no
  // foot below the floor; Y = H: the lower foot on it), and the offset is Y - pelvis.
  const int n = c.num_frames();
  std::vector<double> low(n), pelvis(n), bound(n), target(n);
  for (int t = 0; t < n; ++t) {
    low[t] = std::min(lowest_foot_point(p[t], 0), lowest_foot_point(p[t], 1));
    pelvis[t] = p[t][0].y;
    bound[t] = o.floor_height_m + pelvis[t] - low[t];
    target[t] = bound[t];
  }
  // Jumps: the lower foot above the local floor (the running minimum of the lowest foot point
  // over +-jump_max_s) by jump_min_height_m for jump_min_s .. jump_max_s, while the pelvis rises.
  GroundResult g;
  const int win = std::max(1, static_cast<int>(std::lround(o.jump_max_s * c.fps)));
  std::vector<double> local_floor(n);
  for (int t = 0; t < n; ++t) {
    double m = low[t];
    for (int k = std::max(0, t - win); k <= std::min(n - 1, t + win); ++k) m = std::min(m, low[k]);
    local_floor[t] = m;
  }
  for (int t = 0; t < n;) {
    if (low[t] - local_floor[t] < o.jump_min_height_m) {
      ++t;
      continue;
    }
    int e = t;
    while (e + 1 < n && low[e + 1] - local_floor[e + 1] >= o.jump_min_height_m) ++e;
    const double len_s = (e - t + 1) / c.fps;
    const int a = t - 1, b = e + 1;  // take-off and landing frames (on the floor)
    double rise = 0;
    for (int k = t; k <= e; ++k) rise = std::max(rise, low[k] - local_floor[k]);
    if (a >= 0 && b < n && len_s >= o.jump_min_s && len_s <= o.jump_max_s && rise <= o.jump_max_height_m) {
      double peak = pelvis[a];
      for (int k = t; k <= e; ++k) peak = std::max(peak, pelvis[k]);
      // Ballistic: over a flight of T = (b - a) / fps the pelvis falls with g, so its second
      // difference y_a - 2 y_mid + y_b is -g T^2 / 4; a jump needs half to twice that.
      const double T = (b - a) / c.fps, want = 9.81 * T * T / 4;
      const double bend = -(pelvis[a] - 2 * pelvis[(a + b) / 2] + pelvis[b]);
      if (peak - pelvis[a] >= o.jump_min_pelvis_rise_m && bend >= 0.5 * want && bend <= 2 * want) {
        ++g.jumps;
        // In flight the offset goes linearly from take-off to landing: the flight is kept.
        const double oa = bound[a] - pelvis[a], ob = bound[b] - pelvis[b];
        for (int k = t; k <= e; ++k) target[k] = pelvis[k] + oa + (ob - oa) * (k - a) / double(b - a);
      }
    }
    t = e + 1;
  }
  std::vector<double> y = smooth_above(target, bound, o.ground_smooth_sigma_s * c.fps);
  // The pelvis rises and falls no faster than ground_max_speed_mps (raising only: the feet stay
  // above the floor), then a last smoothing from above.
  rate_limit_up(y, o.ground_max_speed_mps / c.fps);
  y = smooth_above(y, y, o.ground_smooth_sigma_s * c.fps);
  g.offset.resize(n);
  for (int t = 0; t < n; ++t) g.offset[t] = y[t] - pelvis[t];
  return g;
}

// ---- 4. Locking. ----
struct FootLock {
  std::vector<double> weight;  // 0..1: how much of the frame's ankle target is the lock
  std::vector<Vec3> position;  // locked ankle position (valid where weight > 0)
  std::vector<Quat> rotation;  // locked ankle world rotation
  std::vector<double> step;    // 0..1: a re-plant in progress (the lift's shape)
};

Quat mean_rotation(const Quat* qs, const double* w, size_t count) {
  Quat s{0, 0, 0, 0};
  for (size_t i = 0; i < count; ++i) {
    const Quat q = motion::dot(qs[i], qs[0]) < 0 ? motion::negated(qs[i]) : qs[i];
    s = {s.x + w[i] * q.x, s.y + w[i] * q.y, s.z + w[i] * q.z, s.w + w[i] * q.w};
  }
  return motion::normalized(s);
}
Quat mean_rotation(const std::vector<Quat>& qs, const std::vector<double>& w) {
  return mean_rotation(qs.data(), w.data(), qs.size());
}

// Contacts of one foot -> per-frame lock targets. Each contact holds the foot at its mean
// position (on the floor) and mean orientation; its weight is 1 during the contact and a
// smoothstep over lock_blend_s before and after. Overlapping weights (a re-plant: the next
// contact of the same foot right after) are normalised, so the target moves continuously from
// one planted position to the next, and the foot is lifted by step_height_m (4 wA wB) on the way.
FootLock plan_lock(const MotionClip& c, const std::vector<PerJoint<Vec3>>& p, const std::vector<FootContact>& contacts,
                   int foot, const CleanupOptions& o, int workers) {
  const int n = c.num_frames();
  const Leg& leg = kLegs[foot];
  const auto& sk = motion::smpl_skeleton();
  const int blend = std::max(1, static_cast<int>(std::lround(o.lock_blend_s * c.fps)));
  std::vector<double> wsum(n, 0.0), wmax2(n, 0.0), wmax(n, 0.0);
  std::vector<Vec3> psum(n);
  // Each contact's held pose, then the per-frame (rotation, weight) lists in one flat array
  // (frame t's at [start[t], start[t + 1]), in contact order): a 1-hour dance would otherwise
  // hold 2 x 216 000 small vectors.
  struct Held {
    Quat rot;
    Vec3 pos;
    int first, last;
  };
  std::vector<FootContact> own;
  for (const FootContact& ct : contacts)
    if (ct.foot == foot) own.push_back(ct);
  std::vector<Held> held(own.size());
  // Each contact's held pose on its own (a contact is some 30-60 frames' work).
  constexpr int kMinContactsPerWorker = 8;
  for_frames(
      static_cast<int>(own.size()), workers,
      [&](int i) {
        const FootContact& ct = own[static_cast<std::size_t>(i)];
        std::vector<Quat> qs;
        std::vector<double> ones;
        Vec3 mean{};
        for (int t = ct.first_frame; t <= ct.last_frame; ++t) {
          qs.push_back(motion::forward_kinematics(sk, c.frames[t]).rotations[leg.ankle]);
          ones.push_back(1.0);
          mean += p[t][leg.ankle];
        }
        mean = mean / static_cast<double>(qs.size());
        const Quat rot = mean_rotation(qs, ones);
        // The lowest point of the held foot on the floor.
        const Vec3 toe = motion::rotate(rot, sk.rest_offsets_m[leg.foot]);
        held[static_cast<std::size_t>(i)] = {rot, Vec3{mean.x, o.floor_height_m + std::max(0.0, -toe.y), mean.z},
                                             ct.first_frame, ct.last_frame};
      },
      kMinContactsPerWorker);
  auto weight = [&](const Held& h, int t) {
    double w = 1;
    if (t < h.first) w = smoothstep(double(t - (h.first - blend)) / blend);
    if (t > h.last) w = smoothstep(double(h.last + blend - t) / blend);
    return w;
  };
  std::vector<int> start(static_cast<size_t>(n) + 1, 0);
  for (const Held& h : held)
    for (int t = std::max(0, h.first - blend); t <= std::min(n - 1, h.last + blend); ++t)
      if (weight(h, t) > 0) ++start[static_cast<size_t>(t) + 1];
  for (int t = 0; t < n; ++t) start[static_cast<size_t>(t) + 1] += start[static_cast<size_t>(t)];
  std::vector<Quat> rots(static_cast<size_t>(start[static_cast<size_t>(n)]));
  std::vector<double> rw(rots.size());
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (const Held& h : held) {
    for (int t = std::max(0, h.first - blend); t <= std::min(n - 1, h.last + blend); ++t) {
      const double w = weight(h, t);
      if (w <= 0) continue;
      wsum[t] += w;
      psum[t] += h.pos * w;
      rots[static_cast<size_t>(fill[t])] = h.rot;
      rw[static_cast<size_t>(fill[t]++)] = w;
      if (w > wmax[t])
        wmax2[t] = wmax[t], wmax[t] = w;
      else if (w > wmax2[t])
        wmax2[t] = w;
    }
  }
  FootLock L{std::vector<double>(n, 0.0), std::vector<Vec3>(n), std::vector<Quat>(n), std::vector<double>(n, 0.0)};
  for (int t = 0; t < n; ++t) {
    if (wsum[t] <= 0) continue;
    L.weight[t] = std::min(1.0, wsum[t]);
    L.position[t] = psum[t] / wsum[t];
    L.step[t] = std::min(1.0, 4 * wmax[t] * wmax2[t]);
    const size_t a = static_cast<size_t>(start[static_cast<size_t>(t)]);
    L.rotation[t] =
        mean_rotation(rots.data() + a, rw.data() + a, static_cast<size_t>(start[static_cast<size_t>(t) + 1]) - a);
  }
  return L;
}

}  // namespace

void CleanupOptions::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw usage_error("cleanup options: ", what);
  };
  need(std::isfinite(floor_height_m), "floor_height_m must be finite");
  need(knee_min_flexion_deg >= -30 && knee_min_flexion_deg < knee_max_flexion_deg && knee_max_flexion_deg <= 180,
       "knee flexion limits must satisfy -30 <= min < max <= 180 degrees");
  need(knee_max_swing_deg >= 0 && knee_max_swing_deg <= 90, "knee_max_swing_deg must be in [0, 90]");
  need(knee_soft_width_deg > 0 && knee_soft_width_deg <= 20, "knee_soft_width_deg must be in (0, 20]");
  need(ground_smooth_sigma_s >= 0 && ground_smooth_sigma_s <= 1, "ground_smooth_sigma_s must be in [0, 1]");
  need(ground_max_speed_mps > 0 && ground_max_speed_mps <= 100, "ground_max_speed_mps must be in (0, 100]");
  need(jump_min_height_m > 0 && jump_min_pelvis_rise_m >= 0 && jump_max_height_m >= jump_min_height_m,
       "jump heights: 0 < jump_min_height_m <= jump_max_height_m, jump_min_pelvis_rise_m >= 0");
  need(jump_min_s > 0 && jump_min_s <= jump_max_s && jump_max_s <= 5, "jump durations: 0 < min <= max <= 5 s");
  need(contact_height_on_m > 0 && contact_height_on_m <= contact_height_off_m && contact_height_off_m <= 0.5,
       "contact heights: 0 < on <= off <= 0.5 m");
  need(contact_speed_on_mps > 0 && contact_speed_on_mps <= contact_speed_off_mps && contact_speed_off_mps <= 20,
       "contact speeds: 0 < on <= off <= 20 m/s");
  need(contact_min_s >= 0 && contact_min_s <= 5, "contact_min_s must be in [0, 5]");
  need(contact_max_drift_m > 0 && contact_max_drift_m <= 5, "contact_max_drift_m must be in (0, 5]");
  need(step_height_m >= 0 && step_height_m <= 0.5, "step_height_m must be in [0, 0.5]");
  need(lock_blend_s > 0 && lock_blend_s <= 2, "lock_blend_s must be in (0, 2]");
  need(max_leg_extension > 0.5 && max_leg_extension <= 1, "max_leg_extension must be in (0.5, 1]");
  need(pelvis_smooth_sigma_s >= 0 && pelvis_smooth_sigma_s <= 1, "pelvis_smooth_sigma_s must be in [0, 1]");
}

FootTrack foot_track(const std::vector<PerJoint<Vec3>>& p, int foot, double fps, double floor_height_m) {
  const int n = static_cast<int>(p.size());
  const Leg& leg = kLegs[foot];
  FootTrack tr{std::vector<double>(n), std::vector<double>(n, 0.0)};
  auto hs = [&](int j, int t) {
    const int a = std::max(0, t - 1), b = std::min(n - 1, t + 1);
    if (a == b) return 0.0;
    const Vec3 d = p[b][j] - p[a][j];
    return std::hypot(d.x, d.z) * fps / (b - a);
  };
  for (int t = 0; t < n; ++t) {
    const bool ankle_low = p[t][leg.ankle].y < p[t][leg.foot].y;
    tr.height_m[t] = lowest_foot_point(p[t], foot) - floor_height_m;
    tr.hspeed_mps[t] = hs(ankle_low ? leg.ankle : leg.foot, t);
  }
  return tr;
}

std::vector<FootContact> detect_contacts(const FootTrack& tr, const FootTrack& other, const std::vector<Vec3>& hip_xz,
                                         int foot, double fps, const CleanupOptions& o) {
  std::vector<FootContact> out;
  const int n = static_cast<int>(tr.height_m.size());
  const int min_len = std::max(1, static_cast<int>(std::lround(o.contact_min_s * fps)));
  bool on = false;
  int start = 0;
  for (int t = 0; t <= n; ++t) {
    bool end_here = t == n;
    if (t < n) {
      const double h = tr.height_m[t], v = tr.hspeed_mps[t];
      // The support foot: the lower one (the body stands on it unless it flies).
      const bool support = other.height_m.empty() || h <= other.height_m[t];
      if (!on) {
        if (h < o.contact_height_on_m && (v < o.contact_speed_on_mps || support)) on = true, start = t;
        continue;
      }
      const Vec3 drift = hip_xz[t] - hip_xz[start];
      const bool drifted = std::hypot(drift.x, drift.z) > o.contact_max_drift_m;
      end_here = h > o.contact_height_off_m || (v > o.contact_speed_off_mps && !support) || drifted;
      if (!end_here) continue;
    }
    if (on) {
      if (t - start >= min_len) out.push_back({foot, start, t - 1});
      on = false;
    }
  }
  return out;
}

std::vector<FootContact> detect_contacts(const FootTrack& track, int foot, double fps, const CleanupOptions& o) {
  std::vector<Vec3> still(track.height_m.size());
  return detect_contacts(track, FootTrack{}, still, foot, fps, o);
}

namespace {

// ---- 3 and 4. Contacts and locking: the planted feet held by IK on the legs, the pelvis moved
// where the legs cannot reach (smoothed). `p` (the frames' joint positions) is updated.
void lock_feet(MotionClip& c, std::vector<PerJoint<Vec3>>& p, CleanupReport& report, const CleanupOptions& o,
               int workers) {
  const int n = c.num_frames();
  // 3. Contacts (the tracks freed before the locking's arrays exist: 7 MB for a 1-hour dance).
  {
    const FootTrack tracks[2] = {foot_track(p, 0, c.fps, o.floor_height_m), foot_track(p, 1, c.fps, o.floor_height_m)};
    for (int foot = 0; foot < 2; ++foot) {
      std::vector<Vec3> hip(n);
      for (int t = 0; t < n; ++t) hip[t] = p[t][kLegs[foot].hip];
      const auto cs = detect_contacts(tracks[foot], tracks[1 - foot], hip, foot, c.fps, o);
      report.contacts.insert(report.contacts.end(), cs.begin(), cs.end());
    }
  }
  // 4. Locking: targets, the pelvis moves the legs cannot absorb (smoothed), then IK.
  FootLock locks[2] = {plan_lock(c, p, report.contacts, 0, o, workers),
                       plan_lock(c, p, report.contacts, 1, o, workers)};
  // A re-planted foot is lifted (step_height_m) only while the other foot stands (fully locked,
  // not re-planting itself): the body never loses its support for a step.
  for (int foot = 0; foot < 2; ++foot) {
    const FootLock& other = locks[1 - foot];
    for (int t = 0; t < n; ++t) {
      const double stand = std::clamp(other.weight[t] - other.step[t], 0.0, 1.0);
      locks[foot].position[t].y += o.step_height_m * locks[foot].step[t] * stand;
    }
  }
  LegIkOptions ik;
  ik.min_flexion_rad = o.knee_min_flexion_deg * kDeg;
  ik.max_flexion_rad = o.knee_max_flexion_deg * kDeg;
  ik.max_extension = o.max_leg_extension;
  const auto& sk = motion::smpl_skeleton();
  auto target_of = [&](int foot, int t, const PerJoint<Vec3>& pt) {
    const double w = locks[foot].weight[t];
    const Vec3 a = pt[kLegs[foot].ankle];
    return a + (locks[foot].position[t] - a) * w;
  };
  std::vector<Vec3> shift(n);
  for (int round = 0; round < 2; ++round) {
    std::vector<Vec3> need(n);
    for_frames(n, workers, [&](int t) {
      if (locks[0].weight[t] <= 0 && locks[1].weight[t] <= 0) return;
      motion::Pose pose = c.frames[t];
      pose.root_translation_m += shift[t];
      const auto pt = motion::forward_kinematics(sk, pose).positions_m;
      Vec3 d{};
      for (int it = 0; it < 4; ++it) {
        Vec3 step{};
        for (int foot = 0; foot < 2; ++foot) {
          if (locks[foot].weight[t] <= 0) continue;
          const Reach reach = leg_reach(pose, kLegs[foot], ik);
          const Vec3 hip = pt[kLegs[foot].hip] + d;
          const Vec3 to = target_of(foot, t, p[t]) - hip;
          const double dist = motion::norm(to);
          const double hi = o.max_leg_extension * reach.max_m * 0.999, lo = reach.min_m * 1.001;
          if (dist > hi && dist > 1e-9)
            step += to * ((dist - hi) / dist);
          else if (dist < lo && dist > 1e-9)
            step += to * ((dist - lo) / dist);
        }
        if (motion::norm(step) < 1e-6) break;
        d += step * 0.7;
      }
      need[t] = d;
    });
    // Smooth each component; where smoothing lowered a peak, the next round adds the rest.
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> v(n);
      for (int t = 0; t < n; ++t) v[t] = axis == 0 ? need[t].x : axis == 1 ? need[t].y : need[t].z;
      v = gaussian(v, o.pelvis_smooth_sigma_s * c.fps);
      for (int t = 0; t < n; ++t) (axis == 0 ? shift[t].x : axis == 1 ? shift[t].y : shift[t].z) += v[t];
    }
  }
  for (int t = 0; t < n; ++t) report.max_pelvis_shift_m = std::max(report.max_pelvis_shift_m, motion::norm(shift[t]));
  for_frames(n, workers, [&](int t) {
    motion::Pose& pose = c.frames[t];
    pose.root_translation_m += shift[t];
    for (int foot = 0; foot < 2; ++foot) {
      const double w = locks[foot].weight[t];
      if (w <= 0) continue;
      const auto wp = motion::forward_kinematics(sk, pose);
      const Quat rot = motion::slerp(wp.rotations[kLegs[foot].ankle], locks[foot].rotation[t], w);
      solve_leg(pose, kLegs[foot], target_of(foot, t, p[t]), &rot, ik);
    }
  });
  positions(c, workers, p);  // in place (a second array would be 124 MB for a 1-hour dance)
}

// ---- 5. Floor pass: lift what the locking left below the floor (`p`: the frames' positions).
void floor_pass(MotionClip& c, const std::vector<PerJoint<Vec3>>& p, CleanupReport& report, const CleanupOptions& o) {
  const int n = c.num_frames();
  std::vector<double> bound(n), zero(n, 0.0);
  bool any = false;
  for (int t = 0; t < n; ++t) {
    bound[t] = std::max(0.0, o.floor_height_m - std::min(lowest_foot_point(p[t], 0), lowest_foot_point(p[t], 1)));
    any = any || bound[t] > 1e-4;
  }
  if (any) {
    auto lift = smooth_above(zero, bound, o.ground_smooth_sigma_s * c.fps);
    rate_limit_up(lift, o.ground_max_speed_mps / c.fps);
    lift = smooth_above(lift, lift, o.ground_smooth_sigma_s * c.fps);
    for (int t = 0; t < n; ++t) {
      c.frames[t].root_translation_m.y += lift[t];
      report.max_lift_m = std::max(report.max_lift_m, lift[t]);
    }
  }
}

}  // namespace

CleanupResult clean_motion(const MotionClip& in, const CleanupOptions& o, int workers) {
  return clean_motion(MotionClip(in), o, workers);
}

CleanupResult clean_motion(MotionClip&& in, const CleanupOptions& o, int workers) {
  if (workers < 0) throw internal_error("clean_motion: ", workers, " workers");
  if (workers == 0) workers = hardware_workers(4);
  o.validate();
  in.validate("cleanup input");
  CleanupResult r{std::move(in), {}};
  MotionClip& c = r.clip;
  const int n = c.num_frames();
  if (n < 3) return r;

  // 1. Knee limits.
  if (o.limit_knees) r.report.knee_frames_limited = limit_knees(c, o);

  // 2. Grounding.
  std::vector<PerJoint<Vec3>> p;
  positions(c, workers, p);
  if (o.ground) {
    const GroundResult g = ground_offsets(c, p, o);
    r.report.jumps = g.jumps;
    r.report.ground_offset_min_m = *std::min_element(g.offset.begin(), g.offset.end());
    r.report.ground_offset_max_m = *std::max_element(g.offset.begin(), g.offset.end());
    for (int t = 0; t < n; ++t) {
      c.frames[t].root_translation_m.y += g.offset[t];
      for (auto& q : p[t]) q.y += g.offset[t];
    }
  }

  if (o.lock_feet) lock_feet(c, p, r.report, o, workers);  // 3, 4
  if (o.ground) floor_pass(c, p, r.report, o);             // 5
  for (auto& f : c.frames)
    for (auto& q : f.local_rotations) q = motion::normalized(q);
  c.canonicalize_signs();
  return r;
}

Jerk joint_jerk(const MotionClip& clip, double fps) {
  Jerk j;
  if (clip.num_frames() < 2) return j;
  const MotionClip c = clip.fps == fps ? clip : clip.resampled(fps);
  const auto p = motion::joint_positions(motion::smpl_skeleton(), c);
  const int n = static_cast<int>(p.size());
  if (n < 4) return j;
  double sum = 0;
  long count = 0;
  for (int t = 0; t + 3 < n; ++t) {
    double frame_mean = 0;
    for (int k = 0; k < motion::kNumJoints; ++k) {
      const Vec3 d = p[t + 3][k] - p[t + 2][k] * 3.0 + p[t + 1][k] * 3.0 - p[t][k];
      const double v = motion::norm(d) * fps * fps * fps;
      sum += v;
      frame_mean += v / motion::kNumJoints;
      ++count;
    }
    j.max = std::max(j.max, frame_mean);
  }
  j.mean = sum / count;
  return j;
}

}  // namespace df::cleanup
