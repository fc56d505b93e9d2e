// vergence: the vergence controller (vergence.hpp) on ports. Each Disparity is answered with one
// position command for the two eyes, stamped with the disparity's stamp (= its image's stamp), so
// in lockstep it answers that frame (hal/README.md) even when it has nothing new to say: a
// disparity it cannot use (NaN, low confidence, the first frame, no time step) is answered with
// the held set-point, which keeps the eyes where they are.
//
// The disparity is combined with the joint state of its stamp. sim_head publishes a frame's image
// before its joint state, on another topic: in lockstep (a simulated clock) a disparity waits until
// the joint state of its stamp (or a newer one, or a newer disparity) is in, so that no run
// depends on which arrived first. Under the system clock it does not wait.
//
// With `target` connected (the tracking scheme's TargetEstimate of the same images), the centre's
// disparity is used only while the target is there: a valid target further than
// hold_off_target_px from the image centre (it jumped; the head has not yet made the saccade)
// holds the set-point, since the centre then sees whatever lies behind. A disparity waits for the
// target of its stamp as for its joint state, on every clock (both come from the same image).
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>

#include "common/joint_history.hpp"
#include "common/stamped_ring.hpp"
#include "fovea/component.hpp"
#include "vergence/vergence.hpp"

namespace fovea::vergence {

class VergenceComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc("Vergence control (report section 3.3): disparity to left/right eye position commands");
    d.input<msg::Disparity>("disparity",
                            "disparity of what the eyes look at; one command per sample");
    d.input<msg::JointState>("joint_state",
                             "the head's joints (measured vergence and version), paired by stamp");
    d.input<msg::TargetEstimate>(
        "target", "the tracked target (optional): far from the centre, the set-point holds");
    d.output<msg::JointCommand>(
        "command",
        "MODE_POSITION, joints = JOINT_LEFT_VERGENCE | JOINT_RIGHT_VERGENCE, "
        "stamped with the disparity's stamp");
    d.param<double>("focal_length_px")
        .default_value(c.focal_length_px)
        .unit("px")
        .range(1, 100000)
        .doc("focal length of the eye cameras: disparity to angle, dv = 2 atan(d / 2f)");
    d.param<double>("image_width_px")
        .default_value(c.image_width_px)
        .unit("px")
        .range(1, 16384)
        .doc("image width: undoes the normalisation d_n = d / width");
    d.param<double>("kp_per_s")
        .default_value(c.kp_per_s)
        .unit("1/s")
        .range(0, 1000)
        .doc("proportional gain; 1 / kp is the closed-loop time constant");
    d.param<double>("ki_per_s2")
        .default_value(c.ki_per_s2)
        .unit("1/s^2")
        .range(0, 10000)
        .doc("integral gain: removes the lag on targets moving in depth (0 = P control)");
    d.param<double>("integral_limit_deg_s")
        .default_value(c.integral_limit_deg_s)
        .unit("deg/s")
        .range(0, 10000)
        .doc("anti-windup: |ki * integral| is clamped to this");
    d.param<double>("integration_zone_deg")
        .default_value(c.integration_zone_deg)
        .unit("deg")
        .range(0, 180)
        .doc("anti-windup: the integrator runs only while |error| is below this");
    d.param<double>("max_velocity_deg_s")
        .default_value(c.max_velocity_deg_s)
        .unit("deg/s")
        .range(0.001, 10000)
        .doc("vergence velocity limit");
    d.param<double>("min_vergence_deg")
        .default_value(c.min_vergence_deg)
        .unit("deg")
        .range(-90, 90)
        .doc("lowest vergence set-point (0 = parallel eyes)");
    d.param<double>("max_vergence_deg")
        .default_value(c.max_vergence_deg)
        .unit("deg")
        .range(-90, 90)
        .doc("highest vergence set-point (>= min_vergence_deg)");
    d.param<double>("max_lead_deg")
        .default_value(c.max_lead_deg)
        .unit("deg")
        .range(0.001, 180)
        .doc("the set-point stays within this of the measured vergence (anti-windup)");
    d.param<double>("deadband_deg")
        .default_value(c.deadband_deg)
        .unit("deg")
        .range(0, 10)
        .doc("errors below this count as zero");
    d.param<double>("rate_window_s")
        .default_value(c.rate_window_s)
        .unit("s")
        .range(0, 1)
        .doc(
            "depth-rate feed-forward: the target vergence's slope over this long is added to the "
            "velocity (0 = off; P alone lags an approach by rate / kp)");
    d.param<double>("rate_gate_deg")
        .default_value(c.rate_gate_deg)
        .unit("deg")
        .range(0, 180)
        .doc(
            "a target vergence this far from the newest sample advanced at the fitted rate "
            "restarts the fit (a step in depth)");
    d.param<int>("rate_min_samples")
        .default_value(c.rate_min_samples)
        .range(2, 64)
        .doc("the fitted rate is used only from this many samples (spanning half the window)");
    d.param<double>("max_rate_deg_s")
        .default_value(c.max_rate_deg_s)
        .unit("deg/s")
        .range(0, 10000)
        .doc("the depth-rate feed-forward is clamped to this");
    d.param<double>("min_confidence")
        .default_value(0)
        .range(0, 1)
        .doc("disparities of lower confidence hold the set-point");
    d.param<double>("hold_above_gaze_rate_deg_s")
        .default_value(40)
        .unit("deg/s")
        .range(0, 100000)
        .doc(
            "the set-point holds while the gaze turns faster than this (a saccade: the centre of "
            "the retina then sweeps over whatever lies between, the background mostly)");
    d.param<double>("hold_off_target_px")
        .default_value(48)
        .unit("px")
        .range(0, 100000)
        .doc("the set-point holds while a valid target is further than this from the image centre");
    d.param<bool>("hold_while_target_lost")
        .default_value(false)
        .doc(
            "also hold while the target is invalid once it has been seen (a tracker that says "
            "'lost' while it searches; not the ZDF centroid, which is invalid until vergence "
            "finds the target)");
  }

  void configure(Context& ctx) override {
    disparity_in_ = ctx.input<msg::Disparity>("disparity");
    joints_in_ = ctx.input<msg::JointState>("joint_state");
    command_out_ = ctx.output<msg::JointCommand>("command");
    Config c;
    c.focal_length_px = ctx.param<double>("focal_length_px");
    c.image_width_px = ctx.param<double>("image_width_px");
    c.kp_per_s = ctx.param<double>("kp_per_s");
    c.ki_per_s2 = ctx.param<double>("ki_per_s2");
    c.integral_limit_deg_s = ctx.param<double>("integral_limit_deg_s");
    c.integration_zone_deg = ctx.param<double>("integration_zone_deg");
    c.max_velocity_deg_s = ctx.param<double>("max_velocity_deg_s");
    c.min_vergence_deg = ctx.param<double>("min_vergence_deg");
    c.max_vergence_deg = ctx.param<double>("max_vergence_deg");
    c.max_lead_deg = ctx.param<double>("max_lead_deg");
    c.deadband_deg = ctx.param<double>("deadband_deg");
    c.rate_window_s = ctx.param<double>("rate_window_s");
    c.rate_gate_deg = ctx.param<double>("rate_gate_deg");
    c.rate_min_samples = ctx.param<int>("rate_min_samples");
    c.max_rate_deg_s = ctx.param<double>("max_rate_deg_s");
    min_confidence_ = ctx.param<double>("min_confidence");
    hold_above_gaze_rate_deg_s_ = ctx.param<double>("hold_above_gaze_rate_deg_s");
    hold_off_target_px_ = ctx.param<double>("hold_off_target_px");
    hold_while_lost_ = ctx.param<bool>("hold_while_target_lost");
    target_in_ = ctx.input<msg::TargetEstimate>("target");
    controller_ = std::make_unique<Controller>(c);  // throws naming a bad parameter
    const std::string prefix(ctx.name());
    error_metric_ = ctx.metric(prefix + "_error_deg");
    setpoint_metric_ = ctx.metric(prefix + "_setpoint_deg");
    rate_metric_ = ctx.metric(prefix + "_rate_deg_s");
    commands_metric_ = ctx.metric(prefix + "_commands");
    wait_for_joints_ = ctx.clock().simulated();
  }

  void step(const Trigger&) override {
    joints_.drain(joints_in_);
    while (auto t = target_in_.take()) {
      seen_target_ = seen_target_ || t->valid();
      // Whether the set-point holds for this target's image: valid and off the centre, or lost.
      const bool off_centre =
          t->valid() ? std::hypot(t->centroid_x_px(), t->centroid_y_px()) > hold_off_target_px_
                     : hold_while_lost_ && seen_target_;
      off_centre_.add(t->hdr().stamp_ns(), off_centre);
    }
    while (auto d = disparity_in_.take()) {
      if (queued_ == pending_.size()) {  // full: the oldest cannot wait any longer
        answer(pending_[first_++ % pending_.size()]);
        --queued_;
      }
      Pending& slot = pending_[(first_ + queued_++) % pending_.size()];
      slot.stamp_ns = d->hdr().stamp_ns();
      slot.normalized = d->normalized();
      slot.confidence = d->confidence();
    }
    while (queued_ > 0) {
      const Pending& front = pending_[first_ % pending_.size()];
      const bool joints_in =
          !joints_in_.connected() ||
          (!joints_.empty() && joints_.latest().hdr().stamp_ns() >= front.stamp_ns);
      const bool target_in = !target_in_.connected() || off_centre_.newest_ns() >= front.stamp_ns;
      if (queued_ == 1 && ((wait_for_joints_ && !joints_in) || !target_in)) break;
      answer(front);
      ++first_;
      --queued_;
    }
  }

 private:
  struct Pending {
    std::int64_t stamp_ns = 0;
    double normalized = 0.0;
    double confidence = 0.0;
  };

  // Whether the target of `stamp_ns` (else the newest one before it) is valid and off the centre.
  bool target_off_centre(std::int64_t stamp_ns) const noexcept {
    const bool* off = off_centre_.at(stamp_ns);
    return off != nullptr && *off;
  }

  void answer(const Pending& p) noexcept {
    const std::int64_t stamp_ns = p.stamp_ns;
    // Without a joint state yet the head is taken to be where the set-point says (it starts at
    // the set-point's reset value, 0): the command then holds it.
    double measured_deg = controller_->setpoint_deg(), version_deg = 0.0, gaze_rate = 0.0;
    if (msg::JointState j; joints_.at_time(stamp_ns, j) != components::JointHistory::Match::none) {
      measured_deg = vergence_from_eyes(j.left_vergence_deg(), j.right_vergence_deg());
      version_deg = (j.left_vergence_deg() + j.right_vergence_deg()) / 2.0;
      gaze_rate =
          std::hypot(j.pan_deg_s() + (j.left_vergence_deg_s() + j.right_vergence_deg_s()) / 2.0,
                     j.tilt_deg_s());
    }
    const bool usable = p.confidence >= min_confidence_ &&
                        gaze_rate <= hold_above_gaze_rate_deg_s_ && !target_off_centre(stamp_ns);
    const double disparity = usable ? p.normalized : std::nan("");
    const std::int64_t dt_ns = last_stamp_ns_ < 0 ? 0 : stamp_ns - last_stamp_ns_;
    last_stamp_ns_ = stamp_ns;
    const Command cmd = controller_->update(disparity, measured_deg, version_deg, dt_ns);

    msg::JointCommand out;
    out.hdr().stamp_ns(stamp_ns);
    out.mode(msg::MODE_POSITION);
    out.joints(msg::JOINT_LEFT_VERGENCE | msg::JOINT_RIGHT_VERGENCE);
    out.left_vergence(cmd.eyes.left_eye_deg);
    out.right_vergence(cmd.eyes.right_eye_deg);
    command_out_.publish(out);
    error_metric_.set(cmd.error_deg);
    setpoint_metric_.set(cmd.vergence_deg);
    rate_metric_.set(cmd.rate_deg_s);
    commands_metric_.set(static_cast<double>(++commands_));
  }

  Input<msg::Disparity> disparity_in_;
  Input<msg::JointState> joints_in_;
  Input<msg::TargetEstimate> target_in_;
  components::StampedRing<bool, 8> off_centre_;  // per target's stamp
  double hold_off_target_px_ = 48.0;
  bool hold_while_lost_ = false, seen_target_ = false;

  Output<msg::JointCommand> command_out_;
  std::unique_ptr<Controller> controller_;
  components::JointHistory joints_;
  double min_confidence_ = 0.0;
  double hold_above_gaze_rate_deg_s_ = 40.0;
  std::array<Pending, 8> pending_{};  // disparities waiting for their joint state, FIFO
  std::size_t first_ = 0, queued_ = 0;
  bool wait_for_joints_ = false;
  std::int64_t last_stamp_ns_ = -1;
  std::uint64_t commands_ = 0;
  Metric error_metric_, setpoint_metric_, rate_metric_, commands_metric_;
};

}  // namespace fovea::vergence

FOVEA_COMPONENT(fovea::vergence::VergenceComponent, "vergence")
