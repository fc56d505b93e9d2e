// Per-hop latency of a 640x480 BGR8 stereo image between two fovea components, in one OS process
// and across two, against a minimal raw Fast DDS writer and reader (data sharing, writer and reader
// loans, the same QoS) measured in the same run. Prints median and p99 per configuration and the
// ratio fovea / raw of the medians.
//
//   transport_bench [--rounds N] [--frames N] [--rate HZ]
#include <fastdds/dds/core/LoanableSequence.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "fovea/msg/imagePubSubTypes.h"
#include "plugins/bench_stamp.hpp"

namespace fdds = eprosima::fastdds::dds;
using fovea::bench::monotonic_ns;

namespace {

struct Stats {
  double median_us = 0, p99_us = 0;
  std::size_t n = 0;
};

Stats stats_of(std::vector<double> v) {
  Stats s;
  s.n = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median_us = v[v.size() / 2];
  s.p99_us = v[std::min(v.size() - 1, v.size() * 99 / 100)];
  return s;
}

// The raw baseline: one participant per process, the same QoS fovea gives images.
struct Raw {
  fdds::DomainParticipant* participant = nullptr;
  fdds::Publisher* publisher = nullptr;
  fdds::Subscriber* subscriber = nullptr;
  fdds::Topic* topic = nullptr;
  fdds::TypeSupport type{new fovea::msg::StereoImagePubSubType()};

  explicit Raw(int domain) {
    eprosima::fastrtps::LibrarySettingsAttributes library;
    library.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
    eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(library);
    participant = fdds::DomainParticipantFactory::get_instance()->create_participant(domain, fdds::PARTICIPANT_QOS_DEFAULT);
    type.register_type(participant);
    topic = participant->create_topic("raw/bench/stereo", type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    publisher = participant->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    subscriber = participant->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
  }
  ~Raw() {
    participant->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant);
  }
  fdds::DataWriter* writer() {
    fdds::DataWriterQos q = publisher->get_default_datawriter_qos();
    q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
    // As fovea's writers (runtime/src/dds.cpp, reliable_without_chatter).
    q.reliable_writer_qos().disable_heartbeat_piggyback = true;
    q.reliable_writer_qos().disable_positive_acks.enabled = true;
    q.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 100'000'000);
    q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    q.history().depth = 4;
    q.resource_limits().max_samples = 4;
    q.resource_limits().max_instances = 1;
    q.resource_limits().max_samples_per_instance = 4;
    q.resource_limits().allocated_samples = 4;
    q.resource_limits().extra_samples = 12;
    return publisher->create_datawriter(topic, q);
  }
  fdds::DataReader* reader(fdds::DataReaderListener* listener) {
    fdds::DataReaderQos q = subscriber->get_default_datareader_qos();
    q.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    q.history().depth = 4;
    q.resource_limits().max_samples = 4;
    q.resource_limits().max_instances = 1;
    q.resource_limits().max_samples_per_instance = 4;
    q.resource_limits().allocated_samples = 4;
    return subscriber->create_datareader(topic, q, listener, fdds::StatusMask::data_available());
  }
};

class RawListener : public fdds::DataReaderListener {
 public:
  explicit RawListener(int skip) : skip_(skip) { latencies.reserve(1 << 20); }
  void on_data_available(fdds::DataReader* reader) override {
    FASTDDS_SEQUENCE(Seq, fovea::msg::StereoImage);
    Seq data;
    fdds::SampleInfoSeq infos;
    while (reader->take(data, infos, 1) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      for (fdds::LoanableCollection::size_type i = 0; i < infos.length(); ++i) {
        if (!infos[i].valid_data) continue;
        const double us = static_cast<double>(monotonic_ns() - data[i].hdr().stamp_ns()) / 1e3;
        if (seen++ >= skip_) latencies.push_back(us);
      }
      reader->return_loan(data, infos);
    }
  }
  std::vector<double> latencies;
  std::atomic<long> seen{0};

 private:
  int skip_;
};

void publish_raw(fdds::DataWriter* w, int frames, double rate_hz) {
  const auto period = std::chrono::nanoseconds(static_cast<long>(1e9 / rate_hz));
  auto next = std::chrono::steady_clock::now();
  for (int i = 0; i < frames; ++i) {
    next += period;
    std::this_thread::sleep_until(next);
    void* sample = nullptr;
    if (w->loan_sample(sample, fdds::DataWriter::LoanInitializationKind::NO_LOAN_INITIALIZATION) !=
        eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      continue;
    }
    auto* img = static_cast<fovea::msg::StereoImage*>(sample);
    img->width(640);
    img->height(480);
    img->encoding(fovea::msg::ENCODING_BGR8);
    img->hdr().seq(static_cast<std::uint64_t>(i));
    img->hdr().stamp_ns(monotonic_ns());
    w->write(sample);
  }
}

void wait_matched(fdds::DataWriter* w, int readers) {
  for (int i = 0; i < 500; ++i) {
    fdds::PublicationMatchedStatus st;
    w->get_publication_matched_status(st);
    if (st.current_count >= readers) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

void print_stats(const Stats& s) { std::printf("%.3f %.3f %zu\n", s.median_us, s.p99_us, s.n); }

int role_raw_local(int domain, int frames, double rate) {
  Raw raw(domain);
  RawListener listener(20);
  fdds::DataReader* r = raw.reader(&listener);
  fdds::DataWriter* w = raw.writer();
  wait_matched(w, 1);
  publish_raw(w, frames, rate);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  r->set_listener(nullptr);
  print_stats(stats_of(listener.latencies));
  return 0;
}

int role_raw_writer(int domain, int frames, double rate) {
  Raw raw(domain);
  fdds::DataWriter* w = raw.writer();
  wait_matched(w, 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  publish_raw(w, frames, rate);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  return 0;
}

int role_raw_reader(int domain, int frames, double rate) {
  Raw raw(domain);
  RawListener listener(20);
  fdds::DataReader* r = raw.reader(&listener);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(frames / rate + 8.0);
  while (listener.seen < frames && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  r->set_listener(nullptr);
  print_stats(stats_of(listener.latencies));
  return 0;
}

std::string self_path() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

std::string capture(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  pclose(p);
  return out;
}

Stats parse_stats(const std::string& line) {
  Stats s;
  if (std::sscanf(line.c_str(), "%lf %lf %zu", &s.median_us, &s.p99_us, &s.n) != 3) s = Stats{};
  return s;
}

Stats fovea_report_stats(const std::string& report) {
  std::ifstream in(report);
  if (!in) return {};
  const auto j = nlohmann::json::parse(in);
  Stats s;
  s.median_us = j["metrics"].value("bench_latency_us_median", 0.0);
  s.p99_us = j["metrics"].value("bench_latency_us_p99", 0.0);
  s.n = static_cast<std::size_t>(j["metrics"].value("bench_frames", 0.0));
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> opt;
  for (int i = 1; i + 1 < argc; i += 2) opt[argv[i]] = argv[i + 1];
  const int frames = opt.count("--frames") ? std::atoi(opt["--frames"].c_str()) : 400;
  const double rate = opt.count("--rate") ? std::atof(opt["--rate"].c_str()) : 100.0;
  const int rounds = opt.count("--rounds") ? std::atoi(opt["--rounds"].c_str()) : 3;
  const int domain = opt.count("--domain") ? std::atoi(opt["--domain"].c_str()) : 77;
  if (opt.count("--role")) {
    const std::string role = opt["--role"];
    if (role == "raw-local") return role_raw_local(domain, frames, rate);
    if (role == "raw-writer") return role_raw_writer(domain, frames, rate);
    if (role == "raw-reader") return role_raw_reader(domain, frames, rate);
    std::cerr << "unknown --role " << role << "\n";
    return 2;
  }

  const std::string self = self_path();
  const std::filesystem::path bin = std::filesystem::path(self).parent_path();
  const std::string fovea = (bin / "fovea").string();
  const std::string plugins = (bin.parent_path() / "lib" / "fovea" / "bench-plugins").string();
  const std::string graph = std::string(FOVEA_SOURCE_DIR) + "/bench/graphs/transport.xml";
  const std::string tmp = std::filesystem::temp_directory_path() / ("fovea-bench-" + std::to_string(getpid()));
  std::filesystem::create_directories(tmp);
  const std::string common = " --frames " + std::to_string(frames) + " --rate " + std::to_string(rate) +
                             " --domain " + std::to_string(domain);
  const std::string fovea_args = " --plugin-path " + plugins + " --domain " + std::to_string(domain) +
                                 " --arg frames=" + std::to_string(frames) + " --arg rate_hz=" + std::to_string(rate);
  const double run_s = frames / rate + 1.5;

  std::map<std::string, std::vector<Stats>> results;
  for (int round = 0; round < rounds; ++round) {
    results["raw, one process"].push_back(parse_stats(capture(self + " --role raw-local" + common)));
    {
      const std::string report = tmp + "/local.json";
      std::system((fovea + " run " + graph + fovea_args + " --for " + std::to_string(run_s) + " --report " + report +
                   " >/dev/null 2>&1")
                      .c_str());
      results["fovea, one process"].push_back(fovea_report_stats(report));
    }
    results["raw, two processes"].push_back(parse_stats(capture(
        "(" + self + " --role raw-writer" + common + " &) ; " + self + " --role raw-reader" + common)));
    {
      const std::string report = tmp + "/sink.json";
      std::system(("(" + fovea + " run " + graph + fovea_args + " --process sink --for " + std::to_string(run_s + 2.5) +
                   " --report " + report + " >/dev/null 2>&1 &); sleep 1; " + fovea + " run " + graph + fovea_args +
                   " --process source --for " + std::to_string(run_s) + " >/dev/null 2>&1; sleep 2")
                      .c_str());
      results["fovea, two processes"].push_back(fovea_report_stats(report));
    }
  }
  std::filesystem::remove_all(tmp);

  auto median_of = [](const std::vector<Stats>& v, double Stats::*field) {
    std::vector<double> x;
    for (const auto& s : v) x.push_back(s.*field);
    std::sort(x.begin(), x.end());
    return x.empty() ? 0.0 : x[x.size() / 2];
  };
  std::printf("Per-hop latency, 640x480 BGR8 stereo (1.8 MB), %d frames at %.0f Hz, %d rounds (median of rounds)\n",
              frames, rate, rounds);
  std::printf("%-22s %12s %12s %10s\n", "configuration", "median_us", "p99_us", "samples");
  bool complete = true;
  for (const char* name : {"raw, one process", "fovea, one process", "raw, two processes", "fovea, two processes"}) {
    const auto& v = results[name];
    std::size_t n = 0;
    for (const auto& s : v) n += s.n;
    complete = complete && n > 0;
    std::printf("%-22s %12.1f %12.1f %10zu\n", name, median_of(v, &Stats::median_us), median_of(v, &Stats::p99_us), n);
  }
  const double r1 = median_of(results["fovea, one process"], &Stats::median_us) /
                    median_of(results["raw, one process"], &Stats::median_us);
  const double r2 = median_of(results["fovea, two processes"], &Stats::median_us) /
                    median_of(results["raw, two processes"], &Stats::median_us);
  std::printf("ratio fovea/raw (median): one process %.2f, two processes %.2f (target <= 1.20)\n", r1, r2);
  return complete ? 0 : 1;
}
