// A component that fails on purpose: in configure, by throwing from every n-th step, or by
// aborting its process (a crash, for the supervisor's tests).
#include <cstdlib>
#include <stdexcept>

#include "fovea/component.hpp"

namespace fovea::test {

class Faulty : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test component that throws: from configure, or from every n-th step");
    d.input<msg::StereoImage>("stereo", "each sample taken is one step");
    d.param<bool>("fail_configure").default_value(false).doc("throw from configure()");
    d.param<int>("throw_every").default_value(1).range(1, 1000000).doc("throw from every n-th step");
    d.param<int>("abort_after_steps").default_value(0).range(0, 1000000)
        .doc("abort the process (SIGABRT) at this step instead of throwing (0: never)");
  }
  void configure(Context& ctx) override {
    if (ctx.param<bool>("fail_configure")) throw std::runtime_error("configured to fail");
    in_ = ctx.input<msg::StereoImage>("stereo");
    every_ = ctx.param<int>("throw_every");
    abort_after_ = ctx.param<int>("abort_after_steps");
    steps_ = ctx.metric("faulty_steps");
  }
  void step(const Trigger&) override {
    // Steps with a sample only: a notification can come for a sample an earlier step of the same
    // wake-up already took (the runner steps again while samples are unread), and that step takes
    // nothing. Counting it made pipeline_test's 20 frames 21 steps under ASan's timing.
    if (!in_.take()) return;
    steps_.set(static_cast<double>(++n_));
    if (abort_after_ > 0) {
      if (n_ >= abort_after_) std::abort();
      return;
    }
    if (n_ % every_ == 0) throw std::runtime_error("step " + std::to_string(n_) + " failed on purpose");
  }

 private:
  Input<msg::StereoImage> in_;
  int every_ = 1;
  int abort_after_ = 0;
  long n_ = 0;
  Metric steps_;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::Faulty, "test_faulty")
