# The fovea command: the application above the libraries, and the one place that combines the
# runtime, component cores and the HAL (the runtime library itself knows no component and no HAL).
# status.cpp still reads fovea/status through the runtime's internal DDS layer (runtime/src).
add_executable(fovea main.cpp commands.cpp calibrate.cpp status.cpp experiment.cpp shm_clean.cpp)
target_compile_options(fovea PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea PRIVATE ${CLI11_INCLUDE_DIR} ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/runtime/src)
target_link_libraries(fovea PRIVATE fovea_runtime fovea_hal_core fovea_disparity_core
  fovea_hal_sim_suite_core fovea_evaluator_core fastrtps fastcdr)
