fovea_add_core(finder
  SOURCES finder.cpp
  LIBS ${OpenCV_LIBS})

fovea_add_gtest(finder_test
  SOURCES finder_test.cpp
  LIBS fovea_allocation_counter fovea_finder_core fovea_hal_sim_core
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

# The cost volume's loops (absolute differences, running sums, minima over disparities) vectorise
# at -O3 and not at the -O2 of RelWithDebInfo: 
set_source_files_properties(finder.cpp PROPERTIES COMPILE_OPTIONS "-O3")
