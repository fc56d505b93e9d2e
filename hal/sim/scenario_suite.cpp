#include "hal/sim/scenario_suite.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>

namespace fovea::hal::sim {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = std::numbers::pi / 180.0;

// Uniform draws from the engine's raw 64-bit output: std::uniform_real_distribution is
// implemented differently by libstdc++, libc++ and MSVC, so it would not give one suite.
class Draw {
 public:
  explicit Draw(std::uint64_t seed) : engine_(seed) {}
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int integer(int lo, int hi) {  // [lo, hi]
    return std::min(hi, lo + static_cast<int>(uniform() * (hi - lo + 1)));
  }
  bool chance(double p) { return uniform() < p; }
  template <class T>
  const T& pick(const std::vector<T>& from) {
    return from[static_cast<std::size_t>(integer(0, static_cast<int>(from.size()) - 1))];
  }

 private:
  std::mt19937_64 engine_;
};

// SplitMix64's finaliser: scenario seeds of neighbouring indices share no low-bit structure.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// The model holds the values as written (4 decimals), so the file and the model agree exactly.
double q(double v) {
  const double r = std::round(v * 1e4) / 1e4;
  return r == 0 ? 0.0 : r;  // no "-0"
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f", q(v));
  std::string s = buf;
  while (s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  return s;
}

double& field_of(Direction& d, int field) {
  return field == 0 ? d.azimuth_deg : field == 1 ? d.elevation_deg : d.range_m;
}

double angle_between_deg(const Direction& a, const Direction& b) {
  const Eigen::Vector3d u = point_from_direction({a.azimuth_deg, a.elevation_deg, 1.0});
  const Eigen::Vector3d v = point_from_direction({b.azimuth_deg, b.elevation_deg, 1.0});
  return std::acos(std::clamp(u.dot(v), -1.0, 1.0)) / kDeg;
}

// Half the angular diagonal of a plane of w x h at range r.
double half_extent_deg(double w, double h, double r) {
  return std::atan(0.5 * std::hypot(w, h) / r) / kDeg;
}

// How far from (az, el) along (c, s) the point may go and stay within |az| <= a, |el| <= e.
double room_along(double az, double el, double c, double s, double a, double e) {
  double t = 1e9;
  if (std::abs(c) > 1e-9) t = std::min(t, ((c > 0 ? a : -a) - az) / c);
  if (std::abs(s) > 1e-9) t = std::min(t, ((s > 0 ? e : -e) - el) / s);
  return std::max(0.0, t);
}

struct TargetPlan {
  double az_limit, el_limit;  // for the base path (steps and ramps), oscillations excluded
};

// Sinusoids and a random walk first: their amplitude is the margin the base path must keep from
// the limits.
TargetPlan add_oscillations(Draw& draw, const SuiteOptions& o, double duration, SuiteObject& target,
                            double& pursuit_peak) {
  double amplitude[2] = {0, 0};
  if (draw.chance(0.55)) {
    const double period = q(draw.uniform(1.5, 5));
    const double speed = draw.uniform(10, o.max_pursuit_deg_s);
    const double a = speed * period / (2 * std::numbers::pi);
    const int which = draw.integer(0, 2);  // azimuth, elevation, both (an ellipse)
    amplitude[0] = which != 1 ? q(std::min(a, 8.0)) : 0;
    amplitude[1] = which != 0 ? q(std::min(a * (which == 2 ? draw.uniform(0.4, 1) : 1), 5.0)) : 0;
    // A sinusoid that starts late starts at its zero crossing (phase 0 or 180): any other phase
    // would be a jump at its start. The ellipse has a non-zero field at any phase: from t = 0.
    const bool late = which != 2 && draw.chance(0.5);
    const double start = late ? q(draw.uniform(0.5, 2)) : 0;
    const double phase = late ? (draw.chance(0.5) ? 0 : 180) : q(draw.uniform(0, 360));
    for (int f = 0; f < 2; ++f) {
      if (amplitude[f] == 0) continue;
      SuiteOscillation s;
      s.field = f;
      s.start_s = start;
      s.end_s = duration;
      s.amplitude = amplitude[f];
      s.period_s = period;
      // 90 degrees apart on the two fields: an ellipse, whose peak speed is that of its larger
      // axis.
      s.phase_deg = f == 1 && which == 2 ? q(std::fmod(phase + 90, 360)) : phase;
      target.oscillations.push_back(s);
    }
    pursuit_peak = 2 * std::numbers::pi / period * std::max(amplitude[0], amplitude[1]);
  }
  if (draw.chance(0.4) && duration > 3) {
    SuiteOscillation w;
    w.kind = SuiteOscillation::Kind::random_walk;
    w.field = draw.integer(0, 1);
    w.start_s = q(draw.uniform(0.5, duration - 2.5));
    w.end_s = q(w.start_s + draw.uniform(2, std::min(4.0, duration - w.start_s)));
    w.interval_s = 0.05;
    const double sigma_deg = draw.uniform(0.3, 1.0);  // of the walk's end
    w.step_std = q(sigma_deg / std::sqrt((w.end_s - w.start_s) / w.interval_s));
    target.oscillations.push_back(w);
  }
  TargetPlan p;
  p.az_limit = o.max_target_azimuth_deg - amplitude[0] - walk_bound_deg(target, 0) - 1;
  p.el_limit = o.max_target_elevation_deg - amplitude[1] - walk_bound_deg(target, 1) - 1;
  return p;
}

// Jumps (steps of direction), with ramps (pursuit) in the gaps between them when the scenario's
// pursuit is not a sinusoid; then depth changes on their own timeline.
void add_changes(Draw& draw, const SuiteOptions& o, double duration, const TargetPlan& plan,
                 bool ramp_pursuit, SuiteScenario& s) {
  SuiteObject& target = s.target;
  std::vector<double> jumps;
  if (draw.chance(o.jump_probability)) {
    const int n = draw.integer(1, 3);
    double t = draw.uniform(1.5, 2.5);
    for (int k = 0; k < n && t <= duration - 1.0; ++k) {
      jumps.push_back(q(t));
      t += draw.uniform(std::max(o.min_jump_interval_s, 1.2), 2.5);
    }
  }
  double az = target.start.azimuth_deg, el = target.start.elevation_deg;
  double segment_start = 0;
  for (std::size_t k = 0; k <= jumps.size(); ++k) {
    const double segment_end = k < jumps.size() ? jumps[k] : duration;
    const double ramp_start = q(segment_start + draw.uniform(0.3, 0.5));
    if (ramp_pursuit && segment_end - ramp_start >= 1.2 && draw.chance(0.8)) {
      const double length = q(draw.uniform(0.8, std::min(2.0, segment_end - ramp_start - 0.2)));
      const double heading = draw.uniform(0, 2 * std::numbers::pi);
      const double c = std::cos(heading), sn = std::sin(heading);
      double distance = draw.uniform(10, o.max_pursuit_deg_s) * length;
      distance = std::min(distance, 0.95 * room_along(az, el, c, sn, plan.az_limit, plan.el_limit));
      if (distance >= 1) {
        SuiteChange r;
        r.start_s = ramp_start;
        r.end_s = q(ramp_start + length);
        r.azimuth_deg = az = q(az + distance * c);
        r.elevation_deg = el = q(el + distance * sn);
        target.changes.push_back(r);
        s.pursuit_peak_deg_s = std::max(s.pursuit_peak_deg_s, distance / length);
      }
    }
    if (k == jumps.size()) break;
    // A jump that stays inside the limits: smaller ones if the big one does not fit, and at
    // worst the smallest one towards the middle (the limits leave room for it).
    double size = draw.uniform(o.min_jump_deg, o.max_jump_deg), heading = 0;
    bool fits = false;
    for (int attempt = 0; attempt < 40 && !fits; ++attempt) {
      if (attempt % 10 == 9) size = std::max(o.min_jump_deg, 0.8 * size);
      heading = draw.uniform(0, 2 * std::numbers::pi);
      fits = room_along(az, el, std::cos(heading), std::sin(heading), plan.az_limit,
                        plan.el_limit) >= size;
    }
    if (!fits) {
      size = o.min_jump_deg;
      heading = std::atan2(-el, -az);
    }
    SuiteChange j;
    j.start_s = j.end_s = jumps[k];
    const double new_az = q(az + size * std::cos(heading)),
                 new_el = q(el + size * std::sin(heading));
    s.jump_sizes_deg.push_back(angle_between_deg({az, el, 1}, {new_az, new_el, 1}));
    j.azimuth_deg = az = new_az;
    j.elevation_deg = el = new_el;
    target.changes.push_back(j);
    segment_start = jumps[k];
  }
  s.jump_times_s = jumps;

  const int depth_changes = draw.chance(0.65) ? draw.integer(1, 2) : 0;
  double depth = target.start.range_m, t = draw.uniform(0.5, 2);
  for (int k = 0; k < depth_changes; ++k) {
    const bool ramp = draw.chance(0.6);
    const double end = ramp ? t + draw.uniform(1, 3) : t;
    if (end > duration - 0.3) break;
    double next = depth;
    for (int attempt = 0; attempt < 20 && std::abs(next - depth) < 0.3; ++attempt) {
      next = draw.uniform(o.min_target_depth_m, o.max_target_depth_m);
    }
    SuiteChange d;
    d.start_s = q(t);
    d.end_s = ramp ? q(end) : d.start_s;
    d.depth_m = depth = q(next);
    target.changes.push_back(d);
    t = end + draw.uniform(0.5, 2);
  }
  std::stable_sort(
      target.changes.begin(), target.changes.end(),
      [](const SuiteChange& a, const SuiteChange& b) { return a.start_s < b.start_s; });
}

std::vector<std::string> distractor_textures(const SuiteOptions& o, const SuiteScenario& s) {
  std::vector<std::string> all;
  for (const auto* list : {&o.target_textures, &o.background_textures}) {
    for (const auto& t : *list) {
      if (t != s.target.texture && t != s.background_texture &&
          std::find(all.begin(), all.end(), t) == all.end()) {
        all.push_back(t);
      }
    }
  }
  return all;
}

void add_distractors(Draw& draw, const SuiteOptions& o, SuiteScenario& s) {
  const int n = draw.integer(0, o.max_distractors);
  const std::vector<std::string> textures = distractor_textures(o, s);
  const Direction& t0 = s.target.start;
  const double nearest = o.distractor_depth_ratio * t0.range_m + 0.05;
  const double farthest = s.background_distance_m - 0.5;
  for (int k = 0; k < n && nearest < farthest && !textures.empty(); ++k) {
    SuiteObject d;
    d.name = "distractor" + std::to_string(k + 1);
    d.texture = draw.pick(textures);
    d.start.range_m = q(draw.uniform(nearest, farthest));
    // 8-20 deg wide wherever it stands: large textured objects that compete with the target.
    d.width_m = q(2 * d.start.range_m * std::tan(draw.uniform(4, 10) * kDeg));
    d.height_m = q(d.width_m * draw.uniform(0.6, 1.2));
    const double clearance = half_extent_deg(s.target.width_m, s.target.height_m, t0.range_m) +
                             half_extent_deg(d.width_m, d.height_m, d.start.range_m) + 3;
    bool placed = false;
    for (int attempt = 0; attempt < 30 && !placed; ++attempt) {
      d.start.azimuth_deg = q(draw.uniform(-30, 30));
      d.start.elevation_deg = q(draw.uniform(-15, 15));
      placed = angle_between_deg(d.start, t0) >= clearance;
    }
    if (!placed) continue;
    if (draw.chance(0.5)) {
      SuiteOscillation m;
      m.field = 0;
      m.end_s = s.duration_s;
      m.amplitude = q(draw.uniform(2, 6));
      m.period_s = q(draw.uniform(2, 6));
      m.phase_deg = q(draw.uniform(0, 360));
      d.oscillations.push_back(m);
    }
    // The target's own motion must not take it behind a distractor: only the occluder hides it,
    // and briefly. Seed 19's 007 stepped its target to a distractor's depth and behind it for
    // 0.65 s, and 030's passed behind one for 0.56 s; such a distractor is left out (its draws
    // made, so the rest of the scenario is drawn as before).
    if (occlusion_s(s, d, o.geometry, 0.01) > 0) continue;
    s.objects.push_back(d);
  }
}

// An object nearer than the target, smaller than its view, crossing the line of sight to its
// centre at t_c by a ramp in azimuth, fast enough to cover it for at most max_occlusion_s. It is
// in the scene only while it crosses: before and after, it waits behind the head (azimuth + 180
// deg), where no camera sees it, and it starts to cross after occluder_clear_s, when the head has
// acquired the target (SuiteOptions).
void add_occluder(Draw& draw, const SuiteOptions& o, SuiteScenario& s) {
  const HeadKinematics kinematics(o.geometry);
  const std::vector<std::string> textures = distractor_textures(o, s);
  for (int attempt = 0; attempt < 10; ++attempt) {
    const double t_c = draw.uniform(1.5, s.duration_s - 1.5);
    bool near_jump = false;
    for (double j : s.jump_times_s) near_jump |= std::abs(j - t_c) < 0.7;
    if (near_jump) continue;
    const Direction tc = nominal_at(s.target, t_c);
    const double depth = draw.uniform(0.35, 0.7) * tc.range_m;
    if (depth < 0.3) continue;
    const Eigen::Vector3d target = point_from_direction(tc);
    const Fixation fix = kinematics.fixation(target);
    const Eigen::Vector3d eyes =
        0.5 * (kinematics.camera_pose(fix.joints_deg, true).translation() +
               kinematics.camera_pose(fix.joints_deg, false).translation());
    // On the line from between the eyes to the target's centre, `depth` from the base origin.
    double lo = 0, hi = 1;
    for (int i = 0; i < 50; ++i) {
      const double mid = 0.5 * (lo + hi);
      ((eyes + mid * (target - eyes)).norm() < depth ? lo : hi) = mid;
    }
    const Direction on_line = direction_from_point(eyes + lo * (target - eyes));
    const double target_view_deg =
        2 * std::atan(0.5 * std::min(s.target.width_m, s.target.height_m) / tc.range_m) / kDeg;
    const double view_deg = draw.uniform(0.3, 0.6) * target_view_deg;
    SuiteObject occ;
    occ.name = "occluder";
    occ.texture = draw.pick(textures);
    occ.width_m = q(2 * on_line.range_m * std::tan(0.5 * view_deg * kDeg));
    occ.height_m = q(occ.width_m * draw.uniform(0.8, 1.0));
    const double cover_s = draw.uniform(0.1, 0.6 * o.max_occlusion_s);
    const double speed = std::max(view_deg / cover_s, 20.0);
    const double sweep = 25 + view_deg, half_s = sweep / speed, side = draw.chance(0.5) ? 1 : -1;
    if (q(t_c - half_s) < o.occluder_clear_s || t_c + half_s > s.duration_s) continue;
    const double behind = on_line.azimuth_deg + (on_line.azimuth_deg > 0 ? -180 : 180);
    occ.start = {q(behind), q(on_line.elevation_deg), q(on_line.range_m)};
    SuiteChange enter, cross, leave;
    enter.start_s = enter.end_s = cross.start_s = q(t_c - half_s);
    enter.azimuth_deg = q(on_line.azimuth_deg - side * sweep);
    cross.end_s = leave.start_s = leave.end_s = q(t_c + half_s);
    cross.azimuth_deg = q(on_line.azimuth_deg + side * sweep);
    leave.azimuth_deg = occ.start.azimuth_deg;
    occ.changes = {enter, cross, leave};
    const double covered = occlusion_s(s, occ, o.geometry);
    // The target moves meanwhile: keep the crossing only if it does cover the centre, briefly.
    if (covered > 0 && covered <= 0.85 * o.max_occlusion_s) {
      s.objects.push_back(occ);
      s.has_occluder = true;
      return;
    }
  }
}

void add_head(Draw& draw, const SuiteOptions& o, SuiteScenario& s) {
  const HeadKinematics kinematics(o.geometry);
  const Direction& t0 = s.target.start;
  const double offset = draw.uniform(o.min_gaze_offset_deg, o.max_gaze_offset_deg);
  Direction gaze;
  for (int attempt = 0; attempt < 40; ++attempt) {
    const double heading = draw.uniform(0, 2 * std::numbers::pi);
    gaze.azimuth_deg = t0.azimuth_deg + offset * std::cos(heading);
    gaze.elevation_deg = t0.elevation_deg + offset * std::sin(heading);
    if (std::abs(gaze.elevation_deg) <= 24 && std::abs(gaze.azimuth_deg) <= 50) break;
  }
  // Off the target in direction, and verged for another depth, as a head that looked elsewhere.
  gaze.range_m = draw.uniform(o.min_fixation_depth_m, o.max_fixation_depth_m);
  s.gaze_point = gaze;
  const Fixation fix = kinematics.fixation(point_from_direction(gaze));
  const auto& j = fix.joints_deg;
  s.has_head = o.start_pose;
  s.pan_deg = q(j[index(Joint::pan)]);
  s.tilt_deg = q(j[index(Joint::tilt)]);
  s.version_deg = q(0.5 * (j[index(Joint::left_eye)] + j[index(Joint::right_eye)]));
  s.vergence_deg = q(j[index(Joint::left_eye)] - j[index(Joint::right_eye)]);
}

void describe(const SuiteOptions& o, SuiteScenario& s) {
  std::ostringstream d;
  d.setf(std::ios::fixed);
  d.precision(1);
  if (s.jump_sizes_deg.empty()) {
    d << "no jumps";
  } else {
    d << "jumps " << s.jump_sizes_deg.size() << " (";
    for (std::size_t i = 0; i < s.jump_sizes_deg.size(); ++i) {
      d << (i ? ", " : "") << s.jump_sizes_deg[i];
    }
    d << " deg)";
  }
  d.precision(0);
  if (s.pursuit_peak_deg_s > 0) d << ", pursuit " << s.pursuit_peak_deg_s << " deg/s";
  d.precision(1);
  d << ", depth " << s.target.start.range_m;
  for (const SuiteChange& c : s.target.changes) {
    if (!std::isnan(c.depth_m)) d << "->" << c.depth_m;
  }
  d << " m";
  for (const SuiteOscillation& w : s.target.oscillations) {
    if (w.kind == SuiteOscillation::Kind::random_walk) d << ", random walk";
  }
  const std::size_t distractors = s.objects.size() - (s.has_occluder ? 1 : 0);
  std::size_t moving = 0;
  for (std::size_t i = 0; i < distractors; ++i) moving += !s.objects[i].oscillations.empty();
  d << ", " << distractors << (distractors == 1 ? " distractor" : " distractors");
  if (moving > 0) d << " (" << moving << " moving)";
  if (s.has_occluder) {
    d.precision(2);
    d << ", occluder " << occlusion_s(s, s.objects.back(), o.geometry) << " s";
  }
  d.precision(1);
  if (s.has_head) d << ", start " << angle_between_deg(s.gaze_point, s.target.start) << " deg off";
  s.description = d.str();
}

void write_object(std::ostream& x, const SuiteObject& o) {
  const bool target = o.name.empty();
  x << "  <" << (target ? "target" : "object");
  if (!target) x << " name=\"" << o.name << "\"";
  x << " texture=\"" << o.texture << "\" width_m=\"" << num(o.width_m) << "\" height_m=\""
    << num(o.height_m) << "\"\n      azimuth_deg=\"" << num(o.start.azimuth_deg)
    << "\" elevation_deg=\"" << num(o.start.elevation_deg) << "\" depth_m=\""
    << num(o.start.range_m) << "\"";
  if (o.changes.empty() && o.oscillations.empty()) {
    x << "/>\n";
    return;
  }
  x << ">\n";
  for (const SuiteChange& c : o.changes) {
    if (c.is_step()) {
      x << "    <step at_s=\"" << num(c.start_s) << "\"";
    } else {
      x << "    <ramp start_s=\"" << num(c.start_s) << "\" end_s=\"" << num(c.end_s) << "\"";
    }
    if (!std::isnan(c.azimuth_deg)) x << " azimuth_deg=\"" << num(c.azimuth_deg) << "\"";
    if (!std::isnan(c.elevation_deg)) x << " elevation_deg=\"" << num(c.elevation_deg) << "\"";
    if (!std::isnan(c.depth_m)) x << " depth_m=\"" << num(c.depth_m) << "\"";
    x << "/>\n";
  }
  static const char* const kFields[] = {"azimuth_deg", "elevation_deg", "depth_m"};
  for (const SuiteOscillation& m : o.oscillations) {
    if (m.kind == SuiteOscillation::Kind::sinusoid) {
      x << "    <sinusoid field=\"" << kFields[m.field] << "\" start_s=\"" << num(m.start_s)
        << "\" end_s=\"" << num(m.end_s) << "\" amplitude=\"" << num(m.amplitude)
        << "\" period_s=\"" << num(m.period_s) << "\" phase_deg=\"" << num(m.phase_deg) << "\"/>\n";
    } else {
      x << "    <random_walk field=\"" << kFields[m.field] << "\" start_s=\"" << num(m.start_s)
        << "\" end_s=\"" << num(m.end_s) << "\" step_std=\"" << num(m.step_std)
        << "\" interval_s=\"" << num(m.interval_s) << "\"/>\n";
    }
  }
  x << "  </" << (target ? "target" : "object") << ">\n";
}

[[noreturn]] void bad_row(const std::string& file, int line, const std::string& message) {
  throw std::runtime_error(file + ":" + std::to_string(line) + ": " + message);
}

}  // namespace

Direction nominal_at(const SuiteObject& object, double t) {
  Direction d = object.start;
  for (const SuiteChange& c : object.changes) {
    if (t < c.start_s) break;  // sorted by start; earlier changes of a field have ended
    const double values[3] = {c.azimuth_deg, c.elevation_deg, c.depth_m};
    for (int f = 0; f < 3; ++f) {
      if (std::isnan(values[f])) continue;
      double& v = field_of(d, f);
      v = c.is_step() || t >= c.end_s
              ? values[f]
              : v + (values[f] - v) * (t - c.start_s) / (c.end_s - c.start_s);
    }
  }
  for (const SuiteOscillation& m : object.oscillations) {
    if (m.kind != SuiteOscillation::Kind::sinusoid || t < m.start_s || t >= m.end_s) continue;
    field_of(d, m.field) +=
        m.amplitude *
        std::sin(2 * std::numbers::pi * (t - m.start_s) / m.period_s + m.phase_deg * kDeg);
  }
  return d;
}

double walk_bound_deg(const SuiteObject& object, int field) {
  double bound = 0;
  for (const SuiteOscillation& m : object.oscillations) {
    if (m.kind == SuiteOscillation::Kind::random_walk && m.field == field) {
      bound += 4 * m.step_std * std::sqrt((m.end_s - m.start_s) / m.interval_s);
    }
  }
  return bound;
}

double occlusion_s(const SuiteScenario& s, const SuiteObject& occluder,
                   const HeadGeometry& geometry, double dt_s) {
  const HeadKinematics kinematics(geometry);
  int covered = 0;
  for (double t = 0; t <= s.duration_s; t += dt_s) {
    const Eigen::Vector3d target = point_from_direction(nominal_at(s.target, t));
    const Direction od = nominal_at(occluder, t);
    const Eigen::Vector3d centre = point_from_direction(od);
    // The plane faces the base origin: its normal points there, its rows stay level.
    const Eigen::Vector3d normal = centre.normalized();
    const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(normal).normalized();
    const Eigen::Vector3d up = normal.cross(right);
    const Fixation fix = kinematics.fixation(target);
    bool hidden = false;
    for (bool left : {true, false}) {
      const Eigen::Vector3d eye = kinematics.camera_pose(fix.joints_deg, left).translation();
      const double along = normal.dot(target - eye);
      if (std::abs(along) < 1e-9) continue;
      const double k = normal.dot(centre - eye) / along;
      if (k <= 0 || k >= 1) continue;  // not between the eye and the target
      const Eigen::Vector3d hit = eye + k * (target - eye) - centre;
      hidden |= std::abs(hit.dot(right)) <= 0.5 * occluder.width_m &&
                std::abs(hit.dot(up)) <= 0.5 * occluder.height_m;
    }
    covered += hidden;
  }
  return covered * dt_s;
}

bool seen_while_acquiring(const SuiteScenario& s, const SuiteObject& object, const SuiteOptions& o,
                          double dt_s) {
  const HeadKinematics kinematics(o.geometry);
  // Without a <head> the simulator starts at all joints 0.
  const PerJoint<double> start =
      s.has_head ? head_joints_deg(s.pan_deg, s.tilt_deg, s.version_deg, s.vergence_deg)
                 : PerJoint<double>{};
  for (double t = 0; t <= o.occluder_clear_s; t += dt_s) {
    const PerJoint<double> fixating =
        kinematics.fixation(point_from_direction(nominal_at(s.target, t))).joints_deg;
    const Eigen::Vector3d centre = point_from_direction(nominal_at(object, t));
    const double radius_m = 0.5 * std::hypot(object.width_m, object.height_m);
    for (double along : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      PerJoint<double> joints{};
      for (std::size_t j = 0; j < joints.size(); ++j) {
        joints[j] = start[j] + along * (fixating[j] - start[j]);
      }
      for (bool left : {true, false}) {
        const Eigen::Vector3d c = kinematics.camera_pose(joints, left).inverse() * centre;
        if (c.z() + radius_m <= 0) continue;  // wholly behind the camera
        if (c.z() <= radius_m) return true;   // reaching its plane: taken as seen
        // The object's bounding sphere, projected: its disc against the image's rectangle.
        const double u = o.view_focal_px * c.x() / c.z() + 0.5 * o.view_width_px;
        const double v = o.view_focal_px * c.y() / c.z() + 0.5 * o.view_height_px;
        const double r = o.view_focal_px * radius_m / (c.z() - radius_m);
        if (u > -r && u < o.view_width_px + r && v > -r && v < o.view_height_px + r) return true;
      }
    }
  }
  return false;
}

SuiteScenario make_scenario(std::uint64_t suite_seed, int index, const SuiteOptions& o) {
  if (o.target_textures.size() < 2 || o.background_textures.empty()) {
    throw std::invalid_argument("scenario suite: at least 2 target and 1 background textures");
  }
  const std::uint64_t own = mix(suite_seed * 0x100000001B3ull + static_cast<std::uint64_t>(index));
  Draw draw(own);
  SuiteScenario s;
  char name[32];
  std::snprintf(name, sizeof name, "suite_%03d", index);
  s.name = name;
  s.seed = own % 1000000007ull + 1;  // small enough for any reader of the attribute
  s.duration_s = q(draw.uniform(o.min_duration_s, o.max_duration_s));

  SuiteObject& target = s.target;
  target.texture = draw.pick(o.target_textures);
  target.width_m = q(draw.uniform(o.min_target_size_m, o.max_target_size_m));
  target.height_m = q(std::clamp(target.width_m * draw.uniform(0.8, 1.25), o.min_target_size_m,
                                 o.max_target_size_m));
  target.start.range_m = q(draw.uniform(o.min_target_depth_m, o.max_target_depth_m));

  do {
    s.background_texture = draw.pick(o.background_textures);
  } while (s.background_texture == target.texture && o.background_textures.size() > 1);
  // Beyond every distractor; wide enough to fill the view of a head turned to the target's limits.
  s.background_distance_m =
      q(draw.uniform(std::max(4.0, o.distractor_depth_ratio * target.start.range_m + 1.5), 8));
  s.background_width_m = q(2 * s.background_distance_m * std::tan(66 * kDeg));
  s.background_height_m = q(2 * s.background_distance_m * std::tan(50 * kDeg));

  const TargetPlan plan = add_oscillations(draw, o, s.duration_s, target, s.pursuit_peak_deg_s);
  // Near eye level (eyes 0.15 m above the base origin), within the base path's limits.
  const double eye_level = std::asin(0.15 / target.start.range_m) / kDeg;
  target.start.azimuth_deg = q(draw.uniform(-0.6, 0.6) * plan.az_limit);
  target.start.elevation_deg =
      q(std::clamp(eye_level + draw.uniform(-6, 6), -0.8 * plan.el_limit, 0.8 * plan.el_limit));
  const bool ramp_pursuit = s.pursuit_peak_deg_s == 0;
  add_changes(draw, o, s.duration_s, plan, ramp_pursuit, s);
  add_distractors(draw, o, s);
  if (draw.chance(o.occluder_probability)) add_occluder(draw, o, s);
  add_head(draw, o, s);
  describe(o, s);
  return s;
}

std::string scenario_xml(const SuiteScenario& s) {
  std::ostringstream x;
  x << "<!-- " << s.description << " -->\n";
  x << "<scenario name=\"" << s.name << "\" duration_s=\"" << num(s.duration_s) << "\" seed=\""
    << s.seed << "\">\n";
  x << "  <background texture=\"" << s.background_texture << "\" distance_m=\""
    << num(s.background_distance_m) << "\" width_m=\"" << num(s.background_width_m)
    << "\" height_m=\"" << num(s.background_height_m) << "\"/>\n";
  if (s.has_head) {
    x << "  <head pan_deg=\"" << num(s.pan_deg) << "\" tilt_deg=\"" << num(s.tilt_deg)
      << "\" version_deg=\"" << num(s.version_deg) << "\" vergence_deg=\"" << num(s.vergence_deg)
      << "\"/>\n";
  }
  write_object(x, s.target);
  for (const SuiteObject& o : s.objects) write_object(x, o);
  x << "</scenario>\n";
  return x.str();
}

std::string generate_scenario(std::uint64_t suite_seed, int index, const SuiteOptions& options) {
  return scenario_xml(make_scenario(suite_seed, index, options));
}

void write_suite(const std::string& dir, std::uint64_t suite_seed, int count,
                 const SuiteOptions& options) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error("cannot create the folder '" + dir + "'");
  const std::string csv_path = (fs::path(dir) / "suite.csv").string();
  std::ofstream csv(csv_path);
  csv << "index,file,seed,duration_s,description\n";
  for (int i = 0; i < count; ++i) {
    const SuiteScenario s = make_scenario(suite_seed, i, options);
    char file[16];
    std::snprintf(file, sizeof file, "%03d.xml", i);
    const std::string path = (fs::path(dir) / file).string();
    std::ofstream out(path);
    out << scenario_xml(s);
    if (!out) throw std::runtime_error("cannot write '" + path + "'");
    csv << i << ',' << file << ',' << s.seed << ',' << num(s.duration_s) << ",\"" << s.description
        << "\"\n";
  }
  if (!csv) throw std::runtime_error("cannot write '" + csv_path + "'");
}

std::vector<SuiteEntry> read_suite(const std::string& dir) {
  const std::string path = (fs::path(dir) / "suite.csv").string();
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error(
        path + ":0: cannot open the suite (write one with `fovea experiment scenario-suite`)");
  const std::string header = "index,file,seed,duration_s,description";
  std::string line;
  int number = 1;
  if (!std::getline(in, line) || line != header) {
    bad_row(path, number, "the header must be '" + header + "'");
  }
  std::vector<SuiteEntry> entries;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty()) continue;
    std::array<std::string, 4> f;
    std::size_t at = 0;
    for (std::size_t k = 0; k < f.size(); ++k) {
      const std::size_t comma = line.find(',', at);
      if (comma == std::string::npos) {
        bad_row(path, number, "expected 5 fields (" + header + "), found " + std::to_string(k + 1));
      }
      f[k] = line.substr(at, comma - at);
      at = comma + 1;
    }
    SuiteEntry e;
    auto integer = [&](const std::string& text, const char* field, auto& value) {
      const auto [ptr, err] = std::from_chars(text.data(), text.data() + text.size(), value);
      if (err != std::errc() || ptr != text.data() + text.size()) {
        bad_row(
            path, number,
            std::string("field '") + field + "' = '" + text + "' is not a non-negative integer");
      }
    };
    integer(f[0], "index", e.index);
    if (e.index < 0) bad_row(path, number, "field 'index' = '" + f[0] + "' must be >= 0");
    e.file = f[1];
    integer(f[2], "seed", e.seed);
    const auto [ptr, err] = std::from_chars(f[3].data(), f[3].data() + f[3].size(), e.duration_s);
    if (err != std::errc() || ptr != f[3].data() + f[3].size() || !(e.duration_s > 0)) {
      bad_row(path, number, "field 'duration_s' = '" + f[3] + "' is not a number > 0");
    }
    e.description = line.substr(at);
    if (e.description.size() >= 2 && e.description.front() == '"' && e.description.back() == '"') {
      e.description = e.description.substr(1, e.description.size() - 2);
    }
    if (e.file.empty() || !fs::is_regular_file(fs::path(dir) / e.file)) {
      bad_row(path, number, "field 'file' = '" + e.file + "': no such file in " + dir);
    }
    entries.push_back(e);
  }
  if (entries.empty()) bad_row(path, number, "no scenarios listed");
  return entries;
}

}  // namespace fovea::hal::sim
