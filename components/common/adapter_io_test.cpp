// The helpers the control adapters share (logpolar_io.hpp, joint_history.hpp): geometry round
// trip, BGR -> grey and in-place MONO8 maps without allocation, joint states by stamp.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>

#include "allocation_counter.hpp"
#include "common/joint_history.hpp"
#include "common/logpolar_io.hpp"
#include "common/stamped_ring.hpp"

// Allocations are counted by tests/support/allocation_counter (linked into this test).

namespace fovea::components {
namespace {

TEST(LogPolarIo, AGeometryFilledFromARetinaRebuildsTheSameRetina) {
  logpolar::Geometry g;
  g.sectors = 96;
  g.rings = 40;
  const logpolar::Retina original(320, 240, g, 150.0, 130.0);
  msg::RetinaGeometry filled;
  fill_geometry(original, filled);
  EXPECT_EQ(filled.rings(), static_cast<std::uint32_t>(original.log_rings()));
  EXPECT_EQ(map_rings(filled), static_cast<std::size_t>(original.rings_total()));
  const auto rebuilt = retina_for(filled, 40960);
  EXPECT_EQ(rebuilt->map_size(), original.map_size());
  EXPECT_EQ(rebuilt->fovea_rings(), original.fovea_rings());
  EXPECT_EQ(rebuilt->pixel_count(500), original.pixel_count(500));
  EXPECT_NEAR(rebuilt->cell_centre_px(700).x, original.cell_centre_px(700).x, 1e-3);
  msg::RetinaGeometry again;
  fill_geometry(*rebuilt, again);
  EXPECT_TRUE(same_geometry(filled, again));
  again.sectors(97);
  EXPECT_FALSE(same_geometry(filled, again));
}

// The logpolar component publishes geometry.rings = the logarithmic rings (52 of the default 72);
// the readers once took it for all rings and rebuilt a retina of 52 (rho_max 93 px, not 246 px),
// so the ZDF, centroid and flow saw only the middle of the image and cut the target off.
TEST(LogPolarIo, TheGeometryTheLogPolarComponentPublishesRebuildsItsWholeRetina) {
  const logpolar::Retina published(640, 480);
  msg::RetinaGeometry g;  // as logpolar_component.cpp fills it
  g.source_width(640);
  g.source_height(480);
  g.center_x(static_cast<float>(published.centre_x_px()));
  g.center_y(static_cast<float>(published.centre_y_px()));
  g.sectors(static_cast<std::uint32_t>(published.sectors()));
  g.rings(static_cast<std::uint32_t>(published.log_rings()));
  g.fovea_rings(static_cast<std::uint32_t>(published.fovea_rings()));
  g.rho_min_px(static_cast<float>(published.rho_min_px()));
  g.log_factor(static_cast<float>(published.log_factor()));
  const auto rebuilt = retina_for(g, msg::LogPolarMask().cells().size());
  EXPECT_EQ(rebuilt->rings_total(), 72);
  EXPECT_EQ(rebuilt->map_size(), published.map_size());
  EXPECT_NEAR(rebuilt->rho_max_px(), published.rho_max_px(), 1e-3);
  auto sample = std::make_unique<msg::LogPolarStereoImage>();
  sample->geometry(g);
  sample->encoding(msg::ENCODING_MONO8);
  GreyMaps maps;
  maps.allocate(*rebuilt);
  ASSERT_TRUE(maps.read(*sample));
  EXPECT_EQ(maps.left().rows, 72);
}

TEST(LogPolarIo, GeometriesThatDoNotFitOrNoRetinaMakesAreRefusedByName) {
  const logpolar::Retina retina(640, 480);
  msg::RetinaGeometry g;
  fill_geometry(retina, g);
  try {
    retina_for(g, 1000);
    FAIL() << "accepted 9216 cells into 1000";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("128 sectors x 72 rings"), std::string::npos) << e.what();
  }
  g.fovea_rings(g.fovea_rings() + 3);  // not what a retina with this rho_min has
  EXPECT_THROW(retina_for(g, 40960), std::invalid_argument);
}

TEST(LogPolarIo, GreyMapsAverageBgrAndReadMonoInPlaceWithoutAllocating) {
  const logpolar::Retina retina(64, 48);
  auto sample = std::make_unique<msg::LogPolarStereoImage>();
  fill_geometry(retina, sample->geometry());
  const int cells = retina.cells();
  for (int i = 0; i < 3 * cells; ++i) {
    sample->left()[i] = static_cast<float>(i % 7);
    sample->right()[i] = static_cast<float>(i % 5);
  }
  GreyMaps maps;
  maps.allocate(retina);
  sample->encoding(msg::ENCODING_BGR8);
  const long before = fovea::test::allocation_count();
  ASSERT_TRUE(maps.read(*sample));
  EXPECT_EQ(fovea::test::allocation_count() - before, 0);
  for (int cell : {0, 1, cells / 2, cells - 1}) {
    const float* l = &sample->left()[3 * cell];
    EXPECT_FLOAT_EQ(maps.left().ptr<float>()[cell], (l[0] + l[1] + l[2]) / 3.0f) << cell;
    const float* r = &sample->right()[3 * cell];
    EXPECT_FLOAT_EQ(maps.right().ptr<float>()[cell], (r[0] + r[1] + r[2]) / 3.0f) << cell;
  }
  sample->encoding(msg::ENCODING_MONO8);
  const long before_mono = fovea::test::allocation_count();
  ASSERT_TRUE(maps.read(*sample));
  EXPECT_EQ(fovea::test::allocation_count() - before_mono, 0);
  EXPECT_EQ(maps.left().ptr<float>(), sample->left().data());  // no copy
  EXPECT_EQ(maps.left().size(), retina.map_size());
  sample->encoding(7);
  EXPECT_FALSE(maps.read(*sample));
}

TEST(JointHistory, FindsTheStateOfAStampOrTheNewestBeforeItOrTheOldestKept) {
  using Match = JointHistory::Match;
  JointHistory h;
  msg::JointState out;
  std::array<msg::JointState, JointHistory::kCapacity + 5> states{};
  for (std::size_t i = 0; i < states.size(); ++i) {
    states[i].hdr().stamp_ns(static_cast<std::int64_t>(i) * 100);
    states[i].pan_deg(static_cast<double>(i));
  }
  for (const auto& s : states) h.add(s);
  EXPECT_EQ(h.latest().pan_deg(), static_cast<double>(states.size() - 1));
  ASSERT_EQ(h.at_time(1000, out), Match::exact);
  EXPECT_EQ(out.pan_deg(), 10.0);
  ASSERT_EQ(h.at_time(1050, out), Match::interpolated);  // between two states
  EXPECT_DOUBLE_EQ(out.pan_deg(), 10.5);
  ASSERT_EQ(h.at_time(1'000'000'000, out), Match::newest_before);
  EXPECT_EQ(out.pan_deg(), static_cast<double>(states.size() - 1));
  // Older than everything kept (the first 5 were overwritten): the oldest kept.
  ASSERT_EQ(h.at_time(0, out), Match::oldest);
  EXPECT_EQ(out.pan_deg(), 5.0);
}

// An image whose own joint state was lost (sent while a link was down) takes the joints between
// the samples either side, not the newest before it: that one can be from before the outage.
TEST(JointHistory, InterpolatesTheJointsOfAStampBetweenTheSamplesEitherSide) {
  using Match = JointHistory::Match;
  JointHistory h;
  msg::JointState out;
  EXPECT_EQ(h.at_time(0, out), Match::none);
  msg::JointState before, after;
  before.hdr().stamp_ns(1'000);
  before.pan_deg(-6.9);
  before.tilt_deg(-7.3);
  before.pan_deg_s(-14.0);
  before.left_vergence_deg(2.0);
  before.right_vergence_deg(-2.0);
  after = before;
  after.hdr().stamp_ns(2'000);
  after.pan_deg(-9.3);
  after.tilt_deg(-4.3);
  after.pan_deg_s(0.0);
  after.left_vergence_deg(4.0);
  h.add(before);
  EXPECT_EQ(h.at_time(1'500, out), Match::newest_before);  // nothing after it yet
  EXPECT_EQ(out.pan_deg(), -6.9);
  h.add(after);

  ASSERT_EQ(h.at_time(1'750, out), Match::interpolated);
  EXPECT_EQ(out.hdr().stamp_ns(), 1'750);
  EXPECT_NEAR(out.pan_deg(), -6.9 + 0.75 * (-9.3 + 6.9), 1e-12);
  EXPECT_NEAR(out.tilt_deg(), -7.3 + 0.75 * (-4.3 + 7.3), 1e-12);
  EXPECT_NEAR(out.pan_deg_s(), -3.5, 1e-12);
  EXPECT_NEAR(out.left_vergence_deg(), 3.5, 1e-12);
  EXPECT_EQ(out.right_vergence_deg(), -2.0);

  ASSERT_EQ(h.at_time(2'000, out), Match::exact);
  EXPECT_EQ(out.pan_deg(), -9.3);
  ASSERT_EQ(h.at_time(1'000, out), Match::exact);
  EXPECT_EQ(out.pan_deg(), -6.9);
  EXPECT_EQ(h.at_time(5'000, out), Match::newest_before);
  EXPECT_EQ(out.pan_deg(), -9.3);
  EXPECT_EQ(h.at_time(10, out), Match::oldest);
  EXPECT_EQ(out.pan_deg(), -6.9);
}

TEST(StampedRing, GivesTheValueOfAStampOrTheNewestBeforeItAndNoneBeforeAll) {
  StampedRing<int, 4> r;
  EXPECT_EQ(r.at(0), nullptr);
  EXPECT_EQ(r.newest_ns(), -1);
  for (int i = 1; i <= 6; ++i) r.add(i * 100, i);  // 100 and 200 are overwritten
  EXPECT_EQ(r.newest_ns(), 600);
  EXPECT_EQ(*r.at(400), 4);  // exact stamp
  EXPECT_EQ(*r.at(450), 4);  // a skipped image: the one before
  EXPECT_EQ(*r.at(1000), 6);
  EXPECT_EQ(r.at(250), nullptr);  // older than everything kept: none
  r.add(500, 50);                 // late, out of order: the newest stamp stays
  EXPECT_EQ(r.newest_ns(), 600);
  EXPECT_EQ(*r.at(500), 5);  // the first kept of two equal stamps (300 was overwritten)
}

}  // namespace
}  // namespace fovea::components
