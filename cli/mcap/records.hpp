#pragma once
// MCAP's record serialization (little endian integers, uint32-prefixed strings and maps), shared
// by the writer and the reader. Internal to cli/mcap.
#include <cstdint>
#include <cstring>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "mcap.hpp"

namespace fovea::mcap::detail {

inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

/// Appends fields to a byte vector; begin()/end() frame one record (opcode + uint64 length).
class Out {
 public:
  explicit Out(std::vector<std::uint8_t>& bytes) : b_(bytes) {}
  void u8(std::uint8_t v) { b_.push_back(v); }
  void u16(std::uint16_t v) { raw(&v, 2); }
  void u32(std::uint32_t v) { raw(&v, 4); }
  void u64(std::uint64_t v) { raw(&v, 8); }
  void raw(const void* p, std::size_t n) {
    auto* c = static_cast<const std::uint8_t*>(p);
    b_.insert(b_.end(), c, c + n);
  }
  void str(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void bytes32(std::span<const std::uint8_t> s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void string_map(const std::map<std::string, std::string>& m) {
    std::size_t at = b_.size();
    u32(0);
    for (const auto& [k, v] : m) {
      str(k);
      str(v);
    }
    patch32(at, static_cast<std::uint32_t>(b_.size() - at - 4));
  }
  void u16_u64_map(const std::map<std::uint16_t, std::uint64_t>& m) {
    u32(static_cast<std::uint32_t>(m.size() * 10));
    for (const auto& [k, v] : m) {
      u16(k);
      u64(v);
    }
  }
  /// Starts a record; returns the position to pass to end().
  std::size_t begin(std::uint8_t opcode) {
    u8(opcode);
    std::size_t at = b_.size();
    u64(0);
    return at;
  }
  void end(std::size_t at) {
    std::uint64_t len = b_.size() - at - 8;
    std::memcpy(b_.data() + at, &len, 8);
  }
  std::size_t size() const { return b_.size(); }

 private:
  void patch32(std::size_t at, std::uint32_t v) { std::memcpy(b_.data() + at, &v, 4); }
  std::vector<std::uint8_t>& b_;
};

/// Reads fields of one record's content, every read bounds-checked; `fail(offset, what)` gets the
/// absolute file offset of the field that does not fit.
template <class Fail>
class In {
 public:
  In(std::span<const std::uint8_t> bytes, std::uint64_t file_offset, const char* record,
     const Fail& fail)
      : b_(bytes), base_(file_offset), record_(record), fail_(fail) {}
  std::uint8_t u8() { return take<std::uint8_t>("uint8"); }
  std::uint16_t u16() { return take<std::uint16_t>("uint16"); }
  std::uint32_t u32() { return take<std::uint32_t>("uint32"); }
  std::uint64_t u64() { return take<std::uint64_t>("uint64"); }
  std::string str(const char* field) {
    std::uint32_t n = u32();
    need(n, field);
    std::string s(reinterpret_cast<const char*>(b_.data() + pos_), n);
    pos_ += n;
    return s;
  }
  std::span<const std::uint8_t> bytes(std::uint64_t n, const char* field) {
    need(n, field);
    auto s = b_.subspan(pos_, n);
    pos_ += n;
    return s;
  }
  std::map<std::string, std::string> string_map(const char* field) {
    std::uint32_t n = u32();
    need(n, field);
    std::size_t end = pos_ + n;
    std::map<std::string, std::string> m;
    while (pos_ < end) {
      std::string k = str(field);
      m[k] = str(field);
    }
    if (pos_ != end)
      fail_(base_ + end, std::string(record_) + ": map '" + field + "' overruns its length");
    return m;
  }
  std::map<std::uint16_t, std::uint64_t> u16_u64_map(const char* field) {
    std::uint32_t n = u32();
    if (n % 10)
      fail_(base_ + pos_ - 4, std::string(record_) + ": map '" + field + "' length " +
                                  std::to_string(n) + " is not a multiple of 10");
    need(n, field);
    std::map<std::uint16_t, std::uint64_t> m;
    for (std::uint32_t i = 0; i < n / 10; ++i) {
      std::uint16_t k = u16();
      m[k] = u64();
    }
    return m;
  }
  std::size_t pos() const { return pos_; }
  std::size_t left() const { return b_.size() - pos_; }
  std::uint64_t offset() const { return base_ + pos_; }

 private:
  template <class T>
  T take(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  void need(std::uint64_t n, const char* field) {
    if (n > b_.size() - pos_)
      fail_(base_ + pos_, std::string(record_) + " record ends inside field '" + field + "' (" +
                              std::to_string(n) + " bytes needed, " +
                              std::to_string(b_.size() - pos_) + " left)");
  }
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
  std::uint64_t base_;
  const char* record_;
  const Fail& fail_;
};

}  // namespace fovea::mcap::detail
