#pragma once
// Types from discovery, for observe.cpp: a TypeDescription built from a complete TypeObject (the
// one an endpoint announces, or one fovea registered), and what the raw reader and writer need
// of it (the largest sample, the key). Also how fovea's participants and ports say who they are.

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastrtps/types/TypeObject.h>
#include <fastrtps/types/TypesBase.h>
#include <fastdds/rtps/common/Types.h>

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "fovea/observe.hpp"

namespace fovea::observe::detail {

/// Participant property that carries the host name of a fovea participant.
inline constexpr const char* kHostProperty = "fovea.host";

/// The component named in a writer's or reader's user data ("fovea.component=<name>"), or "".
std::string component_from_user_data(const std::vector<eprosima::fastrtps::rtps::octet>& data);
/// User data that names a port's component.
std::vector<eprosima::fastrtps::rtps::octet> component_user_data(const std::string& component);

/// The description of `type_name` from what an endpoint announced: its complete TypeObject, or
/// the type information's identifier looked up among the TypeObjects this process knows. Null
/// when neither gives a complete type whose every nested type is known.
std::shared_ptr<const TypeDescription> describe_announced(
    const std::string& type_name, const eprosima::fastrtps::types::TypeInformation* information,
    const eprosima::fastrtps::types::TypeObject* object);

/// Largest serialized sample of the type, encapsulation included; 0 when unbounded.
std::uint32_t max_serialized_size(const TypeDescription& description);

/// The key members of one serialized sample as big-endian CDR (what DDS hashes into a key); empty
/// for a type without key members.
std::vector<std::uint8_t> key_bytes(const TypeDescription& description,
                                    std::span<const std::uint8_t> cdr);

/// MD5 of `bytes` into `digest` (16 bytes).
void md5(const std::vector<std::uint8_t>& bytes, eprosima::fastrtps::rtps::octet* digest);

}  // namespace fovea::observe::detail
