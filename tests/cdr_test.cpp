// fovea::msg::to_cdr / from_cdr: the bytes are the ones Fast DDS puts in a serialized payload, and
// they read back in either byte order.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastdds/dds/topic/TopicDataType.hpp>

#include "fovea/msg/cdr.hpp"
#include "fovea/msg/type_support.hpp"

namespace fovea::msg {
namespace {

JointState joint_state() {
  JointState s;
  s.hdr().stamp_ns(1'234'567'890'123);
  s.hdr().delivered_ns(1'234'567'990'123);
  s.hdr().seq(42);
  std::strcpy(s.hdr().frame_id().data(), "head");
  s.enabled(true);
  s.pan_deg(-12.5);
  s.tilt_deg(3.25);
  s.left_vergence_deg(4.0);
  s.right_vergence_deg(-4.0);
  s.pan_deg_s(17.0);
  return s;
}

template <class T>
std::vector<std::uint8_t> fast_dds_payload(const T& sample) {
  auto type = make_type_support(MessageTraits<T>::name);
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type->m_typeSize);
  EXPECT_TRUE(type->serialize(const_cast<T*>(&sample), &payload));
  return {payload.data, payload.data + payload.length};
}

TEST(Cdr, JointStateBytesAreFastDdsPayloadBytes) {
  const JointState s = joint_state();
  EXPECT_EQ(to_cdr(s), fast_dds_payload(s));
}

TEST(Cdr, StereoImageRoundTrips) {
  auto image = std::make_unique<StereoImage>();
  image->hdr().seq(7);
  image->width(640);
  image->height(480);
  image->encoding(ENCODING_MONO8);
  for (std::size_t i = 0; i < image->left().size(); ++i) {
    image->left()[i] = static_cast<std::uint8_t>(i * 7);
    image->right()[i] = static_cast<std::uint8_t>(i * 13);
  }
  const auto bytes = to_cdr(*image);
  EXPECT_EQ(bytes, fast_dds_payload(*image));
  auto back = std::make_unique<StereoImage>();
  ASSERT_TRUE(from_cdr(bytes, *back));
  EXPECT_EQ(back->hdr().seq(), 7u);
  EXPECT_EQ(back->width(), 640u);
  EXPECT_EQ(back->left(), image->left());
  EXPECT_EQ(back->right(), image->right());
}

TEST(Cdr, ReadsBigEndian) {
  const JointState s = joint_state();
  std::vector<char> bytes(4 + JointState::getCdrSerializedSize(s));
  eprosima::fastcdr::FastBuffer buffer(bytes.data(), bytes.size());
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::BIG_ENDIANNESS, eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.serialize_encapsulation();
  s.serialize(cdr);
  ASSERT_EQ(bytes[1], 0x00);  // CDR_BE
  JointState back;
  const auto* p = reinterpret_cast<const std::uint8_t*>(bytes.data());
  ASSERT_TRUE(from_cdr(std::span(p, cdr.getSerializedDataLength()), back));
  EXPECT_EQ(back, s);
}

TEST(Cdr, RejectsShortBytes) {
  const auto bytes = to_cdr(joint_state());
  JointState back;
  EXPECT_FALSE(from_cdr(std::span(bytes.data(), bytes.size() - 9), back));
  EXPECT_FALSE(from_cdr(std::span(bytes.data(), 2), back));
}

}  // namespace
}  // namespace fovea::msg
