fovea_add_core(disparity
  SOURCES disparity.cpp experiments.cpp
  LIBS fovea_logpolar_core ${OpenCV_LIBS} Eigen3::Eigen)

fovea_add_gtest(disparity_test
  SOURCES disparity_test.cpp
  LIBS fovea_disparity_core
  LABELS vision
  TIMEOUT 600)

if(FOVEA_BUILD_BENCH)
  fovea_add_bench(disparity_bench
    SOURCES disparity_bench.cpp
    LIBS fovea_disparity_core)
endif()
