#pragma once
/// @file
/// The fovea component API. A component is a class in its own shared library:
///
///   class Relay : public fovea::Component {
///    public:
///     static void declare(fovea::Declaration& d) {
///       d.doc("Forwards stereo images");
///       d.input<fovea::msg::StereoImage>("in", "images to forward");
///       d.output<fovea::msg::StereoImage>("out", "forwarded images");
///       d.param<double>("gain").default_value(1.0).range(0, 10).doc("brightness gain");
///     }
///     void configure(fovea::Context& ctx) override { in_ = ctx.input<...>("in"); ... }
///     void step(const fovea::Trigger&) override { ... }
///   };
///   FOVEA_COMPONENT(Relay, "relay")
///
/// The declaration is the single source of truth: graph validation and `fovea plugins` read it.
/// configure() may throw (the graph then does not start); step() should not, but an exception that
/// escapes it is caught, counted and reported in the component's status.

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "fovea/clock.hpp"
#include "fovea/detail/ports.hpp"
#include "fovea/msg/messages.hpp"
#include "fovea/params.hpp"

/// Bumped whenever this header changes in a way that breaks built plug-ins.
#define FOVEA_PLUGIN_ABI 4u

namespace fovea {

struct PortSpec {
  std::string name;
  std::string type_name;  ///< IDL name, "fovea::msg::StereoImage"
  std::string doc;
  bool triggers = true;  ///< inputs: an arriving sample runs step()
};

/// What a plug-in declares about itself: doc, ports, parameters and how it is triggered.
class Declaration {
 public:
  Declaration& doc(std::string text) {
    doc_ = std::move(text);
    return *this;
  }
  template <msg::Message T>
  Declaration& input(std::string name, std::string doc, bool triggers = true) {
    inputs_.push_back(
        {std::move(name), std::string(msg::MessageTraits<T>::name), std::move(doc), triggers});
    return *this;
  }
  template <msg::Message T>
  Declaration& output(std::string name, std::string doc) {
    outputs_.push_back(
        {std::move(name), std::string(msg::MessageTraits<T>::name), std::move(doc), false});
    return *this;
  }
  template <class T>
  ParamBuilder<T> param(std::string name) {
    ParamSpec& spec = params_.emplace_back();
    spec.name = std::move(name);
    spec.type = param_type_of<T>();
    return ParamBuilder<T>(spec);
  }
  /// What paces a periodic component.
  enum class Pacing {
    kGraphClock,  ///< graph time: under a simulated clock the component steps in lockstep with it
    kWallClock,   ///< the system clock, always: for the simulator that drives graph time
  };
  /// The component runs step() periodically, at the rate (Hz) of the named double parameter; a
  /// rate of 0 turns the period off. Inputs declared with triggers = true still run step() too.
  Declaration& periodic(std::string rate_param_hz, Pacing pacing = Pacing::kGraphClock) {
    rate_param_ = std::move(rate_param_hz);
    pacing_ = pacing;
    return *this;
  }

  /// Marks a component that scores runs against simulator ground truth. Only such components may
  /// read fovea::msg::HeadGroundTruth: graph validation refuses it to every other one, so no
  /// controller can see the ground truth it is scored against.
  Declaration& evaluation_only() {
    evaluation_only_ = true;
    return *this;
  }
  bool is_evaluation_only() const { return evaluation_only_; }

  const std::string& doc() const { return doc_; }
  const std::vector<PortSpec>& inputs() const { return inputs_; }
  const std::vector<PortSpec>& outputs() const { return outputs_; }
  const std::deque<ParamSpec>& params() const { return params_; }
  const std::optional<std::string>& rate_param() const { return rate_param_; }
  Pacing pacing() const { return pacing_; }
  const PortSpec* find_input(std::string_view name) const { return find(inputs_, name); }
  const PortSpec* find_output(std::string_view name) const { return find(outputs_, name); }
  const ParamSpec* find_param(std::string_view name) const {
    for (const auto& p : params_) {
      if (p.name == name) return &p;
    }
    return nullptr;
  }

 private:
  static const PortSpec* find(const std::vector<PortSpec>& ports, std::string_view name) {
    for (const auto& p : ports) {
      if (p.name == name) return &p;
    }
    return nullptr;
  }
  std::string doc_;
  std::vector<PortSpec> inputs_;
  std::vector<PortSpec> outputs_;
  std::deque<ParamSpec> params_;  // deque: ParamBuilder keeps a reference while the chain runs
  std::optional<std::string> rate_param_;
  Pacing pacing_ = Pacing::kGraphClock;
  bool evaluation_only_ = false;
};

/// A loaned input sample. Holds the DDS loan until destroyed; no copy is made.
template <msg::Message T>
class Sample {
 public:
  Sample() = default;
  Sample(detail::ReaderPort* port, const void* data, int slot, detail::SampleMeta meta)
      : port_(port), data_(static_cast<const T*>(data)), slot_(slot), meta_(meta) {}
  Sample(Sample&& other) noexcept { *this = std::move(other); }
  Sample& operator=(Sample&& other) noexcept {
    if (this != &other) {
      release();
      port_ = std::exchange(other.port_, nullptr);
      data_ = std::exchange(other.data_, nullptr);
      slot_ = other.slot_;
      meta_ = other.meta_;
    }
    return *this;
  }
  Sample(const Sample&) = delete;
  Sample& operator=(const Sample&) = delete;
  ~Sample() { release(); }

  explicit operator bool() const noexcept { return data_ != nullptr; }
  const T& operator*() const noexcept { return *data_; }
  const T* operator->() const noexcept { return data_; }
  /// False when the writer overwrote the sample while it was held: results computed from it must
  /// be discarded. Check after processing.
  bool still_valid() const noexcept { return data_ != nullptr && port_->still_valid(slot_); }
  const detail::SampleMeta& meta() const noexcept { return meta_; }
  void release() noexcept {
    if (data_ != nullptr) {
      port_->release(slot_);
      data_ = nullptr;
    }
  }

 private:
  detail::ReaderPort* port_ = nullptr;
  const T* data_ = nullptr;
  int slot_ = -1;
  detail::SampleMeta meta_;
};

/// A typed input port handle.
template <msg::Message T>
class Input {
 public:
  Input() = default;
  explicit Input(detail::ReaderPort* port) : port_(port) {}
  /// The next unread sample, or an empty Sample.
  Sample<T> take() noexcept { return take_impl(false); }
  /// The newest unread sample; older unread ones are skipped and counted as dropped.
  Sample<T> take_latest() noexcept { return take_impl(true); }
  bool connected() const noexcept { return port_ != nullptr && port_->connected(); }
  int index() const noexcept { return port_ ? port_->index() : -1; }

 private:
  Sample<T> take_impl(bool latest) noexcept {
    if (port_ == nullptr) return {};
    detail::SampleMeta meta;
    int slot = -1;
    const void* data = port_->take(latest, meta, slot);
    if (data == nullptr) return {};
    return Sample<T>(port_, data, slot, meta);
  }
  detail::ReaderPort* port_ = nullptr;
};

template <msg::Message T>
class Output;

/// Memory for one output sample, filled in place and then published; discarded if not published.
template <msg::Message T>
class Loan {
 public:
  Loan() = default;
  Loan(Loan&& other) noexcept { *this = std::move(other); }
  Loan& operator=(Loan&& other) noexcept {
    if (this != &other) {
      discard();
      port_ = std::exchange(other.port_, nullptr);
      data_ = std::exchange(other.data_, nullptr);
    }
    return *this;
  }
  Loan(const Loan&) = delete;
  Loan& operator=(const Loan&) = delete;
  ~Loan() { discard(); }

  explicit operator bool() const noexcept { return data_ != nullptr; }
  T& operator*() noexcept { return *data_; }
  T* operator->() noexcept { return data_; }

  /// Publishes the sample. Its header's seq is set by the runtime, and its stamp too when left 0.
  bool publish() noexcept {
    if (data_ == nullptr) return false;
    stamp(*data_, *port_);
    const bool ok = port_->publish_loan(data_);
    data_ = nullptr;
    return ok;
  }
  void discard() noexcept {
    if (data_ != nullptr) {
      port_->discard_loan(data_);
      data_ = nullptr;
    }
  }

  static void stamp(T& sample, detail::WriterPort& port) noexcept {
    if constexpr (requires { sample.hdr(); }) {
      sample.hdr().seq(port.next_seq());
      if (sample.hdr().stamp_ns() == 0) sample.hdr().stamp_ns(port.now_ns());
    }
  }

 private:
  friend class Output<T>;
  Loan(detail::WriterPort* port, T* data) : port_(port), data_(data) {}
  detail::WriterPort* port_ = nullptr;
  T* data_ = nullptr;
};

/// A typed output port handle.
template <msg::Message T>
class Output {
 public:
  Output() = default;
  explicit Output(detail::WriterPort* port) : port_(port) {}
  /// A loan to fill in place: for plain types, memory inside the DDS pool (zero copy). The loan's
  /// contents are unspecified but for its header (zeroed): write every field you publish. Empty on
  /// failure (counted as dropped).
  Loan<T> loan() noexcept {
    if (port_ == nullptr) return {};
    T* data = static_cast<T*>(port_->loan());
    // The header at least starts defined: a writer that sets only the stamp publishes
    // delivered_ns = 0 ("not known"), not what the pool's memory held before.
    if constexpr (requires { data->hdr(); }) {
      if (data != nullptr) {
        // Field by field: the generated Header() constructor registers the IDL types, which
        // allocates, and a loan is on the per-frame path.
        data->hdr().stamp_ns(0);
        data->hdr().delivered_ns(0);
        data->hdr().seq(0);
        data->hdr().frame_id().fill('\0');
      }

    }
    return Loan<T>(port_, data);
  }

  /// Publishes a copy of `sample` (small messages). Its header is stamped as in Loan::publish.
  bool publish(T& sample) noexcept {
    if (port_ == nullptr) return false;
    Loan<T>::stamp(sample, *port_);
    return port_->publish_copy(&sample);
  }
  bool connected() const noexcept { return port_ != nullptr && port_->connected(); }

 private:
  detail::WriterPort* port_ = nullptr;
};

/// Why step() runs.
struct Trigger {
  enum class Kind { kInput, kPeriod };
  Kind kind = Kind::kPeriod;
  int input_index = -1;  ///< for kInput: the input port's index in declaration order
  std::int64_t now_ns = 0;
  template <msg::Message T>
  bool from(const Input<T>& input) const noexcept {
    return kind == Kind::kInput && input.index() == input_index;
  }
};

/// A named number in the run report's "metrics" object, registered at configure time so that
/// setting it on the per-frame path costs no allocation.
class Metric {
 public:
  Metric() = default;
  explicit Metric(double* slot) : slot_(slot) {}
  void set(double value) noexcept {
    if (slot_ != nullptr) *slot_ = value;
  }

 private:
  double* slot_ = nullptr;
};

/// What the runtime gives a component while it is configured.
class Context {
 public:
  virtual ~Context() = default;

  /// The parameter's value (its graph value, or its default), converted to T.
  template <class T>
  T param(std::string_view name) const {
    const ParamValue& v = param_value(name, param_type_of<T>());
    if constexpr (std::is_same_v<T, bool>) {
      return std::get<bool>(v);
    } else if constexpr (std::is_integral_v<T>) {
      return static_cast<T>(std::get<std::int64_t>(v));
    } else if constexpr (std::is_floating_point_v<T>) {
      return static_cast<T>(std::get<double>(v));
    } else {
      return std::get<std::string>(v);
    }
  }
  template <msg::Message T>
  Input<T> input(std::string_view name) {
    return Input<T>(reader_port(name, msg::MessageTraits<T>::name));
  }
  template <msg::Message T>
  Output<T> output(std::string_view name) {
    return Output<T>(writer_port(name, msg::MessageTraits<T>::name));
  }

  virtual const Clock& clock() const = 0;
  virtual Metric metric(std::string_view name) = 0;
  /// The component's name in the graph.
  virtual std::string_view name() const = 0;
  /// The folder for files the component writes (plots, recordings): the run's output folder.
  virtual std::string output_dir() const = 0;
  virtual void log(std::string_view message) = 0;
  /// Asks for the whole run to end (a simulator whose scenario is over): `fovea run` then stops
  /// every component in order, as on SIGTERM. May be called from step().
  virtual void request_shutdown(std::string_view reason) = 0;

 protected:
  /// Throws std::logic_error when the component asks for an undeclared name or another type.
  virtual const ParamValue& param_value(std::string_view name, ParamType type) const = 0;
  virtual detail::ReaderPort* reader_port(std::string_view name, std::string_view type) = 0;
  virtual detail::WriterPort* writer_port(std::string_view name, std::string_view type) = 0;
};

class Component {
 public:
  virtual ~Component() = default;
  /// Reads parameters and takes port handles. May throw: the graph then starts nothing.
  virtual void configure(Context& ctx) = 0;
  virtual void activate() {}
  virtual void deactivate() {}
  virtual void cleanup() {}
  /// The per-frame path: runs when a triggering input arrives or at the declared rate.
  virtual void step(const Trigger& trigger) = 0;
};

/// What a plug-in library exports (through FOVEA_COMPONENT).
struct PluginInfo {
  const char* name;
  void (*declare)(Declaration&);
  Component* (*create)();
  void (*destroy)(Component*);
};

}  // namespace fovea

/// Registers `Class` as the plug-in named `plugin_name`: exports the versioned entry points that
/// the runtime's loader looks for. One per shared library.
#define FOVEA_COMPONENT(Class, plugin_name)                                                    \
  extern "C" __attribute__((visibility("default"))) std::uint32_t fovea_plugin_abi() {         \
    return FOVEA_PLUGIN_ABI;                                                                   \
  }                                                                                            \
  extern "C" __attribute__((visibility("default"))) const ::fovea::PluginInfo*                 \
  fovea_plugin_info() {                                                                        \
    static const ::fovea::PluginInfo info{plugin_name, &Class::declare,                        \
                                          []() -> ::fovea::Component* { return new Class(); }, \
                                          [](::fovea::Component* c) { delete c; }};            \
    return &info;                                                                              \
  }
