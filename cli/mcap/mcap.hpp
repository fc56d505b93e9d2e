#pragma once
// MCAP files (https://mcap.dev, specification in foxglove/mcap docs/specification): the container
// Foxglove and the ROS tools read. A pure library: no DDS, only the file, zstd and lz4.
//
//   fovea::mcap::Writer out("run.mcap", {.compression = fovea::mcap::Compression::zstd});
//   auto schema = out.add_schema("fovea::msg::JointState", "omgidl", idl_text);
//   auto channel = out.add_channel(schema, "head/joint_state", "cdr", {});
//   out.write({.channel_id = channel, .sequence = 1, .log_time = t, .publish_time = t,
//              .data = cdr_bytes});
//   out.close();  // Data End, summary (schemas, channels, statistics, chunk indexes), footer
//
//   fovea::mcap::Reader in("run.mcap");  // reads and checks the footer and summary
//   in.read_messages([](const fovea::mcap::MessageView& m) { ... return true; });
//
// Messages are written in chunks compressed as a whole, each followed by one Message Index record
// per channel it holds, so readers can seek by time without decompressing everything. Every
// error names the file and the byte offset where the file stops making sense.

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace fovea::mcap {

/// A file that cannot be written or read; what() names the file and, when reading, the offset.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Compression { none, zstd, lz4 };

/// "none" / "zstd" / "lz4"; nullopt for anything else.
std::optional<Compression> parse_compression(const std::string& name);
/// The name a Chunk record carries: "", "zstd", "lz4".
const char* chunk_compression_name(Compression compression);

struct Schema {
  std::uint16_t id = 0;
  std::string name;
  std::string encoding;  ///< "omgidl", "ros2msg", ...
  std::vector<std::uint8_t> data;
};

struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;  ///< "cdr", "json", ...
  std::map<std::string, std::string> metadata;
};

struct Message {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0;      ///< ns, when the recorder received it
  std::uint64_t publish_time = 0;  ///< ns, when the publisher stamped it
  std::span<const std::uint8_t> data;
};

struct Statistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0;
  std::uint32_t attachment_count = 0;
  std::uint32_t metadata_count = 0;
  std::uint32_t chunk_count = 0;
  std::uint64_t message_start_time = 0;
  std::uint64_t message_end_time = 0;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

struct ChunkIndex {
  std::uint64_t message_start_time = 0;
  std::uint64_t message_end_time = 0;
  std::uint64_t chunk_start_offset = 0;
  std::uint64_t chunk_length = 0;
  std::map<std::uint16_t, std::uint64_t> message_index_offsets;
  std::uint64_t message_index_length = 0;
  std::string compression;
  std::uint64_t compressed_size = 0;
  std::uint64_t uncompressed_size = 0;
};

struct WriterOptions {
  Compression compression = Compression::zstd;
  /// A chunk is closed once its uncompressed records reach this size.
  std::size_t chunk_size = 4 << 20;
  /// zstd level: 1 keeps up with raw 640x480 stereo at 30 Hz on one core; higher packs tighter.
  int zstd_level = 1;
  std::string profile = "";       ///< Header profile ("" = none of the well-known ones)
  std::string library = "fovea";  ///< Header library
};

/// Writes one MCAP file. Not thread safe: one writer thread owns it.
class Writer {
 public:
  /// Creates (truncates) `path` and writes the magic and Header. Throws Error.
  Writer(const std::string& path, const WriterOptions& options = {});
  ~Writer();  ///< closes the file (as close(), errors swallowed)
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// Adds a Schema record; returns its id (1, 2, ...). The same name, encoding and data twice
  /// returns the first id.
  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           std::span<const std::uint8_t> data);
  std::uint16_t add_schema(const std::string& name, const std::string& encoding,
                           const std::string& data);
  /// Adds a Channel record; returns its id (1, 2, ...). `schema_id` 0 means no schema.
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic,
                            const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  /// Appends a Message to the open chunk (closing the chunk when it is full). Throws Error on an
  /// unknown channel or a failed write.
  void write(const Message& message);
  /// Closes the last chunk, writes Data End, the summary section and the Footer. Throws Error.
  void close();

  const Statistics& statistics() const { return stats_; }
  /// Bytes written to the file so far (the open chunk not included).
  std::uint64_t bytes_written() const { return offset_; }

 private:
  void write_raw(const void* data, std::size_t size, bool data_section = true);
  void flush_chunk();

  std::string path_;
  WriterOptions options_;
  std::FILE* file_ = nullptr;
  std::uint64_t offset_ = 0;
  std::uint32_t data_crc_state_ = 0;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::vector<ChunkIndex> chunk_indexes_;
  Statistics stats_;
  // The open chunk.
  std::vector<std::uint8_t> chunk_records_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  std::uint64_t chunk_start_time_ = 0, chunk_end_time_ = 0;
  std::vector<std::uint8_t> scratch_;
  struct Compressor;
  std::unique_ptr<Compressor> compressor_;
  bool closed_ = false;
};

/// One message as the reader yields it; `data` is valid only during the callback.
struct MessageView {
  const Message& message;
  const Channel& channel;
  const Schema* schema;  ///< null when the channel has no schema
};

/// Reads an MCAP file through its summary and chunk indexes (the way Foxglove seeks), checking
/// every CRC the file carries.
class Reader {
 public:
  /// Opens `path`, checks both magics, the Footer and the summary CRC, and reads the summary.
  /// Throws Error naming the file and the offset of the first inconsistency (a truncated file,
  /// a recording cut short without its summary, a bad CRC, a record running past its end).
  explicit Reader(const std::string& path);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  const std::string& header_profile() const { return profile_; }
  const std::string& header_library() const { return library_; }
  const std::map<std::uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }
  const Statistics& statistics() const { return stats_; }
  const std::vector<ChunkIndex>& chunk_indexes() const { return chunk_indexes_; }
  std::uint64_t file_size() const { return size_; }

  /// Calls `on_message` for every message (of the channels in `channel_ids`, all when empty) in
  /// log-time order (file order among equal times), until it returns false. Decompresses one
  /// chunk at a time (plus any whose time range overlaps), checks each chunk's CRC and each
  /// record's bounds. Throws Error.
  void read_messages(const std::function<bool(const MessageView&)>& on_message,
                     const std::vector<std::uint16_t>& channel_ids = {}) const;

  /// Recomputes the Data End's data section CRC over the file (a full read). Throws on mismatch.
  void verify_data_crc() const;

 private:
  struct LoadedChunk;
  void read_at(std::uint64_t offset, void* out, std::size_t size) const;
  [[noreturn]] void fail(std::uint64_t offset, const std::string& what) const;
  void parse_summary(std::uint64_t start, std::uint64_t end);
  std::unique_ptr<LoadedChunk> load_chunk(const ChunkIndex& index,
                                          const std::vector<std::uint16_t>& channel_ids) const;

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t size_ = 0;
  std::uint64_t summary_start_ = 0;
  std::uint64_t data_end_offset_ = 0;  ///< offset of the Data End record (0: unknown)
  std::string profile_, library_;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  Statistics stats_;
  std::vector<ChunkIndex> chunk_indexes_;
};

/// CRC-32 (IEEE 802.3, zlib's) as MCAP uses it. `crc32_update` continues a running value
/// started at 0: crc32_update(crc32_update(0, a), b) == crc32(a + b).
std::uint32_t crc32_update(std::uint32_t crc, const void* data, std::size_t size);
inline std::uint32_t crc32(std::span<const std::uint8_t> data) {
  return crc32_update(0, data.data(), data.size());
}

}  // namespace fovea::mcap
