fovea_add_core(logpolar
  SOURCES logpolar.cpp
  LIBS ${OpenCV_LIBS} Eigen3::Eigen)

fovea_add_gtest(logpolar_test
  SOURCES logpolar_test.cpp
  LIBS fovea_logpolar_core
  LABELS vision)

if(FOVEA_BUILD_BENCH)
  fovea_add_bench(logpolar_bench
    SOURCES logpolar_bench.cpp
    LIBS fovea_logpolar_core)
endif()

# The component adapter: plug-in `logpolar` (StereoImage -> LogPolarStereoImage).
fovea_add_plugin(fovea_logpolar
  SOURCES logpolar_component.cpp
  LIBS fovea_logpolar_core)
