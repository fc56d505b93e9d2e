fovea_add_core(tracker
  SOURCES tracker.cpp
  LIBS Eigen3::Eigen)

fovea_add_gtest(tracker_test
  SOURCES tracker_test.cpp
  LIBS fovea_allocation_counter fovea_tracker_core fovea_hal_sim_core
  LABELS control
  TIMEOUT 120)

fovea_add_plugin(tracker
  SOURCES tracker_component.cpp
  LIBS fovea_tracker_core)
