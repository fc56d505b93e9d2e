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
#include <array>
#include <cmath>
#include <memory>
#include <string>

#include "common/joint_history.hpp"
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
    d.param<double>("min_confidence")
        .default_value(0)
        .range(0, 1)
        .doc("disparities of lower confidence hold the set-point");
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
    min_confidence_ = ctx.param<double>("min_confidence");
    controller_ = std::make_unique<Controller>(c);  // throws naming a bad parameter
    const std::string prefix(ctx.name());
    error_metric_ = ctx.metric(prefix + "_error_deg");
    setpoint_metric_ = ctx.metric(prefix + "_setpoint_deg");
    commands_metric_ = ctx.metric(prefix + "_commands");
    wait_for_joints_ = ctx.clock().simulated();
  }

  void step(const Trigger&) override {
    joints_.drain(joints_in_);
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
      if (queued_ == 1 && wait_for_joints_ && !joints_in) break;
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

  void answer(const Pending& p) noexcept {
    const std::int64_t stamp_ns = p.stamp_ns;
    // Without a joint state yet the head is taken to be where the set-point says (it starts at
    // the set-point's reset value, 0): the command then holds it.
    double measured_deg = controller_->setpoint_deg(), version_deg = 0.0;
    if (const msg::JointState* j = joints_.at(stamp_ns)) {
      measured_deg = vergence_from_eyes(j->left_vergence_deg(), j->right_vergence_deg());
      version_deg = (j->left_vergence_deg() + j->right_vergence_deg()) / 2.0;
    }
    const bool usable = p.confidence >= min_confidence_;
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
    commands_metric_.set(static_cast<double>(++commands_));
  }

  Input<msg::Disparity> disparity_in_;
  Input<msg::JointState> joints_in_;
  Output<msg::JointCommand> command_out_;
  std::unique_ptr<Controller> controller_;
  components::JointHistory joints_;
  double min_confidence_ = 0.0;
  std::array<Pending, 8> pending_{};  // disparities waiting for their joint state, FIFO
  std::size_t first_ = 0, queued_ = 0;
  bool wait_for_joints_ = false;
  std::int64_t last_stamp_ns_ = -1;
  std::uint64_t commands_ = 0;
  Metric error_metric_, setpoint_metric_, commands_metric_;
};

}  // namespace fovea::vergence

FOVEA_COMPONENT(fovea::vergence::VergenceComponent, "vergence")
