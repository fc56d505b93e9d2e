#include "hal/sim/scenario.hpp"

#include <tinyxml2.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "hal/sim/sim_head_motors.hpp"

namespace fovea::hal::sim {
namespace {

constexpr std::array<std::string_view, 3> kFieldNames{"azimuth_deg", "elevation_deg", "depth_m"};
constexpr std::string_view kMotionElements = "step, ramp, sinusoid, random_walk";

std::string join(std::initializer_list<std::string_view> names) {
  std::string out;
  for (std::string_view n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out;
}

// Builds "FILE:LINE: message" errors for one file.
class Reader {
 public:
  Reader(std::string source, std::string base_dir, const ScenarioOptions& options)
      : source_(std::move(source)), base_dir_(std::move(base_dir)), options_(options) {}

  [[noreturn]] void fail(int line, const std::string& message) const {
    throw ScenarioError(source_ + ":" + std::to_string(line) + ": " + message);
  }
  [[noreturn]] void fail(const tinyxml2::XMLElement* e, const std::string& message) const {
    fail(e->GetLineNum(), "<" + std::string(e->Name()) + ">: " + message);
  }

  // Rejects attributes not in `allowed`: a misspelt key must not pass silently.
  void only(const tinyxml2::XMLElement* e, std::initializer_list<std::string_view> allowed) const {
    for (const tinyxml2::XMLAttribute* a = e->FirstAttribute(); a != nullptr; a = a->Next()) {
      if (std::find(allowed.begin(), allowed.end(), std::string_view(a->Name())) == allowed.end())
        fail(e, "unknown attribute '" + std::string(a->Name()) +
                    "'; valid attributes: " + join(allowed));
    }
  }

  bool has(const tinyxml2::XMLElement* e, const char* name) const {
    return e->Attribute(name) != nullptr;
  }

  double number(const tinyxml2::XMLElement* e, const char* name) const {
    const char* text = e->Attribute(name);
    if (text == nullptr) fail(e, std::string("missing attribute '") + name + "'");
    double value = 0.0;
    if (e->QueryDoubleAttribute(name, &value) != tinyxml2::XML_SUCCESS || !std::isfinite(value))
      fail(e, std::string("attribute '") + name + "' = '" + text + "' is not a finite number");
    return value;
  }

  double number(const tinyxml2::XMLElement* e, const char* name, double fallback) const {
    return has(e, name) ? number(e, name) : fallback;
  }

  double positive(const tinyxml2::XMLElement* e, const char* name) const {
    const double value = number(e, name);
    if (!(value > 0.0))
      fail(e, std::string("attribute '") + name + "' = " + e->Attribute(name) +
                  " is out of range (0, inf)");
    return value;
  }

  double in_range(const tinyxml2::XMLElement* e, const char* name, double value, double lo,
                  double hi) const {
    if (!(value >= lo && value <= hi)) {
      std::ostringstream m;
      m << "attribute '" << name << "' = " << value << " is out of range [" << lo << ", " << hi
        << "]";
      fail(e, m.str());
    }
    return value;
  }

  // Checks a field's value (azimuth, elevation, depth) is physically meaningful.
  double field_value(const tinyxml2::XMLElement* e, TargetField f, double value) const {
    switch (f) {
      case TargetField::azimuth_deg:
        return in_range(e, "azimuth_deg", value, -180.0, 180.0);
      case TargetField::elevation_deg:
        return in_range(e, "elevation_deg", value, -89.0, 89.0);
      case TargetField::depth_m:
        return in_range(e, "depth_m", value, 0.05, 1000.0);
    }
    return value;
  }

  TargetField field(const tinyxml2::XMLElement* e) const {
    const char* text = e->Attribute("field");
    if (text == nullptr)
      fail(e, "missing attribute 'field'; valid values: azimuth_deg, elevation_deg, depth_m");
    for (std::size_t i = 0; i < kFieldNames.size(); ++i)
      if (kFieldNames[i] == text) return static_cast<TargetField>(i);
    fail(e, std::string("attribute 'field' = '") + text +
                "' is not valid; valid values: azimuth_deg, elevation_deg, depth_m");
  }

  PlaneConfig plane(const tinyxml2::XMLElement* e) const {
    PlaneConfig p;
    const char* texture = e->Attribute("texture");
    if (texture == nullptr)
      fail(e, "missing attribute 'texture' (an image file or checkerboard:COLSxROWS)");
    p.texture = texture;
    p.width_m = positive(e, "width_m");
    p.height_m = positive(e, "height_m");
    p.image = load_texture(e, p.texture);
    return p;
  }

 private:
  cv::Mat load_texture(const tinyxml2::XMLElement* e, const std::string& name) const {
    constexpr std::string_view kBoard = "checkerboard:";
    if (name.starts_with(kBoard)) {
      int cols = 0, rows = 0;
      char x = 0;
      std::istringstream in(name.substr(kBoard.size()));
      if (!(in >> cols >> x >> rows) || x != 'x' || cols < 2 || rows < 2 || cols > 64 || rows > 64)
        fail(e, "attribute 'texture' = '" + name +
                    "' is not a valid checkerboard; expected checkerboard:COLSxROWS, 2..64 each");
      return make_checkerboard(cols, rows, 40);
    }
    std::vector<std::filesystem::path> candidates;
    const std::filesystem::path path(name);
    if (path.is_absolute()) {
      candidates.push_back(path);
    } else {
      candidates.push_back(std::filesystem::path(base_dir_) / path);
      for (const std::string& dir : options_.texture_dirs)
        candidates.push_back(std::filesystem::path(dir) / path);
    }
    std::string looked;
    for (const auto& candidate : candidates) {
      std::error_code ignored;
      if (!std::filesystem::is_regular_file(candidate, ignored)) {
        looked += (looked.empty() ? "" : ", ") + candidate.string();
        continue;
      }
      cv::Mat image = cv::imread(candidate.string(), cv::IMREAD_COLOR);
      if (!image.empty()) return image;
      looked += (looked.empty() ? "" : ", ") + candidate.string();
    }
    fail(e, "attribute 'texture' = '" + name + "' could not be read; looked in: " + looked);
  }

 public:
  // The same bound for the whole file as for one walk: a 15 kB file of 200 maximal walks ran
  // past libFuzzer's 10 s timeout and would have held 1.6 GB of offsets (reproduced through
  // tests/fuzz/scenario_fuzz).
  void count_walk_increments(const tinyxml2::XMLElement* e, std::size_t steps) const {
    walk_increments_ += steps;
    if (walk_increments_ > kMaxWalkIncrements)
      fail(e, "the scenario's random walks have more than 1e6 increments in all; raise "
              "interval_s or shorten the walks");
  }

 private:
  static constexpr std::size_t kMaxWalkIncrements = 1'000'000;
  std::string source_;
  std::string base_dir_;
  const ScenarioOptions& options_;
  mutable std::size_t walk_increments_ = 0;
};

void parse_motion(const Reader& r, const tinyxml2::XMLElement* e, std::mt19937_64& rng,
                  std::vector<Motion>& out) {
  const std::string parent = e->Parent()->ToElement()->Name();
  const std::string_view kind = e->Name();
  Motion m;
  m.line = e->GetLineNum();
  if (kind == "step" || kind == "ramp") {
    const bool step = kind == "step";
    if (step) {
      r.only(e, {"at_s", "azimuth_deg", "elevation_deg", "depth_m"});
      m.kind = Motion::Kind::step;
      m.start_s = m.end_s = r.number(e, "at_s");
    } else {
      r.only(e, {"start_s", "end_s", "azimuth_deg", "elevation_deg", "depth_m"});
      m.kind = Motion::Kind::ramp;
      m.start_s = r.number(e, "start_s");
      m.end_s = r.number(e, "end_s");
      if (!(m.end_s > m.start_s))
        r.fail(e, "attribute 'end_s' = " + std::string(e->Attribute("end_s")) +
                      " must be greater than start_s = " + e->Attribute("start_s"));
    }
    r.in_range(e, step ? "at_s" : "start_s", m.start_s, 0.0, 1e6);
    bool any = false;
    for (std::size_t i = 0; i < kFieldNames.size(); ++i) {
      if (!r.has(e, kFieldNames[i].data())) continue;
      Motion per_field = m;
      per_field.field = static_cast<TargetField>(i);
      per_field.value = r.field_value(e, per_field.field, r.number(e, kFieldNames[i].data()));
      out.push_back(per_field);
      any = true;
    }
    if (!any) r.fail(e, "needs at least one of: azimuth_deg, elevation_deg, depth_m");
    return;
  }
  if (kind == "sinusoid") {
    r.only(e, {"field", "start_s", "end_s", "amplitude", "period_s", "phase_deg"});
    m.kind = Motion::Kind::sinusoid;
    m.field = r.field(e);
    m.start_s = r.in_range(e, "start_s", r.number(e, "start_s", 0.0), 0.0, 1e6);
    m.end_s = r.number(e, "end_s", 1e9);
    if (!(m.end_s > m.start_s)) r.fail(e, "attribute 'end_s' must be greater than start_s");
    m.value = r.number(e, "amplitude");
    m.period_s = r.positive(e, "period_s");
    m.phase_deg = r.number(e, "phase_deg", 0.0);
    out.push_back(m);
    return;
  }
  if (kind == "random_walk") {
    r.only(e, {"field", "start_s", "end_s", "step_std", "interval_s"});
    m.kind = Motion::Kind::random_walk;
    m.field = r.field(e);
    m.start_s = r.in_range(e, "start_s", r.number(e, "start_s", 0.0), 0.0, 1e6);
    m.end_s = r.number(e, "end_s");
    if (!(m.end_s > m.start_s)) r.fail(e, "attribute 'end_s' must be greater than start_s");
    const double step_std = r.positive(e, "step_std");
    m.interval_s = r.positive(e, "interval_s");
    const double steps = std::ceil((m.end_s - m.start_s) / m.interval_s);
    if (steps > 1e6) r.fail(e, "more than 1e6 increments; raise interval_s or shorten the walk");
    r.count_walk_increments(e, static_cast<std::size_t>(steps));
    // Drawn here, once, so evaluation is a pure function of time.
    std::normal_distribution<double> increment(0.0, step_std);
    m.walk.assign(1, 0.0);
    for (int i = 0; i < static_cast<int>(steps); ++i)
      m.walk.push_back(m.walk.back() + increment(rng));
    out.push_back(m);
    return;
  }
  r.fail(e->GetLineNum(), "unknown element <" + std::string(kind) + "> in <" + parent +
                              ">; valid elements: " + std::string(kMotionElements));
}

// The target and every <object> share attributes, motions and checks.
SceneObject parse_object(const Reader& r, const tinyxml2::XMLElement* e, std::mt19937_64 rng) {
  SceneObject o;
  o.line = e->GetLineNum();
  o.plane = r.plane(e);
  o.start.azimuth_deg = r.field_value(e, TargetField::azimuth_deg, r.number(e, "azimuth_deg", 0.0));
  o.start.elevation_deg =
      r.field_value(e, TargetField::elevation_deg, r.number(e, "elevation_deg", 0.0));
  o.start.range_m = r.field_value(e, TargetField::depth_m, r.number(e, "depth_m"));
  for (const tinyxml2::XMLElement* m = e->FirstChildElement(); m; m = m->NextSiblingElement())
    parse_motion(r, m, rng, o.motions);
  std::stable_sort(o.motions.begin(), o.motions.end(),
                   [](const Motion& a, const Motion& b) { return a.start_s < b.start_s; });

  // Steps and ramps set a field's base value; two of them overlapping on one field would
  // make the result depend on evaluation order, so they are refused.
  std::array<const Motion*, 3> last{};
  for (const Motion& m : o.motions) {
    if (m.kind != Motion::Kind::step && m.kind != Motion::Kind::ramp) continue;
    const Motion*& previous = last[static_cast<std::size_t>(m.field)];
    if (previous != nullptr && m.start_s < previous->end_s)
      r.fail(m.line, "<" + std::string(m.kind == Motion::Kind::step ? "step" : "ramp") + "> on " +
                         std::string(kFieldNames[static_cast<std::size_t>(m.field)]) +
                         " starts before the ramp of line " + std::to_string(previous->line) +
                         " ends");
    previous = &m;
  }
  return o;
}

// An independent random stream per object, all from the scenario's seed: adding an object
// leaves the target's walk (stream 0, the one scenarios had before objects) unchanged.
std::mt19937_64 object_stream(std::uint64_t seed, std::size_t object) {
  if (object == 0) return std::mt19937_64(seed);
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(object)};
  return std::mt19937_64(seq);
}

double angle_between_deg(const Direction& a, const Direction& b) {
  const Direction ua{a.azimuth_deg, a.elevation_deg, 1.0};
  const Direction ub{b.azimuth_deg, b.elevation_deg, 1.0};
  const double c = std::clamp(point_from_direction(ua).dot(point_from_direction(ub)), -1.0, 1.0);
  return std::acos(c) * 180.0 / std::numbers::pi;
}

void parse_head(const Reader& r, const tinyxml2::XMLElement* e, Scenario& s) {
  r.only(e, {"pan_deg", "tilt_deg", "version_deg", "vergence_deg"});
  const double version = r.number(e, "version_deg", 0.0);
  const double vergence = r.number(e, "vergence_deg", 0.0);
  const double pan = r.number(e, "pan_deg", 0.0);
  const double tilt = r.number(e, "tilt_deg", 0.0);
  s.start_joints_deg = head_joints_deg(pan, tilt, version, vergence);
  const PerJoint<double>& q = s.start_joints_deg;
  const PerJoint<JointLimits> limits = default_head_limits();
  constexpr std::array<const char*, kJointCount> kWhat{
      "pan_deg", "tilt_deg", "left eye (version_deg + vergence_deg / 2)",
      "right eye (version_deg - vergence_deg / 2)"};
  for (Joint j : kAllJoints) {
    const JointLimits& l = limits[index(j)];
    const double v = q[index(j)];
    if (!(v >= l.min_deg && v <= l.max_deg)) {
      std::ostringstream m;
      m << kWhat[index(j)] << " = " << v << " is outside the joint limits [" << l.min_deg << ", "
        << l.max_deg << "] deg";
      r.fail(e, m.str());
    }
  }
}

}  // namespace

Scenario parse_scenario(std::string_view xml, const std::string& source,
                        const std::string& base_dir, const ScenarioOptions& options) {
  Reader r(source, base_dir, options);
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.data(), xml.size()) != tinyxml2::XML_SUCCESS)
    r.fail(doc.ErrorLineNum(), std::string("XML syntax error: ") + doc.ErrorStr());
  const tinyxml2::XMLElement* root = doc.RootElement();
  if (root == nullptr || std::string_view(root->Name()) != "scenario")
    r.fail(root ? root->GetLineNum() : 1, "the root element must be <scenario>");
  r.only(root, {"name", "duration_s", "seed"});

  Scenario s;
  s.source = source;
  s.name = root->Attribute("name") ? root->Attribute("name") : "";
  s.duration_s = r.in_range(root, "duration_s", r.number(root, "duration_s", 0.0), 0.0, 1e6);
  const double seed = r.number(root, "seed", 1.0);
  if (!(seed >= 0.0 && seed <= 9.0e15 && seed == std::floor(seed)))
    r.fail(root, "attribute 'seed' must be an integer in [0, 9e15]");
  s.seed = static_cast<std::uint64_t>(seed);

  const tinyxml2::XMLElement* background = nullptr;
  const tinyxml2::XMLElement* target = nullptr;
  const tinyxml2::XMLElement* head = nullptr;
  std::vector<const tinyxml2::XMLElement*> objects;
  for (const tinyxml2::XMLElement* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
    const std::string_view name = e->Name();
    if (name == "object") {
      if (objects.size() == Scenario::kMaxObjects)
        r.fail(e, "more than " + std::to_string(Scenario::kMaxObjects) +
                      " objects; the renderer draws at most 8 planes (the background, the "
                      "target and 6 objects)");
      objects.push_back(e);
      continue;
    }
    const tinyxml2::XMLElement** slot = name == "background" ? &background
                                        : name == "target"   ? &target
                                        : name == "head"     ? &head
                                                             : nullptr;
    if (slot == nullptr)
      r.fail(e->GetLineNum(),
             "unknown element <" + std::string(name) +
                 "> in <scenario>; valid elements: background, head, target, object");
    if (*slot != nullptr)
      r.fail(e, "given twice (first on line " + std::to_string((*slot)->GetLineNum()) + ")");
    *slot = e;
  }
  if (background == nullptr) r.fail(root, "missing element <background>");
  if (target == nullptr) r.fail(root, "missing element <target>");

  r.only(background, {"texture", "distance_m", "width_m", "height_m"});
  s.background = r.plane(background);
  s.background_distance_m = r.positive(background, "distance_m");

  if (head != nullptr) parse_head(r, head, s);

  r.only(target, {"texture", "width_m", "height_m", "azimuth_deg", "elevation_deg", "depth_m"});
  s.target = parse_object(r, target, object_stream(s.seed, 0));
  s.target.name = "target";

  for (std::size_t i = 0; i < objects.size(); ++i) {
    const tinyxml2::XMLElement* e = objects[i];
    r.only(e,
           {"name", "texture", "width_m", "height_m", "azimuth_deg", "elevation_deg", "depth_m"});
    const char* name = e->Attribute("name");
    if (name == nullptr || *name == '\0')
      r.fail(e, "missing attribute 'name' (unique among the objects)");
    for (const SceneObject& other : s.objects)
      if (other.name == name)
        r.fail(e, "name '" + std::string(name) + "' is already used by the object of line " +
                      std::to_string(other.line));
    SceneObject o = parse_object(r, e, object_stream(s.seed, i + 1));
    o.name = name;
    s.objects.push_back(std::move(o));
  }

  // A step is a jump when the direction just before it and at it differ.
  for (const Motion& m : s.target.motions) {
    if (m.kind != Motion::Kind::step) continue;
    const auto t = static_cast<std::int64_t>(std::llround(m.start_s * 1e9));
    if (!s.target_jump_ns.empty() && s.target_jump_ns.back() == t) continue;  // one element
    if (angle_between_deg(s.target.at(t - 1), s.target.at(t)) > Scenario::kJumpDeg)
      s.target_jump_ns.push_back(t);
  }
  return s;
}

std::uint32_t Scenario::target_jumps_at(std::int64_t t_ns) const noexcept {
  return static_cast<std::uint32_t>(
      std::upper_bound(target_jump_ns.begin(), target_jump_ns.end(), t_ns) -
      target_jump_ns.begin());
}

Scenario load_scenario(const std::string& path, const ScenarioOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ScenarioError(path + ":0: cannot open the scenario file");
  std::stringstream text;
  text << in.rdbuf();
  const std::string base = std::filesystem::path(path).parent_path().string();
  return parse_scenario(text.str(), path, base.empty() ? "." : base, options);
}

Direction SceneObject::at(std::int64_t t_ns) const noexcept {
  const double t = static_cast<double>(t_ns) * 1e-9;
  std::array<double, 3> base{start.azimuth_deg, start.elevation_deg, start.range_m};
  std::array<double, 3> offset{};
  for (const Motion& m : motions) {
    if (t < m.start_s) break;  // sorted by start time
    double& b = base[static_cast<std::size_t>(m.field)];
    double& o = offset[static_cast<std::size_t>(m.field)];
    switch (m.kind) {
      case Motion::Kind::step:
        b = m.value;
        break;
      case Motion::Kind::ramp:
        // Earlier steps and ramps on this field have ended (checked at load), so b is the
        // value the ramp starts from.
        b = t >= m.end_s ? m.value : b + (m.value - b) * (t - m.start_s) / (m.end_s - m.start_s);
        break;
      case Motion::Kind::sinusoid:
        if (t < m.end_s)
          o += m.value * std::sin(2.0 * std::numbers::pi * (t - m.start_s) / m.period_s +
                                  m.phase_deg * std::numbers::pi / 180.0);
        break;
      case Motion::Kind::random_walk: {
        // Piecewise linear between the drawn samples, so the path is continuous; the walk
        // keeps its last offset once it has ended.
        const double k = std::min(t, m.end_s) - m.start_s;
        const double position = k / m.interval_s;
        const std::size_t i = std::min(static_cast<std::size_t>(position), m.walk.size() - 1);
        const double frac = position - static_cast<double>(i);
        const double next = m.walk[std::min(i + 1, m.walk.size() - 1)];
        o += m.walk[i] + (next - m.walk[i]) * std::clamp(frac, 0.0, 1.0);
        break;
      }
    }
  }
  Direction d;
  d.azimuth_deg = base[0] + offset[0];
  d.elevation_deg = std::clamp(base[1] + offset[1], -89.0, 89.0);
  d.range_m = std::max(base[2] + offset[2], 0.05);  // a sinusoid may not pass through the head
  return d;
}

cv::Mat make_checkerboard(int cols, int rows, int square_px) {
  const int squares_x = cols + 1;
  const int squares_y = rows + 1;
  cv::Mat board((squares_y + 2) * square_px, (squares_x + 2) * square_px, CV_8UC3,
                cv::Scalar(255, 255, 255));
  for (int y = 0; y < squares_y; ++y)
    for (int x = 0; x < squares_x; ++x)
      if ((x + y) % 2 == 0)
        board(cv::Rect((x + 1) * square_px, (y + 1) * square_px, square_px, square_px))
            .setTo(cv::Scalar(0, 0, 0));
  return board;
}

}  // namespace fovea::hal::sim
