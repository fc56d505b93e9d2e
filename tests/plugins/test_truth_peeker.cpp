// A controller that tries to read the ground truth: graph validation must refuse it.
#include "fovea/component.hpp"

namespace fovea::test {

class TruthPeeker : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test: a would-be controller reading ground truth (refused by validation)");
    d.input<msg::HeadGroundTruth>("ground_truth", "what no controller may read");
  }
  void configure(Context& ctx) override { in_ = ctx.input<msg::HeadGroundTruth>("ground_truth"); }
  void step(const Trigger&) override { in_.take(); }

 private:
  Input<msg::HeadGroundTruth> in_;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::TruthPeeker, "test_truth_peeker")
