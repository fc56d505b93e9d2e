# Header-only helpers shared by the control adapters (zdf, centroid, patch_tracker, optical_flow,
# vergence, tracker): log-polar samples to Retina and grey maps, target estimates, joint states by
# stamp.
fovea_add_gtest(adapter_io_test
  SOURCES adapter_io_test.cpp
  LIBS fovea_allocation_counter fovea_logpolar_core fovea_runtime
  LABELS control
  TIMEOUT 60)
target_include_directories(adapter_io_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
