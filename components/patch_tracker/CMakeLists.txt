fovea_add_core(patch_tracker
  SOURCES patch_tracker.cpp
  LIBS fovea_finder_core ${OpenCV_LIBS})

fovea_add_gtest(patch_tracker_test
  SOURCES patch_tracker_test.cpp
  LIBS fovea_patch_tracker_core fovea_suite_scene
  LABELS control
  # 16-46 s in build/; under the sanitizers 102 s on an idle machine and past 120 s on a busy one
  # (a fresh clone's ./scripts/test, session 21).
  TIMEOUT 300)

fovea_add_plugin(patch_tracker
  SOURCES patch_tracker_component.cpp
  LIBS fovea_patch_tracker_core fovea_finder_core)


if(FOVEA_BUILD_BENCH)
  fovea_add_bench(patch_tracker_bench
    SOURCES patch_tracker_bench.cpp
    LIBS fovea_patch_tracker_core)
endif()
