#pragma once
// A suite of randomised scenarios (issue 10 section 2) that nobody tunes to: each scenario is
// drawn from its own seed (the suite's seed and its index) and written in the scenario XML of
// hal/README.md, with a target, distractors, an occluder and a start pose that is not fixated.
// Pure: no DDS, no file read but the textures' existence; the same seed gives the same text on
// every platform (raw std::mt19937_64 output through our own uniform and normal transforms, as
// the standard distributions differ between standard libraries).
//
// The generator builds a model of the scenario (SuiteScenario) and writes it; tests check the
// suite's invariants on that model (nominal_at, walk_bound_deg, occlusion_s).

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "hal/sim/head_kinematics.hpp"

namespace fovea::hal::sim {

/// What the suite draws from; the defaults are issue 10's.
struct SuiteOptions {
  double min_duration_s = 6, max_duration_s = 10;
  double min_target_depth_m = 0.5, max_target_depth_m = 3.0;
  double min_target_size_m = 0.2, max_target_size_m = 0.4;
  double jump_probability = 0.6;  ///< a scenario with 1-3 jumps of 5-20 deg
  double min_jump_deg = 5, max_jump_deg = 20;
  double min_jump_interval_s = 1.0;
  double max_pursuit_deg_s = 40;  ///< peak angular speed of sinusoids and ramps together
  int max_distractors = 3;
  double distractor_depth_ratio =
      1.3;  ///< at t = 0, each distractor this much farther than the target
  double occluder_probability = 0.3;
  double max_occlusion_s = 0.3;  ///< the occluder covers the target's centre at most this long
  /// The occluder is nearer than the target: in the head's view while it acquires, it would be
  /// the nearest large object there, which by the acquisition policy is the target. It enters the
  /// scene after this (and leaves it when it has crossed). seen_while_acquiring checks it for a
  /// camera of `view_*` (the simulator's default).
  double occluder_clear_s = 1.5;
  double view_focal_px = 534, view_width_px = 640, view_height_px = 480;
  /// Target direction at every time: |azimuth| and |elevation| at most these (the joints' ranges
  /// with margin: pan +-60, tilt +-30).
  double max_target_azimuth_deg = 35, max_target_elevation_deg = 20;
  /// `<head>`: the gaze this far from the target, vergence for a fixation depth in the range.
  double min_gaze_offset_deg = 3, max_gaze_offset_deg = 15;
  double min_fixation_depth_m = 0.8, max_fixation_depth_m = 4.0;
  /// Off: no `<head>` element (the simulator's own start), for loaders without it.
  bool start_pose = true;
  /// Well-textured photographs among the opencv-doc images (names relative to texture_dir).
  std::vector<std::string> target_textures{
      "baboon.jpg", "fruits.jpg",    "HappyFish.jpg", "messi5.jpg",       "starry_night.jpg",
      "stuff.jpg",  "butterfly.jpg", "graf1.png",     "squirrel_cls.jpg", "home.jpg"};
  std::vector<std::string> background_textures{"building.jpg", "home.jpg", "leuvenA.jpg",
                                               "aero1.jpg", "stuff.jpg"};
  std::string texture_dir = "/usr/share/doc/opencv-doc/examples/data";
  HeadGeometry geometry{};
};

constexpr double kUnset = std::numeric_limits<double>::quiet_NaN();

/// A `<step>` (at start_s == end_s) or a `<ramp>`: the fields it sets, NaN for the others.
struct SuiteChange {
  double start_s = 0, end_s = 0;
  double azimuth_deg = kUnset, elevation_deg = kUnset, depth_m = kUnset;
  bool is_step() const { return start_s == end_s; }
};

/// A `<sinusoid>` or a `<random_walk>` on one field (0 azimuth, 1 elevation, 2 depth).
struct SuiteOscillation {
  enum class Kind { sinusoid, random_walk };
  Kind kind = Kind::sinusoid;
  int field = 0;
  double start_s = 0, end_s = 0;
  double amplitude = 0, period_s = 1, phase_deg = 0;  ///< sinusoid
  double step_std = 0, interval_s = 0.05;             ///< random walk
};

/// The target or an `<object>`.
struct SuiteObject {
  std::string name;  ///< empty for the target
  std::string texture;
  double width_m = 0.3, height_m = 0.3;
  Direction start;                   ///< at t = 0, from the base origin
  std::vector<SuiteChange> changes;  ///< sorted by start, steps and ramps of one field disjoint
  std::vector<SuiteOscillation> oscillations;
};

struct SuiteScenario {
  std::string name;
  std::uint64_t seed = 1;  ///< the scenario's own (random walks, sensor noise)
  double duration_s = 8;
  std::string background_texture;
  double background_distance_m = 5, background_width_m = 12, background_height_m = 9;
  bool has_head = true;
  double pan_deg = 0, tilt_deg = 0, version_deg = 0, vergence_deg = 0;
  Direction gaze_point;  ///< the point the start pose fixates
  SuiteObject target;
  std::vector<SuiteObject> objects;  ///< distractors, then the occluder if any
  bool has_occluder = false;
  std::vector<double> jump_times_s, jump_sizes_deg;
  double pursuit_peak_deg_s = 0;
  std::string description;
};

/// The scenario `index` of the suite `suite_seed`, as a model.
SuiteScenario make_scenario(std::uint64_t suite_seed, int index, const SuiteOptions& options = {});
/// The model in the scenario XML of hal/README.md.
std::string scenario_xml(const SuiteScenario& scenario);
/// make_scenario written as XML.
std::string generate_scenario(std::uint64_t suite_seed, int index,
                              const SuiteOptions& options = {});

/// Where the object is at t without its random walks (they are drawn by the loader).
Direction nominal_at(const SuiteObject& object, double t_s);
/// A bound on the random walks' offset on `field` (4 standard deviations of each walk's end).
double walk_bound_deg(const SuiteObject& object, int field);
/// Whether either eye of a head on its way from the start pose to the target, or fixating the
/// target, sees any of `object` before options.occluder_clear_s (sampled every `dt_s`).
bool seen_while_acquiring(const SuiteScenario& scenario, const SuiteObject& object,
                          const SuiteOptions& options, double dt_s = 0.05);
/// How long (s) `occluder` covers the target's centre as seen from either eye of a head that
/// fixates the target, sampled every `dt_s`.
double occlusion_s(const SuiteScenario& scenario, const SuiteObject& occluder,
                   const HeadGeometry& geometry, double dt_s = 0.002);

/// Writes DIR/000.xml ... and DIR/suite.csv (index,file,seed,duration_s,description; the
/// description quoted). Creates DIR; throws std::runtime_error naming a file it cannot write.
void write_suite(const std::string& dir, std::uint64_t suite_seed, int count,
                 const SuiteOptions& options = {});

/// One row of suite.csv.
struct SuiteEntry {
  int index = 0;
  std::string file;  ///< as written (relative to the suite folder)
  std::uint64_t seed = 0;
  double duration_s = 0;
  std::string description;
};
/// Reads DIR/suite.csv; throws std::runtime_error "FILE:LINE: message" naming the bad field and
/// what is valid, or a scenario file that is missing.
std::vector<SuiteEntry> read_suite(const std::string& dir);

}  // namespace fovea::hal::sim
