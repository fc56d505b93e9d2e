// The MCAP library on its own: files written in every compression read back through the summary
// and chunk indexes, in log-time order, with clear errors for truncated and corrupt files; and
// Foxglove's @mcap/core reads every file written here, decoding each message by its schema with
// @foxglove/omgidl-serialization.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "fovea/msg/cdr.hpp"
#include "mcap/mcap.hpp"

namespace fovea::mcap {
namespace {

namespace fs = std::filesystem;

class Folder {
 public:
  Folder() {
    std::string tmpl = (fs::temp_directory_path() / "fovea-mcap-XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~Folder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::vector<std::uint8_t> read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_all(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

std::vector<std::uint8_t> payload(std::uint32_t i, std::size_t size) {
  std::vector<std::uint8_t> p(size);
  for (std::size_t k = 0; k < size; ++k) p[k] = static_cast<std::uint8_t>(i * 31 + k * 7);
  return p;
}

// One channel of small messages and one of bigger ones, interleaved; chunks of ~64 KB.
void write_two_channels(const std::string& path, Compression compression, int count) {
  Writer w(path, {.compression = compression, .chunk_size = 64 << 10});
  auto s = w.add_schema("test::Blob", "x-test", std::string("blob"));
  auto small = w.add_channel(s, "small", "x-test", {{"k", "v"}});
  auto big = w.add_channel(s, "big", "x-test");
  for (int i = 0; i < count; ++i) {
    auto a = payload(i, 40);
    w.write({small, static_cast<std::uint32_t>(i), 1000u + 10u * i, 900u + 10u * i, a});
    if (i % 4 == 0) {
      auto b = payload(i, 30000);
      w.write({big, static_cast<std::uint32_t>(i / 4), 1005u + 10u * i, 1005u + 10u * i, b});
    }
  }
  w.close();
}

class RoundTrip : public ::testing::TestWithParam<Compression> {};

TEST_P(RoundTrip, EveryMessageReadsBackThroughTheIndex) {
  Folder dir;
  const auto path = dir.file("two.mcap");
  write_two_channels(path, GetParam(), 200);
  Reader r(path);
  EXPECT_EQ(r.header_library(), "fovea");
  ASSERT_EQ(r.channels().size(), 2u);
  EXPECT_EQ(r.channels().at(1).topic, "small");
  EXPECT_EQ(r.channels().at(1).metadata.at("k"), "v");
  EXPECT_EQ(r.schemas().at(1).encoding, "x-test");
  EXPECT_EQ(r.statistics().message_count, 250u);
  EXPECT_EQ(r.statistics().channel_message_counts.at(2), 50u);
  EXPECT_GT(r.statistics().chunk_count, 10u);  // 50 x 30 KB in 64 KB chunks
  EXPECT_EQ(r.chunk_indexes().size(), r.statistics().chunk_count);
  EXPECT_EQ(r.chunk_indexes()[0].compression, chunk_compression_name(GetParam()));
  r.verify_data_crc();

  int n_small = 0, n_big = 0;
  std::uint64_t last = 0;
  r.read_messages([&](const MessageView& m) {
    EXPECT_GE(m.message.log_time, last);
    last = m.message.log_time;
    if (m.channel.topic == "small") {
      EXPECT_EQ(m.message.sequence, static_cast<std::uint32_t>(n_small));
      EXPECT_EQ(m.message.publish_time, 900u + 10u * n_small);
      auto want = payload(n_small, 40);
      EXPECT_TRUE(
          std::equal(want.begin(), want.end(), m.message.data.begin(), m.message.data.end()));
      ++n_small;
    } else {
      auto want = payload(n_big * 4, 30000);
      EXPECT_TRUE(
          std::equal(want.begin(), want.end(), m.message.data.begin(), m.message.data.end()))
          << "big message " << n_big;
      ++n_big;
    }
    EXPECT_NE(m.schema, nullptr);
    return true;
  });
  EXPECT_EQ(n_small, 200);
  EXPECT_EQ(n_big, 50);
}

INSTANTIATE_TEST_SUITE_P(Compressions, RoundTrip,
                         ::testing::Values(Compression::none, Compression::zstd, Compression::lz4),
                         [](const auto& info) {
                           return std::string(info.param == Compression::none
                                                  ? "none"
                                                  : chunk_compression_name(info.param));
                         });

template <class T>
T get(const std::vector<std::uint8_t>& b, std::size_t at) {
  T v;
  std::memcpy(&v, b.data() + at, sizeof(T));
  return v;
}

// Every Message Index entry after every chunk points at a Message record of its channel with its
// log time, and every message of a chunk is indexed once.
TEST(Mcap, MessageIndexesPointAtTheirMessages) {
  Folder dir;
  const auto path = dir.file("indexed.mcap");
  write_two_channels(path, Compression::none, 120);
  const auto bytes = read_all(path);
  Reader r(path);
  std::size_t indexed = 0;
  for (const auto& ci : r.chunk_indexes()) {
    ASSERT_EQ(bytes[ci.chunk_start_offset], 0x06);
    const std::size_t records_len_at =
        ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4;  // empty compression
    const std::size_t records_at = records_len_at + 8;
    ASSERT_EQ(get<std::uint64_t>(bytes, records_len_at), ci.uncompressed_size);
    std::size_t in_chunk = 0;
    for (std::size_t at = records_at; at < records_at + ci.uncompressed_size;
         at += 9 + get<std::uint64_t>(bytes, at + 1))
      in_chunk += bytes[at] == 0x05;
    std::size_t entries = 0;
    std::uint64_t index_bytes = 0;
    for (const auto& [channel, offset] : ci.message_index_offsets) {
      ASSERT_EQ(bytes[offset], 0x07);
      index_bytes += 9 + get<std::uint64_t>(bytes, offset + 1);
      ASSERT_EQ(get<std::uint16_t>(bytes, offset + 9), channel);
      const auto n = get<std::uint32_t>(bytes, offset + 11);
      for (std::size_t k = 0; k < n / 16; ++k) {
        const auto time = get<std::uint64_t>(bytes, offset + 15 + 16 * k);
        const auto rel = get<std::uint64_t>(bytes, offset + 15 + 16 * k + 8);
        const std::size_t msg = records_at + rel;
        ASSERT_EQ(bytes[msg], 0x05);
        EXPECT_EQ(get<std::uint16_t>(bytes, msg + 9), channel);
        EXPECT_EQ(get<std::uint64_t>(bytes, msg + 9 + 6), time);
        EXPECT_GE(time, ci.message_start_time);
        EXPECT_LE(time, ci.message_end_time);
        ++entries;
      }
    }
    EXPECT_EQ(entries, in_chunk);
    EXPECT_EQ(index_bytes, ci.message_index_length);
    EXPECT_EQ(ci.message_index_offsets.begin()->second, ci.chunk_start_offset + ci.chunk_length);
    indexed += entries;
  }
  EXPECT_EQ(indexed, 150u);
}

TEST(Mcap, Crc32IsZlibs) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32_update(0, check.data(), check.size()), 0xCBF43926u);
  auto data = payload(3, 1001);
  EXPECT_EQ(crc32_update(crc32_update(0, data.data(), 500), data.data() + 500, 501), crc32(data));
}

TEST(Mcap, MessagesComeInLogTimeOrderAcrossOverlappingChunks) {
  Folder dir;
  const auto path = dir.file("order.mcap");
  {
    Writer w(path, {.compression = Compression::zstd, .chunk_size = 1000});
    auto c = w.add_channel(0, "t", "x-test");
    // Written late-first in bursts, so chunks overlap in time and each is out of order inside.
    for (std::uint32_t burst = 0; burst < 20; ++burst)
      for (std::uint32_t k = 0; k < 10; ++k) {
        std::uint64_t t = 100 * (burst % 2 ? burst - 1 : burst + 1) + (9 - k) * 3 + burst % 2;
        auto p = payload(burst * 10 + k, 50);
        w.write({c, burst * 10 + k, t, t, p});
      }
    w.close();
  }
  Reader r(path);
  EXPECT_EQ(r.channels().at(1).schema_id, 0);
  std::vector<std::uint64_t> times;
  r.read_messages([&](const MessageView& m) {
    EXPECT_EQ(m.schema, nullptr);
    times.push_back(m.message.log_time);
    return true;
  });
  ASSERT_EQ(times.size(), 200u);
  EXPECT_TRUE(std::is_sorted(times.begin(), times.end()));
}

TEST(Mcap, ReadsOnlyTheChannelsAskedForAndStopsWhenTold) {
  Folder dir;
  const auto path = dir.file("filter.mcap");
  write_two_channels(path, Compression::zstd, 100);
  Reader r(path);
  int n = 0;
  r.read_messages(
      [&](const MessageView& m) {
        EXPECT_EQ(m.channel.topic, "big");
        ++n;
        return true;
      },
      {2});
  EXPECT_EQ(n, 25);
  n = 0;
  r.read_messages([&](const MessageView&) { return ++n < 7; });
  EXPECT_EQ(n, 7);
}

TEST(Mcap, AnEmptyRecordingIsValid) {
  Folder dir;
  const auto path = dir.file("empty.mcap");
  Writer(path).close();
  Reader r(path);
  EXPECT_EQ(r.statistics().message_count, 0u);
  EXPECT_TRUE(r.chunk_indexes().empty());
  r.read_messages([](const MessageView&) -> bool {
    ADD_FAILURE();
    return true;
  });
}

TEST(Mcap, WriterRejectsUnknownChannelsAndSchemas) {
  Folder dir;
  Writer w(dir.file("bad.mcap"));
  EXPECT_THROW(w.add_channel(3, "t", "cdr"), Error);
  std::uint8_t b = 0;
  EXPECT_THROW(w.write({5, 0, 0, 0, std::span(&b, 1)}), Error);
  EXPECT_EQ(w.add_schema("a", "omgidl", std::string("x")),
            w.add_schema("a", "omgidl", std::string("x")));
  EXPECT_THROW(Writer("/nonexistent-dir/x.mcap"), Error);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Mcap, TruncatedFilesNameTheFileAndTheOffset) {
  Folder dir;
  const auto path = dir.file("full.mcap");
  write_two_channels(path, Compression::zstd, 100);
  const auto bytes = read_all(path);
  for (std::size_t keep :
       {std::size_t{0}, std::size_t{5}, std::size_t{30}, bytes.size() / 2, bytes.size() - 1}) {
    const auto cut = dir.file("cut.mcap");
    write_all(cut, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + keep));
    const std::string e = error_of([&] { Reader r(cut); });
    EXPECT_NE(e.find(cut), std::string::npos) << keep << ": " << e;
    EXPECT_NE(e.find("byte offset"), std::string::npos) << keep << ": " << e;
  }
  // Cut in the middle: the message says what happened.
  const auto cut = dir.file("cut.mcap");
  write_all(cut, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + bytes.size() / 2));
  EXPECT_NE(error_of([&] { Reader r(cut); }).find("truncated"), std::string::npos);
  EXPECT_NE(error_of([&] { Reader r(dir.file("missing.mcap")); }).find("cannot open"),
            std::string::npos);
}

TEST(Mcap, CorruptChunksSummariesAndDataSectionsAreCaught) {
  Folder dir;
  const auto path = dir.file("ok.mcap");
  write_two_channels(path, Compression::none, 100);
  const auto bytes = read_all(path);
  const auto chunk = Reader(path).chunk_indexes().at(1);

  // A flipped byte in a message inside the second chunk: its CRC no longer matches.
  auto bad = bytes;
  bad[chunk.chunk_start_offset + chunk.chunk_length - 10] ^= 0x40;
  const auto bad_path = dir.file("bad.mcap");
  write_all(bad_path, bad);
  Reader r(bad_path);  // the summary is intact
  int n = 0;
  const std::string e = error_of([&] {
    r.read_messages([&](const MessageView&) {
      ++n;
      return true;
    });
  });
  EXPECT_NE(e.find("chunk CRC mismatch"), std::string::npos) << e;
  EXPECT_NE(e.find("byte offset " + std::to_string(chunk.chunk_start_offset)), std::string::npos)
      << e;
  EXPECT_NE(e.find(bad_path), std::string::npos) << e;
  EXPECT_NE(error_of([&] { r.verify_data_crc(); }).find("data section CRC mismatch"),
            std::string::npos);

  // A flipped byte in the summary.
  bad = bytes;
  bad[bytes.size() - 8 - 29 - 20] ^= 0x01;
  write_all(bad_path, bad);
  EXPECT_NE(error_of([&] { Reader r2(bad_path); }).find("summary CRC mismatch"), std::string::npos);

  // A zstd chunk whose compressed bytes are damaged.
  write_two_channels(path, Compression::zstd, 100);
  bad = read_all(path);
  const auto zchunk = Reader(path).chunk_indexes().at(0);
  for (std::size_t k = 60; k < 90; ++k) bad[zchunk.chunk_start_offset + k] ^= 0xA5;
  write_all(bad_path, bad);
  Reader r3(bad_path);
  const std::string ez =
      error_of([&] { r3.read_messages([](const MessageView&) { return true; }); });
  EXPECT_NE(ez.find(bad_path), std::string::npos) << ez;
  EXPECT_NE(ez.find("byte offset"), std::string::npos) << ez;

  // Not an MCAP file at all.
  write_all(bad_path, std::vector<std::uint8_t>(100, 'x'));
  EXPECT_NE(error_of([&] { Reader r4(bad_path); }).find("not an MCAP file"), std::string::npos);
}

// IDL of fovea's messages made self-contained (common.idl first, no #include), as the schemas
// of a recording must be.
std::string fovea_idl(const std::string& file) {
  std::string text;
  for (const std::string& f : {std::string("common.idl"), file}) {
    std::ifstream in(std::string(FOVEA_SOURCE_DIR) + "/idl/fovea/msg/" + f);
    for (std::string line; std::getline(in, line);)
      if (line.rfind("#include", 0) != 0) text += line + "\n";
  }
  return text;
}

nlohmann::json foxglove_read(const std::vector<std::string>& files) {
  const std::string node_dir = std::string(FOVEA_SOURCE_DIR) + "/tests/node";
  if (!fs::exists(node_dir + "/node_modules/@mcap/core")) {
    ADD_FAILURE() << node_dir << "/node_modules is missing: run ./scripts/install-deps";
    return {};
  }
  std::string cmd = "cd " + node_dir + " && /usr/bin/node mcap_check.js";
  for (const auto& f : files) cmd += " '" + f + "'";
  cmd += " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 65536> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  EXPECT_EQ(status, 0) << out;
  nlohmann::json results = nlohmann::json::array();
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) {
      ADD_FAILURE() << "not JSON: " << line;
      continue;
    }
    results.push_back(j);
  }
  return results;
}

TEST(Mcap, FoxgloveReadsAndDecodesEveryFileWrittenHere) {
  Folder dir;
  std::vector<std::string> files;
  for (Compression c : {Compression::zstd, Compression::lz4, Compression::none}) {
    const auto path =
        dir.file(std::string("fovea-") +
                 (c == Compression::none ? "none" : chunk_compression_name(c)) + ".mcap");
    files.push_back(path);
    Writer w(path, {.compression = c, .chunk_size = 1 << 20});
    auto js = w.add_schema("fovea::msg::JointState", "omgidl", fovea_idl("control.idl"));
    auto is = w.add_schema("fovea::msg::StereoImage", "omgidl", fovea_idl("image.idl"));
    auto jc =
        w.add_channel(js, "head/joint_state", "cdr", {{"dds_type", "fovea::msg::JointState"}});
    auto ic = w.add_channel(is, "stereo/image", "cdr");
    auto image = std::make_unique<msg::StereoImage>();
    image->width(640);
    image->height(480);
    image->encoding(msg::ENCODING_MONO8);
    for (std::uint32_t i = 0; i < 12; ++i) {
      msg::JointState s;
      s.hdr().stamp_ns(1000 + i);
      s.hdr().seq(i);
      s.pan_deg(-12.5 + i);
      s.tilt_deg(3.25);
      auto bytes = msg::to_cdr(s);
      w.write({jc, i, 5000u + i * 100, 1000u + i, bytes});
      if (i % 3 == 0) {
        image->hdr().seq(i / 3);
        for (std::size_t k = 0; k < 640 * 480; ++k)
          image->left()[k] = static_cast<std::uint8_t>(k + i);
        image->right()[0] = static_cast<std::uint8_t>(i);
        auto ib = msg::to_cdr(*image);
        w.write({ic, i / 3, 5000u + i * 100 + 50, 5000u + i * 100 + 50, ib});
      }
    }
    w.close();
  }
  const auto results = foxglove_read(files);
  ASSERT_EQ(results.size(), files.size());
  for (const auto& r : results) {
    SCOPED_TRACE(r["file"].get<std::string>());
    EXPECT_EQ(r["library"], "fovea");
    EXPECT_EQ(r["messages"], 16);
    EXPECT_EQ(r["statistics_messages"], 16);
    const auto& joints = r["channels"]["head/joint_state"];
    EXPECT_EQ(joints["count"], 12);
    EXPECT_EQ(joints["metadata"]["dds_type"], "fovea::msg::JointState");
    EXPECT_EQ(joints["first"]["pan_deg"], -12.5);
    EXPECT_EQ(joints["last"]["pan_deg"], -12.5 + 11);
    EXPECT_EQ(joints["last"]["tilt_deg"], 3.25);
    EXPECT_EQ(joints["last"]["hdr"]["seq"], 11);
    EXPECT_EQ(joints["last"]["hdr"]["stamp_ns"], 1011);
    const auto& images = r["channels"]["stereo/image"];
    EXPECT_EQ(images["count"], 4);
    EXPECT_EQ(images["last"]["width"], 640);
    EXPECT_EQ(images["last"]["hdr"]["seq"], 3);
    EXPECT_EQ(images["last"]["left"]["size"], 921600);
    double sum = 0;  // left holds (k + 9) mod 256 over the first 640 * 480 bytes, then zeros
    for (std::size_t k = 0; k < 640 * 480; ++k) sum += static_cast<std::uint8_t>(k + 9);
    EXPECT_EQ(images["last"]["left"]["sum"], sum);
    EXPECT_EQ(images["last"]["right"]["sum"], 9);
  }
}

}  // namespace
}  // namespace fovea::mcap
