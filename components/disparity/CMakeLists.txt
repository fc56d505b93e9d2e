fovea_add_core(disparity
  SOURCES disparity.cpp experiments.cpp
  LIBS fovea_logpolar_core fovea_plot_core ${OpenCV_LIBS} Eigen3::Eigen)

fovea_add_gtest(disparity_test
  SOURCES disparity_test.cpp
  LIBS fovea_allocation_counter fovea_disparity_core
  LABELS vision
  TIMEOUT 600)
# The Aloe experiment (about 1000 estimators built, 3 minutes) is its own ctest entry, labelled
# accuracy: its figures do not depend on the build, so the sanitizer run leaves it out
# (scripts/test) while every code path it takes is exercised there by the other tests.
set_tests_properties(disparity_test PROPERTIES ENVIRONMENT "GTEST_FILTER=-Aloe.*")
add_test(NAME disparity_aloe_test COMMAND disparity_test --gtest_filter=Aloe.*)
set_tests_properties(disparity_aloe_test PROPERTIES TIMEOUT 600 LABELS "vision;accuracy")

if(FOVEA_BUILD_BENCH)
  fovea_add_bench(disparity_bench
    SOURCES disparity_bench.cpp
    LIBS fovea_disparity_core)
endif()

# Writes the pictures of docs/: fovea_vision_figures /usr/share/doc/opencv-doc/examples/data docs
add_executable(fovea_vision_figures figures.cpp)
target_compile_options(fovea_vision_figures PRIVATE ${FOVEA_WARNINGS})
target_link_libraries(fovea_vision_figures PRIVATE fovea_disparity_core)

# The component adapter: plug-in `disparity` (LogPolarStereoImage -> Disparity).
fovea_add_plugin(fovea_disparity
  SOURCES disparity_component.cpp
  LIBS fovea_disparity_core)
