#include "dds.hpp"

#include <fastdds/dds/core/LoanableCollection.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastrtps/utils/IPLocator.h>
#include <fastrtps/xmlparser/XMLProfileManager.h>

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

#include "fovea/graph.hpp"
#include "fovea/msg/type_support.hpp"
#include "observe_types.hpp"
#include "fovea/shm_reclaim.hpp"

namespace fovea::dds {

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::types::ReturnCode_t;

namespace {

// Images and other large plain samples. With data sharing a reader reads the writer's pool in
// place; the writer frees a slot when its sample leaves the writer's history and reuses free slots
// oldest first, whatever readers still hold. With history 16 and 4 extra slots a sample stays
// intact for about 20 writes after it was published: 660 ms at 30 Hz, 100 ms at 200 Hz (measured:
// tests/pipeline_test ASlowReaderNeverSeesAnOverwrittenSample holds frames 40 ms at 200 Hz).
// Sample::still_valid() tells a reader that held one longer.
constexpr std::uint32_t kLargeSampleBytes = 64 * 1024;
constexpr int kLargeWriterDepth = 16;
constexpr int kLargeWriterExtra = 4;
constexpr int kLargeReaderDepth = 4;
constexpr int kSmallDepth = 32;
// UDP send and receive buffers of the default participant: two stereo pairs (see Session).
constexpr std::uint32_t kSocketBufferBytes = 4 * 1024 * 1024;

// ReturnCode_t's comparison operators are ambiguous under C++20's rewritten-operator rules.
bool ok(const ReturnCode_t& rc) { return rc() == static_cast<std::uint32_t>(ReturnCode_t::RETCODE_OK); }

constexpr const char* kStatisticsTopics =
    "HISTORY_LATENCY_TOPIC;NETWORK_LATENCY_TOPIC;PUBLICATION_THROUGHPUT_TOPIC;"
    "SUBSCRIPTION_THROUGHPUT_TOPIC;RTPS_SENT_TOPIC;RTPS_LOST_TOPIC;RESENT_DATAS_TOPIC;"
    "HEARTBEAT_COUNT_TOPIC;ACKNACK_COUNT_TOPIC;NACKFRAG_COUNT_TOPIC;GAP_COUNT_TOPIC;DATA_COUNT_TOPIC;"
    "PDP_PACKETS_TOPIC;EDP_PACKETS_TOPIC;DISCOVERY_TOPIC;SAMPLE_DATAS_TOPIC;PHYSICAL_DATA_TOPIC";

bool is_status_type(const std::string& type) { return type == "fovea::msg::ComponentStatus"; }

// A collection whose buffer is always loaned by the reader: take() loans when the collection owns
// no buffer (maximum 0), so resize() is never asked to allocate.
class LoanedCollection final : public fdds::LoanableCollection {
 protected:
  void resize(size_type) override {}
};

}  // namespace

struct ReaderPort::Slot {
  LoanedCollection data;
  fdds::SampleInfoSeq infos;
  const void* sample = nullptr;  // what the component reads: through `pin` when the pool is pinned
  std::shared_ptr<const PoolMapping> pin;
  const fdds::SampleInfo* info = nullptr;
  bool in_use = false;
};

class ReaderPort::Listener final : public fdds::DataReaderListener {
 public:
  explicit Listener(ReaderPort& port) : port_(port) {}
  void on_data_available(fdds::DataReader*) override {
    if (port_.active_.load()) port_.on_data_(port_.index_);
  }
  void on_sample_lost(fdds::DataReader*, const fdds::SampleLostStatus& status) override {
    port_.counters_.dropped.fetch_add(static_cast<std::uint64_t>(status.total_count_change));
  }

 private:
  ReaderPort& port_;
};

void announce_identity(fdds::DomainParticipantQos& qos, const std::string& name) {
  qos.name(name);
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0) host[0] = 0;
  auto& properties = qos.properties().properties();
  properties.emplace_back(observe::detail::kHostProperty, host, true);  // true: sent in discovery
  properties.emplace_back("fovea.pid", std::to_string(getpid()), true);
}

// A stereo pair is 1.8 MB: 28 datagrams of 64 KB leave in one burst when a process on another host
// reads it. The kernel's default socket buffers (208 KB) overflowed at once: of about 850 pairs the
// other host received 220-286 (issue 12; docs/multihost.md measures the options). Fast DDS gives
// these sizes to its built-in UDP transport; the kernel caps them at net.core.wmem_max / rmem_max.
// Shared memory and data sharing within a host do not use them.
void large_sample_socket_buffers(fdds::DomainParticipantQos& qos) {
  qos.transport().send_socket_buffer_size = kSocketBufferBytes;
  qos.transport().listen_socket_buffer_size = kSocketBufferBytes;
}

std::string use_discovery_servers(fdds::DomainParticipantQos& qos, const std::string& servers,
                                  bool super_client) {
  std::string text = servers;
  std::string from = "--discovery-server";
  if (text.empty()) {
    const char* env = std::getenv(kDiscoveryServerVariable);
    if (env == nullptr || *env == 0) return {};
    text = env;
    from = kDiscoveryServerVariable;
  }
  std::vector<DiscoveryServer> parsed;
  std::string error;
  if (!parse_discovery_servers(text, parsed, error)) throw std::runtime_error(from + " " + error);
  auto& discovery = qos.wire_protocol().builtin.discovery_config;
  discovery.discoveryProtocol = super_client ? eprosima::fastrtps::rtps::DiscoveryProtocol_t::SUPER_CLIENT
                                             : eprosima::fastrtps::rtps::DiscoveryProtocol_t::CLIENT;
  discovery.m_DiscoveryServers.clear();
  for (const auto& server : parsed) {
    eprosima::fastdds::rtps::RemoteServerAttributes remote;
    // `fastdds discovery -i ID` takes the GUID prefix of that id (ServerAttributes.h).
    eprosima::fastdds::rtps::get_server_client_default_guidPrefix(server.id, remote.guidPrefix);
    eprosima::fastrtps::rtps::Locator_t locator;
    locator.kind = LOCATOR_KIND_UDPv4;
    eprosima::fastrtps::rtps::IPLocator::setIPv4(locator, server.ip);
    locator.port = static_cast<std::uint32_t>(server.port);
    remote.metatrafficUnicastLocatorList.push_back(locator);
    discovery.m_DiscoveryServers.push_back(remote);
  }
  return text;
}

// ---------------------------------------------------------------------------------------------
Session::Session(const SessionOptions& options) : reliable_readers_(options.reliable_readers) {
  // Data-sharing pools of a process killed earlier stay in /dev/shm until someone removes them.
  shm::reclaim_before_participant();
  // Before the participant exists, so that no discovery thread reads the factory while it fills.
  msg::register_type_objects();
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  // Same-process readers take samples from the writer's data-sharing pool instead of a copy made
  // by intra-process delivery: no copy of an image between components of one process.
  eprosima::fastrtps::LibrarySettingsAttributes library;
  library.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
  eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(library);
  // fastdds.md: default QoS read before the profiles are loaded are the built-in ones.
  factory->load_profiles();
  if (!options.profiles_file.empty() &&
      !ok(factory->load_XML_profiles_file(options.profiles_file))) {
    throw std::runtime_error("cannot load Fast DDS profiles from " + options.profiles_file);
  }
  fdds::DomainParticipantQos qos;
  if (!options.participant_profile.empty()) {
    if (!ok(factory->get_participant_qos_from_profile(options.participant_profile, qos))) {
      throw std::runtime_error("no participant profile '" + options.participant_profile + "'");
    }
  } else {
    qos = factory->get_default_participant_qos();
    // Processes of one graph find each other within about a second: a participant whose first
    // announcements crossed a peer's start-up is otherwise only found at the next periodic
    // announcement (3 s by default; measured here: 1 start in 3 took 2.5 s).
    auto& discovery = qos.wire_protocol().builtin.discovery_config;
    discovery.leaseDuration_announcementperiod = eprosima::fastrtps::Duration_t(0, 500'000'000);
    discovery.initial_announcements.count = 10;
    discovery.initial_announcements.period = eprosima::fastrtps::Duration_t(0, 100'000'000);
    large_sample_socket_buffers(qos);
  }
  announce_identity(qos, options.participant_name);
  const std::string servers = use_discovery_servers(qos, options.discovery_server, /*super_client=*/false);
  if (options.statistics) {
    // Debian's Fast DDS is built with FASTDDS_STATISTICS: this property makes the participant
    // create one statistics writer per listed topic (Fast DDS Monitor reads them). All of them, so
    // every chart of the monitor has data; PHYSICAL_DATA names the host and process.
    qos.properties().properties().emplace_back("fastdds.statistics", kStatisticsTopics);
  }
  if (!options.security_dir.empty()) {
    permissions_ = apply_security(qos, options.security_dir, options.security_identity);
  }
  participant_ = factory->create_participant(options.domain, qos);
  if (participant_ == nullptr) {
    throw std::runtime_error("cannot create the DDS participant on domain " + std::to_string(options.domain) +
                             (options.participant_profile.empty() ? "" : " with profile '" +
                                                                             options.participant_profile + "'") +
                             (servers.empty() ? "" : " as a client of the Discovery Server " + servers) +
                             (options.security_dir.empty() ? "" : " with the DDS Security identity '" +
                                                                      options.security_identity + "' of " +
                                                                      options.security_dir));
  }
  publisher_ = participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher_ == nullptr || subscriber_ == nullptr) {
    throw std::runtime_error("cannot create the DDS publisher and subscriber");
  }
}

Session::~Session() {
  if (participant_ == nullptr) return;
  participant_->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

fdds::TypeSupport Session::type(const std::string& name) {
  std::lock_guard lock(mutex_);
  if (auto it = types_.find(name); it != types_.end()) return it->second;
  auto support = msg::make_type_support(name);
  if (!support) throw std::runtime_error("unknown message type '" + name + "'");
  fdds::TypeSupport ts(support.release());
  if (!ok(ts.register_type(participant_))) {
    throw std::runtime_error("cannot register type '" + name + "'");
  }
  types_.emplace(name, ts);
  return ts;
}

fdds::Topic* Session::topic(const std::string& name, const std::string& type_name) {
  type(type_name);
  std::lock_guard lock(mutex_);
  if (auto it = topics_.find(name); it != topics_.end()) return it->second;
  fdds::Topic* t = participant_->create_topic(name, type_name, fdds::TOPIC_QOS_DEFAULT);
  if (t == nullptr) throw std::runtime_error("cannot create topic '" + name + "' of type " + type_name);
  topics_.emplace(name, t);
  return t;
}

// fovea's defaults, the same for writers and readers but for the depth of large samples' history,
// the writer's extra pool slots and how reliable each side is (writer_qos, reader_qos).
template <class Qos>
void apply_defaults(Qos& qos, bool status, bool large, int large_depth, bool reliable) {
  qos.reliability().kind = reliable || status ? fdds::RELIABLE_RELIABILITY_QOS : fdds::BEST_EFFORT_RELIABILITY_QOS;
  qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  if (status) {
    // Monitors that join late still see every component's latest status.
    qos.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
    qos.history().depth = 1;
  } else if (large) {
    qos.history().depth = large_depth;
    qos.resource_limits().max_samples = large_depth;
    qos.resource_limits().max_instances = 1;
    qos.resource_limits().max_samples_per_instance = large_depth;
    qos.resource_limits().allocated_samples = large_depth;
  } else {
    qos.history().depth = kSmallDepth;
  }
}

// Writers offer reliability, so that every reader matches (a reliable one of another vendor's tool
// too), without the chatter a reliable reader does not need here: no heartbeat piggybacked on each
// sample and no positive acknowledgements. A reliable reader still sends NACKs and gets repairs,
// prompted by a heartbeat every 100 ms.
void reliable_without_chatter(fdds::DataWriterQos& qos) {
  auto& reliable = qos.reliable_writer_qos();
  reliable.disable_heartbeat_piggyback = true;
  reliable.disable_positive_acks.enabled = true;
  reliable.times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100'000'000);
}

fdds::DataWriterQos Session::writer_qos(const std::string& type_name, const std::string& profile) {
  fdds::DataWriterQos qos = publisher_->get_default_datawriter_qos();
  if (!profile.empty()) {
    if (!ok(publisher_->get_datawriter_qos_from_profile(profile, qos))) {
      throw std::runtime_error("no data_writer profile '" + profile + "'");
    }
    return qos;
  }
  const bool large = type(type_name)->m_typeSize > kLargeSampleBytes;
  apply_defaults(qos, is_status_type(type_name), large, kLargeWriterDepth, true);
  if (large) qos.resource_limits().extra_samples = kLargeWriterExtra;
  if (!is_status_type(type_name)) reliable_without_chatter(qos);  // status: 1 Hz, the plain defaults
  return qos;
}

fdds::DataReaderQos Session::reader_qos(const std::string& type_name, const std::string& profile) {
  fdds::DataReaderQos qos = subscriber_->get_default_datareader_qos();
  if (!profile.empty()) {
    if (!ok(subscriber_->get_datareader_qos_from_profile(profile, qos))) {
      throw std::runtime_error("no data_reader profile '" + profile + "'");
    }
    return qos;
  }
  const bool large = type(type_name)->m_typeSize > kLargeSampleBytes;
  apply_defaults(qos, is_status_type(type_name), large, kLargeReaderDepth, reliable_readers_);
  if (large) {
    // A loaned sample keeps its place in the reader's history until the loan returns: a
    // component may hold kSlots samples of a port (take() loans one at a time), and the history
    // keeps up to depth unread ones besides. Room for all of them, so that a sample is never
    // refused for want of a place: Debian's Fast DDS 2.9.1 spins for ever on a data-sharing
    // sample its reader refused (fixed upstream in 2026, eProsima/Fast-DDS PR 6490), and the
    // stop then hangs in DataSharingListener::stop() (gdb: process_new_data; malformed_test's
    // graph with a core at 100 % hung in 1 of 3 runs while a take of the latest loaned all that
    // waited and the limits were twice the depth). Allocated at twice the depth; the rest only if
    // ever needed (a reader without data sharing holds payloads of the type's size).
    auto& limits = qos.resource_limits();
    limits.max_samples = limits.max_samples_per_instance =
        (ReaderPort::kSlots + 1) * kLargeReaderDepth;
    limits.allocated_samples = 2 * kLargeReaderDepth;
  }
  return qos;
}

// ---------------------------------------------------------------------------------------------
WriterPort::WriterPort(Session& session, const std::string& topic, const std::string& type,
                       const std::string& qos, const Clock& clock, const std::string& component)
    : session_(session), clock_(clock), type_(session.type(type)) {
  plain_ = type_->is_plain();
  fdds::DataWriterQos wqos = session.writer_qos(type, qos);
  if (!component.empty()) wqos.user_data().data_vec(observe::detail::component_user_data(component));
  writer_ = session.publisher()->create_datawriter(session.topic(topic, type), wqos);
  if (writer_ == nullptr) throw std::runtime_error("cannot create a writer on topic '" + topic + "'");
  if (!plain_) scratch_ = type_->createData();
}

WriterPort::~WriterPort() {
  if (scratch_ != nullptr) type_->deleteData(scratch_);
  if (writer_ != nullptr) session_.publisher()->delete_datawriter(writer_);
}

void* WriterPort::loan() noexcept {
  if (!plain_) {
    if (scratch_in_use_) return nullptr;
    scratch_in_use_ = true;
    return scratch_;
  }
  void* sample = nullptr;
  if (writer_->loan_sample(sample, fdds::DataWriter::LoanInitializationKind::NO_LOAN_INITIALIZATION) !=
      ReturnCode_t::RETCODE_OK) {
    counters_.dropped.fetch_add(1);
    return nullptr;
  }
  return sample;
}

bool WriterPort::publish_loan(void* sample) noexcept {
  if (!plain_) scratch_in_use_ = false;
  if (!writer_->write(sample)) {  // write(void*) returns bool in Fast DDS 2.9
    // A loan the writer refused is still ours to give back.
    if (plain_) writer_->discard_loan(sample);
    counters_.dropped.fetch_add(1);
    return false;
  }
  counters_.samples.fetch_add(1);
  return true;
}

void WriterPort::discard_loan(void* sample) noexcept {
  if (!plain_) {
    scratch_in_use_ = false;
    return;
  }
  writer_->discard_loan(sample);
}

bool WriterPort::publish_copy(const void* sample) noexcept {
  if (!writer_->write(const_cast<void*>(sample))) {
    counters_.dropped.fetch_add(1);
    return false;
  }
  counters_.samples.fetch_add(1);
  return true;
}

std::size_t matched_reader_count(eprosima::fastdds::dds::DataWriter& writer) {
  eprosima::fastdds::dds::PublicationMatchedStatus status;
  if (writer.get_publication_matched_status(status) != eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
    return 0;
  }
  return static_cast<std::size_t>(std::max(status.current_count, 0));
}

std::size_t WriterPort::matched_readers() const { return matched_reader_count(*writer_); }

// ---------------------------------------------------------------------------------------------
ReaderPort::ReaderPort(Session& session, const std::string& topic, const std::string& type,
                       const std::string& qos, int index, std::function<void(int)> on_data,
                       const std::string& component, const Clock* clock)
    : session_(session),
      index_(index),
      on_data_(std::move(on_data)),
      listener_(std::make_unique<Listener>(*this)),
      slots_(std::make_unique<Slot[]>(kSlots)),
      clock_(clock),
      validator_(clock != nullptr ? msg::validator_for(type) : nullptr),
      sample_bytes_(session.type(type)->m_typeSize) {
  fdds::StatusMask mask = fdds::StatusMask::data_available() << fdds::StatusMask::sample_lost();
  fdds::DataReaderQos rqos = session.reader_qos(type, qos);
  if (!component.empty()) rqos.user_data().data_vec(observe::detail::component_user_data(component));
  reader_ = session.subscriber()->create_datareader(session.topic(topic, type), rqos, listener_.get(), mask);
  if (reader_ == nullptr) throw std::runtime_error("cannot create a reader on topic '" + topic + "'");
}

ReaderPort::~ReaderPort() {
  active_.store(false);
  if (reader_ != nullptr) {
    for (int i = 0; i < kSlots; ++i) release(i);
    reader_->set_listener(nullptr);
    session_.subscriber()->delete_datareader(reader_);
  }
}

void ReaderPort::note_sequence(const fdds::SampleInfo& info) noexcept {
  const auto& id = info.sample_identity;
  const std::int64_t seq = static_cast<std::int64_t>(id.sequence_number().to64long());
  WriterSeq* entry = nullptr;
  for (auto& w : writers_) {
    if (w.last >= 0 && w.guid == id.writer_guid()) {
      entry = &w;
      break;
    }
  }
  if (entry == nullptr) {
    for (auto& w : writers_) {
      if (w.last < 0) {
        entry = &w;
        entry->guid = id.writer_guid();
        break;
      }
    }
  }
  if (entry == nullptr) return;  // more writers than tracked: gaps go uncounted
  if (entry->last >= 0 && seq > entry->last + 1) {
    counters_.dropped.fetch_add(static_cast<std::uint64_t>(seq - entry->last - 1));
  }
  if (seq > entry->last) entry->last = seq;
}

const void* ReaderPort::take(bool latest, detail::SampleMeta& meta, int& slot_index) noexcept {
  int free_slot = -1;
  for (int i = 0; i < kSlots; ++i) {
    if (!slots_[i].in_use) {
      free_slot = i;
      break;
    }
  }
  if (free_slot < 0) return nullptr;  // every slot holds a loan: the component must release some
  Slot& slot = slots_[free_slot];
  for (;;) {
    // One sample per take, also for the latest: a loan keeps its sample in the reader's history
    // until it returns, and a take of all that waited, held by a component for the one it kept,
    // filled a keep-last history with loans, so that the next sample was refused (Debian's Fast
    // DDS 2.9.1 then spins for ever on a data-sharing sample: reader limits above). An older
    // sample goes back at once.
    if (!ok(reader_->take(slot.data, slot.infos, 1))) return nullptr;
    int chosen = -1;
    for (fdds::LoanableCollection::size_type i = 0; i < slot.infos.length(); ++i) {
      if (!slot.infos[i].valid_data) continue;
      note_sequence(slot.infos[i]);
      chosen = i;
    }
    if (chosen < 0) {  // only state changes (a writer left): nothing to hand out
      reader_->return_loan(slot.data, slot.infos);
      continue;
    }
    if (latest && has_unread()) {  // an older sample skipped by take_latest
      counters_.dropped.fetch_add(1);
      counters_.skipped.fetch_add(1);
      reader_->return_loan(slot.data, slot.infos);
      continue;
    }
    // From here on the sample is read through the runtime's own mapping of the writer's pool,
    // which outlives the writer (pool_pins.hpp).
    auto pinned = session_.pins().pin(slot.data.buffer()[chosen], sample_bytes_,
                                      slot.infos[chosen].sample_identity.writer_guid());
    // One check per message type for every reader (a foreign writer's sample included): a refused
    // sample never reaches the component.
    if (validator_ != nullptr) {
      if (const char* why = validator_(pinned.sample, clock_->now_ns())) {
        counters_.rejected.fetch_add(1);
        counters_.last_rejection.store(why);
        reader_->return_loan(slot.data, slot.infos);
        continue;
      }
    }
    slot.sample = pinned.sample;
    slot.pin = std::move(pinned.pin);
    slot.info = &slot.infos[chosen];
    slot.in_use = true;
    counters_.samples.fetch_add(1);
    const auto& ts = slot.info->source_timestamp;
    meta.source_stamp_ns = static_cast<std::int64_t>(ts.seconds()) * 1'000'000'000 + ts.nanosec();
    meta.writer_seq = static_cast<std::uint64_t>(slot.info->sample_identity.sequence_number().to64long());
    slot_index = free_slot;
    return slot.sample;
  }
}

bool ReaderPort::still_valid(int slot_index) noexcept {
  if (slot_index < 0 || slot_index >= kSlots || !slots_[slot_index].in_use) return false;
  const Slot& slot = slots_[slot_index];
  return reader_->is_sample_valid(slot.sample, slot.info);
}

void ReaderPort::release(int slot_index) noexcept {
  if (slot_index < 0 || slot_index >= kSlots) return;
  Slot& slot = slots_[slot_index];
  if (!slot.in_use) return;
  if (!reader_->is_sample_valid(slot.sample, slot.info)) counters_.dropped.fetch_add(1);
  reader_->return_loan(slot.data, slot.infos);
  slot.in_use = false;
  slot.pin.reset();
  slot.sample = nullptr;
  slot.info = nullptr;
}

std::size_t ReaderPort::matched_writers() const {
  fdds::SubscriptionMatchedStatus status;
  if (!ok(reader_->get_subscription_matched_status(status))) return 0;
  return static_cast<std::size_t>(std::max(status.current_count, 0));
}

bool ReaderPort::has_unread() const {
  // Not get_unread_count(): Debian's Fast DDS 2.9.1 is built with assertions, and that call asserts
  // that the RTPS reader's count of unread samples equals its history's, which they need not be
  // (measured: malformed_test's graph aborted in get_unread_count, during the foreign writer's
  // samples and at shutdown). A loaned read of one untaken sample, handed back at once, asks the
  // history itself; it marks that sample read, which nothing here looks at (take() takes any).
  LoanedCollection data;
  fdds::SampleInfoSeq infos;
  if (!ok(reader_->read(data, infos, 1))) return false;
  reader_->return_loan(data, infos);
  return true;
}

}  // namespace fovea::dds
