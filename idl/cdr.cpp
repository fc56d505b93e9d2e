#include "fovea/msg/cdr.hpp"

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>

namespace fovea::msg {

template <Message T>
std::vector<std::uint8_t> to_cdr(const T& sample) {
  constexpr std::size_t kEncapsulation = 4;
  std::vector<std::uint8_t> bytes(kEncapsulation + T::getCdrSerializedSize(sample));
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(bytes.data()), bytes.size());
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.serialize_encapsulation();
  sample.serialize(cdr);
  bytes.resize(cdr.getSerializedDataLength());
  return bytes;
}

template <Message T>
bool from_cdr(std::span<const std::uint8_t> cdr_bytes, T& sample) noexcept {
  // Fast CDR reads through a mutable buffer type but does not write while deserializing.
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(const_cast<std::uint8_t*>(cdr_bytes.data())),
                                       cdr_bytes.size());
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  try {
    cdr.read_encapsulation();
    sample.deserialize(cdr);
  } catch (const eprosima::fastcdr::exception::Exception&) {
    return false;
  } catch (const std::bad_alloc&) {  // a sequence length read from bad bytes
    return false;
  }
  return true;
}

#define FOVEA_MESSAGE(T)                                         \
  template std::vector<std::uint8_t> to_cdr<T>(const T&);        \
  template bool from_cdr<T>(std::span<const std::uint8_t>, T&) noexcept;
#include "fovea/msg/messages.def"
#undef FOVEA_MESSAGE

}  // namespace fovea::msg
