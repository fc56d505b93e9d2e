#include <gtest/gtest.h>

#include "fovea/component.hpp"

namespace fovea {
namespace {

TEST(ParamSpec, ParsesEachTypeAndRejectsMistypedText) {
  Declaration d;
  d.param<int>("channels").default_value(60).range(2, 512);
  d.param<double>("fps").default_value(30).range(1, 240);
  d.param<bool>("enabled").default_value(true);
  d.param<std::string>("method").default_value("ncc").choices({"ncc", "ssd1", "ssd3"});
  std::string error;
  EXPECT_EQ(std::get<std::int64_t>(*d.find_param("channels")->parse("64", error)), 64);
  EXPECT_DOUBLE_EQ(std::get<double>(*d.find_param("fps")->parse("29.97", error)), 29.97);
  EXPECT_FALSE(std::get<bool>(*d.find_param("enabled")->parse("false", error)));
  EXPECT_EQ(std::get<std::string>(*d.find_param("method")->parse("ssd3", error)), "ssd3");

  EXPECT_FALSE(d.find_param("channels")->parse("6.5", error));
  EXPECT_EQ(error, "= '6.5' is not an int");
  EXPECT_FALSE(d.find_param("fps")->parse("fast", error));
  EXPECT_EQ(error, "= 'fast' is not a finite number");
  EXPECT_FALSE(d.find_param("fps")->parse("nan", error));
  EXPECT_FALSE(d.find_param("enabled")->parse("yes", error));
  EXPECT_EQ(error, "= 'yes' is not a bool (true or false)");
}

TEST(ParamSpec, ChecksRangesAndChoices) {
  Declaration d;
  d.param<int>("channels").range(2, 512);
  d.param<std::string>("method").choices({"ncc", "ssd1", "ssd3"});
  d.param<double>("gain").at_least(0);
  std::string error;
  EXPECT_FALSE(d.find_param("channels")->parse("0", error));
  EXPECT_EQ(error, "= 0 is out of range [2, 512]");
  EXPECT_TRUE(d.find_param("channels")->parse("512", error));
  EXPECT_FALSE(d.find_param("method")->parse("sad", error));
  EXPECT_EQ(error, "= 'sad' is not one of: ncc, ssd1, ssd3");
  EXPECT_FALSE(d.find_param("gain")->parse("-1", error));
  EXPECT_EQ(error, "= -1 must be >= 0");
  EXPECT_FALSE(d.find_param("channels")->default_value.has_value());
}

TEST(Declaration, RecordsPortsWithTheirIdlTypes) {
  Declaration d;
  d.input<msg::StereoImage>("stereo", "images", /*triggers=*/false);
  d.output<msg::Disparity>("disparity", "estimate");
  d.periodic("fps");
  ASSERT_NE(d.find_input("stereo"), nullptr);
  EXPECT_EQ(d.find_input("stereo")->type_name, "fovea::msg::StereoImage");
  EXPECT_FALSE(d.find_input("stereo")->triggers);
  EXPECT_EQ(d.find_output("disparity")->type_name, "fovea::msg::Disparity");
  EXPECT_EQ(d.find_input("disparity"), nullptr);
  EXPECT_EQ(*d.rate_param(), "fps");
}

}  // namespace
}  // namespace fovea
