# libFuzzer targets for the loaders that read what users write (issue 12 §4): the graph loader,
# the scenario loader and the calibration reader. Built only with -DFOVEA_FUZZ=ON and clang, in a
# tree of their own (scripts/fuzz), from just the sources they need: the loaders and what they
# call are instrumented (-fsanitize=fuzzer-no-link,address,undefined); OpenCV, tinyxml2 and the
# standard library are Debian's, uninstrumented (ASan still sees their heap through malloc).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FOVEA_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

set(fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
               -fno-sanitize=alignment -fno-omit-frame-pointer -g -O1)

add_library(fovea_fuzz_graph STATIC ${PROJECT_SOURCE_DIR}/runtime/src/graph.cpp)
target_include_directories(fovea_fuzz_graph PUBLIC ${PROJECT_SOURCE_DIR}/runtime/include)
target_link_libraries(fovea_fuzz_graph PUBLIC tinyxml2::tinyxml2)

add_library(fovea_fuzz_hal STATIC
  ${PROJECT_SOURCE_DIR}/hal/core/strings.cpp
  ${PROJECT_SOURCE_DIR}/hal/core/safety.cpp
  ${PROJECT_SOURCE_DIR}/hal/calibration/calibration.cpp
  ${PROJECT_SOURCE_DIR}/hal/sim/scenario.cpp
  ${PROJECT_SOURCE_DIR}/hal/sim/sim_head_motors.cpp
  ${PROJECT_SOURCE_DIR}/hal/sim/head_kinematics.cpp)
target_include_directories(fovea_fuzz_hal PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/hal/include)
target_link_libraries(fovea_fuzz_hal PUBLIC tinyxml2::tinyxml2 Eigen3::Eigen ${OpenCV_LIBS})

foreach(lib fovea_fuzz_graph fovea_fuzz_hal)
  target_compile_options(${lib} PRIVATE ${FOVEA_WARNINGS} ${fuzz_flags})
endforeach()

# fovea_add_fuzzer(NAME SOURCE LIB): bin/NAME, a libFuzzer executable.
function(fovea_add_fuzzer name source lib)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE ${FOVEA_WARNINGS} ${fuzz_flags})
  target_compile_definitions(${name} PRIVATE FOVEA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${lib})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

fovea_add_fuzzer(graph_fuzz graph_fuzz.cpp fovea_fuzz_graph)
fovea_add_fuzzer(scenario_fuzz scenario_fuzz.cpp fovea_fuzz_hal)
fovea_add_fuzzer(calibration_fuzz calibration_fuzz.cpp fovea_fuzz_hal)
