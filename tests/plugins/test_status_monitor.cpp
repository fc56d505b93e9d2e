// Reads the runtime's ComponentStatus samples, as a remote monitor would.
#include <set>
#include <string>

#include "fovea/component.hpp"

namespace fovea::test {

class StatusMonitor : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test monitor: counts ComponentStatus samples and the components they name");
    d.input<msg::ComponentStatus>("status", "fovea/status (written by the runtime)");
  }
  void configure(Context& ctx) override {
    in_ = ctx.input<msg::ComponentStatus>("status");
    samples_ = ctx.metric("monitor_samples");
    components_ = ctx.metric("monitor_components");
    camera_published_ = ctx.metric("monitor_camera_published");
  }
  void step(const Trigger&) override {
    while (auto s = in_.take()) {
      const std::string name(s->component_name().data());
      seen_.insert(name);
      if (name == "camera") camera_published_.set(static_cast<double>(s->published()));
      samples_.set(static_cast<double>(++n_));
    }
    components_.set(static_cast<double>(seen_.size()));
  }

 private:
  Input<msg::ComponentStatus> in_;
  std::set<std::string> seen_;
  long n_ = 0;
  Metric samples_, components_, camera_published_;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::StatusMonitor, "test_status_monitor")
