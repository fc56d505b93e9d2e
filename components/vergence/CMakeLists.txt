fovea_add_core(vergence
  SOURCES vergence.cpp)

fovea_add_gtest(vergence_test
  SOURCES vergence_test.cpp
  LIBS fovea_vergence_core fovea_hal_sim_core
  LABELS control
  TIMEOUT 60)

fovea_add_plugin(vergence
  SOURCES vergence_component.cpp
  LIBS fovea_vergence_core)
