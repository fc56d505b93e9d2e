fovea_add_core(lowpass
  SOURCES lowpass.cpp)

fovea_add_gtest(lowpass_test
  SOURCES lowpass_test.cpp
  LIBS fovea_lowpass_core
  LABELS control
  TIMEOUT 60)

fovea_add_plugin(lowpass
  SOURCES lowpass_component.cpp
  LIBS fovea_lowpass_core)
