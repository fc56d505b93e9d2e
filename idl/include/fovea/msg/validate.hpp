#pragma once
// The one check of a received sample, per message type: what a component could not use without
// reading out of bounds or computing with NaN, and stamps from the future. The runtime's reader
// ports apply it to every sample before a component sees it (a foreign writer's malformed samples
// are rejected and counted in the component's status); components need no checks of their own.
// Fast CDR only, no Fast DDS.

#include <cstdint>
#include <string_view>

#include "fovea/msg/messages.hpp"

namespace fovea::msg {

/// How far ahead of the reader's clock a sample's hdr.stamp_ns may be: more than the offset of
/// two hosts' clocks or a lockstep frame, far less than any bogus stamp.
inline constexpr std::int64_t kFutureStampToleranceNs = 1'000'000'000;

/// Why `sample` must not be used (a static string naming the field and what is valid), or
/// nullptr when it may. `now_ns` is the reader's clock; <= 0 (a simulated clock that has not
/// started) skips the stamp check.
template <Message T>
const char* invalid_reason(const T& sample, std::int64_t now_ns) noexcept;

/// The same for a sample of the type named `type_name` ("fovea::msg::StereoImage"); nullptr for a
/// type it does not know.
using Validator = const char* (*)(const void* sample, std::int64_t now_ns) noexcept;
Validator validator_for(std::string_view type_name) noexcept;

}  // namespace fovea::msg
