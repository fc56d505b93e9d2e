// The observation API (fovea/observe.hpp) on Fast DDS: a participant that follows discovery, and
// readers and writers of serialized samples under a discovered type name.
#include "fovea/observe.hpp"

#include <fastdds/rtps/builtin/data/ParticipantProxyData.h>
#include <fastdds/rtps/builtin/data/ReaderProxyData.h>
#include <fastdds/rtps/builtin/data/WriterProxyData.h>
#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "dds.hpp"
#include "fovea/msg/type_support.hpp"
#include "observe_types.hpp"

namespace fovea::observe {

namespace fdds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using eprosima::fastrtps::types::ReturnCode_t;

namespace {

bool ok(const ReturnCode_t& rc) {
  return rc() == static_cast<std::uint32_t>(ReturnCode_t::RETCODE_OK);
}

std::string guid_hex(const rtps::GUID_t& guid) {
  std::ostringstream out;
  out << std::hex;
  for (auto b : guid.guidPrefix.value) out << (b < 16 ? "0" : "") << static_cast<int>(b);
  out << ".";
  for (auto b : guid.entityId.value) out << (b < 16 ? "0" : "") << static_cast<int>(b);
  return out.str();
}

std::int64_t system_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Largest serialized sample (with encapsulation) of a type: from its description when it is
// bounded, else from fovea's own type support, else 0 (unbounded: no preallocation, no data
// sharing).
std::uint32_t max_sample_bytes(const std::string& type,
                               const std::shared_ptr<const TypeDescription>& description) {
  if (description) {
    if (auto bytes = detail::max_serialized_size(*description); bytes > 0) return bytes;
  }
  if (auto support = msg::make_type_support(type)) return support->m_typeSize;
  return 0;
}

// The serialized bytes of one sample, as the raw type hands them in and out.
struct RawSample {
  std::vector<std::uint8_t> bytes;
};

// A type support that carries samples as the bytes DDS sends (encapsulation header included)
// under any type name, so one reader or writer serves every type discovery shows.
class RawType final : public fdds::TopicDataType {
 public:
  RawType(const std::string& name, std::uint32_t max_bytes, bool keyed,
          std::shared_ptr<const TypeDescription> description)
      : bounded_(max_bytes > 0), description_(std::move(description)) {
    setName(name.c_str());
    // Unbounded: a ceiling for the history's reallocations, far above any fovea message.
    m_typeSize = bounded_ ? max_bytes : 64u * 1024u * 1024u;
    m_isGetKeyDefined = keyed;
    // Endpoints announce what fovea's own announce (msg::make_type_support): the TypeObject this
    // process knows for the name, not the type information; none for another type (then
    // matching is by name).
    auto_fill_type_information(false);
    auto_fill_type_object(true);
  }

  bool serialize(void* data, rtps::SerializedPayload_t* payload) override {
    const auto& s = *static_cast<const RawSample*>(data);
    if (s.bytes.size() < 4 || s.bytes.size() > payload->max_size) return false;
    std::memcpy(payload->data, s.bytes.data(), s.bytes.size());
    payload->length = static_cast<std::uint32_t>(s.bytes.size());
    // Representation identifier (big endian): odd = little-endian CDR.
    payload->encapsulation = (s.bytes[1] & 1) != 0 ? CDR_LE : CDR_BE;
    return true;
  }
  bool deserialize(rtps::SerializedPayload_t* payload, void* data) override {
    auto& s = *static_cast<RawSample*>(data);
    s.bytes.assign(payload->data, payload->data + payload->length);
    return true;
  }
  std::function<std::uint32_t()> getSerializedSizeProvider(void* data) override {
    const auto size = static_cast<std::uint32_t>(static_cast<RawSample*>(data)->bytes.size());
    return [size] { return size; };
  }
  void* createData() override { return new RawSample; }
  void deleteData(void* data) override { delete static_cast<RawSample*>(data); }
  bool getKey(void* data, rtps::InstanceHandle_t* handle, bool force_md5) override {
    if (!m_isGetKeyDefined) return false;
    const auto& s = *static_cast<const RawSample*>(data);
    std::vector<std::uint8_t> key;
    if (description_) key = detail::key_bytes(*description_, s.bytes);
    // A key of at most 16 bytes is the handle itself (DDS-RTPS 9.6.3.8), else its MD5.
    if (!force_md5 && key.size() <= 16) {
      std::memset(handle->value, 0, 16);
      std::memcpy(handle->value, key.data(), key.size());
    } else {
      detail::md5(key, handle->value);
    }
    return true;
  }
  bool is_bounded() const override { return bounded_; }
  bool is_plain() const override { return false; }

 private:
  bool bounded_;
  std::shared_ptr<const TypeDescription> description_;
};

// Deletes the observer's participant once the Observer and every reader and writer it made are
// gone, whichever goes last.
struct ParticipantLifetime {
  fdds::DomainParticipant* participant = nullptr;
  ~ParticipantLifetime() {
    if (participant == nullptr) return;
    participant->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant);
  }
};

// The raw type of a topic, registered once per (topic, type) with the observer's participant.
struct TopicEntities {
  fdds::TypeSupport type;
  fdds::Topic* topic = nullptr;
};

}  // namespace

// --------------------------------------------------------------------------------------------
struct Observer::Impl final : public fdds::DomainParticipantListener {
  struct Participant {
    std::string name;
    std::string host;
  };
  struct EndpointRecord {
    std::string topic;
    std::string type;
    bool writer = false;
    bool keyed = false;
    bool transient_local = false;
    rtps::GuidPrefix_t prefix;
    std::string component;
    bool reliable = false;
  };
  struct TopicRecord {
    std::string type;
    bool keyed = false;
    std::shared_ptr<const TypeDescription> description;
    std::map<std::string, EndpointRecord> endpoints;  // by GUID
  };

  fdds::DomainParticipant* participant = nullptr;
  fdds::Publisher* publisher = nullptr;
  fdds::Subscriber* subscriber = nullptr;
  std::shared_ptr<ParticipantLifetime> lifetime;

  // Held while callbacks run, so that each callback sees a topic's changes in order, and a new
  // callback's replay of what was seen before it is not overtaken by a later change.
  std::mutex callback_mutex;
  mutable std::mutex mutex;  // discovery state and the callbacks' list
  std::map<rtps::GuidPrefix_t, Participant> participants;
  std::map<std::string, TopicRecord> topics;
  std::vector<std::function<void(const TopicInfo&)>> callbacks;

  std::mutex entities_mutex;  // topics and types of this participant
  std::map<std::string, TopicEntities> entities;

  ~Impl() override = default;

  Endpoint endpoint_of(const std::string& guid, const EndpointRecord& e) const {
    Endpoint out;
    out.guid = guid;
    out.component = e.component;
    out.reliable = e.reliable;
    if (auto it = participants.find(e.prefix); it != participants.end()) {
      out.host = it->second.host;
      out.process = it->second.name;
    }
    return out;
  }

  // Every topic with an endpoint, as the caller (holding `mutex`) sees it now.
  std::vector<TopicInfo> snapshot() const {
    std::vector<TopicInfo> out;
    for (const auto& [name, t] : topics) {
      if (!t.endpoints.empty()) out.push_back(info_of(name, t));
    }
    return out;
  }

  TopicInfo info_of(const std::string& name, const TopicRecord& t) const {
    TopicInfo info;
    info.name = name;
    info.type = t.type;
    info.description = t.description;
    for (const auto& [guid, e] : t.endpoints) {
      (e.writer ? info.writers : info.readers).push_back(endpoint_of(guid, e));
    }
    return info;
  }

  void notify(const std::string& topic) {
    std::lock_guard in_order(callback_mutex);
    std::vector<std::function<void(const TopicInfo&)>> cbs;
    TopicInfo info;
    {
      std::lock_guard lock(mutex);
      auto it = topics.find(topic);
      if (it == topics.end() || callbacks.empty()) return;
      info = info_of(topic, it->second);
      cbs = callbacks;
    }
    for (auto& cb : cbs) cb(info);
  }

  bool own(const rtps::GUID_t& guid) const {
    return participant != nullptr && guid.guidPrefix == participant->guid().guidPrefix;
  }

  void on_participant_discovery(fdds::DomainParticipant*,
                                rtps::ParticipantDiscoveryInfo&& info) override {
    const auto& data = info.info;
    std::vector<std::string> changed;
    {
      std::lock_guard lock(mutex);
      if (info.status == rtps::ParticipantDiscoveryInfo::REMOVED_PARTICIPANT ||
          info.status == rtps::ParticipantDiscoveryInfo::DROPPED_PARTICIPANT) {
        participants.erase(data.m_guid.guidPrefix);
        // Its endpoints go with it (Fast DDS does not always report each one).
        for (auto& [name, t] : topics) {
          for (auto it = t.endpoints.begin(); it != t.endpoints.end();) {
            if (it->second.prefix == data.m_guid.guidPrefix) {
              it = t.endpoints.erase(it);
              if (changed.empty() || changed.back() != name) changed.push_back(name);
            } else {
              ++it;
            }
          }
        }
      } else {
        Participant p;
        p.name = data.m_participantName.to_string();
        for (auto it = data.m_properties.begin(); it != data.m_properties.end(); ++it) {
          if (it->first() == detail::kHostProperty) p.host = it->second();
          // Fast DDS's own (any Fast DDS participant), when fovea's is missing.
          if (it->first() == "fastdds.physical_data.host" && p.host.empty()) p.host = it->second();
        }
        participants[data.m_guid.guidPrefix] = p;
        for (auto& [name, t] : topics) {
          for (auto& [guid, e] : t.endpoints) {
            if (e.prefix == data.m_guid.guidPrefix) {
              changed.push_back(name);
              break;
            }
          }
        }
      }
    }
    for (const auto& name : changed) notify(name);
  }

  // What a writer's or reader's discovery data says about its topic.
  template <class ProxyData>
  void endpoint_seen(const ProxyData& data, bool writer, bool removed) {
    if (own(data.guid())) return;
    const std::string topic = data.topicName().to_string();
    const std::string guid = guid_hex(data.guid());
    {
      std::lock_guard lock(mutex);
      auto& t = topics[topic];
      if (removed) {
        t.endpoints.erase(guid);
      } else {
        EndpointRecord e;
        e.topic = topic;
        e.type = data.typeName().to_string();
        e.writer = writer;
        e.keyed = data.topicKind() == rtps::WITH_KEY;
        e.prefix = data.guid().guidPrefix;
        e.reliable = data.m_qos.m_reliability.kind == fdds::RELIABLE_RELIABILITY_QOS;
        e.transient_local = data.m_qos.m_durability.kind != fdds::VOLATILE_DURABILITY_QOS;
        e.component = detail::component_from_user_data(data.m_qos.m_userData.data_vec());
        if (t.type.empty() || t.endpoints.empty()) t.type = e.type;
        t.keyed = e.keyed;
        if (!t.description && e.type == t.type) {
          const bool info = data.has_type_information() && data.type_information().assigned();
          t.description = detail::describe_announced(
              e.type, info ? &data.type_information().type_information : nullptr,
              data.has_type() ? &data.type().m_type_object : nullptr);
        }
        t.endpoints[guid] = e;
      }
    }
    notify(topic);
  }

  void on_publisher_discovery(fdds::DomainParticipant*, rtps::WriterDiscoveryInfo&& info) override {
    endpoint_seen(info.info, true, info.status == rtps::WriterDiscoveryInfo::REMOVED_WRITER);
  }
  void on_subscriber_discovery(fdds::DomainParticipant*,
                               rtps::ReaderDiscoveryInfo&& info) override {
    endpoint_seen(info.info, false, info.status == rtps::ReaderDiscoveryInfo::REMOVED_READER);
  }

  // Keyed-ness, largest sample and durability of a topic as discovery knows them.
  struct TopicFacts {
    bool keyed = false;
    bool transient_local = false;
    std::shared_ptr<const TypeDescription> description;
  };
  TopicFacts facts(const std::string& topic, const std::string& type) {
    TopicFacts f;
    {
      std::lock_guard lock(mutex);
      if (auto it = topics.find(topic); it != topics.end() && it->second.type == type) {
        f.keyed = it->second.keyed;
        f.description = it->second.description;
        for (const auto& [guid, e] : it->second.endpoints) {
          if (e.writer && e.transient_local) f.transient_local = true;
        }
        if (!it->second.endpoints.empty()) return f;
      }
    }
    // Not discovered (yet): fovea's own types are known here.
    if (auto support = msg::make_type_support(type)) f.keyed = support->m_isGetKeyDefined;
    if (!f.description) f.description = describe_fovea_type(type);
    return f;
  }

  fdds::Topic* topic_for(const std::string& name, const std::string& type, const TopicFacts& f) {
    std::lock_guard lock(entities_mutex);
    const std::string key = name + '\n' + type;
    if (auto it = entities.find(key); it != entities.end()) return it->second.topic;
    // A type name is registered once per participant; later topics of that type share it.
    TopicEntities e;
    auto raw = new RawType(type, max_sample_bytes(type, f.description), f.keyed, f.description);
    e.type = fdds::TypeSupport(raw);
    const std::string registered = type;
    if (participant->find_type(registered).empty()) {
      if (!ok(e.type.register_type(participant, registered))) {
        throw std::runtime_error("cannot register the raw type '" + type + "' for topic '" + name +
                                 "'");
      }
    }
    e.topic = participant->create_topic(name, registered, fdds::TOPIC_QOS_DEFAULT);
    if (e.topic == nullptr) {
      throw std::runtime_error("cannot create topic '" + name + "' of type '" + type +
                               "' (a topic of that name exists with another type)");
    }
    entities.emplace(key, e);
    return e.topic;
  }
};

// --------------------------------------------------------------------------------------------
namespace {

class RawReaderImpl final : public RawReader, public fdds::DataReaderListener {
 public:
  RawReaderImpl(std::shared_ptr<ParticipantLifetime> lifetime, fdds::Subscriber* subscriber,
                fdds::Topic* topic, const ReaderOptions& options, bool bounded,
                bool transient_local, std::function<void(const Sample&)> on_sample)
      : lifetime_(std::move(lifetime)), subscriber_(subscriber), on_sample_(std::move(on_sample)) {
    fdds::DataReaderQos qos = subscriber->get_default_datareader_qos();
    qos.reliability().kind =
        options.reliable ? fdds::RELIABLE_RELIABILITY_QOS : fdds::BEST_EFFORT_RELIABILITY_QOS;
    // Transient-local when the topic's writers offer it (fovea/status): a late reader still gets
    // what was published before it joined. Asking it of a volatile writer would match nothing.
    qos.durability().kind =
        transient_local ? fdds::TRANSIENT_LOCAL_DURABILITY_QOS : fdds::VOLATILE_DURABILITY_QOS;
    qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    qos.history().depth = std::max(1, options.depth);
    const int depth = qos.history().depth;
    qos.resource_limits().max_instances = 0;  // keyed topics: every instance
    qos.resource_limits().max_samples_per_instance = depth;
    qos.resource_limits().allocated_samples = depth;
    qos.resource_limits().max_samples = 0;
    // Bounded types: read a data-sharing writer's pool in place (images between processes would
    // not fit the shared-memory transport's default segment). Unbounded: allocate as they come.
    qos.endpoint().history_memory_policy =
        bounded ? rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE : rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
    if (!bounded) qos.data_sharing().off();
    const fdds::StatusMask mask = fdds::StatusMask::data_available()
                                  << fdds::StatusMask::sample_lost();
    reader_ = subscriber->create_datareader(topic, qos, this, mask);
    if (reader_ == nullptr) {
      throw std::runtime_error("cannot create a reader on topic '" + topic->get_name() + "'");
    }
  }
  ~RawReaderImpl() override {
    reader_->set_listener(nullptr);
    std::lock_guard lock(mutex_);  // waits for a callback in progress
    subscriber_->delete_datareader(reader_);
  }
  std::uint64_t received() const override { return received_.load(); }
  std::uint64_t lost() const override { return lost_.load(); }

  void on_data_available(fdds::DataReader* reader) override {
    std::lock_guard lock(mutex_);
    fdds::SampleInfo info;
    while (ok(reader->take_next_sample(&sample_, &info))) {
      if (!info.valid_data) continue;
      Sample s;
      s.cdr = sample_.bytes;
      s.received_ns = system_now_ns();
      s.source_ns = static_cast<std::int64_t>(info.source_timestamp.seconds()) * 1'000'000'000 +
                    info.source_timestamp.nanosec();
      s.sequence = static_cast<std::uint64_t>(info.sample_identity.sequence_number().to64long());
      auto& last = last_seq_[info.sample_identity.writer_guid()];
      if (last > 0 && s.sequence > last + 1) s.lost_before = s.sequence - last - 1;
      if (s.sequence > last) last = s.sequence;
      lost_.fetch_add(s.lost_before);
      received_.fetch_add(1);
      on_sample_(s);
    }
  }

 private:
  std::shared_ptr<ParticipantLifetime> lifetime_;
  fdds::Subscriber* subscriber_;
  fdds::DataReader* reader_ = nullptr;
  std::function<void(const Sample&)> on_sample_;
  std::mutex mutex_;
  RawSample sample_;
  std::map<rtps::GUID_t, std::uint64_t> last_seq_;
  std::atomic<std::uint64_t> received_{0};
  std::atomic<std::uint64_t> lost_{0};
};

class RawWriterImpl final : public RawWriter {
 public:
  RawWriterImpl(std::shared_ptr<ParticipantLifetime> lifetime, fdds::Publisher* publisher,
                fdds::Topic* topic, bool reliable, bool transient_local, bool bounded,
                std::uint32_t max_bytes)
      : lifetime_(std::move(lifetime)), publisher_(publisher), max_bytes_(max_bytes) {
    fdds::DataWriterQos qos = publisher->get_default_datawriter_qos();
    qos.reliability().kind =
        reliable ? fdds::RELIABLE_RELIABILITY_QOS : fdds::BEST_EFFORT_RELIABILITY_QOS;
    qos.durability().kind =
        transient_local ? fdds::TRANSIENT_LOCAL_DURABILITY_QOS : fdds::VOLATILE_DURABILITY_QOS;
    qos.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    // Large samples: a history like fovea's own writers' (dds.cpp).
    const bool large = bounded && max_bytes > 64 * 1024;
    const int depth = transient_local ? 1 : large ? 16 : 32;
    qos.history().depth = depth;
    qos.resource_limits().max_instances = 0;
    qos.resource_limits().max_samples_per_instance = depth;
    qos.resource_limits().max_samples = 0;
    qos.resource_limits().allocated_samples = depth;
    if (large) qos.resource_limits().extra_samples = 4;
    qos.endpoint().history_memory_policy =
        bounded ? rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE : rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
    // Never data sharing: a tool's samples (replay, bridge, a test's foreign writer) reach a graph
    // through a transport, copied into each reader's own history. Shared from this process's pool,
    // a sample a busy reader could not take was refused, and Debian's Fast DDS 2.9.1 then spins
    // on it for ever (dds.cpp, reader limits): malformed_test's graph hung in its stop in 1 of 6
    // runs with a core busy, and in a fresh clone's ctest.
    qos.data_sharing().off();
    writer_ = publisher->create_datawriter(topic, qos);
    if (writer_ == nullptr) {
      throw std::runtime_error("cannot create a writer on topic '" + topic->get_name() + "'");
    }
  }
  ~RawWriterImpl() override { publisher_->delete_datawriter(writer_); }

  bool write(std::span<const std::uint8_t> cdr, std::int64_t source_ns) override {
    if (cdr.size() < 4 || (max_bytes_ > 0 && cdr.size() > max_bytes_)) return false;
    std::lock_guard lock(mutex_);
    sample_.bytes.assign(cdr.begin(), cdr.end());
    const eprosima::fastrtps::Time_t stamp(static_cast<std::int32_t>(source_ns / 1'000'000'000),
                                           static_cast<std::uint32_t>(source_ns % 1'000'000'000));
    return ok(writer_->write_w_timestamp(&sample_, fdds::HANDLE_NIL, stamp));
  }
  std::size_t matched_readers() const override { return dds::matched_reader_count(*writer_); }

 private:
  std::shared_ptr<ParticipantLifetime> lifetime_;
  fdds::Publisher* publisher_;
  fdds::DataWriter* writer_ = nullptr;
  std::uint32_t max_bytes_;
  std::mutex mutex_;
  RawSample sample_;
};

}  // namespace

// --------------------------------------------------------------------------------------------
Observer::Observer(const ObserverOptions& options, const ObserverSecurity& security)
    : impl_(std::make_unique<Impl>()) {
  // FOVEA_DDS_LOG=warning or info shows why endpoints do not match (Fast DDS logs errors only by
  // default).
  if (const char* level = std::getenv("FOVEA_DDS_LOG")) {
    const std::string l = level;
    if (l == "warning") fdds::Log::SetVerbosity(fdds::Log::Warning);
    if (l == "info") fdds::Log::SetVerbosity(fdds::Log::Info);
  }
  // fovea's own TypeObjects, to resolve the type identifiers its endpoints announce (a Fast DDS
  // 2.9 endpoint announces its type information: identifiers, not the TypeObjects themselves).
  for (const auto& name : msg::message_names()) describe_fovea_type(name);
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  factory->load_profiles();
  if (!options.profiles_file.empty() &&
      !ok(factory->load_XML_profiles_file(options.profiles_file))) {
    throw std::runtime_error("cannot load Fast DDS profiles from " + options.profiles_file);
  }
  fdds::DomainParticipantQos qos = factory->get_default_participant_qos();
  // fovea record or echo on another host than the camera's reads the stereo pairs over UDP.
  dds::large_sample_socket_buffers(qos);
  dds::announce_identity(qos, options.name);
  dds::use_discovery_servers(qos, options.discovery_server, /*super_client=*/true);
  if (!security.dir.empty()) dds::apply_security(qos, security.dir, security.identity);
  fdds::StatusMask mask =
      fdds::StatusMask::none();  // discovery callbacks come regardless of the mask
  impl_->participant = factory->create_participant(options.domain, qos, impl_.get(), mask);
  if (impl_->participant == nullptr) {
    throw std::runtime_error(
        "cannot create a DDS participant on domain " + std::to_string(options.domain) +
        (security.dir.empty() ? "" : " with the DDS Security identity '" + security.identity +
                                         "' of " + security.dir));
  }
  impl_->lifetime = std::make_shared<ParticipantLifetime>();
  impl_->lifetime->participant = impl_->participant;
  impl_->publisher = impl_->participant->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  impl_->subscriber = impl_->participant->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  if (impl_->publisher == nullptr || impl_->subscriber == nullptr) {
    impl_->participant->set_listener(nullptr);
    impl_->lifetime.reset();
    throw std::runtime_error("cannot create the observer's publisher and subscriber");
  }
}

Observer::~Observer() {
  if (impl_->participant == nullptr) return;
  impl_->participant->set_listener(nullptr);
  impl_->lifetime.reset();  // the participant goes now, or with the last reader or writer
}

std::vector<TopicInfo> Observer::topics() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->snapshot();
}

void Observer::on_topic(std::function<void(const TopicInfo&)> callback) {
  std::lock_guard in_order(impl_->callback_mutex);
  std::vector<TopicInfo> seen;
  {
    std::lock_guard lock(impl_->mutex);
    impl_->callbacks.push_back(callback);
    seen = impl_->snapshot();
  }
  // Discovery runs from the constructor on: what it found before this call is not lost.
  for (const auto& info : seen) callback(info);
}

std::unique_ptr<RawReader> Observer::subscribe(const std::string& topic, const std::string& type,
                                               const ReaderOptions& options,
                                               std::function<void(const Sample&)> on_sample) {
  const auto f = impl_->facts(topic, type);
  fdds::Topic* t = impl_->topic_for(topic, type, f);
  return std::make_unique<RawReaderImpl>(impl_->lifetime, impl_->subscriber, t, options,
                                         max_sample_bytes(type, f.description) > 0,
                                         f.transient_local, std::move(on_sample));
}

std::unique_ptr<RawWriter> Observer::advertise(const std::string& topic, const std::string& type,
                                               std::shared_ptr<const TypeDescription> description,
                                               bool reliable) {
  auto f = impl_->facts(topic, type);
  if (description) f.description = description;
  fdds::Topic* t = impl_->topic_for(topic, type, f);
  const std::uint32_t max_bytes = max_sample_bytes(type, f.description);
  return std::make_unique<RawWriterImpl>(impl_->lifetime, impl_->publisher, t, reliable,
                                         f.transient_local, max_bytes > 0, max_bytes);
}

}  // namespace fovea::observe
