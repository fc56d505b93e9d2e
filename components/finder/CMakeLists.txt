fovea_add_core(finder
  SOURCES finder.cpp
  LIBS ${OpenCV_LIBS})

fovea_add_gtest(finder_test
  SOURCES finder_test.cpp
  LIBS fovea_allocation_counter fovea_finder_core fovea_hal_sim_suite_core
  LABELS vision
  TIMEOUT 120)

fovea_add_plugin(finder
  SOURCES finder_component.cpp
  LIBS fovea_finder_core)

if(FOVEA_BUILD_BENCH)
  fovea_add_bench(finder_bench
    SOURCES finder_bench.cpp
    LIBS fovea_finder_core)
endif()

# The cost volume's loops (absolute differences, sums over the window, minima over disparities)
# vectorise at -O3, not at the -O2 of RelWithDebInfo; they are 70 % of a search.
set_source_files_properties(finder.cpp PROPERTIES COMPILE_OPTIONS "-O3")

# The adapter through the loader and DDS, with a probe among the test plug-ins.
fovea_add_test_plugin(test_finder_probe SOURCES finder_test_probe.cpp)
fovea_add_gtest(finder_component_test
  SOURCES finder_component_test.cpp
  LIBS fovea_runtime
  LABELS vision
  TIMEOUT 120)
target_include_directories(finder_component_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
add_dependencies(finder_component_test finder test_finder_probe test_shifted_image)
