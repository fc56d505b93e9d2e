#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <set>
#include <thread>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "clocks.hpp"
#include "dds.hpp"
#include "fovea/access.hpp"
#include "fovea/enforce.hpp"
#include "fovea/runtime.hpp"

namespace fovea {
namespace {

using Steady = std::chrono::steady_clock;

// Processing latency of the last kWindow steps, kept without allocation on the per-frame path.
class LatencyWindow {
 public:
  static constexpr std::size_t kWindow = 8192;
  void add(double us) noexcept {
    samples_[next_ % kWindow] = static_cast<float>(us);
    ++next_;
  }
  std::uint64_t count() const { return next_; }
  // Quantile q in [0, 1] over the window, or 0 with no samples.
  double quantile(double q) const {
    const std::size_t n = std::min<std::uint64_t>(next_, kWindow);
    if (n == 0) return 0;
    std::vector<float> v(samples_.begin(), samples_.begin() + static_cast<std::ptrdiff_t>(n));
    const std::size_t k = std::min(n - 1, static_cast<std::size_t>(q * static_cast<double>(n)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }

 private:
  std::vector<float> samples_ = std::vector<float>(kWindow);
  std::uint64_t next_ = 0;
};

// An output declared by the plug-in but bound to no topic: it accepts samples and drops them.
class UnboundWriter final : public detail::WriterPort {
 public:
  UnboundWriter(dds::Session& session, const std::string& type, const Clock& clock)
      : type_(session.type(type)), clock_(clock), scratch_(type_->createData()) {}
  ~UnboundWriter() override { type_->deleteData(scratch_); }
  void* loan() noexcept override { return scratch_; }
  bool publish_loan(void*) noexcept override { return true; }
  void discard_loan(void*) noexcept override {}
  bool publish_copy(const void*) noexcept override { return true; }
  std::uint64_t next_seq() noexcept override { return seq_++; }
  std::int64_t now_ns() const noexcept override { return clock_.now_ns(); }
  bool connected() const noexcept override { return false; }

 private:
  eprosima::fastdds::dds::TypeSupport type_;
  const Clock& clock_;
  void* scratch_;
  std::uint64_t seq_ = 0;
};

void copy_name(char* dst, std::size_t size, const std::string& src) {
  const std::size_t n = std::min(size - 1, src.size());
  std::memcpy(dst, src.data(), n);
  dst[n] = '\0';
}

template <std::size_t N>
void copy_name(std::array<char, N>& dst, const std::string& src) {
  copy_name(dst.data(), N, src);
}

}  // namespace

// Set by the first component that asks the run to end.
struct ShutdownRequest {
  std::mutex mutex;
  std::string reason;
};

// One component, its ports and its threads. It is the component's Context while it configures.
class ComponentHost final : public Context {
 public:
  ComponentHost(ResolvedComponent rc, dds::Session& session, const Clock& clock, std::string output_dir,
                ShutdownRequest& shutdown)
      : rc_(std::move(rc)), session_(session), clock_(clock), output_dir_(std::move(output_dir)),
        shutdown_(&shutdown) {}

  ~ComponentHost() override { destroy(); }

  const ResolvedComponent& spec() const { return rc_; }

  void create_ports() {
    // Input i is bit i of the dispatcher's pending word; bit 63 is its stop bit.
    FOVEA_ENFORCE(rc_.inputs.size() < 63, "a component may declare at most 62 inputs");
    for (const auto& in : rc_.inputs) {
      if (in.topic.empty()) {
        readers_.push_back(nullptr);
        continue;
      }
      const bool triggers = in.spec->triggers;
      auto callback = triggers ? std::function<void(int)>([this](int index) { on_data(index); })
                              : std::function<void(int)>([](int) {});
      readers_.push_back(std::make_unique<dds::ReaderPort>(session_, in.topic, in.spec->type_name, in.qos,
                                                           in.index, std::move(callback), rc_.name, &clock_));
    }
    for (const auto& out : rc_.outputs) {
      if (out.topic.empty()) {
        unbound_writers_.push_back(std::make_unique<UnboundWriter>(session_, out.spec->type_name, clock_));
        writers_.push_back(nullptr);
      } else {
        writers_.push_back(
            std::make_unique<dds::WriterPort>(session_, out.topic, out.spec->type_name, out.qos, clock_, rc_.name));
        unbound_writers_.push_back(nullptr);
      }
    }
  }

  /// Appends a line for each bound port matched to fewer endpoints than `readers` (expected
  /// readers of a topic, for outputs) or `writers` (expected writers, for inputs) say.
  void unmatched(const std::map<std::string, std::size_t>& readers,
                 const std::map<std::string, std::size_t>& writers, std::vector<std::string>& out) const {
    auto expected = [](const std::map<std::string, std::size_t>& m, const std::string& topic) {
      const auto it = m.find(topic);
      return it == m.end() ? std::size_t{0} : it->second;
    };
    for (std::size_t i = 0; i < readers_.size(); ++i) {
      if (!readers_[i]) continue;
      const std::string& topic = rc_.inputs[i].topic;
      const std::size_t want = expected(writers, topic), have = readers_[i]->matched_writers();
      if (have < want) {
        out.push_back(rc_.name + " input '" + rc_.inputs[i].spec->name + "' on " + topic + ": " +
                      std::to_string(have) + " of " + std::to_string(want) + " writers");
      }
    }
    for (std::size_t i = 0; i < writers_.size(); ++i) {
      if (!writers_[i]) continue;
      const std::string& topic = rc_.outputs[i].topic;
      const std::size_t want = expected(readers, topic), have = writers_[i]->matched_readers();
      if (have < want) {
        out.push_back(rc_.name + " output '" + rc_.outputs[i].spec->name + "' on " + topic + ": " +
                      std::to_string(have) + " of " + std::to_string(want) + " readers");
      }
    }
  }

  void configure() {
    component_ = rc_.plugin->info->create();
    state_ = msg::STATE_UNCONFIGURED;
    component_->configure(*this);
    state_ = msg::STATE_INACTIVE;
  }

  void activate() {
    component_->activate();
    active_ = true;
    state_ = msg::STATE_ACTIVE;
    for (auto& r : readers_) {
      if (r) r->set_active(true);
    }
    if (rc_.rate_hz > 0) {
      periodic_ = std::jthread([this](std::stop_token stop) { run_periodic(stop); });
    }
    bool triggered = false;
    for (const auto& r : readers_) {
      triggered |= r && rc_.inputs[static_cast<std::size_t>(r->index())].spec->triggers;
    }
    if (triggered) {
      dispatcher_ = std::jthread([this](std::stop_token stop) { run_dispatch(stop); });
      // Samples that arrived between port creation and activation are not lost.
      for (auto& r : readers_) {
        if (r && r->has_unread() && rc_.inputs[static_cast<std::size_t>(r->index())].spec->triggers) {
          notify(r->index());
        }
      }
    }
  }

  // Nothing to do: no step running or pending and no triggering input unread.
  bool idle() {
    if (!active_ || pending_.load() != 0) return !active_;
    if (!step_mutex_.try_lock()) return false;
    step_mutex_.unlock();
    for (const auto& r : readers_) {
      if (r && rc_.inputs[static_cast<std::size_t>(r->index())].spec->triggers && r->has_unread()) return false;
    }
    return true;
  }

  void deactivate() {
    if (!active_) return;
    for (auto& r : readers_) {
      if (r) r->set_active(false);
    }
    restore_priority();
    for (auto* t : {&periodic_, &dispatcher_}) {
      if (t->joinable()) {
        t->request_stop();
        t->join();
      }
    }
    std::lock_guard lock(step_mutex_);  // waits for a step running on a DDS thread
    active_ = false;
    if (component_ == nullptr) return;  // a restart failed to configure it again
    guarded("deactivate", [&] { component_->deactivate(); });
    state_ = msg::STATE_INACTIVE;
  }

  void cleanup() {
    if (component_ == nullptr) return;
    if (state_ != msg::STATE_UNCONFIGURED) guarded("cleanup", [&] { component_->cleanup(); });
    state_ = msg::STATE_FINALIZED;
  }

  void destroy() {
    deactivate();
    readers_.clear();
    writers_.clear();
    unbound_writers_.clear();
    if (component_ != nullptr) {
      rc_.plugin->info->destroy(component_);
      component_ = nullptr;
    }
  }

  void fill_status(msg::ComponentStatus& s, const std::string& graph, std::int64_t now_ns) const {
    s.hdr().stamp_ns(now_ns);
    copy_name(s.graph_name(), graph);
    copy_name(s.process_name(), rc_.process);
    copy_name(s.component_name(), rc_.name);
    copy_name(s.plugin_name(), rc_.plugin->name);
    s.state(state_.load());
    const auto c = counts();
    s.received(c.received);
    s.published(c.published);
    s.dropped(c.dropped);
    s.skipped(c.skipped);
    // Rejected input samples are errors of the component that would have read them (fovea status).
    s.errors(errors_.load() + c.rejected);
    std::lock_guard lock(stats_mutex_);
    s.latency_median_us(static_cast<float>(latency_.quantile(0.5)));
    s.latency_p99_us(static_cast<float>(latency_.quantile(0.99)));
    copy_name(s.last_error(), last_error_.empty() ? last_rejection() : last_error_);
  }

  nlohmann::json report() const {
    const auto c = counts();
    nlohmann::json j;
    j["plugin"] = rc_.plugin->name;
    j["process"] = rc_.process;
    j["received"] = c.received;
    j["published"] = c.published;
    j["dropped"] = c.dropped;
    j["skipped"] = c.skipped;  // of the dropped: older samples a take_latest skipped
    j["errors"] = errors_.load() + c.rejected;
    j["restarts"] = restarts_.load();
    j["rejected"] = c.rejected;
    // Per input: what a reader of several topics received of each (a stereo stream beside its
    // joint states), and what it dropped (lost in transit, or older samples a take_latest skipped:
    // "skipped", newest-only by design).
    for (std::size_t i = 0; i < readers_.size(); ++i) {
      if (!readers_[i]) continue;
      j["inputs"][rc_.inputs[i].spec->name] = {{"received", readers_[i]->counters().samples.load()},
                                               {"dropped", readers_[i]->counters().dropped.load()},
                                               {"skipped", readers_[i]->counters().skipped.load()}};
    }
    for (std::size_t i = 0; i < readers_.size(); ++i) {
      if (!readers_[i] || readers_[i]->counters().rejected.load() == 0) continue;
      j["rejected_by_input"][rc_.inputs[i].spec->name] = {
          {"count", readers_[i]->counters().rejected.load()},
          {"last", readers_[i]->counters().last_rejection.load()}};
    }
    if (const std::string r = last_rejection(); !r.empty()) j["last_rejection"] = r;
    std::lock_guard lock(stats_mutex_);
    j["steps"] = latency_.count();
    j["steps_on_dds_thread"] = inline_steps_.load();
    j["latency_us"] = {{"median", latency_.quantile(0.5)}, {"p99", latency_.quantile(0.99)}};
    j["cpu_us"] = {{"median", cpu_.quantile(0.5)}, {"p99", cpu_.quantile(0.99)}, {"steps", cpu_.count()}};
    if (!last_error_.empty()) j["last_error"] = last_error_;
    return j;
  }

  const std::deque<std::pair<std::string, double>>& metrics() const { return metrics_; }

  // --- Context -------------------------------------------------------------------------------
  const Clock& clock() const override { return clock_; }
  std::string_view name() const override { return rc_.name; }
  std::string output_dir() const override { return output_dir_; }
  void request_shutdown(std::string_view reason) override {
    std::lock_guard lock(shutdown_->mutex);
    if (shutdown_->reason.empty()) shutdown_->reason = rc_.name + ": " + std::string(reason);
  }
  void log(std::string_view message) override {
    std::lock_guard lock(log_mutex());
    std::cerr << "[" << rc_.name << "] " << message << "\n";
  }
  Metric metric(std::string_view name) override {
    for (auto& [k, v] : metrics_) {
      if (k == name) return Metric(&v);
    }
    auto& entry = metrics_.emplace_back(std::string(name), 0.0);
    return Metric(&entry.second);
  }

 protected:
  const ParamValue& param_value(std::string_view name, ParamType type) const override {
    const ParamSpec* spec = rc_.plugin->declaration.find_param(name);
    if (spec == nullptr) {
      throw std::logic_error("plug-in '" + rc_.plugin->name + "' asked for undeclared parameter '" +
                             std::string(name) + "'");
    }
    if (spec->type != type) {
      throw std::logic_error("plug-in '" + rc_.plugin->name + "' reads parameter '" + std::string(name) +
                             "' as " + std::string(to_string(type)) + ", but declared it " +
                             std::string(to_string(spec->type)));
    }
    return rc_.params.at(std::string(name));
  }

  detail::ReaderPort* reader_port(std::string_view name, std::string_view type) override {
    for (std::size_t i = 0; i < rc_.inputs.size(); ++i) {
      if (rc_.inputs[i].spec->name == name) {
        check_type("input", name, rc_.inputs[i].spec->type_name, type);
        return readers_[i].get();
      }
    }
    throw std::logic_error("plug-in '" + rc_.plugin->name + "' asked for undeclared input '" + std::string(name) + "'");
  }

  detail::WriterPort* writer_port(std::string_view name, std::string_view type) override {
    for (std::size_t i = 0; i < rc_.outputs.size(); ++i) {
      if (rc_.outputs[i].spec->name == name) {
        check_type("output", name, rc_.outputs[i].spec->type_name, type);
        if (writers_[i]) return writers_[i].get();
        return unbound_writers_[i].get();
      }
    }
    throw std::logic_error("plug-in '" + rc_.plugin->name + "' asked for undeclared output '" + std::string(name) + "'");
  }

 private:
  struct Counts {
    std::uint64_t received = 0, published = 0, dropped = 0, skipped = 0, rejected = 0;
  };

  // "input 'command' (topic T): <why>" of the last input that refused a sample, or "".
  std::string last_rejection() const {
    for (std::size_t i = 0; i < readers_.size(); ++i) {
      if (!readers_[i]) continue;
      if (const char* why = readers_[i]->counters().last_rejection.load()) {
        return "input '" + rc_.inputs[i].spec->name + "' (topic " + rc_.inputs[i].topic +
               ") rejected a sample: " + why;
      }
    }
    return "";
  }

  Counts counts() const {
    Counts c;
    for (const auto& r : readers_) {
      if (!r) continue;
      c.received += r->counters().samples.load();
      c.dropped += r->counters().dropped.load();
      c.skipped += r->counters().skipped.load();
      c.rejected += r->counters().rejected.load();
    }
    for (const auto& w : writers_) {
      if (!w) continue;
      c.published += w->counters().samples.load();
      c.dropped += w->counters().dropped.load();
    }
    return c;
  }

  void check_type(const char* kind, std::string_view name, const std::string& declared, std::string_view asked) const {
    if (declared != asked) {
      throw std::logic_error("plug-in '" + rc_.plugin->name + "' asked for " + kind + " '" + std::string(name) +
                             "' as " + std::string(asked) + ", but declared it " + declared);
    }
  }

  static std::mutex& log_mutex() {
    static std::mutex m;
    return m;
  }

  // Runs f; an exception is recorded as one error. True when f returned normally.
  template <class F>
  bool guarded(const char* what, F&& f) noexcept {
    try {
      f();
      return true;
    } catch (const std::exception& e) {
      record_error(std::string(what) + ": " + e.what());
    } catch (...) {
      record_error(std::string(what) + ": unknown exception");
    }
    return false;
  }

  // restart_after_errors: a component whose steps keep throwing may hold a broken state that only
  // a fresh instance clears. It is destroyed, created, configured and activated again in place,
  // under step_mutex_ (held by every caller of run_step), on the thread that ran the failing
  // step: its ports, threads and counters stay, so its peers see no change in the graph. A
  // restart that fails to configure leaves the component out (state error, steps skipped).
  void restart_component() noexcept {
    const auto n = restarts_.fetch_add(1) + 1;
    // The first restarts are logged, then every 100th: one that fails at frame rate must not flood.
    if (n <= 3 || n % 100 == 0) {
      log("restarting after " + std::to_string(consecutive_errors_) +
          " step errors in a row (restart_after_errors); restart " + std::to_string(n));
    }
    consecutive_errors_ = 0;
    guarded("deactivate", [&] { component_->deactivate(); });
    guarded("cleanup", [&] { component_->cleanup(); });
    rc_.plugin->info->destroy(component_);
    component_ = nullptr;
    state_ = msg::STATE_UNCONFIGURED;
    Component* fresh = nullptr;
    const bool ok = guarded("restart", [&] {
      fresh = rc_.plugin->info->create();
      fresh->configure(*this);
      fresh->activate();
    });
    if (ok) {
      component_ = fresh;
      state_ = msg::STATE_ACTIVE;
      return;
    }
    if (fresh != nullptr) rc_.plugin->info->destroy(fresh);
    state_ = msg::STATE_ERROR;
    log("restart failed: the component stays stopped");
  }

  void record_error(const std::string& message) noexcept {
    const auto n = errors_.fetch_add(1) + 1;
    {
      std::lock_guard lock(stats_mutex_);
      last_error_ = message;
    }
    // The first errors are logged; after that only the count grows, so a failing component
    // cannot flood the log at frame rate.
    if (n <= 3) log("error: " + message + (n == 3 ? " (further errors are only counted)" : ""));
  }

  void run_step(const Trigger& trigger) noexcept {
    // Every kCpuSampleEvery-th step also reads the thread's CPU clock (a system call, ~1 us in a
    // VM, where the wall clock is a vDSO read): the report's cpu_us beside latency_us tells a
    // step that computes from one that waits or is preempted.
    const bool sample_cpu = cpu_tick_++ % kCpuSampleEvery == 0;
    const double cpu0_us = sample_cpu ? thread_cpu_us() : 0.0;
    if (component_ == nullptr) return;  // a failed restart left it out
    const auto t0 = Steady::now();
    const bool ok = guarded("step", [&] { component_->step(trigger); });
    const auto elapsed = Steady::now() - t0;
    if (ok) {
      consecutive_errors_ = 0;
    } else if (rc_.restart_after_errors > 0 && ++consecutive_errors_ >= rc_.restart_after_errors) {
      restart_component();
    }
    const double cpu_us = sample_cpu ? thread_cpu_us() - cpu0_us : 0.0;
    const std::int32_t score = fast_score_.load(std::memory_order_relaxed);
    fast_score_.store(elapsed <= kInlineStepBudget ? std::min(score + 1, 2 * kInlineScore)
                                                   : std::max(score - kSlowStepPenalty, 0),
                      std::memory_order_relaxed);
    const double us = std::chrono::duration<double, std::micro>(elapsed).count();
    std::lock_guard lock(stats_mutex_);
    latency_.add(us);
    if (sample_cpu) cpu_.add(cpu_us);
  }

  static double thread_cpu_us() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
  }

  // Runs on a Fast DDS thread when input `index` has data. A component whose recent steps were all
  // short steps right here, on that thread, which saves the hand-off to the dispatcher (a thread
  // wake-up: bench/transport_bench). Any other step runs on the component's own dispatcher thread,
  // because a step that blocks the data-sharing listener thread delays the reader's view of the
  // writer's pool and held samples were then found overwritten (measured: most frames held 10 ms
  // at 200 Hz). The fast path is taken only when nothing is pending and no step is running, so
  // steps stay serialised and in arrival order.
  void on_data(int index) noexcept {
    if (fast_score_.load(std::memory_order_relaxed) >= kInlineScore &&
        pending_.load(std::memory_order_acquire) == 0 && step_mutex_.try_lock()) {
      std::lock_guard lock(step_mutex_, std::adopt_lock);
      if (active_) {
        inline_steps_.fetch_add(1, std::memory_order_relaxed);
        step_while_unread(index);
      }
      return;
    }
    notify(index);
  }

  void notify(int index) noexcept {
    pending_.fetch_or(std::uint64_t{1} << index, std::memory_order_release);
    pending_.notify_one();
  }

  // The hand-off is one atomic word: atomic::wait spins briefly before it sleeps on a futex, which
  // keeps the wake-up cost of this extra hop small (bench/transport_bench).
  // <component nice="N">: this thread (the component's own, not Fast DDS's) at that nice value.
  // Linux keeps the nice value per thread; a value the process may not take (below 0 without
  // CAP_SYS_NICE) is said once and the thread runs at the process's.
  void apply_nice() noexcept {
    if (rc_.nice == 0) return;
    const auto tid = static_cast<id_t>(::syscall(SYS_gettid));
    errno = 0;
    const int before = ::getpriority(PRIO_PROCESS, tid);
    if (errno == 0) base_nice_.store(before);
    if (::setpriority(PRIO_PROCESS, tid, rc_.nice) != 0) {
      const int e = errno;
      log("nice " + std::to_string(rc_.nice) + " not applied: " + std::strerror(e));
      return;
    }
    for (auto& t : niced_tids_) {
      pid_t none = 0;
      if (t.compare_exchange_strong(none, static_cast<pid_t>(tid))) break;
    }
  }

  // Before a stop waits for the component's threads: back at the nice value they started with.
  // A step at nice 19 on a busy machine (one that built its tables on the first frame) got so
  // little CPU that the stop waited 20 s for it (malformed_test with both cores busy). Going back
  // down needs CAP_SYS_NICE or RLIMIT_NICE; without them the stop waits as before.
  void restore_priority() noexcept {
    for (auto& t : niced_tids_) {
      const pid_t tid = t.exchange(0);
      if (tid > 0) (void)::setpriority(PRIO_PROCESS, static_cast<id_t>(tid), base_nice_.load());
    }
  }

  void run_dispatch(std::stop_token stop) noexcept {
    apply_nice();
    std::stop_callback wake(stop, [this] {
      pending_.fetch_or(kStopBit, std::memory_order_release);
      pending_.notify_one();
    });
    for (;;) {
      pending_.wait(0, std::memory_order_acquire);
      std::uint64_t pending = pending_.exchange(0, std::memory_order_acq_rel);
      if (stop.stop_requested()) return;
      for (int i = 0; pending != 0; ++i, pending >>= 1) {
        if (pending & 1) on_input(i);
      }
    }
  }

  // Steps are serialised per component.
  void on_input(int index) noexcept {
    std::lock_guard lock(step_mutex_);
    if (active_) step_while_unread(index);
  }

  // One step per arrival; if samples are still unread after a step that took one, step again (a
  // notification may cover several samples). A component that takes nothing ends the loop.
  void step_while_unread(int index) noexcept {
    auto& reader = readers_[static_cast<std::size_t>(index)];
    for (;;) {
      const auto before = reader->counters().samples.load();
      run_step(Trigger{Trigger::Kind::kInput, index, clock_.now_ns()});
      if (reader->counters().samples.load() == before || !reader->has_unread()) break;
    }
  }

  void run_periodic(std::stop_token stop) noexcept {
    apply_nice();
    const auto period_ns = static_cast<std::int64_t>(1e9 / rc_.rate_hz);
    static const SystemClock wall;
    const Clock& pace = rc_.plugin->declaration.pacing() == Declaration::Pacing::kWallClock
                            ? static_cast<const Clock&>(wall)
                            : clock_;
    std::int64_t next = pace.now_ns();
    while (!stop.stop_requested()) {
      next += period_ns;
      if (!pace.sleep_until(next, stop)) break;
      {
        std::lock_guard lock(step_mutex_);
        if (!active_) break;
        run_step(Trigger{Trigger::Kind::kPeriod, -1, clock_.now_ns()});
      }
      // Behind by more than a period (a slow step, a paused simulator): skip the missed ticks
      // instead of bursting to catch up.
      if (const auto now = pace.now_ns(); now > next + period_ns) next = now;
    }
  }

  ResolvedComponent rc_;
  dds::Session& session_;
  const Clock& clock_;
  std::string output_dir_;
  ShutdownRequest* shutdown_;
  Component* component_ = nullptr;
  std::vector<std::unique_ptr<dds::ReaderPort>> readers_;
  std::vector<std::unique_ptr<dds::WriterPort>> writers_;
  std::vector<std::unique_ptr<UnboundWriter>> unbound_writers_;
  std::mutex step_mutex_;
  bool active_ = false;
  std::atomic<std::uint8_t> state_{msg::STATE_UNCONFIGURED};
  std::atomic<pid_t> niced_tids_[2] = {0, 0};  // the threads apply_nice() reniced
  std::atomic<int> base_nice_{0};
  std::jthread periodic_;
  std::jthread dispatcher_;
  static constexpr std::uint64_t kStopBit = std::uint64_t{1} << 63;
  std::atomic<std::uint64_t> pending_{0};  // bit i: input i has data; kStopBit: stop
  // Whether steps are short enough to run on the DDS thread: a step of at most kInlineStepBudget
  // adds 1 to the score (up to twice kInlineScore), a longer one takes kSlowStepPenalty off, and
  // the fast path is open from kInlineScore on. A component starts on its dispatcher thread; one
  // that is steadily slow leaves the fast path within two steps, while the odd step that a busy
  // machine stretches does not close it.
  static constexpr auto kInlineStepBudget = std::chrono::microseconds(250);
  static constexpr std::uint64_t kCpuSampleEvery = 8;
  static constexpr std::int32_t kInlineScore = 16;
  static constexpr std::int32_t kSlowStepPenalty = 8;
  std::atomic<std::int32_t> fast_score_{0};  // written under step_mutex_
  std::atomic<std::uint64_t> inline_steps_{0};  // arrivals stepped on the DDS thread
  std::atomic<std::uint64_t> errors_{0};
  int consecutive_errors_ = 0;  // step errors since the last good step (under step_mutex_)
  std::atomic<std::uint64_t> restarts_{0};
  mutable std::mutex stats_mutex_;
  LatencyWindow latency_;
  LatencyWindow cpu_;  // CPU time of every kCpuSampleEvery-th step
  std::uint64_t cpu_tick_ = 0;  // steps are serialised (step_mutex_)
  std::string last_error_;
  std::deque<std::pair<std::string, double>> metrics_;
};

StartError::StartError(std::vector<Diagnostic> diagnostics)
    : std::runtime_error(diagnostics.empty() ? "start failed" : diagnostics.front().str()),
      diagnostics_(std::move(diagnostics)) {}

struct GraphRunner::Impl {
  GraphSpec graph;
  std::vector<ResolvedComponent> components;
  std::string process;
  RunOptions options;
  std::unique_ptr<Clock> clock;
  SimClock* sim_clock = nullptr;
  std::unique_ptr<dds::Session> session;
  std::unique_ptr<dds::ReaderPort> clock_reader;
  std::vector<std::unique_ptr<ComponentHost>> hosts;
  std::unique_ptr<dds::WriterPort> status_writer;
  std::jthread status_thread;
  bool running = false;
  ShutdownRequest shutdown;
  Steady::time_point started;
  Steady::time_point session_created;
  double ran_s = 0;
  // From the participant's creation to every endpoint of this process matched to all those the
  // whole graph binds to its topics; < 0: not (yet) reached. Written by watch_discovery.
  mutable std::mutex discovery_mutex;
  double discovery_s = -1;
  double discovered_at_unix_s = 0;  // the system clock then (for tools lining up several processes)
  std::vector<std::string> discovery_unmatched;  // what was still missing when the watch gave up
  std::jthread discovery_thread;
  // Processes of one graph (or Discovery Server clients) match within a second or two; the limit
  // only bounds the watch (and a simulator's wait) when the graph's other processes never come.
  static constexpr auto kDiscoveryLimit = std::chrono::seconds(60);

  // Lockstep across OS processes. Discovery is two-sided: the simulator's process seeing another
  // process's endpoints (watch_discovery) does not mean that process sees the simulator's, and a
  // frame sent to a reader that has not matched its writer yet, or an answer from a writer that has
  // not matched the simulator's reader, is lost: the simulator then waits answer_timeout_s and the
  // run differs (heads_test caught it, 3 runs in 10 with both cores busy). So every other process
  // says when all its endpoints are matched, on <clock topic>/ready (a ComponentStatus keyed by
  // process name: reliable, transient local, so the order the processes start in does not matter),
  // and the simulator's first frame waits for all of them.
  std::unique_ptr<dds::WriterPort> ready_writer;  // the other processes'
  std::unique_ptr<dds::ReaderPort> ready_reader;  // the simulator's process's
  std::mutex ready_mutex;
  std::condition_variable ready_changed;
  std::set<std::string> ready_processes;

  // The graph's processes other than this one that have not said they are ready (ready_mutex held).
  std::vector<std::string> not_ready_locked() const {
    std::vector<std::string> out;
    for (const auto& p : graph.processes) {
      if (p.name != process && !ready_processes.contains(p.name)) out.push_back(p.name);
    }
    return out;
  }

  // Waits for every other process's ready, up to kDiscoveryLimit from the participant's creation;
  // returns those still missing.
  std::vector<std::string> wait_for_other_processes() {
    std::unique_lock lock(ready_mutex);
    ready_changed.wait_until(lock, session_created + kDiscoveryLimit,
                             [this] { return not_ready_locked().empty(); });
    return not_ready_locked();
  }

  std::string ready_topic() const { return graph.resolve_topic(graph.clock.topic) + "/ready"; }

  // The ready topic's writer: a process other than the simulator's says it sees every endpoint.
  void open_ready_writer(std::vector<Diagnostic>& errors) {
    try {
      ready_writer = std::make_unique<dds::WriterPort>(
          *session, ready_topic(), std::string(msg::MessageTraits<msg::ComponentStatus>::name), "",
          *clock);
    } catch (const std::exception& e) {
      errors.push_back({graph.dds.where, "DDS: " + ready_topic() + ": " + e.what()});
    }
  }

  // The ready topic's reader: the simulator's process collects which processes are ready.
  void open_ready_reader(std::vector<Diagnostic>& errors) {
    try {
      ready_reader = std::make_unique<dds::ReaderPort>(
          *session, ready_topic(), std::string(msg::MessageTraits<msg::ComponentStatus>::name), "",
          0, [this](int) {
            detail::SampleMeta meta;
            int slot = -1;
            while (const void* s = ready_reader->take(false, meta, slot)) {
              const auto* status = static_cast<const msg::ComponentStatus*>(s);
              const auto& chars =
                  status->process_name();  // a foreign writer's need not end in '\0'
              std::string name(chars.data(), strnlen(chars.data(), chars.size()));
              ready_reader->release(slot);
              std::lock_guard lock(ready_mutex);
              ready_processes.insert(std::move(name));
              ready_changed.notify_all();
            }
          });
      ready_reader->set_active(true);
    } catch (const std::exception& e) {
      errors.push_back({graph.dds.where, "DDS: " + ready_topic() + ": " + e.what()});
    }
  }

  // The simulator's process before its first frame (lockstep): see ready_writer.
  void wait_until_discovered_everywhere() {
    const std::string limit = std::to_string(kDiscoveryLimit.count()) + " s";
    const char* const anyway =
        "starting anyway (the simulator then waits for answers that may not come)";
    if (!watch_discovery({})) {
      std::cerr << "fovea: graph '" << graph.name << "': after " << limit
                << " not every endpoint is matched; " << anyway << ":\n";
      for (const auto& line : discovery_unmatched) std::cerr << "  " << line << "\n";
      return;
    }
    if (!ready_reader) return;
    for (const auto& p : wait_for_other_processes()) {
      std::cerr << "fovea: graph '" << graph.name << "': process '" << p << "' has not said within "
                << limit << " that it sees every endpoint; " << anyway << "\n";
    }
  }

  void publish_ready() {
    auto* sample = static_cast<msg::ComponentStatus*>(ready_writer->loan());
    if (sample == nullptr) return;
    *sample = msg::ComponentStatus();
    copy_name(sample->graph_name(), graph.name);
    copy_name(sample->process_name(), process);
    copy_name(sample->component_name(), process);
    sample->state(msg::STATE_ACTIVE);
    Loan<msg::ComponentStatus>::stamp(*sample, *ready_writer);
    ready_writer->publish_loan(sample);
  }

  // The graph's clock (a simulator's ClockTick reader in lockstep, else the system clock) and the
  // status writer, on the new session.
  void open_clock_and_status() {
    if (graph.clock.source != "topic") {
      clock = std::make_unique<SystemClock>();
    } else {
      auto sim = std::make_unique<SimClock>();
      sim_clock = sim.get();
      clock = std::move(sim);
      clock_reader = std::make_unique<dds::ReaderPort>(
          *session, graph.resolve_topic(graph.clock.topic),
          std::string(msg::MessageTraits<msg::ClockTick>::name), "", 0, [this](int) {
            detail::SampleMeta meta;
            int slot = -1;
            while (const void* s = clock_reader->take(false, meta, slot)) {
              sim_clock->advance_to(static_cast<const msg::ClockTick*>(s)->now_ns());
              clock_reader->release(slot);
            }
          });
      clock_reader->set_active(true);
    }
    if (options.status_period_s > 0) {
      status_writer = std::make_unique<dds::WriterPort>(
          *session, graph.resolve_topic("fovea/status"),
          std::string(msg::MessageTraits<msg::ComponentStatus>::name), "", *clock);
    }
  }

  // Polls the matches until every endpoint is matched, the limit, or a stop; records the result.
  bool watch_discovery(std::stop_token stop) {
    std::vector<std::string> missing = unmatched_endpoints();
    while (!missing.empty() && !stop.stop_requested() && Steady::now() - session_created < kDiscoveryLimit) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      missing = unmatched_endpoints();
    }
    std::lock_guard lock(discovery_mutex);
    if (missing.empty()) {
      discovery_s = std::chrono::duration<double>(Steady::now() - session_created).count();
      discovered_at_unix_s =
          std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    } else if (!stop.stop_requested()) {
      discovery_unmatched = missing;
    }
    return missing.empty();
  }

  // Whether a component of this process writes the graph's clock: the simulator's process.
  bool writes_clock() const {
    const std::string simulator = clock_writer_process(graph);
    return !simulator.empty() && (process.empty() || process == simulator);
  }

  // Endpoints of this process not yet matched to all the graph's endpoints of their topics: every
  // binding in every process of the graph is one reader or writer, and in lockstep each OS process
  // running the graph (all processes in one, or one each) has a clock reader too.
  std::vector<std::string> unmatched_endpoints() const {
    std::map<std::string, std::size_t> readers, writers;
    for (const auto& p : graph.processes) {
      for (const auto& c : p.components) {
        for (const auto& b : c.inputs) ++readers[graph.resolve_topic(b.topic)];
        for (const auto& b : c.outputs) ++writers[graph.resolve_topic(b.topic)];
      }
    }
    const std::string clock_topic = graph.resolve_topic(graph.clock.topic);
    if (clock_reader) readers[clock_topic] += process.empty() ? 1 : graph.processes.size();
    std::vector<std::string> out;
    for (const auto& h : hosts) h->unmatched(readers, writers, out);
    if (clock_reader && clock_reader->matched_writers() < writers[clock_topic]) {
      out.push_back("the graph clock's reader on " + clock_topic + ": no writer");
    }
    return out;
  }

  void publish_status() {
    SystemClock wall;
    auto* sample = static_cast<msg::ComponentStatus*>(status_writer->loan());
    for (const auto& h : hosts) {
      if (sample == nullptr) return;
      *sample = msg::ComponentStatus();
      h->fill_status(*sample, graph.name, wall.now_ns());
      Loan<msg::ComponentStatus>::stamp(*sample, *status_writer);
      status_writer->publish_loan(sample);
      sample = static_cast<msg::ComponentStatus*>(status_writer->loan());
    }
    if (sample != nullptr) status_writer->discard_loan(sample);
  }

  nlohmann::json final_report;

  nlohmann::json build_report() const {
    nlohmann::json j;
    j["graph"] = graph.name;
    j["process"] = process.empty() ? "all" : process;
    j["clock"] = graph.clock.source;
    j["namespace"] = graph.topic_namespace;
    j["discovery_server"] = graph.dds.discovery_server;
    {
      std::lock_guard lock(discovery_mutex);
      if (discovery_s >= 0) {
        j["discovery_s"] = discovery_s;
        j["discovered_at_unix_s"] = discovered_at_unix_s;
      } else {
        j["discovery_s"] = nullptr;
      }
      if (!discovery_unmatched.empty()) j["discovery_unmatched"] = discovery_unmatched;
    }
    j["wall_time_s"] = running ? std::chrono::duration<double>(Steady::now() - started).count() : ran_s;
    if (clock) j["graph_time_ns"] = clock->now_ns();
    nlohmann::json comps = nlohmann::json::object();
    nlohmann::json metrics = nlohmann::json::object();
    for (const auto& h : hosts) {
      comps[h->spec().name] = h->report();
      for (const auto& [key, value] : h->metrics()) {
        // Metric names are the components' own; two components using one name keep both.
        const std::string k = metrics.contains(key) ? h->spec().name + "." + key : key;
        metrics[k] = value;
      }
    }
    j["components"] = comps;
    j["metrics"] = metrics;
    if (session) {
      // The runtime's own mappings of writers' data-sharing pools (runtime/src/pool_pins.hpp).
      j["held_sample_pools"] = {{"mapped", session->pins().mapped()},
                                {"lookups", session->pins().lookups()}};
    }
    return j;
  }

  // Stops every component; they stay alive so their counters and metrics can still be read.
  void quiesce() {
    if (discovery_thread.joinable()) {
      discovery_thread.request_stop();
      discovery_thread.join();
    }
    if (status_thread.joinable()) {
      status_thread.request_stop();
      status_thread.join();
    }
    // Samples already published are processed first (a simulator's last frame reaches the
    // evaluator), for as long as the graph keeps having work, up to kDrainLimit.
    constexpr auto kDrainLimit = std::chrono::milliseconds(500);
    const auto drain_until = Steady::now() + kDrainLimit;
    while (Steady::now() < drain_until &&
           !std::all_of(hosts.begin(), hosts.end(), [](const auto& h) { return h->idle(); })) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    for (auto& h : hosts) h->deactivate();
    if (status_writer && options.status_period_s > 0) publish_status();  // final counts
    for (auto& h : hosts) h->cleanup();
  }

  void release() {
    hosts.clear();
    status_writer.reset();
    ready_writer.reset();
    ready_reader.reset();
    clock_reader.reset();
    session.reset();
  }
};

GraphRunner::GraphRunner(const GraphSpec& graph, std::vector<ResolvedComponent> components, std::string process,
                         RunOptions options)
    : impl_(std::make_unique<Impl>()) {
  impl_->graph = graph;
  impl_->components = std::move(components);
  impl_->process = std::move(process);
  impl_->options = std::move(options);
}

GraphRunner::~GraphRunner() { stop(); }

void GraphRunner::start() {
  Impl& m = *impl_;
  FOVEA_ENFORCE(!m.running, "GraphRunner::start called twice");
  std::vector<Diagnostic> errors;
  try {
    dds::SessionOptions so;
    so.domain = m.options.domain;
    so.profiles_file = m.graph.dds.profiles_file;
    so.participant_profile = m.graph.dds.participant_profile;
    so.statistics = m.graph.dds.statistics;
    // A namespaced graph's participants carry the namespace as its topics do: tools tell the heads apart.
    so.participant_name = (m.graph.topic_namespace.empty() ? "" : m.graph.topic_namespace + "/") + "fovea/" +
                          m.graph.name + (m.process.empty() ? "" : "/" + m.process);
    so.reliable_readers = m.graph.clock.source == "topic";
    so.discovery_server = m.graph.dds.discovery_server;
    so.security_dir = m.graph.dds.security_dir;
    so.security_identity = security_identity(m.process);
    m.session_created = Steady::now();
    m.session = std::make_unique<dds::Session>(so);
    // DDS Security: what the permissions leave out is named at its graph line before any endpoint
    // exists (Fast DDS would refuse the endpoint with a log line only).
    if (const dds::VerifiedPermissions* permissions = m.session->permissions()) {
      errors = dds::check_permissions(*permissions, process_access(m.graph, m.process), so.domain);
      for (auto& d : errors) {
        if (d.where.file.empty()) d.where = m.graph.dds.where;
      }
    }
    if (errors.empty()) m.open_clock_and_status();
  } catch (const std::exception& e) {
    errors.push_back({m.graph.dds.where, std::string("DDS: ") + e.what()});
  }
  if (!errors.empty()) {
    m.quiesce();
    m.release();
    throw StartError(std::move(errors));
  }
  std::error_code ec;
  std::filesystem::create_directories(m.options.output_dir, ec);

  // Configure everything, then activate everything: a graph with any failure starts nothing.
  for (auto& rc : m.components) {
    auto host = std::make_unique<ComponentHost>(rc, *m.session, *m.clock, m.options.output_dir, m.shutdown);
    const std::string who = "component '" + rc.name + "' (plug-in '" + rc.plugin->name + "')";
    try {
      host->create_ports();
      host->configure();
    } catch (const std::exception& e) {
      errors.push_back({rc.where, who + ": configure failed: " + e.what()});
    }
    m.hosts.push_back(std::move(host));
  }
  if (errors.empty()) {
    if (m.clock_reader && m.writes_clock()) {
      // Lockstep, the simulator's process: its first frame must reach every controller, and their
      // answers the simulator, or it waits answer_timeout_s and the run differs from one where
      // discovery was quicker. So it waits until it sees every endpoint, and every other process
      // says it does too (the ready topic). The other processes need not wait: nothing reaches
      // them before the simulator starts, and a process fed by a replay (fovea replay --lockstep)
      // must be running before the replay begins.
      if (!m.process.empty()) m.open_ready_reader(errors);
      if (errors.empty()) m.wait_until_discovered_everywhere();
    } else {
      // Measured (the report's discovery_s), and in lockstep across processes said on the ready
      // topic once reached.
      if (m.clock_reader && !m.process.empty()) m.open_ready_writer(errors);
      m.discovery_thread = std::jthread([&m](std::stop_token stop) {
        if (m.watch_discovery(stop) && m.ready_writer) m.publish_ready();
      });
    }
  }
  if (errors.empty()) {
    for (auto& h : m.hosts) {
      try {
        h->activate();
      } catch (const std::exception& e) {
        errors.push_back({h->spec().where, "component '" + h->spec().name + "': activate failed: " + e.what()});
        break;
      }
    }
  }
  if (!errors.empty()) {
    m.quiesce();
    m.release();
    throw StartError(std::move(errors));
  }
  m.running = true;
  m.started = Steady::now();
  if (m.status_writer) {
    m.status_thread = std::jthread([&m](std::stop_token stop) {
      SystemClock wall;
      const auto period_ns = static_cast<std::int64_t>(m.options.status_period_s * 1e9);
      std::int64_t next = wall.now_ns();
      for (;;) {
        m.publish_status();
        next += period_ns;
        if (!wall.sleep_until(next, stop)) break;
      }
    });
  }
}

void GraphRunner::finish() {
  Impl& m = *impl_;
  if (!m.running) return;
  m.running = false;
  m.ran_s = std::chrono::duration<double>(Steady::now() - m.started).count();
  m.quiesce();
  // Components may set their final metrics when deactivated: the report is taken after that,
  // and before the hosts go.
  m.final_report = m.build_report();
}

void GraphRunner::stop() {
  finish();
  impl_->release();
}

nlohmann::json GraphRunner::report() const {
  if (impl_->running) return impl_->build_report();
  return impl_->final_report;
}

std::string GraphRunner::shutdown_requested() const {
  std::lock_guard lock(impl_->shutdown.mutex);
  return impl_->shutdown.reason;
}

}  // namespace fovea
