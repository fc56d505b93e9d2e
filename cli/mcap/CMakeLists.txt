# MCAP files (record and replay): a pure library, no DDS. zstd and lz4 from Debian.
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
add_library(fovea_mcap STATIC crc32.cpp writer.cpp reader.cpp)
target_compile_options(fovea_mcap PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea_mcap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(fovea_mcap PRIVATE PkgConfig::ZSTD PkgConfig::LZ4)
if(FOVEA_BUILD_BENCH)
  # What fovea record's writer thread costs per 640x480 stereo frame, and the file size per minute.
  fovea_add_bench(mcap_bench SOURCES mcap_bench.cpp
    LIBS fovea_mcap fovea_foxglove_images fovea_msgs ${OpenCV_LIBS})
endif()
