#pragma once
// The runtime's only contact with Fast DDS: one participant per OS process, topics, and the
// writer and reader ports behind the component API's typed ports.

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "fovea/access.hpp"
#include "fovea/clock.hpp"
#include "fovea/detail/ports.hpp"
#include "fovea/msg/validate.hpp"
#include "pool_pins.hpp"

namespace fovea::dds {

/// Counters of one port, read by the status publisher while the port's thread updates them.
struct PortCounters {
  std::atomic<std::uint64_t> samples{0};  ///< received (inputs) or published (outputs)
  std::atomic<std::uint64_t> dropped{0};  ///< lost, skipped, overwritten while held, or failed writes
  /// Inputs: of the dropped, the older samples a take_latest skipped (newest-only by design).
  std::atomic<std::uint64_t> skipped{0};
  /// Inputs: samples refused by msg::invalid_reason (malformed, NaN, stamps from the future).
  std::atomic<std::uint64_t> rejected{0};
  std::atomic<const char*> last_rejection{nullptr};  ///< why the last one was (a static string)
};

struct SessionOptions {
  int domain = 0;
  std::string profiles_file;        ///< Fast DDS XML profiles; empty: none
  std::string participant_profile;  ///< empty: fovea's default participant QoS
  std::string participant_name = "fovea";
  /// Fast DDS statistics module: every statistics topic published (Fast DDS Monitor charts them).
  bool statistics = false;
  /// Readers request reliability (writers always offer it). A graph on a simulator's clock needs
  /// every sample, since lockstep waits for each answer; on the system clock a late sample is worth
  /// less than the next one, and a best-effort reader spares each hop the reliability protocol's
  /// thread wake-ups (bench/vision, bench/transport_bench).
  bool reliable_readers = false;
  /// Fast DDS Discovery Servers ("IP:PORT[;IP:PORT...]") this participant is a client of; empty:
  /// FOVEA_DISCOVERY_SERVER if set, else multicast discovery.
  std::string discovery_server;
  /// DDS Security: the folder scripts/make-certs made, or empty for none.
  std::string security_dir;
  /// The identity in security_dir this participant authenticates as (security_dir/<identity>/).
  std::string security_identity;
};

class Session;

/// Readers matched to a writer now, from its publication-matched status (Fast DDS 2.9's
/// get_matched_subscriptions lists none).
std::size_t matched_reader_count(eprosima::fastdds::dds::DataWriter& writer);

/// UDP socket buffers for large samples read on another host (a 1.8 MB stereo pair): fovea's
/// default participants (graph processes, observers) ask for them; docs/multihost.md.
void large_sample_socket_buffers(eprosima::fastdds::dds::DomainParticipantQos& qos);

/// Names a participant for discovery: `name` (fovea: "fovea/<graph>/<process>") and the host name
/// and OS process id as properties, which `fovea topics` shows. Also the discovery timing every
/// fovea participant uses.
void announce_identity(eprosima::fastdds::dds::DomainParticipantQos& qos, const std::string& name);

/// Makes the participant a client of the Discovery Servers in `servers` (or, when empty, of those
/// in FOVEA_DISCOVERY_SERVER; neither: nothing changes). A graph's participant is a CLIENT: the
/// servers send it only the endpoints its own topics match, so heads in their own namespaces do
/// not learn of each other's endpoints. A tool's is a SUPER_CLIENT: it is told of everything.
/// Throws std::runtime_error naming what is wrong with the text. Returns the servers used ("").
std::string use_discovery_servers(eprosima::fastdds::dds::DomainParticipantQos& qos,
                                  const std::string& servers, bool super_client);

/// A participant's permissions document as apply_security verified it (signed by the
/// permissions CA), for check_permissions.
struct VerifiedPermissions {
  std::string dir;          ///< the folder of scripts/make-certs
  std::string path;         ///< dir/<identity>/permissions.smime
  std::string xml;          ///< its signed content
  std::string certificate;  ///< dir/<identity>/cert.pem
  std::string subject;      ///< its subject (RFC 2253)
};

/// Turns on DDS Security for a participant: Fast DDS's builtin PKI-DH authentication,
/// Access-Permissions access control and AES-GCM-GMAC encryption, with the CAs and governance of
/// `dir` and the certificate, key and permissions of `dir/<identity>/` (scripts/make-certs).
/// Throws std::runtime_error naming the file that is missing or invalid (not PEM, not signed by
/// its CA, expired, a key that does not match the certificate), before Fast DDS sees any of it.
/// Returns the permissions document it verified, for check_permissions.
VerifiedPermissions apply_security(eprosima::fastdds::dds::DomainParticipantQos& qos,
                                   const std::string& dir, const std::string& identity);

/// What `verified` (apply_security's) does not grant of `access` on `domain`: one diagnostic per
/// topic, at the graph line that binds it; or one if the document has no grant for the identity's
/// certificate or is outside its validity. Fast DDS would refuse such an endpoint with no more
/// than a log line.
std::vector<Diagnostic> check_permissions(const VerifiedPermissions& verified,
                                          const ProcessAccess& access, int domain);

class WriterPort final : public detail::WriterPort {
 public:
  /// `component` names the port's owner in its discovery data (user data), for tools.
  WriterPort(Session& session, const std::string& topic, const std::string& type, const std::string& qos,
             const Clock& clock, const std::string& component = "");
  ~WriterPort() override;
  void* loan() noexcept override;
  bool publish_loan(void* sample) noexcept override;
  void discard_loan(void* sample) noexcept override;
  bool publish_copy(const void* sample) noexcept override;
  std::uint64_t next_seq() noexcept override { return seq_++; }
  std::int64_t now_ns() const noexcept override { return clock_.now_ns(); }
  bool connected() const noexcept override { return true; }
  const PortCounters& counters() const { return counters_; }
  bool plain() const { return plain_; }
  /// Number of readers currently matched (for tests and tools).
  std::size_t matched_readers() const;

 private:
  Session& session_;
  const Clock& clock_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  eprosima::fastdds::dds::TypeSupport type_;
  bool plain_ = false;
  void* scratch_ = nullptr;  // non-plain types: the sample handed out by loan()
  bool scratch_in_use_ = false;
  std::uint64_t seq_ = 0;
  PortCounters counters_;
};

class ReaderPort final : public detail::ReaderPort {
 public:
  /// Samples a component may hold from one port at once (each a loan).
  static constexpr int kSlots = 4;
  /// `on_data` runs on a Fast DDS thread each time samples arrive (once armed with set_active).
  /// With a `clock`, every sample is checked (msg::invalid_reason, stamps against that clock)
  /// before take() hands it out; refused ones are counted (counters().rejected) and skipped.
  ReaderPort(Session& session, const std::string& topic, const std::string& type, const std::string& qos,
             int index, std::function<void(int)> on_data, const std::string& component = "",
             const Clock* clock = nullptr);
  ~ReaderPort() override;
  int index() const noexcept override { return index_; }
  const void* take(bool latest, detail::SampleMeta& meta, int& slot) noexcept override;
  bool still_valid(int slot) noexcept override;
  void release(int slot) noexcept override;
  bool connected() const noexcept override { return true; }
  void set_active(bool active) { active_.store(active); }
  bool has_unread() const;
  const PortCounters& counters() const { return counters_; }
  /// Number of writers currently matched, from the subscription-matched status.
  std::size_t matched_writers() const;

 private:
  class Listener;
  struct Slot;
  void note_sequence(const eprosima::fastdds::dds::SampleInfo& info) noexcept;

  Session& session_;
  int index_;
  std::function<void(int)> on_data_;
  std::atomic<bool> active_{false};
  std::unique_ptr<Listener> listener_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::unique_ptr<Slot[]> slots_;
  const Clock* clock_ = nullptr;
  msg::Validator validator_ = nullptr;
  std::size_t sample_bytes_ = 0;  // of the type's largest sample (pool_pins.hpp)
  // Last sequence number seen per writer, to count samples lost between them (gaps).
  struct WriterSeq {
    eprosima::fastrtps::rtps::GUID_t guid;
    std::int64_t last = -1;
  };
  WriterSeq writers_[8];
  PortCounters counters_;
};

/// A DDS participant and its topics for one OS process.
class Session {
 public:
  explicit Session(const SessionOptions& options);  // throws std::runtime_error
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  eprosima::fastdds::dds::Topic* topic(const std::string& name, const std::string& type);
  eprosima::fastdds::dds::TypeSupport type(const std::string& name);
  eprosima::fastdds::dds::DomainParticipant* participant() { return participant_; }
  eprosima::fastdds::dds::Publisher* publisher() { return publisher_; }
  eprosima::fastdds::dds::Subscriber* subscriber() { return subscriber_; }
  /// fovea's default writer / reader QoS for a type, or the named profile's.
  eprosima::fastdds::dds::DataWriterQos writer_qos(const std::string& type, const std::string& profile);
  eprosima::fastdds::dds::DataReaderQos reader_qos(const std::string& type, const std::string& profile);
  /// The second mappings of the writers' pools that readers' loans point into.
  PoolPins& pins() { return pins_; }
  /// With DDS Security, the permissions document the participant was created with; else nullptr.
  const VerifiedPermissions* permissions() const { return permissions_ ? &*permissions_ : nullptr; }

 private:
  std::mutex mutex_;
  PoolPins pins_;  // every ReaderPort, and so every held pin, goes before its Session
  bool reliable_readers_ = false;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, eprosima::fastdds::dds::TypeSupport> types_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  std::optional<VerifiedPermissions> permissions_;
};

}  // namespace fovea::dds
