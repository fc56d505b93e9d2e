# Counts operator new in the tests that prove a per-frame path allocates nothing.
add_library(fovea_allocation_counter STATIC support/allocation_counter.cpp)
target_compile_options(fovea_allocation_counter PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea_allocation_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
# The suite's generated scenes rendered at given joints: the offline harness of tracking cores.
add_library(fovea_suite_scene INTERFACE)
target_include_directories(fovea_suite_scene INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(fovea_suite_scene INTERFACE fovea_hal_sim_suite_core fovea_hal_sim_core)

# Test plug-ins: real shared libraries loaded by the real loader, from their own folder
# (lib/fovea/test-plugins) so that they do not show among a user's plug-ins.
foreach(p test_pattern_camera test_image_sink test_faulty test_clock_source test_periodic_probe
          test_status_monitor test_head_commander test_truth_peeker)
  fovea_add_test_plugin(${p} SOURCES plugins/${p}.cpp)
endforeach()
# For the vision pipeline: a photograph with a known disparity in, the estimate out.
fovea_add_test_plugin(test_shifted_image SOURCES plugins/test_shifted_image.cpp LIBS ${OpenCV_LIBS})
fovea_add_test_plugin(test_disparity_sink SOURCES plugins/test_disparity_sink.cpp)
# The control tests' head: sim_head's renders as log-polar maps, with a synthetic disparity.
fovea_add_test_plugin(test_logpolar_head SOURCES plugins/test_logpolar_head.cpp
  LIBS fovea_hal_sim_core fovea_logpolar_core)
target_include_directories(test_logpolar_head PRIVATE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/components)
# Tracking diagnosis: estimates next to the truth in image coordinates (evaluation only).
fovea_add_test_plugin(test_tracking_probe SOURCES plugins/test_tracking_probe.cpp
  LIBS fovea_hal_sim_core fovea_logpolar_core)
target_include_directories(test_tracking_probe PRIVATE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/components)

# Libraries the loader must refuse, kept out of the plug-in folder.
set(bad_dir ${CMAKE_BINARY_DIR}/lib/fovea/bad-plugins)
foreach(p bad_abi not_a_plugin)
  add_library(${p} MODULE bad_plugins/${p}.cpp)
  set_target_properties(${p} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${bad_dir})
endforeach()

set(test_libs fovea_runtime)
fovea_add_gtest(params_test SOURCES params_test.cpp LIBS ${test_libs})
fovea_add_gtest(cdr_test SOURCES cdr_test.cpp LIBS fovea_msgs)
# MCAP files, and Foxglove's @mcap/core reading them (tests/node).
fovea_add_gtest(mcap_test SOURCES mcap_test.cpp LIBS fovea_mcap fovea_msgs nlohmann_json::nlohmann_json)
fovea_add_gtest(graph_test SOURCES graph_test.cpp LIBS ${test_libs})
fovea_add_gtest(loader_test SOURCES loader_test.cpp LIBS ${test_libs})
fovea_add_gtest(pipeline_test SOURCES pipeline_test.cpp LIBS ${test_libs})
fovea_add_gtest(cli_test SOURCES cli_test.cpp LIBS ${test_libs} ${OpenCV_LIBS})
# The vision plug-ins (logpolar, disparity) through the loader, DDS and the CLI.
fovea_add_gtest(vision_pipeline_test SOURCES vision_pipeline_test.cpp LIBS ${test_libs}
  LABELS vision TIMEOUT 120)
fovea_add_gtest(vision_cli_test SOURCES vision_cli_test.cpp LIBS ${test_libs} ${OpenCV_LIBS}
  LABELS vision TIMEOUT 120)
# The same plug-ins' steady-state steps, counted for allocations per thread through DDS.
fovea_add_gtest(vision_allocation_test SOURCES vision_allocation_test.cpp
  LIBS ${test_libs} fovea_allocation_counter LABELS vision TIMEOUT 120)
foreach(t loader_test pipeline_test graph_test cli_test vision_pipeline_test vision_cli_test
          vision_allocation_test)
  add_dependencies(${t} fovea bad_abi not_a_plugin)
endforeach()
# cli_test runs several DDS processes at once; run alone it is not slowed by the rest.
set_tests_properties(cli_test PROPERTIES RUN_SERIAL TRUE)
fovea_add_gtest(head_test SOURCES head_test.cpp LIBS ${test_libs} fovea_hal_sim_core)
add_dependencies(head_test fovea)
fovea_add_gtest(closed_loop_test SOURCES closed_loop_test.cpp LIBS ${test_libs} LABELS "control;loop" TIMEOUT 900)
add_dependencies(closed_loop_test fovea)
fovea_add_gtest(fixation_test SOURCES fixation_test.cpp
  LIBS ${test_libs} fovea_hal_sim_suite_core LABELS "control;loop" TIMEOUT 900)
add_dependencies(fixation_test fovea)
fovea_add_gtest(realtime_loop_test SOURCES realtime_loop_test.cpp LIBS ${test_libs} LABELS "control;loop" TIMEOUT 300)

add_dependencies(realtime_loop_test fovea)
if(TEST realtime_loop_test)  # not in a sanitizer build (fovea_add_gtest)
  set_tests_properties(realtime_loop_test PROPERTIES RUN_SERIAL TRUE)
endif()
# Issue 12: head and vision of sim_tracking.xml on two hosts (network namespaces joined by a veth
# pair, UDP between them, scripts/two-hosts), and the network failing during a run (the link down,
# 90 % of packets dropped). Needs root;
# skips without. Alone, so that its realtime loops are not slowed by other tests.
fovea_add_gtest(multihost_test SOURCES multihost_test.cpp LIBS ${test_libs} LABELS loop TIMEOUT 300)
add_dependencies(multihost_test fovea)
if(TEST multihost_test)  # not in a sanitizer build (label loop)
  set_tests_properties(multihost_test PROPERTIES RUN_SERIAL TRUE)
endif()
fovea_add_gtest(control_test SOURCES control_test.cpp LIBS ${test_libs} fovea_hal_sim_core LABELS control TIMEOUT 120)
add_dependencies(control_test fovea)
# Issue 10's scenario suite through the CLI: generated scenarios, played in lockstep, scored.
fovea_add_gtest(suite_run_test SOURCES suite_run_test.cpp LIBS ${test_libs} LABELS "control;loop" TIMEOUT 900)
add_dependencies(suite_run_test fovea)

# Issue 11 §4: Fast DDS statistics for Fast DDS Monitor, and Cyclone DDS interop.
fovea_add_gtest(dds_statistics_test SOURCES dds_statistics_test.cpp LIBS ${test_libs} fastrtps fastcdr
  LABELS interop TIMEOUT 240)
add_dependencies(dds_statistics_test fovea)
add_subdirectory(cyclone)
# Issue 11: the observation API against graphs in other processes (domains 200-204).
fovea_add_gtest(observe_test SOURCES observe_test.cpp LIBS ${test_libs} TIMEOUT 180)
add_dependencies(observe_test fovea test_pattern_camera test_image_sink)
# Issue 11: the topic tools (the real fovea binary) against running graphs (domains 205-209).
# Labelled rate: fovea hz is checked against 640x480 stereo at 30 and 100 Hz, a rate the
# sanitizers' slowdown does not let the test camera keep; the sanitizer run leaves it out.
fovea_add_gtest(topic_tools_test SOURCES topic_tools_test.cpp LIBS ${test_libs} ${OpenCV_LIBS} TIMEOUT 300
  LABELS rate)
add_dependencies(topic_tools_test fovea test_pattern_camera test_image_sink test_shifted_image fovea_logpolar zdf)
if(TEST topic_tools_test)  # not in a sanitizer build (fovea_add_gtest)
  set_tests_properties(topic_tools_test PROPERTIES RUN_SERIAL TRUE)
endif()
# fovea bridge end to end: sim_head's graph, the bridge and Foxglove's node client (issue 11 §2).
fovea_add_gtest(bridge_test SOURCES bridge_test.cpp LIBS ${test_libs} TIMEOUT 180)
add_dependencies(bridge_test fovea)
# fovea record and replay: 30 Hz stereo recorded without drops, lockstep replay reproduces the
# joint commands (domains 210-213).
# Labelled rate as well: recording is checked to keep up with 30 Hz stereo.
fovea_add_gtest(replay_test SOURCES replay_test.cpp LIBS ${test_libs} fovea_mcap fovea_msgs LABELS "control;rate" TIMEOUT 600)
add_dependencies(replay_test fovea)
# Its lockstep recording must match the head before the head's first tick: alone, not beside other
# tests' processes on 2 cores (with -j2 under a parallel build it once missed the first ticks).
if(TEST replay_test)  # not in a sanitizer build (fovea_add_gtest)
  set_tests_properties(replay_test PROPERTIES RUN_SERIAL TRUE)
endif()
# Reclaiming what dead Fast DDS processes left in /dev/shm (issue 12 §3): rules on a fake folder,
# then real graph processes, one killed with -9 (domains 196 and 197).
fovea_add_gtest(shm_reclaim_test SOURCES shm_reclaim_test.cpp LIBS ${test_libs} TIMEOUT 180)
add_dependencies(shm_reclaim_test fovea)
# Issue 12 §6: two simulated heads on one domain in their own namespaces, and split into processes
# through a Fast DDS Discovery Server; each scores as when alone (domains 130-134).
fovea_add_gtest(heads_test SOURCES heads_test.cpp LIBS ${test_libs} LABELS loop TIMEOUT 300)
add_dependencies(heads_test fovea)
# Issue 12 §2: a component whose steps keep throwing is re-created in its process
# (restart_after_errors; domains 100-101).
fovea_add_gtest(restart_test SOURCES restart_test.cpp LIBS ${test_libs} TIMEOUT 120)
add_dependencies(restart_test test_pattern_camera test_faulty test_image_sink)
# Issue 12 §2-3: fovea launch (all-or-none start, restart policies, logs) and kill -9 of each
# process of config/sim_tracking.xml (domains 102-105). Whole multi-process graphs: labelled loop,
# and alone, so that nothing else on 2 cores delays the restarts it times or leaves /dev/shm files.
fovea_add_gtest(launch_test SOURCES launch_test.cpp LIBS ${test_libs} TIMEOUT 300 LABELS loop)
add_dependencies(launch_test fovea test_pattern_camera test_faulty test_image_sink)
if(TEST launch_test)  # not in a sanitizer build (fovea_add_gtest)
  set_tests_properties(launch_test PROPERTIES RUN_SERIAL TRUE)
endif()
# DDS Security (issue 12 §5): scripts/make-certs, the tracking graph secured as two processes on
# the system clock, participants without valid credentials (domains 110-111). A whole graph for
# ~25 s on wall-clock time: alone (as realtime_loop_test), and labelled loop.
fovea_add_gtest(security_test SOURCES security_test.cpp LIBS ${test_libs} fovea_msgs TIMEOUT 180 LABELS loop)
add_dependencies(security_test fovea)
if(TEST security_test)  # not in a sanitizer build (fovea_add_gtest)
  set_tests_properties(security_test PROPERTIES RUN_SERIAL TRUE)
endif()
# Malformed samples from a foreign writer (issue 12 §4): the tracking graph's reader ports refuse
# and count them (domain 112).
fovea_add_gtest(malformed_test SOURCES malformed_test.cpp LIBS ${test_libs} fovea_msgs TIMEOUT 180)
add_dependencies(malformed_test fovea)
