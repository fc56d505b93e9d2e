// The MCAP writer: data section (Schema and Channel records, compressed Chunks each followed by
// its Message Index records), Data End, summary section grouped by opcode, Summary Offsets,
// Footer, magic.
#include <lz4frame.h>
#include <zstd.h>

#include <cerrno>
#include <cstring>

#include "mcap.hpp"
#include "records.hpp"

namespace fovea::mcap {

using namespace detail;

std::optional<Compression> parse_compression(const std::string& name) {
  if (name == "none") return Compression::none;
  if (name == "zstd") return Compression::zstd;
  if (name == "lz4") return Compression::lz4;
  return std::nullopt;
}

const char* chunk_compression_name(Compression compression) {
  switch (compression) {
    case Compression::zstd:
      return "zstd";
    case Compression::lz4:
      return "lz4";
    case Compression::none:
      break;
  }
  return "";
}

// Contexts kept for the file's life: creating one per chunk would allocate megabytes each time.
struct Writer::Compressor {
  ZSTD_CCtx* zstd = nullptr;
  ~Compressor() { ZSTD_freeCCtx(zstd); }
};

Writer::Writer(const std::string& path, const WriterOptions& options)
    : path_(path), options_(options), compressor_(std::make_unique<Compressor>()) {
  if (options_.chunk_size == 0) throw Error(path_ + ": chunk size must be > 0");
  if (options_.compression == Compression::zstd) {
    compressor_->zstd = ZSTD_createCCtx();
    if (!compressor_->zstd) throw Error(path_ + ": cannot create a zstd context");
  }
  file_ = std::fopen(path_.c_str(), "wb");
  if (!file_) throw Error(path_ + ": cannot create: " + std::strerror(errno));
  std::setvbuf(file_, nullptr, _IOFBF, 1 << 20);
  std::vector<std::uint8_t> b;
  Out out(b);
  out.raw(kMagic, 8);
  auto at = out.begin(kHeader);
  out.str(options_.profile);
  out.str(options_.library);
  out.end(at);
  write_raw(b.data(), b.size());
}

Writer::~Writer() {
  if (!closed_) {
    try {
      close();
    } catch (const Error&) {
      // A destructor cannot report; callers that care call close() themselves.
    }
  }
  if (file_) std::fclose(file_);
}

void Writer::write_raw(const void* data, std::size_t size, bool data_section) {
  if (size && std::fwrite(data, 1, size, file_) != size)
    throw Error(path_ + ": write failed at offset " + std::to_string(offset_) + ": " +
                std::strerror(errno));
  if (data_section) data_crc_state_ = crc32_update(data_crc_state_, data, size);
  offset_ += size;
}

namespace {

void put_schema(Out& out, const Schema& s) {
  auto at = out.begin(kSchema);
  out.u16(s.id);
  out.str(s.name);
  out.str(s.encoding);
  out.bytes32(s.data);
  out.end(at);
}

void put_channel(Out& out, const Channel& c) {
  auto at = out.begin(kChannel);
  out.u16(c.id);
  out.u16(c.schema_id);
  out.str(c.topic);
  out.str(c.message_encoding);
  out.string_map(c.metadata);
  out.end(at);
}

}  // namespace

std::uint16_t Writer::add_schema(const std::string& name, const std::string& encoding,
                                 std::span<const std::uint8_t> data) {
  if (closed_) throw Error(path_ + ": add_schema after close");
  for (const auto& s : schemas_)
    if (s.name == name && s.encoding == encoding && s.data.size() == data.size() &&
        std::equal(data.begin(), data.end(), s.data.begin()))
      return s.id;
  if (schemas_.size() >= 0xFFFF) throw Error(path_ + ": more than 65535 schemas");
  Schema s{static_cast<std::uint16_t>(schemas_.size() + 1), name, encoding,
           std::vector<std::uint8_t>(data.begin(), data.end())};
  // Written straight to the data section: the open chunk goes to the file after it, so every
  // message of the chunk finds its schema and channel earlier in the file.
  std::vector<std::uint8_t> b;
  Out out(b);
  put_schema(out, s);
  write_raw(b.data(), b.size());
  schemas_.push_back(std::move(s));
  ++stats_.schema_count;
  return schemas_.back().id;
}

std::uint16_t Writer::add_schema(const std::string& name, const std::string& encoding,
                                 const std::string& data) {
  return add_schema(name, encoding,
                    std::span(reinterpret_cast<const std::uint8_t*>(data.data()), data.size()));
}

std::uint16_t Writer::add_channel(std::uint16_t schema_id, const std::string& topic,
                                  const std::string& message_encoding,
                                  const std::map<std::string, std::string>& metadata) {
  if (closed_) throw Error(path_ + ": add_channel after close");
  if (schema_id > schemas_.size())
    throw Error(path_ + ": channel '" + topic + "' refers to schema " + std::to_string(schema_id) +
                ", but only " + std::to_string(schemas_.size()) + " were added");
  if (channels_.size() >= 0xFFFF) throw Error(path_ + ": more than 65535 channels");
  Channel c{static_cast<std::uint16_t>(channels_.size() + 1), schema_id, topic, message_encoding,
            metadata};
  std::vector<std::uint8_t> b;
  Out out(b);
  put_channel(out, c);
  write_raw(b.data(), b.size());
  channels_.push_back(std::move(c));
  ++stats_.channel_count;
  return channels_.back().id;
}

void Writer::write(const Message& m) {
  if (closed_) throw Error(path_ + ": write after close");
  if (m.channel_id == 0 || m.channel_id > channels_.size())
    throw Error(path_ + ": message on unknown channel " + std::to_string(m.channel_id));
  Out out(chunk_records_);
  std::uint64_t offset_in_chunk = out.size();
  auto at = out.begin(kMessage);
  out.u16(m.channel_id);
  out.u32(m.sequence);
  out.u64(m.log_time);
  out.u64(m.publish_time);
  out.raw(m.data.data(), m.data.size());
  out.end(at);
  chunk_index_[m.channel_id].emplace_back(m.log_time, offset_in_chunk);
  if (chunk_index_.size() == 1 && chunk_index_.begin()->second.size() == 1) {
    chunk_start_time_ = chunk_end_time_ = m.log_time;
  } else {
    chunk_start_time_ = std::min(chunk_start_time_, m.log_time);
    chunk_end_time_ = std::max(chunk_end_time_, m.log_time);
  }
  if (stats_.message_count == 0) {
    stats_.message_start_time = stats_.message_end_time = m.log_time;
  } else {
    stats_.message_start_time = std::min(stats_.message_start_time, m.log_time);
    stats_.message_end_time = std::max(stats_.message_end_time, m.log_time);
  }
  ++stats_.message_count;
  ++stats_.channel_message_counts[m.channel_id];
  if (chunk_records_.size() >= options_.chunk_size) flush_chunk();
}

void Writer::flush_chunk() {
  if (chunk_records_.empty()) return;
  const std::uint32_t crc = crc32(chunk_records_);
  std::span<const std::uint8_t> records = chunk_records_;
  switch (options_.compression) {
    case Compression::none:
      break;
    case Compression::zstd: {
      scratch_.resize(ZSTD_compressBound(chunk_records_.size()));
      std::size_t n =
          ZSTD_compressCCtx(compressor_->zstd, scratch_.data(), scratch_.size(),
                            chunk_records_.data(), chunk_records_.size(), options_.zstd_level);
      if (ZSTD_isError(n)) throw Error(path_ + ": zstd: " + ZSTD_getErrorName(n));
      records = std::span(scratch_.data(), n);
      break;
    }
    case Compression::lz4: {
      LZ4F_preferences_t prefs{};
      prefs.frameInfo.contentSize = chunk_records_.size();
      scratch_.resize(LZ4F_compressFrameBound(chunk_records_.size(), &prefs));
      std::size_t n = LZ4F_compressFrame(scratch_.data(), scratch_.size(), chunk_records_.data(),
                                         chunk_records_.size(), &prefs);
      if (LZ4F_isError(n)) throw Error(path_ + ": lz4: " + LZ4F_getErrorName(n));
      records = std::span(scratch_.data(), n);
      break;
    }
  }
  ChunkIndex index;
  index.message_start_time = chunk_start_time_;
  index.message_end_time = chunk_end_time_;
  index.chunk_start_offset = offset_;
  index.compression = chunk_compression_name(options_.compression);
  index.compressed_size = records.size();
  index.uncompressed_size = chunk_records_.size();

  std::vector<std::uint8_t> head;
  Out out(head);
  out.u8(kChunk);
  const std::string& comp = index.compression;
  out.u64(8 + 8 + 8 + 4 + 4 + comp.size() + 8 + records.size());
  out.u64(chunk_start_time_);
  out.u64(chunk_end_time_);
  out.u64(chunk_records_.size());
  out.u32(crc);
  out.str(comp);
  out.u64(records.size());
  write_raw(head.data(), head.size());
  write_raw(records.data(), records.size());
  index.chunk_length = offset_ - index.chunk_start_offset;

  const std::uint64_t indexes_start = offset_;
  for (const auto& [channel, entries] : chunk_index_) {
    head.clear();
    index.message_index_offsets[channel] = offset_;
    auto at = out.begin(kMessageIndex);
    out.u16(channel);
    out.u32(static_cast<std::uint32_t>(entries.size() * 16));
    for (const auto& [time, off] : entries) {
      out.u64(time);
      out.u64(off);
    }
    out.end(at);
    write_raw(head.data(), head.size());
  }
  index.message_index_length = offset_ - indexes_start;
  chunk_indexes_.push_back(std::move(index));
  ++stats_.chunk_count;
  chunk_records_.clear();
  chunk_index_.clear();
}

void Writer::close() {
  if (closed_) return;
  closed_ = true;
  flush_chunk();
  std::vector<std::uint8_t> b;
  Out out(b);
  auto at = out.begin(kDataEnd);
  out.u32(data_crc_state_);
  out.end(at);
  write_raw(b.data(), b.size(), false);

  // Summary: grouped by opcode, channels before statistics (the specification asks for both).
  const std::uint64_t summary_start = offset_;
  std::uint32_t summary_crc = 0;
  struct Group {
    std::uint8_t opcode;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto emit_group = [&](std::uint8_t opcode, const std::vector<std::uint8_t>& bytes) {
    if (bytes.empty()) return;
    groups.push_back({opcode, offset_, bytes.size()});
    summary_crc = crc32_update(summary_crc, bytes.data(), bytes.size());
    write_raw(bytes.data(), bytes.size(), false);
  };
  b.clear();
  for (const auto& s : schemas_) put_schema(out, s);
  emit_group(kSchema, b);
  b.clear();
  for (const auto& c : channels_) put_channel(out, c);
  emit_group(kChannel, b);
  b.clear();
  at = out.begin(kStatistics);
  out.u64(stats_.message_count);
  out.u16(stats_.schema_count);
  out.u32(stats_.channel_count);
  out.u32(stats_.attachment_count);
  out.u32(stats_.metadata_count);
  out.u32(stats_.chunk_count);
  out.u64(stats_.message_start_time);
  out.u64(stats_.message_end_time);
  out.u16_u64_map(stats_.channel_message_counts);
  out.end(at);
  emit_group(kStatistics, b);
  b.clear();
  for (const auto& ci : chunk_indexes_) {
    at = out.begin(kChunkIndex);
    out.u64(ci.message_start_time);
    out.u64(ci.message_end_time);
    out.u64(ci.chunk_start_offset);
    out.u64(ci.chunk_length);
    out.u16_u64_map(ci.message_index_offsets);
    out.u64(ci.message_index_length);
    out.str(ci.compression);
    out.u64(ci.compressed_size);
    out.u64(ci.uncompressed_size);
    out.end(at);
  }
  emit_group(kChunkIndex, b);

  const std::uint64_t summary_offset_start = offset_;
  b.clear();
  for (const auto& g : groups) {
    at = out.begin(kSummaryOffset);
    out.u8(g.opcode);
    out.u64(g.start);
    out.u64(g.length);
    out.end(at);
  }
  summary_crc = crc32_update(summary_crc, b.data(), b.size());
  write_raw(b.data(), b.size(), false);

  b.clear();
  out.u8(kFooter);
  out.u64(20);
  out.u64(summary_start);
  out.u64(summary_offset_start);
  summary_crc = crc32_update(summary_crc, b.data(), b.size());
  out.u32(summary_crc);
  out.raw(kMagic, 8);
  write_raw(b.data(), b.size(), false);
  if (std::fflush(file_) != 0)
    throw Error(path_ + ": write failed at offset " + std::to_string(offset_) + ": " +
                std::strerror(errno));
}

}  // namespace fovea::mcap
