// Answers every stereo frame with a position command (pan, tilt, vergence from parameters),
// stamped with the frame's stamp as a lockstep controller must, and fingerprints what it saw.
#include <cmath>

#include "fovea/component.hpp"

namespace fovea::test {

class HeadCommander : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test controller: commands fixed joint angles in answer to every frame");
    d.input<msg::StereoImage>("stereo", "frames to answer");
    d.input<msg::JointState>("joint_state", "the head's joints", /*triggers=*/false);
    d.output<msg::JointCommand>("command", "position commands, stamped with the frame answered");
    d.param<double>("pan_deg").default_value(0).unit("deg").range(-90, 90).doc("pan to command");
    d.param<double>("tilt_deg").default_value(0).unit("deg").range(-90, 90).doc("tilt to command");
    d.param<double>("vergence_deg").default_value(0).unit("deg").range(-30, 30).doc("vergence to command");
  }
  void configure(Context& ctx) override {
    stereo_ = ctx.input<msg::StereoImage>("stereo");
    state_ = ctx.input<msg::JointState>("joint_state");
    out_ = ctx.output<msg::JointCommand>("command");
    pan_ = ctx.param<double>("pan_deg");
    tilt_ = ctx.param<double>("tilt_deg");
    vergence_ = ctx.param<double>("vergence_deg");
    frames_ = ctx.metric("commander_frames");
    checksum_ = ctx.metric("commander_image_checksum");
    pan_seen_ = ctx.metric("commander_pan_deg");
    vergence_seen_ = ctx.metric("commander_vergence_deg");
    last_stamp_ = ctx.metric("commander_last_stamp_s");
  }
  void step(const Trigger&) override {
    while (auto s = state_.take()) {
      pan_seen_.set(s->pan_deg());
      vergence_seen_.set(s->left_vergence_deg() - s->right_vergence_deg());
    }
    while (auto img = stereo_.take()) {
      // A fingerprint of the rendered pixels: equal on every run with the same seed.
      const std::size_t bytes = static_cast<std::size_t>(img->width()) * img->height() * 3;
      for (std::size_t i = 0; i < bytes; i += 997) sum_ = sum_ * 31 + img->left()[i] + img->right()[i];
      msg::JointCommand c;
      c.hdr().stamp_ns(img->hdr().stamp_ns());
      c.mode(msg::MODE_POSITION);
      c.joints(msg::JOINT_ALL);
      c.pan(pan_);
      c.tilt(tilt_);
      c.left_vergence(vergence_ / 2);
      c.right_vergence(-vergence_ / 2);
      out_.publish(c);
      frames_.set(static_cast<double>(++n_));
      last_stamp_.set(static_cast<double>(img->hdr().stamp_ns()) / 1e9);
    }
    checksum_.set(static_cast<double>(sum_ % 1000000007ull));
  }

 private:
  Input<msg::StereoImage> stereo_;
  Input<msg::JointState> state_;
  Output<msg::JointCommand> out_;
  double pan_ = 0, tilt_ = 0, vergence_ = 0;
  std::uint64_t sum_ = 0;
  long n_ = 0;
  Metric frames_, checksum_, pan_seen_, vergence_seen_, last_stamp_;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::HeadCommander, "test_head_commander")
