// Drives a simulated graph clock: publishes ClockTick samples, paced by the wall clock.
#include "fovea/component.hpp"

namespace fovea::test {

class ClockSource : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test simulator clock: graph time advances by step_ms at every wall-clock tick");
    d.output<msg::ClockTick>("clock", "graph time");
    d.param<double>("rate_hz").default_value(100).unit("Hz").range(1, 10000).doc("ticks per wall second");
    d.param<double>("step_ms").unit("ms").range(0.001, 1000).doc("graph time per tick");
    d.periodic("rate_hz", Declaration::Pacing::kWallClock);
  }
  void configure(Context& ctx) override {
    out_ = ctx.output<msg::ClockTick>("clock");
    step_ns_ = static_cast<std::int64_t>(ctx.param<double>("step_ms") * 1e6);
  }
  void step(const Trigger&) override {
    msg::ClockTick tick;
    tick.now_ns(++tick_ * step_ns_);
    tick.tick(static_cast<std::uint64_t>(tick_));
    out_.publish(tick);
  }

 private:
  Output<msg::ClockTick> out_;
  std::int64_t step_ns_ = 0, tick_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::ClockSource, "test_clock_source")
