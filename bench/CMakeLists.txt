# Benchmarks: commands that print their figures (not timed tests).
set(bench_plugin_dir ${CMAKE_BINARY_DIR}/lib/fovea/bench-plugins)
foreach(p bench_image_source bench_image_sink)
  add_library(${p} MODULE plugins/${p}.cpp)
  target_compile_options(${p} PRIVATE ${FOVEA_WARNINGS})
  target_link_libraries(${p} PRIVATE fovea_runtime)
  set_target_properties(${p} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${bench_plugin_dir} CXX_VISIBILITY_PRESET hidden)
endforeach()
# The vision benchmark's head: pre-rendered pairs out, answering commands timed.
add_library(bench_frame_player MODULE plugins/bench_frame_player.cpp)
target_compile_options(bench_frame_player PRIVATE ${FOVEA_WARNINGS})
target_include_directories(bench_frame_player PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_frame_player PRIVATE fovea_runtime fovea_hal_sim_core)
set_target_properties(bench_frame_player PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${bench_plugin_dir} CXX_VISIBILITY_PRESET hidden)

add_executable(transport_bench transport_bench.cpp)
target_compile_options(transport_bench PRIVATE ${FOVEA_WARNINGS})
target_compile_definitions(transport_bench PRIVATE FOVEA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(transport_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(transport_bench PRIVATE fovea_msgs fastrtps fastcdr nlohmann_json::nlohmann_json)
add_dependencies(transport_bench fovea bench_image_source bench_image_sink)

# Per-frame cost of the control components' cores (zdf, optical_flow, centroid, tracker, vergence).
fovea_add_bench(control_bench
  SOURCES control_bench.cpp
  LIBS fovea_zdf_core fovea_optical_flow_core fovea_centroid_core fovea_tracker_core fovea_vergence_core
       fovea_lowpass_core fovea_disparity_core fovea_patch_tracker_core fovea_hal_sim_core)
