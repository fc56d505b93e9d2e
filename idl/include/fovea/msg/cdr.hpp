#pragma once
// fovea messages as the bytes DDS carries: CDR with its 4-byte encapsulation header, as a Fast DDS
// serialized payload holds them, an MCAP `cdr` message stores them and Foxglove decodes them.
// For tools that handle samples as bytes (recorder, bridge, viewer); Fast CDR only, no Fast DDS.

#include <cstdint>
#include <span>
#include <vector>

#include "fovea/msg/messages.hpp"

namespace fovea::msg {

/// The sample serialized in the platform's byte order (little endian on every fovea target).
template <Message T>
std::vector<std::uint8_t> to_cdr(const T& sample);

/// Deserializes `cdr` (either byte order, as its encapsulation header says) into `sample`. False
/// when the bytes are too short for the type or the header is not CDR; `sample` is then
/// unspecified.
template <Message T>
bool from_cdr(std::span<const std::uint8_t> cdr, T& sample) noexcept;

}  // namespace fovea::msg
