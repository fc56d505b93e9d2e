# Foxglove live (issue 11 §2): the WebSocket protocol server and the image conversion, both pure
# (no DDS), unit tested against Foxglove's own node client and deserialiser (tests/node).
find_package(Threads REQUIRED)
# WebSocket++ 0.8.2 (Debian 12) does not compile as C++20 (template-id constructors), so the
# server is its own C++17 library behind a header that both standards read.
add_library(fovea_foxglove_server STATIC server.cpp)
set_target_properties(fovea_foxglove_server PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_compile_options(fovea_foxglove_server PRIVATE ${FOVEA_WARNINGS})
# On standalone Asio (Debian's libasio-dev), not Boost.
target_compile_definitions(fovea_foxglove_server PRIVATE ASIO_STANDALONE)
target_include_directories(fovea_foxglove_server PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(fovea_foxglove_server PRIVATE nlohmann_json::nlohmann_json Threads::Threads)

add_library(fovea_foxglove_images STATIC images.cpp)
target_compile_options(fovea_foxglove_images PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea_foxglove_images PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(fovea_foxglove_images PUBLIC fovea_msgs PRIVATE opencv_core opencv_imgcodecs)

fovea_add_gtest(foxglove_images_test SOURCES images_test.cpp
  LIBS fovea_foxglove_images nlohmann_json::nlohmann_json ${OpenCV_LIBS})
fovea_add_gtest(foxglove_server_test SOURCES server_test.cpp
  LIBS fovea_foxglove_server nlohmann_json::nlohmann_json Threads::Threads)
