#pragma once
// Scene and motion scripts for the simulated head, read from XML (format in hal/README.md).
// Loading throws ScenarioError "FILE:LINE: message"; evaluating is noexcept and
// deterministic given the scenario's seed.

#include <cstdint>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "fovea/hal/head_motors.hpp"
#include "hal/sim/head_kinematics.hpp"

namespace fovea::hal::sim {

class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class TargetField { azimuth_deg = 0, elevation_deg = 1, depth_m = 2 };

/// One scripted change of one field of the target's direction.
struct Motion {
  enum class Kind { step, ramp, sinusoid, random_walk };
  Kind kind = Kind::step;
  TargetField field = TargetField::azimuth_deg;
  double start_s = 0.0;      ///< step: the time of the step
  double end_s = 0.0;        ///< ramp, sinusoid, random walk: end of the motion
  double value = 0.0;        ///< step, ramp: new value; sinusoid: amplitude (field's unit)
  double period_s = 0.0;     ///< sinusoid
  double phase_deg = 0.0;    ///< sinusoid
  double interval_s = 0.0;   ///< random walk: time between increments
  std::vector<double> walk;  ///< random walk: offset at each interval, drawn at load time
  int line = 0;              ///< where it was declared
};

struct PlaneConfig {
  std::string texture;  ///< as written in the file
  cv::Mat image;        ///< the decoded texture (BGR)
  double width_m = 1.0;
  double height_m = 1.0;
};

/// One textured rectangle that moves by its script and faces the head's base origin: the
/// target, or another object of the scene (a distractor, an occluder).
struct SceneObject {
  std::string name;  ///< "target" for the target
  PlaneConfig plane;
  Direction start;              ///< at t = 0
  std::vector<Motion> motions;  ///< sorted by start time
  int line = 0;                 ///< where it was declared

  /// Its centre's direction from the base origin at time t (ns since the scenario start).
  Direction at(std::int64_t t_ns) const noexcept;
};

struct Scenario {
  /// The renderer draws at most 8 planes: the background, the target and this many objects.
  static constexpr std::size_t kMaxObjects = 6;

  std::string name;
  std::string source;       ///< file it came from, for messages
  double duration_s = 0.0;  ///< 0 = unbounded
  std::uint64_t seed = 1;
  PlaneConfig background;  ///< fronto-parallel to the head at rest, centred on +z
  double background_distance_m = 5.0;
  SceneObject target;
  std::vector<SceneObject> objects;     ///< the other objects, in file order (at most kMaxObjects)
  PerJoint<double> start_joints_deg{};  ///< <head>: where the joints start (default all 0)

  /// The target's direction from the base origin at time t (ns since the scenario start).
  Direction target_at(std::int64_t t_ns) const noexcept { return target.at(t_ns); }
  /// How many of the target's steps at or before t change its direction (azimuth or
  /// elevation) by more than kJumpDeg: the evaluator times re-fixation from each one.
  std::uint32_t target_jumps_at(std::int64_t t_ns) const noexcept;

  static constexpr double kJumpDeg = 0.5;
  std::vector<std::int64_t> target_jump_ns;  ///< the times of those steps, ascending
};

struct ScenarioOptions {
  /// Where relative texture names are looked up after the scenario file's own directory.
  std::vector<std::string> texture_dirs{"/usr/share/doc/opencv-doc/examples/data"};
};

/// Reads and validates a scenario file, decoding its textures.
Scenario load_scenario(const std::string& path, const ScenarioOptions& options = {});
/// Same, from text; `source` names it in messages, `base_dir` resolves relative textures.
Scenario parse_scenario(std::string_view xml, const std::string& source,
                        const std::string& base_dir, const ScenarioOptions& options = {});

/// A generated chessboard texture with `cols` x `rows` inner corners, `square_px` squares
/// and a one-square white margin (the texture name "checkerboard:COLSxROWS").
cv::Mat make_checkerboard(int cols, int rows, int square_px);

}  // namespace fovea::hal::sim
