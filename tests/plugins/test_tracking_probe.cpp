// Diagnosis of the tracking loop: per frame, what the controllers estimated (the raw and filtered
// ZDF centroid, the flow velocity, the tracker's command) next to the truth in the same image
// coordinates (the target centre projected into both eyes with the joints at that frame), written
// as probe.csv into the run's output folder. Evaluation only: it reads the ground truth, so
// validation keeps it out of the controller path; the controllers never see what it writes.
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "common/logpolar_io.hpp"
#include "fovea/component.hpp"
#include "hal/sim/head_kinematics.hpp"

namespace fovea::test {

class TrackingProbe : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test: logs estimates next to the truth in image coordinates (probe.csv)");
    d.evaluation_only();
    d.input<msg::HeadGroundTruth>("ground_truth", "sim_head's ground truth");
    d.input<msg::JointState>("joint_state", "joints, stamped like the ground truth");
    d.input<msg::TargetEstimate>("target_raw", "centroid output");
    d.input<msg::TargetEstimate>("target", "lowpass output");
    d.input<msg::ImageVelocity>("velocity", "optical_flow output");
    d.input<msg::JointCommand>("command", "joint commands");
    d.input<msg::LogPolarStereoImage>("logpolar", "log-polar maps (dumped with dump_maps)");
    d.param<bool>("dump_maps").default_value(false).doc("write the grey maps to maps.bin");
    d.param<double>("focal_px").default_value(534).unit("px").range(50, 5000).doc("as sim_head");
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    truth_in_ = ctx.input<msg::HeadGroundTruth>("ground_truth");
    joints_in_ = ctx.input<msg::JointState>("joint_state");
    raw_in_ = ctx.input<msg::TargetEstimate>("target_raw");
    filtered_in_ = ctx.input<msg::TargetEstimate>("target");
    velocity_in_ = ctx.input<msg::ImageVelocity>("velocity");
    command_in_ = ctx.input<msg::JointCommand>("command");
    focal_px_ = ctx.param<double>("focal_px");
    logpolar_in_ = ctx.input<msg::LogPolarStereoImage>("logpolar");
    if (ctx.param<bool>("dump_maps")) maps_file_ = std::fopen((ctx.output_dir() + "/maps.bin").c_str(), "wb");
  }

  void step(const Trigger&) override {
    while (auto s = logpolar_in_.take()) {
      if (maps_file_ == nullptr) continue;
      if (!maps_.left().data || maps_.left().rows != static_cast<int>(components::map_rings(s->geometry()))) {
        maps_.allocate(*components::retina_for(s->geometry(), 1 << 20));
      }
      if (!maps_.read(*s)) continue;
      const std::int64_t stamp = s->hdr().stamp_ns();
      const int rows = maps_.left().rows, cols = maps_.left().cols;
      std::fwrite(&stamp, sizeof stamp, 1, maps_file_);
      std::fwrite(&rows, sizeof rows, 1, maps_file_);
      std::fwrite(&cols, sizeof cols, 1, maps_file_);
      std::fwrite(maps_.left().clone().data, sizeof(float), static_cast<std::size_t>(rows) * cols, maps_file_);
      std::fwrite(maps_.right().clone().data, sizeof(float), static_cast<std::size_t>(rows) * cols, maps_file_);
    }
    while (auto g = truth_in_.take()) {
      Row& r = rows_[g->hdr().stamp_ns()];
      r.target = {g->target_x_m(), g->target_y_m(), g->target_z_m()};
      r.fix_pan = g->fixation_pan_deg();
      r.fix_tilt = g->fixation_tilt_deg();
      r.has_truth = true;
    }
    while (auto j = joints_in_.take()) {
      Row& r = rows_[j->hdr().stamp_ns()];
      r.joints = {j->pan_deg(), j->tilt_deg(), j->left_vergence_deg(), j->right_vergence_deg()};
      r.has_joints = true;
    }
    while (auto t = raw_in_.take()) {
      Row& r = rows_[t->hdr().stamp_ns()];
      r.raw_valid = t->valid();
      r.raw_x = t->centroid_x_px();
      r.raw_y = t->centroid_y_px();
      r.area = t->area_px();
    }
    while (auto t = filtered_in_.take()) {
      Row& r = rows_[t->hdr().stamp_ns()];
      r.lp_x = t->centroid_x_px();
      r.lp_y = t->centroid_y_px();
    }
    while (auto v = velocity_in_.take()) {
      Row& r = rows_[v->hdr().stamp_ns()];
      r.flow_valid = v->valid();
      r.flow_x = v->velocity_x_px_s();
      r.flow_y = v->velocity_y_px_s();
      r.flow_since = v->since_ns();
    }
    while (auto c = command_in_.take()) {
      if (!(c->joints() & msg::JOINT_PAN)) continue;
      Row& r = rows_[c->hdr().stamp_ns()];
      r.cmd_mode = c->mode();
      r.cmd_pan = c->pan();
      r.cmd_tilt = c->tilt();
    }
  }

  void deactivate() override {
    if (maps_file_ != nullptr) std::fclose(maps_file_);
    maps_file_ = nullptr;
    const hal::sim::HeadKinematics k{hal::sim::HeadGeometry{}};
    const std::string path = ctx_->output_dir() + "/probe.csv";
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (f == nullptr) return;
    std::fprintf(f,
                 "t,pan,tilt,lv,rv,fix_pan,fix_tilt,true_lx,true_ly,true_rx,true_ry,raw_valid,raw_x,"
                 "raw_y,area,lp_x,lp_y,flow_valid,flow_x,flow_y,flow_since,cmd_mode,cmd_pan,cmd_tilt\n");
    for (const auto& [stamp, r] : rows_) {
      if (!r.has_truth || !r.has_joints) continue;
      double xy[2][2];
      for (int eye = 0; eye < 2; ++eye) {
        const Eigen::Vector3d p = k.camera_pose(r.joints, eye == 0).inverse() * r.target;
        xy[eye][0] = focal_px_ * p.x() / p.z();
        xy[eye][1] = focal_px_ * p.y() / p.z();
      }
      std::fprintf(f,
                   "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.2f,%.2f,%.2f,%.2f,%d,%.2f,%.2f,%.0f,%.2f,%.2f,"
                   "%d,%.2f,%.2f,%.4f,%d,%.4f,%.4f\n",
                   static_cast<double>(stamp) * 1e-9, r.joints[0], r.joints[1], r.joints[2],
                   r.joints[3], r.fix_pan, r.fix_tilt, xy[0][0], xy[0][1], xy[1][0], xy[1][1],
                   r.raw_valid ? 1 : 0, r.raw_x, r.raw_y, r.area, r.lp_x, r.lp_y,
                   r.flow_valid ? 1 : 0, r.flow_x, r.flow_y,
                   static_cast<double>(r.flow_since) * 1e-9, r.cmd_mode, r.cmd_pan, r.cmd_tilt);
    }
    std::fclose(f);
  }

 private:
  struct Row {
    bool has_truth = false, has_joints = false, raw_valid = false, flow_valid = false;
    Eigen::Vector3d target = Eigen::Vector3d::Zero();
    hal::PerJoint<double> joints{};
    double fix_pan = 0, fix_tilt = 0;
    double raw_x = NAN, raw_y = NAN, area = 0, lp_x = NAN, lp_y = NAN;
    double flow_x = NAN, flow_y = NAN;
    std::int64_t flow_since = 0;
    int cmd_mode = -1;
    double cmd_pan = NAN, cmd_tilt = NAN;
  };

  Context* ctx_ = nullptr;
  Input<msg::HeadGroundTruth> truth_in_;
  Input<msg::JointState> joints_in_;
  Input<msg::TargetEstimate> raw_in_, filtered_in_;
  Input<msg::ImageVelocity> velocity_in_;
  Input<msg::JointCommand> command_in_;
  Input<msg::LogPolarStereoImage> logpolar_in_;
  components::GreyMaps maps_;
  std::FILE* maps_file_ = nullptr;
  double focal_px_ = 534;
  std::map<std::int64_t, Row> rows_;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::TrackingProbe, "test_tracking_probe")
