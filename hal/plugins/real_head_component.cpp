// real_head: the real stereo head as a component: OpenCV cameras (V4L2, GStreamer, FireWire, or
// files) and the libgpiod stepper board, behind the same ports as sim_head.
#include "hal/calibration/calibration.hpp"
#include "hal/plugins/head_io.hpp"
#include "hal/real/capture_stereo_camera.hpp"
#include "hal/real/gpio_head_motors.hpp"

namespace fovea::hal::plugins {

class RealHeadComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Real stereo head: OpenCV stereo cameras and a libgpiod stepper motor board");
    d.input<msg::JointCommand>("command", "joint commands");
    d.output<msg::StereoImage>("stereo", "the two eyes, BGR8 (undistorted with a calibration file)");
    d.output<msg::JointState>("joint_state", "joint angles and velocities");
    d.param<std::string>("left").doc("left (or side-by-side) source: v4l2:0, v4l2:/dev/video0, gst:PIPELINE, "
                                     "firewire:0, file:VIDEO, glob:PATTERN");
    d.param<std::string>("right").default_value("").doc("right source (empty for side_by_side)");
    d.param<std::string>("layout").default_value("pair").choices({"pair", "side_by_side"})
        .doc("two devices paired by timestamp, or one device with both eyes side by side");
    d.param<int>("width").default_value(640).unit("px").range(16, 640).doc("image width per eye");
    d.param<int>("height").default_value(480).unit("px").range(16, 480).doc("image height");
    d.param<double>("fps").default_value(30).unit("Hz").range(1, 240).doc("frame rate");
    d.param<std::string>("calibration").default_value("").doc("fovea calibrate YAML: undistort both eyes");
    d.param<std::string>("motors").default_value("gpio").choices({"gpio", "none"})
        .doc("gpio: the libgpiod stepper board; none: cameras only (recordings)");
    d.param<std::string>("gpio_chip").default_value("gpiochip0").doc("GPIO chip of the motor board");
    d.param<double>("steps_per_deg").default_value(100).unit("1/deg").range(1, 100000)
        .doc("motor steps x microstepping x gear ratio / 360, all axes");
    d.periodic("fps");
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    command_in_ = ctx.input<msg::JointCommand>("command");
    stereo_out_ = ctx.output<msg::StereoImage>("stereo");
    state_out_ = ctx.output<msg::JointState>("joint_state");

    real::CaptureCameraConfig cam;
    cam.layout = ctx.param<std::string>("layout") == "side_by_side" ? real::CaptureCameraConfig::Layout::side_by_side
                                                                    : real::CaptureCameraConfig::Layout::pair;
    cam.left = real::parse_capture_source(ctx.param<std::string>("left"));
    if (cam.layout == real::CaptureCameraConfig::Layout::pair) {
      const std::string right = ctx.param<std::string>("right");
      if (right.empty()) throw std::invalid_argument("parameter 'right' is required when layout = pair");
      cam.right = real::parse_capture_source(right);
    }
    cam.width_px = ctx.param<int>("width");
    cam.height_px = ctx.param<int>("height");
    cam.fps = ctx.param<double>("fps");
    cam.calibration_file = ctx.param<std::string>("calibration");
    // Device frames are stamped with the graph clock, the time every component sees.
    const Clock* clock = &ctx.clock();
    cam.clock = [clock] { return clock->now_ns(); };
    camera_ = std::make_unique<real::CaptureStereoCamera>(cam);
    check_fits(camera_->info());

    if (ctx.param<std::string>("motors") == "gpio") {
      real::GpioBoardConfig board = real::default_gpio_board_config();
      board.chip = ctx.param<std::string>("gpio_chip");
      for (auto& axis : board.axes) axis.steps_per_deg = ctx.param<double>("steps_per_deg");
      try {
        motors_ = real::open_gpio_head_motors(board);
      } catch (const std::exception& e) {
        throw std::runtime_error(std::string(e.what()) + " (motors = none runs the cameras without the board)");
      }
      motors_->enable(ctx.clock().now_ns());
      motors_->start_homing(ctx.clock().now_ns());
    }
    lost_metric_ = ctx.metric("camera_lost");
    frames_metric_ = ctx.metric("camera_frames");
    rejected_metric_ = ctx.metric("rejected_commands");
  }

  void deactivate() override {
    if (motors_) motors_->stop(ctx_->clock().now_ns());
  }

  void step(const Trigger& trigger) override {
    const std::int64_t now = ctx_->clock().now_ns();
    while (auto c = command_in_.take()) {
      if (motors_) apply_command(*motors_, *c, now, counts_);
    }
    rejected_metric_.set(static_cast<double>(counts_.rejected));
    if (motors_) motors_->update(now);
    if (trigger.kind != Trigger::Kind::kPeriod) return;

    if (auto image = stereo_out_.loan()) {
      wrap_loan(*image, camera_->info(), frame_);
      if (camera_->grab(now, frame_)) {
        image->hdr().stamp_ns(frame_.left_stamp_ns);
        image->hdr().delivered_ns(now);  // the driver handed it over in this grab
        set_frame_id(image->hdr(), "head");
        image.publish();
        frames_metric_.set(static_cast<double>(++frames_));
      }
    }
    // A lost camera is reported once per loss, then retried by the camera itself.
    const bool lost = camera_->status().health != CameraHealth::ok;
    if (lost && !was_lost_) ctx_->log("camera: " + camera_->status().message);
    if (lost != was_lost_) lost_metric_.set(lost ? 1 : 0);
    was_lost_ = lost;

    if (motors_) {
      msg::JointState state;
      fill_joint_state(motors_->state(), state);
      state.hdr().stamp_ns(now);
      state.hdr().delivered_ns(now);

      state_out_.publish(state);
    }
  }

 private:
  Context* ctx_ = nullptr;
  Input<msg::JointCommand> command_in_;
  Output<msg::StereoImage> stereo_out_;
  Output<msg::JointState> state_out_;
  std::unique_ptr<real::CaptureStereoCamera> camera_;
  std::unique_ptr<real::GpioHeadMotors> motors_;
  StereoFrame frame_;
  CommandCounts counts_;
  bool was_lost_ = false;
  std::uint64_t frames_ = 0;
  Metric lost_metric_, frames_metric_, rejected_metric_;
};

}  // namespace fovea::hal::plugins

FOVEA_COMPONENT(fovea::hal::plugins::RealHeadComponent, "real_head")
