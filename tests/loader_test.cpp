// The real loader on real plug-in libraries.
#include <gtest/gtest.h>

#include "test_util.hpp"

namespace fovea {
namespace {

TEST(Loader, FindsTheTestPluginsAndTheirDeclarations) {
  PluginRegistry registry;
  test::load_plugins(registry);
  EXPECT_TRUE(registry.load_errors().empty()) << registry.load_errors().front();
  const Plugin* camera = registry.find("test_pattern_camera");
  ASSERT_NE(camera, nullptr);
  EXPECT_NE(camera->path.find("libtest_pattern_camera.so"), std::string::npos);
  const Declaration& d = camera->declaration;
  ASSERT_EQ(d.outputs().size(), 1u);
  EXPECT_EQ(d.outputs()[0].type_name, "fovea::msg::StereoImage");
  EXPECT_EQ(*d.rate_param(), "fps");
  const ParamSpec* fps = d.find_param("fps");
  ASSERT_NE(fps, nullptr);
  EXPECT_EQ(fps->unit, "Hz");
  EXPECT_DOUBLE_EQ(std::get<double>(*fps->default_value), 30.0);
}

TEST(Loader, RefusesAPluginBuiltForAnotherAbi) {
  PluginRegistry registry;
  const std::string path = test::bad_plugin_dir() + "/libbad_abi.so";
  const std::string error = registry.load_file(path);
  EXPECT_EQ(error, "built for fovea plug-in ABI 999, but this runtime uses ABI " +
                       std::to_string(FOVEA_PLUGIN_ABI) +
                       "; rebuild the plug-in against this fovea");
  EXPECT_EQ(registry.find("bad_abi"), nullptr);
}

TEST(Loader, RefusesLibrariesThatAreNotPlugins) {
  PluginRegistry registry;
  EXPECT_NE(registry.load_file(test::bad_plugin_dir() + "/libnot_a_plugin.so")
                .find("not a fovea plug-in"),
            std::string::npos);
  EXPECT_NE(registry.load_file("/nonexistent/libx.so").find("cannot load"), std::string::npos);
  registry.load_dir(test::bad_plugin_dir());
  EXPECT_EQ(registry.load_errors().size(), 2u);  // one broken library does not stop the others
}

TEST(Loader, RefusesTwoLibrariesWithOneName) {
  PluginRegistry registry;
  const std::string lib = test::test_plugin_dir() + "/libtest_image_sink.so";
  EXPECT_EQ(registry.load_file(lib), "");
  test::TempDir dir;
  const std::string copy = dir.path() + "/libsink_copy.so";
  std::filesystem::copy_file(lib, copy);
  EXPECT_NE(registry.load_file(copy).find("plug-in name 'test_image_sink' is already provided by"),
            std::string::npos);
}

}  // namespace
}  // namespace fovea
