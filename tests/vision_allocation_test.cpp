// The steady-state per-frame path of the vision plug-ins allocates nothing (STYLE.md: "prove it
// with a test"), measured through the real loader, the real runner and real Fast DDS on
// tests/graphs/vision.xml: camera -> logpolar -> disparity -> sink.
//
// Fast DDS's threads allocate as they please, so allocations are counted per thread
// (tests/support/allocation_counter: thread_allocation_count). Each real component, as its
// plug-in's PluginInfo creates it, is wrapped in a decorator that reads the counter of the thread
// running step() around every step, and hands the component a decorated Context whose ports
// forward to the runtime's and count what happens inside them separately. Fast DDS allocates on
// the step thread inside take() and publish() (SharedMemTransport::copy_to_shared_buffer for the
// DATA and ACKNACK it sends, StatefulWriter::check_acked_status): that is outside the
// components, so it is recorded, not asserted. Asserted, after warm-up, over kSteps steps of each
// component:
//  * the component's own code allocates nothing: the step minus the port calls it made;
//  * nothing else on the step thread does either, from the first counted step to the last:
//    the runtime's dispatcher and step bookkeeping between steps, plus the above. Checked when
//    every step ran on the dispatcher: short steps run on the Fast DDS listener thread
//    (docs/architecture.md), and between steps that thread is Fast DDS's.
// Nothing of the runtime is changed.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <map>
#include <mutex>
#include <ostream>
#include <string>
#include <thread>
#include <vector>

#include "allocation_counter.hpp"
#include "fovea/runtime.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

using namespace std::chrono_literals;

// Allocations inside the runtime's port calls on this thread (they call into Fast DDS).
thread_local long t_port_allocations = 0;

// Brackets a port call: what it allocates on this thread is Fast DDS's, not the component's.
template <class F>
auto in_port(F&& f) noexcept {
  const long before = test::thread_allocation_count();
  auto result = f();
  t_port_allocations += test::thread_allocation_count() - before;
  return result;
}

class CountingReader final : public detail::ReaderPort {
 public:
  explicit CountingReader(detail::ReaderPort* real) : real_(real) {}
  int index() const noexcept override { return real_->index(); }
  const void* take(bool latest, detail::SampleMeta& meta, int& slot) noexcept override {
    return in_port([&] { return real_->take(latest, meta, slot); });
  }
  bool still_valid(int slot) noexcept override {
    return in_port([&] { return real_->still_valid(slot); });
  }
  void release(int slot) noexcept override {
    in_port([&] {
      real_->release(slot);
      return 0;
    });
  }
  bool connected() const noexcept override { return real_->connected(); }

 private:
  detail::ReaderPort* real_;
};

class CountingWriter final : public detail::WriterPort {
 public:
  explicit CountingWriter(detail::WriterPort* real) : real_(real) {}
  void* loan() noexcept override {
    return in_port([&] { return real_->loan(); });
  }
  bool publish_loan(void* sample) noexcept override {
    return in_port([&] { return real_->publish_loan(sample); });
  }
  void discard_loan(void* sample) noexcept override {
    in_port([&] {
      real_->discard_loan(sample);
      return 0;
    });
  }
  bool publish_copy(const void* sample) noexcept override {
    return in_port([&] { return real_->publish_copy(sample); });
  }
  std::uint64_t next_seq() noexcept override { return real_->next_seq(); }
  std::int64_t now_ns() const noexcept override { return real_->now_ns(); }
  bool connected() const noexcept override { return real_->connected(); }

 private:
  detail::WriterPort* real_;
};

// Context's port and parameter look-ups are protected; a pointer to member formed through a
// derived class reaches them on the runtime's Context ([class.protected]).
struct ContextAccess : Context {
  static const ParamValue& param(const Context& c, std::string_view name, ParamType type) {
    return (c.*(&ContextAccess::param_value))(name, type);
  }
  static detail::ReaderPort* reader(Context& c, std::string_view name, std::string_view type) {
    return (c.*(&ContextAccess::reader_port))(name, type);
  }
  static detail::WriterPort* writer(Context& c, std::string_view name, std::string_view type) {
    return (c.*(&ContextAccess::writer_port))(name, type);
  }
};

// The runtime's Context, with its ports wrapped.
class CountingContext final : public Context {
 public:
  explicit CountingContext(Context& real) : real_(real) {}
  const Clock& clock() const override { return real_.clock(); }
  Metric metric(std::string_view name) override { return real_.metric(name); }
  std::string_view name() const override { return real_.name(); }
  std::string output_dir() const override { return real_.output_dir(); }
  void log(std::string_view message) override { real_.log(message); }
  void request_shutdown(std::string_view reason) override { real_.request_shutdown(reason); }

 protected:
  const ParamValue& param_value(std::string_view name, ParamType type) const override {
    return ContextAccess::param(real_, name, type);
  }
  detail::ReaderPort* reader_port(std::string_view name, std::string_view type) override {
    detail::ReaderPort* real = ContextAccess::reader(real_, name, type);
    if (real == nullptr) return nullptr;
    return readers_.emplace_back(std::make_unique<CountingReader>(real)).get();
  }
  detail::WriterPort* writer_port(std::string_view name, std::string_view type) override {
    detail::WriterPort* real = ContextAccess::writer(real_, name, type);
    if (real == nullptr) return nullptr;
    return writers_.emplace_back(std::make_unique<CountingWriter>(real)).get();
  }

 private:
  Context& real_;
  std::vector<std::unique_ptr<CountingReader>> readers_;
  std::vector<std::unique_ptr<CountingWriter>> writers_;
};

// What one wrapped component saw. Written on its step threads, read by the test, under the mutex.
// Steps may run on two threads: the component's dispatcher, and the Fast DDS listener thread once
// its steps have proved short (docs/architecture.md). A thread's first steps may allocate what
// libraries keep per thread (OpenCV's thread-local buffers): a step counts once its thread has
// run kThreadWarmUp steps of this component.
constexpr int kThreadWarmUp = 5;
struct StepStats {
  std::mutex mutex;
  bool counting = false;  // set by the test once warmed up
  long steps = 0;         // steps while counting
  long own = 0;           // allocations in those steps outside the port calls
  long in_ports = 0;      // allocations inside the port calls (Fast DDS)
  long thread_total = 0;  // everything on the step thread from the first counted step to the last
  long first_thread_count = -1;
  long first_port_count = 0;
  std::thread::id thread;
  bool one_thread = true;
  struct Seen {
    std::thread::id id;
    int steps = 0;
  };
  std::array<Seen, 8> threads{};  // no allocation while stepping
  // Steps this thread has run so far, this one included (0: more threads than slots).
  int steps_on_this_thread() {
    for (Seen& t : threads) {
      if (t.id == std::this_thread::get_id() || t.id == std::thread::id()) {
        t.id = std::this_thread::get_id();
        return ++t.steps;
      }
    }
    return 0;
  }
};

// The real component, as its plug-in's PluginInfo made it, with step() bracketed by the counter.
class CountingComponent final : public Component {
 public:
  CountingComponent(const PluginInfo* real, StepStats* stats)
      : real_(real), inner_(real->create()), stats_(stats) {}
  ~CountingComponent() override { real_->destroy(inner_); }

  void configure(Context& ctx) override {
    context_ = std::make_unique<CountingContext>(ctx);
    inner_->configure(*context_);
  }
  void activate() override { inner_->activate(); }
  void deactivate() override { inner_->deactivate(); }
  void cleanup() override { inner_->cleanup(); }
  void step(const Trigger& trigger) override {
    const long before = test::thread_allocation_count();
    const long ports_before = t_port_allocations;
    inner_->step(trigger);
    const long in_ports = t_port_allocations - ports_before;
    const long all = test::thread_allocation_count() - before;
    std::lock_guard lock(stats_->mutex);  // std::mutex: no allocation
    if (stats_->steps_on_this_thread() <= kThreadWarmUp || !stats_->counting) return;
    if (stats_->first_thread_count < 0) {
      stats_->first_thread_count = before;
      stats_->first_port_count = ports_before;
      stats_->thread = std::this_thread::get_id();
    }
    stats_->one_thread &= stats_->thread == std::this_thread::get_id();
    ++stats_->steps;
    stats_->own += all - in_ports;
    stats_->in_ports += in_ports;
    // Since the first counted step began, on this thread, minus what the ports did meanwhile.
    stats_->thread_total = test::thread_allocation_count() - stats_->first_thread_count -
                           (t_port_allocations - stats_->first_port_count);
  }

 private:
  const PluginInfo* real_;
  Component* inner_;
  StepStats* stats_;
  std::unique_ptr<CountingContext> context_;
};

// PluginInfo::create is a plain function pointer: one wrapper per wrapped slot.
struct Wrapped {
  const PluginInfo* real = nullptr;
  StepStats stats;
  PluginInfo info{};
  Plugin plugin;
};
Wrapped g_wrapped[2];

template <int kSlot>
Component* create_counting() {
  return new CountingComponent(g_wrapped[kSlot].real, &g_wrapped[kSlot].stats);
}
void destroy_counting(Component* c) { delete c; }

template <int kSlot>
void wrap(ResolvedComponent& rc) {
  Wrapped& w = g_wrapped[kSlot];
  w.real = rc.plugin->info;
  w.info = *rc.plugin->info;
  w.info.create = &create_counting<kSlot>;
  w.info.destroy = &destroy_counting;
  w.plugin.name = rc.plugin->name;
  w.plugin.path = rc.plugin->path;
  w.plugin.declaration = rc.plugin->declaration;
  w.plugin.info = &w.info;
  rc.plugin = &w.plugin;
}

struct Case {
  const char* encoding;
  const char* method;
  const char* shift_px;
  int domain;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.encoding << " " << c.method; }

class VisionAllocation : public ::testing::TestWithParam<Case> {};

// Warms up (the first frames build the retina's and the estimator's tables, the loans and the
// thread-local buffers), then counts kSteps steps of each component.
TEST_P(VisionAllocation, SteadyStateStepsOfLogpolarAndDisparityAllocateNothing) {
  constexpr double kWarmUpFrames = 10;
  constexpr long kSteps = 40;
  const Case& param = GetParam();
  PluginRegistry registry;
  test::load_plugins(registry);
  std::vector<Diagnostic> diagnostics;
  const GraphSpec graph = read_graph(test::graphs_dir() + "/vision.xml",
                                     {{"encoding", param.encoding},
                                      {"method", param.method},
                                      {"shift_px", param.shift_px},
                                      {"fps", "100"}},
                                     diagnostics);
  auto rc = validate_graph(graph, registry, {}, "", diagnostics);
  for (const auto& d : diagnostics) ADD_FAILURE() << d.str();
  ASSERT_FALSE(rc.empty());
  const char* names[2] = {"retina", "disparity"};
  for (auto& c : rc) {
    if (c.name == names[0]) wrap<0>(c);
    if (c.name == names[1]) wrap<1>(c);
  }
  ASSERT_EQ(g_wrapped[0].plugin.name, "logpolar");
  ASSERT_EQ(g_wrapped[1].plugin.name, "disparity");
  for (Wrapped& w : g_wrapped) {
    std::lock_guard lock(w.stats.mutex);
    w.stats.counting = false;
    w.stats.steps = w.stats.own = w.stats.in_ports = w.stats.thread_total = 0;
    w.stats.first_thread_count = -1;
    w.stats.one_thread = true;
    w.stats.threads = {};
  }

  test::TempDir out;
  RunOptions o;
  o.domain = param.domain;
  o.output_dir = out.path();
  GraphRunner runner(graph, rc, "", o);
  runner.start();
  const auto frames = [&] { return runner.report()["metrics"].value("disparity_frames", 0.0); };
  for (int i = 0; i < 800 && frames() < kWarmUpFrames; ++i) std::this_thread::sleep_for(25ms);
  ASSERT_GE(frames(), kWarmUpFrames) << runner.report().dump(2);
  for (Wrapped& w : g_wrapped) {
    std::lock_guard lock(w.stats.mutex);
    w.stats.counting = true;
  }
  const auto counted = [](Wrapped& w) {
    std::lock_guard lock(w.stats.mutex);
    return w.stats.steps;
  };
  for (int i = 0; i < 800 && std::min(counted(g_wrapped[0]), counted(g_wrapped[1])) < kSteps; ++i) {
    std::this_thread::sleep_for(25ms);
  }
  runner.stop();
  const auto report = runner.report();
  for (int k = 0; k < 2; ++k) {
    StepStats& s = g_wrapped[k].stats;
    std::lock_guard lock(s.mutex);
    SCOPED_TRACE(names[k]);
    ASSERT_GE(s.steps, kSteps) << report.dump(2);
    EXPECT_EQ(s.own, 0) << "allocations in " << s.steps << " steps of the component's own code";
    // Between steps a Fast DDS listener thread runs Fast DDS, which allocates: the whole thread is
    // ours only when every counted step ran on the component's dispatcher.
    const bool on_dispatcher_only =
        s.one_thread && report["components"][names[k]]["steps_on_dds_thread"].get<long>() == 0;
    if (on_dispatcher_only) {
      EXPECT_EQ(s.thread_total, 0) << "allocations on the step thread outside Fast DDS calls";
    }
    RecordProperty(std::string(names[k]) + "_steps_on_one_dispatcher_thread",
                   on_dispatcher_only ? "yes" : "no");
    EXPECT_EQ(report["components"][names[k]]["errors"].get<int>(), 0) << report.dump(2);
    RecordProperty(std::string(names[k]) + "_steps", std::to_string(s.steps));
    RecordProperty(std::string(names[k]) + "_fastdds_allocations_per_step",
                   std::to_string(static_cast<double>(s.in_ports) / s.steps));
  }
  // The pipeline still did its job while being counted.
  EXPECT_NEAR(report["metrics"]["disparity_px"].get<double>(), std::stod(param.shift_px), 1.0);
}

INSTANTIATE_TEST_SUITE_P(EncodingsAndMethods, VisionAllocation,
                         ::testing::Values(Case{"bgr8", "ncc", "12", 85},
                                           Case{"mono8", "ncc", "-20", 86},
                                           Case{"bgr8", "ssd3", "7", 87}));

}  // namespace
}  // namespace fovea
