#pragma once
// Watching a domain from outside a graph: what `fovea topics/echo/hz/view`, the Foxglove bridge
// and the MCAP recorder and replayer need. The runtime is the only place that knows Fast DDS;
// those tools see topics, types and serialized samples through this header only.
//
//   fovea::observe::Observer observer({.domain = 7});
//   auto reader = observer.subscribe("stereo/image", "fovea::msg::StereoImage", {},
//                                    [](const fovea::observe::Sample& s) { /* s.cdr */ });
//
// Types come from discovery: fovea registers a TypeObject for each of its messages, and a
// topic's description is built from the TypeObject its endpoints announce, so the tools need no
// list of types compiled into them and also show a foreign vendor's types that carry one.

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace fovea::observe {

/// One writer or reader seen by discovery.
struct Endpoint {
  std::string guid;       ///< the endpoint's GUID, hex
  std::string host;       ///< host name the participant announced ("" for a foreign participant)
  std::string process;    ///< participant name (fovea: "<graph>/<process>")
  std::string component;  ///< fovea component owning the port ("" when unknown)
  bool reliable = false;
};

/// A data type as discovery describes it.
class TypeDescription {
 public:
  virtual ~TypeDescription() = default;
  /// Fully qualified name, e.g. "fovea::msg::StereoImage".
  virtual const std::string& name() const = 0;
  /// Self-contained OMG IDL: every type it uses declared before use, in its modules, the type
  /// itself last; no #include. Foxglove's omgidl parser reads it.
  virtual std::string idl() const = 0;
  /// One serialized sample (CDR with its 4-byte encapsulation header, as DDS carries it) as JSON.
  /// Arrays and sequences of primitives longer than `summarise_over` become
  /// {"size": N, "mean": M} (char arrays become strings). Throws std::runtime_error when the
  /// bytes do not fit the type.
  virtual nlohmann::json to_json(std::span<const std::uint8_t> cdr,
                                 std::size_t summarise_over = 64) const = 0;
};

struct TopicInfo {
  std::string name;
  std::string type;                                     ///< type name
  std::shared_ptr<const TypeDescription> description;   ///< null while no TypeObject is known
  std::vector<Endpoint> writers;
  std::vector<Endpoint> readers;
};

/// One received sample, valid only during the callback.
struct Sample {
  std::span<const std::uint8_t> cdr;  ///< serialized, with the encapsulation header
  std::int64_t source_ns = 0;         ///< the writer's source timestamp
  std::int64_t received_ns = 0;       ///< system clock at reception
  std::uint64_t sequence = 0;         ///< the writer's sequence number
  std::uint64_t lost_before = 0;      ///< samples of that writer missed just before this one
};

struct ReaderOptions {
  bool reliable = false;  ///< best effort by default: a tool never slows the graph it watches
  int depth = 1;          ///< keep-last history
};

class RawReader {
 public:
  virtual ~RawReader() = default;
  virtual std::uint64_t received() const = 0;
  virtual std::uint64_t lost() const = 0;
};

class RawWriter {
 public:
  virtual ~RawWriter() = default;
  /// Publishes one serialized sample (with its encapsulation header) stamped `source_ns`.
  virtual bool write(std::span<const std::uint8_t> cdr, std::int64_t source_ns) = 0;
  virtual std::size_t matched_readers() const = 0;
};

struct ObserverOptions {
  int domain = 0;
  std::string name = "fovea/observer";  ///< participant name others see
  std::string profiles_file;            ///< Fast DDS XML profiles; empty: none
  /// Fast DDS Discovery Servers, "IP:PORT[;IP:PORT...]": the observer is a SUPER_CLIENT of them
  /// and so sees every participant. Empty: FOVEA_DISCOVERY_SERVER if set, else multicast.
  std::string discovery_server;
};

/// DDS Security credentials of an observer, to watch a secured graph (docs/security.md).
struct ObserverSecurity {
  ObserverSecurity() = default;
  explicit ObserverSecurity(std::string dir_, std::string identity_ = "monitor")
      : dir(std::move(dir_)), identity(std::move(identity_)) {}
  std::string dir;                   ///< a folder of scripts/make-certs; empty: no DDS Security
  std::string identity = "monitor";  ///< the observer authenticates as dir/<identity>/
};

/// A participant that watches a domain. Callbacks run on Fast DDS threads.
class Observer {
 public:
  /// Throws std::runtime_error (with `security`: also for missing or invalid credentials, naming
  /// the file).
  explicit Observer(const ObserverOptions& options, const ObserverSecurity& security = {});
  ~Observer();
  Observer(const Observer&) = delete;
  Observer& operator=(const Observer&) = delete;

  /// Every topic discovery has seen so far (the observer's own endpoints excluded).
  std::vector<TopicInfo> topics() const;
  /// Called at once for every topic seen so far, then whenever a topic appears or its description
  /// or endpoints change; one call at a time, in the order of the changes. A callback must not
  /// call on_topic.
  void on_topic(std::function<void(const TopicInfo&)> callback);
  /// Serialized samples of a topic; `type` is the type name the topic carries.
  std::unique_ptr<RawReader> subscribe(const std::string& topic, const std::string& type,
                                       const ReaderOptions& options,
                                       std::function<void(const Sample&)> on_sample);
  /// Publishes serialized samples (replay). With a description, readers that check TypeObjects
  /// match as they would the original writer.
  std::unique_ptr<RawWriter> advertise(const std::string& topic, const std::string& type,
                                       std::shared_ptr<const TypeDescription> description = nullptr,
                                       bool reliable = true);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The description of one of fovea's own message types, from its registered TypeObject (for
/// tools that need a schema before discovery brings one). Null for an unknown name.
std::shared_ptr<const TypeDescription> describe_fovea_type(const std::string& type_name);

}  // namespace fovea::observe
