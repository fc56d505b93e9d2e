fovea_add_core(zdf
  SOURCES zdf.cpp
  LIBS fovea_logpolar_core ${OpenCV_LIBS})

fovea_add_gtest(zdf_test
  SOURCES zdf_test.cpp
  LIBS fovea_allocation_counter fovea_zdf_core fovea_hal_sim_core
  LABELS control
  TIMEOUT 120)

fovea_add_plugin(zdf
  SOURCES zdf_component.cpp
  LIBS fovea_zdf_core)
