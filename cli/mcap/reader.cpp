// The MCAP reader: footer and summary first (as Foxglove's indexed reader), then chunks in time
// order, each decompressed and checked against its CRC.
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <queue>
#include <set>
#include <tuple>

#include "mcap.hpp"
#include "records.hpp"

namespace fovea::mcap {

using namespace detail;

namespace {
constexpr std::uint64_t kFooterRecord = 1 + 8 + 20;  // opcode, length, content
constexpr std::uint64_t kDataEndRecord = 1 + 8 + 4;
}  // namespace

void Reader::fail(std::uint64_t offset, const std::string& what) const {
  throw Error(path_ + ": at byte offset " + std::to_string(offset) + ": " + what);
}

void Reader::read_at(std::uint64_t offset, void* out, std::size_t size) const {
  if (offset > size_ || size > size_ - offset)
    fail(offset, "needs " + std::to_string(size) + " bytes but the file is " +
                     std::to_string(size_) + " bytes long (truncated?)");
  if (fseeko(file_, static_cast<off_t>(offset), SEEK_SET) != 0 ||
      std::fread(out, 1, size, file_) != size)
    fail(offset, std::string("read failed: ") + std::strerror(errno));
}

Reader::Reader(const std::string& path) : path_(path) {
  file_ = std::fopen(path_.c_str(), "rb");
  if (!file_) throw Error(path_ + ": cannot open: " + std::strerror(errno));
  try {
    if (fseeko(file_, 0, SEEK_END) != 0) fail(0, "cannot seek");
    size_ = static_cast<std::uint64_t>(ftello(file_));
    std::uint8_t magic[8];
    if (size_ < 8) fail(0, "not an MCAP file: " + std::to_string(size_) + " bytes, no magic");
    read_at(0, magic, 8);
    if (std::memcmp(magic, kMagic, 8) != 0)
      fail(0, "not an MCAP file (no MCAP magic at the start)");
    const auto fail_fn = [this](std::uint64_t o, const std::string& w) { fail(o, w); };

    // Header.
    std::uint8_t rec[9];
    read_at(8, rec, 9);
    std::uint64_t len;
    std::memcpy(&len, rec + 1, 8);
    if (rec[0] != kHeader)
      fail(8, "expected the Header record (opcode 0x01), found opcode " + std::to_string(rec[0]));
    if (len > size_ - 17)
      fail(9, "Header record length " + std::to_string(len) + " runs past the end of the file");
    std::vector<std::uint8_t> bytes(len);
    read_at(17, bytes.data(), len);
    In header(std::span<const std::uint8_t>(bytes), 17, "Header", fail_fn);
    profile_ = header.str("profile");
    library_ = header.str("library");

    // Footer and trailing magic.
    const std::uint64_t min_size = 8 + 9 + len + kFooterRecord + 8;
    if (size_ < min_size)
      fail(size_, "the file ends before a Footer and closing magic could follow (" +
                      std::to_string(size_) + " bytes, at least " + std::to_string(min_size) +
                      " needed): truncated, or the recording was not closed");
    read_at(size_ - 8, magic, 8);
    if (std::memcmp(magic, kMagic, 8) != 0)
      fail(size_ - 8,
           "no closing MCAP magic: the file is truncated or the recording was not closed");
    const std::uint64_t footer_at = size_ - 8 - kFooterRecord;
    std::uint8_t footer[kFooterRecord];
    read_at(footer_at, footer, kFooterRecord);
    std::memcpy(&len, footer + 1, 8);
    if (footer[0] != kFooter || len != 20)
      fail(footer_at,
           "expected the Footer record (opcode 0x02, length 20) before the closing magic");
    std::uint64_t summary_offset_start;
    std::uint32_t summary_crc;
    std::memcpy(&summary_start_, footer + 9, 8);
    std::memcpy(&summary_offset_start, footer + 17, 8);
    std::memcpy(&summary_crc, footer + 25, 4);
    if (summary_start_ == 0)
      fail(footer_at,
           "the Footer names no summary section; this reader needs the summary and chunk indexes");
    if (summary_start_ < 8 + 9 + kDataEndRecord || summary_start_ > footer_at)
      fail(footer_at + 9,
           "summary_start " + std::to_string(summary_start_) + " lies outside the file's body [" +
               std::to_string(8 + 9 + kDataEndRecord) + ", " + std::to_string(footer_at) + "]");
    if (summary_offset_start != 0 &&
        (summary_offset_start < summary_start_ || summary_offset_start > footer_at))
      fail(footer_at + 17, "summary_offset_start " + std::to_string(summary_offset_start) +
                               " lies outside [" + std::to_string(summary_start_) + ", " +
                               std::to_string(footer_at) + "]");

    // Summary CRC: from the summary's start through the Footer's summary_offset_start.
    bytes.resize(footer_at + 25 - summary_start_);
    read_at(summary_start_, bytes.data(), bytes.size());
    if (summary_crc != 0) {
      std::uint32_t crc = crc32(bytes);
      if (crc != summary_crc)
        fail(summary_start_, "summary CRC mismatch: computed " + std::to_string(crc) +
                                 ", Footer says " + std::to_string(summary_crc) +
                                 " (the summary section is corrupt)");
    }
    parse_summary(summary_start_, summary_offset_start ? summary_offset_start : footer_at);

    std::uint8_t data_end[kDataEndRecord];
    read_at(summary_start_ - kDataEndRecord, data_end, kDataEndRecord);
    std::memcpy(&len, data_end + 1, 8);
    if (data_end[0] == kDataEnd && len == 4) data_end_offset_ = summary_start_ - kDataEndRecord;

    for (const auto& ci : chunk_indexes_) {
      if (ci.chunk_start_offset < 8 || ci.chunk_length > size_ ||
          ci.chunk_start_offset > summary_start_ - ci.chunk_length)
        fail(ci.chunk_start_offset,
             "a Chunk Index points to a chunk of " + std::to_string(ci.chunk_length) +
                 " bytes here, outside the data section (truncated or corrupt)");
    }
  } catch (...) {
    std::fclose(file_);
    file_ = nullptr;
    throw;
  }
}

Reader::~Reader() {
  if (file_) std::fclose(file_);
}

void Reader::parse_summary(std::uint64_t start, std::uint64_t end) {
  std::vector<std::uint8_t> bytes(end - start);
  read_at(start, bytes.data(), bytes.size());
  const auto fail_fn = [this](std::uint64_t o, const std::string& w) { fail(o, w); };
  std::size_t pos = 0;
  while (pos < bytes.size()) {
    const std::uint64_t at = start + pos;
    if (bytes.size() - pos < 9) fail(at, "summary record header runs past the summary's end");
    std::uint8_t op = bytes[pos];
    std::uint64_t len;
    std::memcpy(&len, &bytes[pos + 1], 8);
    if (len > bytes.size() - pos - 9)
      fail(at, "summary record (opcode " + std::to_string(op) + ") of length " +
                   std::to_string(len) + " runs past the summary's end");
    std::span<const std::uint8_t> content(&bytes[pos + 9], len);
    pos += 9 + len;
    switch (op) {
      case kSchema: {
        In in(content, at + 9, "Schema", fail_fn);
        Schema s;
        s.id = in.u16();
        s.name = in.str("name");
        s.encoding = in.str("encoding");
        auto n = in.u32();
        auto d = in.bytes(n, "data");
        s.data.assign(d.begin(), d.end());
        if (s.id != 0) schemas_[s.id] = std::move(s);  // id 0 is invalid and ignored
        break;
      }
      case kChannel: {
        In in(content, at + 9, "Channel", fail_fn);
        Channel c;
        c.id = in.u16();
        c.schema_id = in.u16();
        c.topic = in.str("topic");
        c.message_encoding = in.str("message_encoding");
        c.metadata = in.string_map("metadata");
        if (c.schema_id != 0 && !schemas_.count(c.schema_id))
          fail(at, "channel " + std::to_string(c.id) + " ('" + c.topic + "') refers to schema " +
                       std::to_string(c.schema_id) + ", which the summary does not hold");
        channels_[c.id] = std::move(c);
        break;
      }
      case kStatistics: {
        In in(content, at + 9, "Statistics", fail_fn);
        stats_.message_count = in.u64();
        stats_.schema_count = in.u16();
        stats_.channel_count = in.u32();
        stats_.attachment_count = in.u32();
        stats_.metadata_count = in.u32();
        stats_.chunk_count = in.u32();
        stats_.message_start_time = in.u64();
        stats_.message_end_time = in.u64();
        stats_.channel_message_counts = in.u16_u64_map("channel_message_counts");
        break;
      }
      case kChunkIndex: {
        In in(content, at + 9, "Chunk Index", fail_fn);
        ChunkIndex ci;
        ci.message_start_time = in.u64();
        ci.message_end_time = in.u64();
        ci.chunk_start_offset = in.u64();
        ci.chunk_length = in.u64();
        ci.message_index_offsets = in.u16_u64_map("message_index_offsets");
        ci.message_index_length = in.u64();
        ci.compression = in.str("compression");
        ci.compressed_size = in.u64();
        ci.uncompressed_size = in.u64();
        chunk_indexes_.push_back(std::move(ci));
        break;
      }
      default:
        break;  // attachment and metadata indexes, records from later versions: not needed here
    }
  }
}

struct Reader::LoadedChunk {
  std::vector<std::uint8_t> records;  ///< uncompressed
  std::vector<Message> messages;      ///< spans into `records`, sorted by log time (stable)
};

std::unique_ptr<Reader::LoadedChunk> Reader::load_chunk(
    const ChunkIndex& index, const std::vector<std::uint16_t>& channel_ids) const {
  const auto fail_fn = [this](std::uint64_t o, const std::string& w) { fail(o, w); };
  const std::uint64_t at = index.chunk_start_offset;
  std::vector<std::uint8_t> raw(index.chunk_length);
  read_at(at, raw.data(), raw.size());
  if (raw.size() < 9 || raw[0] != kChunk)
    fail(at, "a Chunk Index points here, but there is no Chunk record (opcode " +
                 std::to_string(raw.empty() ? 0 : raw[0]) + ")");
  std::uint64_t len;
  std::memcpy(&len, &raw[1], 8);
  if (len != raw.size() - 9)
    fail(at + 1, "Chunk record length " + std::to_string(len) + " differs from its Chunk Index (" +
                     std::to_string(raw.size() - 9) + ")");
  In in(std::span<const std::uint8_t>(raw).subspan(9), at + 9, "Chunk", fail_fn);
  in.u64();  // message_start_time
  in.u64();  // message_end_time
  const std::uint64_t uncompressed_size = in.u64();
  const std::uint32_t crc = in.u32();
  const std::string compression = in.str("compression");
  const std::uint64_t records_at = in.offset() + 8;
  const std::uint64_t n = in.u64();
  auto compressed = in.bytes(n, "records");

  auto chunk = std::make_unique<LoadedChunk>();
  if (uncompressed_size > (std::uint64_t{1} << 34))
    fail(at + 25,
         "Chunk claims " + std::to_string(uncompressed_size) + " uncompressed bytes (corrupt)");
  if (compression.empty()) {
    if (n != uncompressed_size)
      fail(records_at, "uncompressed Chunk holds " + std::to_string(n) + " bytes but says " +
                           std::to_string(uncompressed_size));
    chunk->records.assign(compressed.begin(), compressed.end());
  } else if (compression == "zstd") {
    chunk->records.resize(uncompressed_size);
    std::size_t got = ZSTD_decompress(chunk->records.data(), uncompressed_size, compressed.data(),
                                      compressed.size());
    if (ZSTD_isError(got))
      fail(records_at, std::string("zstd chunk does not decompress: ") + ZSTD_getErrorName(got));
    if (got != uncompressed_size)
      fail(records_at, "zstd chunk decompresses to " + std::to_string(got) + " bytes, not " +
                           std::to_string(uncompressed_size));
  } else if (compression == "lz4") {
    chunk->records.resize(uncompressed_size);
    LZ4F_dctx* dctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&dctx, LZ4F_VERSION)))
      fail(records_at, "cannot create an lz4 context");
    std::size_t out_pos = 0, in_pos = 0, hint = 1;
    while (hint != 0 && in_pos < compressed.size()) {
      std::size_t out_n = uncompressed_size - out_pos, in_n = compressed.size() - in_pos;
      hint = LZ4F_decompress(dctx, chunk->records.data() + out_pos, &out_n,
                             compressed.data() + in_pos, &in_n, nullptr);
      if (LZ4F_isError(hint)) {
        std::string e = LZ4F_getErrorName(hint);
        LZ4F_freeDecompressionContext(dctx);
        fail(records_at + in_pos, "lz4 chunk does not decompress: " + e);
      }
      out_pos += out_n;
      in_pos += in_n;
      if (out_n == 0 && in_n == 0) break;
    }
    LZ4F_freeDecompressionContext(dctx);
    if (hint != 0 || out_pos != uncompressed_size)
      fail(records_at, "lz4 chunk decompresses to " + std::to_string(out_pos) + " bytes, not " +
                           std::to_string(uncompressed_size) + " (truncated frame)");
  } else {
    fail(at + 33, "unknown chunk compression '" + compression + "' (valid: \"\", zstd, lz4)");
  }
  if (crc != 0) {
    std::uint32_t got = crc32(chunk->records);
    if (got != crc)
      fail(at, "chunk CRC mismatch: the uncompressed records give " + std::to_string(got) +
                   ", the Chunk says " + std::to_string(crc) + " (corrupt chunk)");
  }

  // Offsets inside the uncompressed records are named relative to the chunk's records field.
  const std::string where = " (offset ";
  std::size_t pos = 0;
  const auto& r = chunk->records;
  auto fail_inner = [&](std::uint64_t inner, const std::string& w) {
    fail(records_at,
         "in the chunk's uncompressed records at offset " + std::to_string(inner) + ": " + w);
  };
  while (pos < r.size()) {
    if (r.size() - pos < 9) fail_inner(pos, "record header runs past the chunk's end");
    std::uint8_t op = r[pos];
    std::memcpy(&len, &r[pos + 1], 8);
    if (len > r.size() - pos - 9)
      fail_inner(pos, "record (opcode " + std::to_string(op) + ") of length " +
                          std::to_string(len) + " runs past the chunk's end");
    if (op == kMessage) {
      if (len < 22) fail_inner(pos, "Message record shorter than its 22-byte header");
      Message m;
      const std::uint8_t* p = &r[pos + 9];
      std::memcpy(&m.channel_id, p, 2);
      std::memcpy(&m.sequence, p + 2, 4);
      std::memcpy(&m.log_time, p + 6, 8);
      std::memcpy(&m.publish_time, p + 14, 8);
      m.data = std::span(p + 22, len - 22);
      if (!channels_.count(m.channel_id))
        fail_inner(pos, "message on channel " + std::to_string(m.channel_id) +
                            ", which the summary does not hold");
      if (channel_ids.empty() ||
          std::find(channel_ids.begin(), channel_ids.end(), m.channel_id) != channel_ids.end())
        chunk->messages.push_back(m);
    }
    pos += 9 + len;
  }
  std::stable_sort(chunk->messages.begin(), chunk->messages.end(),
                   [](const Message& a, const Message& b) { return a.log_time < b.log_time; });
  return chunk;
}

void Reader::read_messages(const std::function<bool(const MessageView&)>& on_message,
                           const std::vector<std::uint16_t>& channel_ids) const {
  std::vector<const ChunkIndex*> order;
  for (const auto& ci : chunk_indexes_) {
    if (!channel_ids.empty() && !ci.message_index_offsets.empty() &&
        std::none_of(channel_ids.begin(), channel_ids.end(),
                     [&](std::uint16_t id) { return ci.message_index_offsets.count(id); }))
      continue;  // the chunk's message indexes say it holds none of the channels asked for
    order.push_back(&ci);
  }
  std::stable_sort(order.begin(), order.end(), [](const ChunkIndex* a, const ChunkIndex* b) {
    return std::tie(a->message_start_time, a->chunk_start_offset) <
           std::tie(b->message_start_time, b->chunk_start_offset);
  });
  // A merge over the chunks whose time ranges overlap: a chunk is loaded once the earliest
  // pending message is not earlier than the chunk's start, and freed when its last one is out.
  struct Pending {
    std::uint64_t time;
    std::size_t chunk, index;
    bool operator>(const Pending& o) const {
      return std::tie(time, chunk, index) > std::tie(o.time, o.chunk, o.index);
    }
  };
  std::priority_queue<Pending, std::vector<Pending>, std::greater<>> heap;
  std::vector<std::unique_ptr<LoadedChunk>> loaded(order.size());
  std::vector<std::size_t> remaining(order.size());
  std::size_t next = 0;
  for (;;) {
    while (next < order.size() &&
           (heap.empty() || order[next]->message_start_time <= heap.top().time)) {
      loaded[next] = load_chunk(*order[next], channel_ids);
      remaining[next] = loaded[next]->messages.size();
      for (std::size_t i = 0; i < loaded[next]->messages.size(); ++i)
        heap.push({loaded[next]->messages[i].log_time, next, i});
      if (remaining[next] == 0) loaded[next].reset();
      ++next;
    }
    if (heap.empty()) break;
    Pending top = heap.top();
    heap.pop();
    const Message& m = loaded[top.chunk]->messages[top.index];
    const Channel& c = channels_.at(m.channel_id);
    auto s = schemas_.find(c.schema_id);
    MessageView view{m, c, s == schemas_.end() ? nullptr : &s->second};
    if (!on_message(view)) return;
    if (--remaining[top.chunk] == 0) loaded[top.chunk].reset();
  }
}

void Reader::verify_data_crc() const {
  if (data_end_offset_ == 0) fail(summary_start_, "no Data End record just before the summary");
  std::uint8_t tail[4];
  read_at(data_end_offset_ + 9, tail, 4);
  std::uint32_t expected;
  std::memcpy(&expected, tail, 4);
  if (expected == 0) return;  // the writer did not compute one
  std::uint32_t crc = 0;
  std::vector<std::uint8_t> buf(1 << 20);
  for (std::uint64_t at = 0; at < data_end_offset_;) {
    std::size_t n =
        static_cast<std::size_t>(std::min<std::uint64_t>(buf.size(), data_end_offset_ - at));
    read_at(at, buf.data(), n);
    crc = crc32_update(crc, buf.data(), n);
    at += n;
  }
  if (crc != expected)
    fail(data_end_offset_, "data section CRC mismatch: computed " + std::to_string(crc) +
                               ", Data End says " + std::to_string(expected));
}

}  // namespace fovea::mcap
