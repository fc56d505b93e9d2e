find_package(OpenSSL REQUIRED)  # DDS Security: credentials checked before Fast DDS reads them
# The fovea runtime: the only place that knows Fast DDS. Components link it for the API headers.
add_library(fovea_runtime SHARED
  src/params.cpp
  src/graph.cpp
  src/access.cpp
  src/validate.cpp
  src/loader.cpp
  src/clock.cpp
  src/dds.cpp
  src/runner.cpp
  src/observe.cpp
  src/observe_types.cpp
  src/shm_reclaim.cpp
  src/pool_pins.cpp
  src/security.cpp)
target_compile_options(fovea_runtime PRIVATE ${FOVEA_WARNINGS})
target_include_directories(fovea_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fovea_runtime
  PUBLIC fovea_msgs nlohmann_json::nlohmann_json
  PRIVATE tinyxml2::tinyxml2 fastrtps fastcdr OpenSSL::Crypto ${CMAKE_DL_LIBS})
