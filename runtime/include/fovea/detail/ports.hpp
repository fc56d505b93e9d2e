#pragma once
// Type-erased port interfaces between the typed component API (component.hpp) and the runtime's
// Fast DDS implementation. Components never use these directly.

#include <cstdint>

namespace fovea::detail {

/// Where a loaned input sample came from.
struct SampleMeta {
  std::int64_t source_stamp_ns = 0;  ///< when the writer published it (writer's system clock)
  std::uint64_t writer_seq = 0;      ///< DDS sequence number at that writer
};

class ReaderPort {
 public:
  virtual ~ReaderPort() = default;
  virtual int index() const noexcept = 0;
  /// Loans the next unread sample, or with `latest` the newest one (older unread samples are
  /// counted as dropped). Returns nullptr when there is none. `slot` identifies the loan.
  virtual const void* take(bool latest, SampleMeta& meta, int& slot) noexcept = 0;
  /// False when the writer reused the loaned memory while it was held (data sharing).
  virtual bool still_valid(int slot) noexcept = 0;
  virtual void release(int slot) noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

class WriterPort {
 public:
  virtual ~WriterPort() = default;
  /// Memory for one sample to fill in place (a Fast DDS loan for plain types); nullptr on failure.
  virtual void* loan() noexcept = 0;
  virtual bool publish_loan(void* sample) noexcept = 0;
  virtual void discard_loan(void* sample) noexcept = 0;
  virtual bool publish_copy(const void* sample) noexcept = 0;
  /// Sequence number for the next sample's header (counts from 0 per port).
  virtual std::uint64_t next_seq() noexcept = 0;
  /// Graph time now, for stamping headers that the component left at 0.
  virtual std::int64_t now_ns() const noexcept = 0;
  virtual bool connected() const noexcept = 0;
};

}  // namespace fovea::detail
