# The fovea runtime: the only place that knows Fast DDS. Components link it for the API headers.
add_library(fovea_runtime SHARED
  src/params.cpp
  src/graph.cpp
  src/validate.cpp
  src/loader.cpp
  src/clock.cpp
  src/dds.cpp
  src/runner.cpp)
target_compile_options(fovea_runtime PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fovea_runtime
  PUBLIC fovea_msgs nlohmann_json::nlohmann_json
  PRIVATE tinyxml2::tinyxml2 fastrtps fastcdr ${CMAKE_DL_LIBS})

add_executable(fovea cli/main.cpp cli/commands.cpp cli/calibrate.cpp cli/status.cpp cli/experiment.cpp)
target_compile_options(fovea PRIVATE ${FOVEA_WARNINGS})
# The CLI is part of the runtime: its status command reads fovea/status through the runtime's DDS layer.
target_include_directories(fovea PRIVATE ${CLI11_INCLUDE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/cli ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(fovea PRIVATE fovea_runtime fovea_hal_core fovea_disparity_core
  fovea_hal_sim_suite_core fovea_evaluator_core fastrtps fastcdr)
