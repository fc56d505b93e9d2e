# The fovea command: the application above the libraries, and the one place that combines the
# runtime, component cores and the HAL (the runtime library itself knows no component and no HAL).
# It sees DDS only through the runtime's public headers (fovea/observe.hpp for the topic tools).
add_executable(fovea main.cpp commands.cpp calibrate.cpp status.cpp experiment.cpp
  topics.cpp echo.cpp hz.cpp view.cpp bridge.cpp record.cpp replay.cpp
  shm_clean.cpp launch.cpp soak.cpp crash_report.cpp)
target_compile_options(fovea PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea PRIVATE ${CLI11_INCLUDE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fovea PRIVATE fovea_runtime fovea_hal_core fovea_disparity_core
  fovea_hal_sim_suite_core fovea_evaluator_core fovea_logpolar_core fovea_foxglove_server
  fovea_foxglove_images fovea_mcap fovea_plot_core)
add_subdirectory(foxglove)
add_subdirectory(mcap)
