fovea_add_core(optical_flow
  SOURCES optical_flow.cpp
  LIBS fovea_logpolar_core ${OpenCV_LIBS})

fovea_add_gtest(optical_flow_test
  SOURCES optical_flow_test.cpp
  LIBS fovea_allocation_counter fovea_optical_flow_core fovea_zdf_core fovea_hal_sim_core
  LABELS control
  TIMEOUT 120)

fovea_add_plugin(optical_flow
  SOURCES optical_flow_component.cpp
  LIBS fovea_optical_flow_core)
