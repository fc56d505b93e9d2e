cmake_minimum_required(VERSION 3.25)
project(fovea VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(FOVEA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FOVEA_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(FOVEA_FUZZ "Build only the libFuzzer targets of tests/fuzz and the loaders they fuzz (clang)" OFF)

# Everything lands in build/bin and build/lib so the CLI finds its plug-ins
# relative to its own path (bin/../lib/fovea/plugins), with no environment variable.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(FOVEA_PLUGIN_DIR ${CMAKE_BINARY_DIR}/lib/fovea/plugins)
set(CMAKE_BUILD_RPATH ${CMAKE_BINARY_DIR}/lib)

find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tinyxml2 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod>=1.6)
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)

include(cmake/fovea.cmake)
enable_testing()

# A fuzzing tree holds the fuzz targets and the few sources they need, nothing else (scripts/fuzz).
if(FOVEA_FUZZ)
  add_subdirectory(tests/fuzz)
  return()
endif()

add_subdirectory(idl)
add_subdirectory(runtime)
add_subdirectory(components)
add_subdirectory(hal)
add_subdirectory(cli)
add_subdirectory(tests)
if(FOVEA_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Plug-ins are loaded at run time, so building the CLI builds them too.
get_property(fovea_plugins GLOBAL PROPERTY FOVEA_PLUGINS)
if(fovea_plugins)
  add_dependencies(fovea ${fovea_plugins})
endif()
