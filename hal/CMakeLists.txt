# hal: the head's hardware abstraction (issue #4). Pure C++ cores, no DDS:
#   fovea_hal_core  interfaces, safety layer, stereo calibration and undistortion
#   fovea_hal_sim_core  simulated head (kinematics, renderer, scenarios, servo)
#   fovea_hal_real_core  OpenCV cameras, file cameras, GPIO stepper board

find_package(Threads REQUIRED)

fovea_add_core(hal
  SOURCES core/strings.cpp core/safety.cpp calibration/calibration.cpp
  LIBS ${OpenCV_LIBS} tinyxml2::tinyxml2)
target_include_directories(fovea_hal_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)

fovea_add_gtest(hal_core_test
  SOURCES core/safety_test.cpp
  LIBS fovea_hal_core
  LABELS hal TIMEOUT 60)

fovea_add_core(hal_sim
  SOURCES sim/head_kinematics.cpp sim/eye_renderer.cpp sim/scenario.cpp
          sim/sim_head_motors.cpp sim/sim_stereo_camera.cpp sim/sim_head.cpp
          sim/camera_timing.cpp sim/render_worker.cpp
  LIBS fovea_hal_core Eigen3::Eigen tinyxml2::tinyxml2 ${OpenCV_LIBS})

fovea_add_gtest(hal_sim_test
  SOURCES sim/head_kinematics_test.cpp sim/eye_renderer_test.cpp sim/scenario_test.cpp
          sim/sim_head_motors_test.cpp sim/sim_head_test.cpp sim/camera_timing_test.cpp
  LIBS fovea_hal_sim_core
  LABELS hal TIMEOUT 120)

fovea_add_gtest(hal_calibration_test
  SOURCES calibration/calibration_test.cpp
  LIBS fovea_hal_core fovea_hal_sim_core
  LABELS hal TIMEOUT 120)

fovea_add_core(hal_real
  SOURCES real/step_planner.cpp real/gpiod_lines.cpp real/fake_gpio_lines.cpp
          real/gpio_head_motors.cpp real/capture_stereo_camera.cpp
  LIBS fovea_hal_core PkgConfig::GPIOD Threads::Threads ${OpenCV_LIBS})

fovea_add_gtest(hal_real_test
  SOURCES real/step_planner_test.cpp real/gpio_head_motors_test.cpp
          real/capture_stereo_camera_test.cpp
  LIBS fovea_hal_real_core
  LABELS hal TIMEOUT 120)

fovea_add_gtest(hal_conformance_test
  SOURCES conformance/stereo_camera_conformance_test.cpp conformance/head_motors_conformance_test.cpp
  LIBS fovea_hal_sim_core fovea_hal_real_core
  LABELS hal TIMEOUT 120)

# The randomised scenario suite (issue 10): its generator, and a test that the simulator loads
# what it writes (which needs the scenario format of issue 10 section 1).
fovea_add_core(hal_sim_suite SOURCES sim/scenario_suite.cpp LIBS fovea_hal_sim_core)
fovea_add_gtest(scenario_suite_test SOURCES sim/scenario_suite_test.cpp
  LIBS fovea_hal_sim_suite_core tinyxml2::tinyxml2 LABELS hal TIMEOUT 120)
fovea_add_gtest(scenario_suite_load_test SOURCES sim/scenario_suite_load_test.cpp
  LIBS fovea_hal_sim_suite_core LABELS hal TIMEOUT 120)

if(FOVEA_BUILD_BENCH)
  fovea_add_bench(hal_render_bench
    SOURCES sim/eye_renderer_bench.cpp
    LIBS fovea_hal_sim_core)
endif()

# Component plug-ins: the simulated and the real head behind the same ports.
fovea_add_plugin(sim_head SOURCES plugins/sim_head_component.cpp LIBS fovea_hal_sim_core)
fovea_add_plugin(real_head SOURCES plugins/real_head_component.cpp LIBS fovea_hal_real_core)
