# Build helpers shared by every folder.

# Warnings are errors on our own code only (generated IDL code is built without -Werror).
set(FOVEA_WARNINGS -Wall -Wextra -Werror)
if(FOVEA_SANITIZE)
  # GCC 12 reports maybe-uninitialized false positives inside libstdc++ (std::regex, std::function)
  # when instrumenting; the release build keeps the warning.
  list(APPEND FOVEA_WARNINGS -Wno-maybe-uninitialized)
  # Fast DDS hands out loans of plain samples at a 4-byte offset inside its data-sharing payloads
  # (after the CDR encapsulation header), so 8-byte-aligned message types are read and written at
  # 4-byte alignment: fine on x86-64 and ARMv8 for plain loads and stores, but UBSan's alignment
  # check flags every access. It is left out; every other UBSan check stays.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=alignment -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# fovea_add_core(NAME SOURCES ... [LIBS ...]): a component's or HAL's pure core, a static library
# named fovea_<NAME>_core that knows nothing of DDS.
function(fovea_add_core name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  add_library(fovea_${name}_core STATIC ${A_SOURCES})
  target_compile_options(fovea_${name}_core PRIVATE ${FOVEA_WARNINGS})
  target_include_directories(fovea_${name}_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(fovea_${name}_core PUBLIC ${A_LIBS})
endfunction()

# fovea_add_plugin(NAME SOURCES ... [LIBS ...]): a component plug-in, a MODULE library
# lib<NAME>.so in lib/fovea/plugins, loaded with dlopen by the runtime.
function(fovea_add_plugin name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  add_library(${name} MODULE ${A_SOURCES})
  target_compile_options(${name} PRIVATE ${FOVEA_WARNINGS})
  target_link_libraries(${name} PRIVATE fovea_runtime ${A_LIBS})
  set_target_properties(${name} PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${FOVEA_PLUGIN_DIR}
    PREFIX "lib"
    CXX_VISIBILITY_PRESET hidden)
  set_property(GLOBAL APPEND PROPERTY FOVEA_PLUGINS ${name})
endfunction()

# fovea_add_test_plugin(NAME SOURCES ... [LIBS ...]): a plug-in only the tests load, built into
# lib/fovea/test-plugins so a user's `fovea plugins` lists only real ones. The tests reach it
# through FOVEA_PLUGIN_PATH (the CLI) or test::load_plugins (the loader).
function(fovea_add_test_plugin name)
  fovea_add_plugin(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib/fovea/test-plugins)
endfunction()

# fovea_add_gtest(NAME SOURCES ... [LIBS ...] [LABELS ...]): a GoogleTest executable run by ctest.
#
# Tests labelled `loop` (whole graphs closed over DDS for many seconds) or `rate` (a stream checked
# at its frame rate) are not built in a sanitizer build: the 2-3x slowdown changes what they
# measure, and their code runs sanitized in the unit and pipeline tests. The executable is still
# defined (excluded from `all`) so that add_dependencies() on it holds.
function(fovea_add_gtest name)
  cmake_parse_arguments(A "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  set(skip FALSE)
  if(FOVEA_SANITIZE AND ("loop" IN_LIST A_LABELS OR "rate" IN_LIST A_LABELS))
    set(skip TRUE)
  endif()
  if(skip)
    add_executable(${name} EXCLUDE_FROM_ALL ${A_SOURCES})
  else()
    add_executable(${name} ${A_SOURCES})
  endif()
  target_compile_options(${name} PRIVATE ${FOVEA_WARNINGS})
  target_link_libraries(${name} PRIVATE GTest::gtest GTest::gtest_main ${A_LIBS})
  target_compile_definitions(${name} PRIVATE
    FOVEA_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FOVEA_BINARY_DIR="${PROJECT_BINARY_DIR}"
    FOVEA_OPENCV_DATA="/usr/share/doc/opencv-doc/examples/data")
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 300)
  endif()
  if(NOT skip)
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES TIMEOUT ${A_TIMEOUT} LABELS "${A_LABELS}")
  endif()
endfunction()

# fovea_add_bench(NAME SOURCES ... [LIBS ...]): a Google Benchmark executable in bin/.
function(fovea_add_bench name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_compile_options(${name} PRIVATE ${FOVEA_WARNINGS})
  target_link_libraries(${name} PRIVATE benchmark::benchmark ${A_LIBS})
  target_compile_definitions(${name} PRIVATE
    FOVEA_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FOVEA_OPENCV_DATA="/usr/share/doc/opencv-doc/examples/data")
endfunction()
