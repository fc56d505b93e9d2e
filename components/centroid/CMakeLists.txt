fovea_add_core(centroid
  SOURCES centroid.cpp guide.cpp
  LIBS fovea_logpolar_core ${OpenCV_LIBS})

fovea_add_gtest(centroid_test
  SOURCES centroid_test.cpp
  LIBS fovea_allocation_counter fovea_centroid_core fovea_zdf_core fovea_suite_scene
  LABELS control
  TIMEOUT 300)

fovea_add_gtest(guide_test
  SOURCES guide_test.cpp
  LIBS fovea_centroid_core
  LABELS control
  TIMEOUT 60)

fovea_add_plugin(centroid
  SOURCES centroid_component.cpp
  LIBS fovea_centroid_core)
