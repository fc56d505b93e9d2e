# Cyclone DDS interop (issue 11 §4): fovea's IDL through Cyclone's idlc, a C program on Cyclone's
# API, and the test that runs it against a fovea graph. idlc reads all six fovea IDL files as they
# are; their structs carry no extensibility annotation, and `final` is said here (idlc's default
# today, and what Fast DDS 2.9 uses: plain XCDR1 structs) so that a change of idlc's default cannot
# silently make the types appendable.
find_package(CycloneDDS REQUIRED)
enable_language(C)

set(idl_dir ${PROJECT_SOURCE_DIR}/idl/fovea/msg)
idlc_generate(TARGET fovea_cyclone_msgs
  FILES ${idl_dir}/common.idl ${idl_dir}/control.idl ${idl_dir}/image.idl ${idl_dir}/vision.idl
  INCLUDES ${idl_dir}
  DEFAULT_EXTENSIBILITY final)

add_executable(cyclone_interop cyclone_interop.c)
target_link_libraries(cyclone_interop PRIVATE fovea_cyclone_msgs CycloneDDS::ddsc m)
target_compile_options(cyclone_interop PRIVATE -Wall -Wextra -Werror)
set_target_properties(cyclone_interop PROPERTIES C_STANDARD 11)

fovea_add_gtest(cyclone_interop_test SOURCES cyclone_interop_test.cpp LIBS fovea_runtime
  LABELS interop TIMEOUT 240)
target_include_directories(cyclone_interop_test PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(cyclone_interop_test PRIVATE
  CYCLONE_INTEROP_BIN="$<TARGET_FILE:cyclone_interop>")
# The graph's plug-ins (the test loads them, not the fovea command).
add_dependencies(cyclone_interop_test cyclone_interop sim_head fovea_logpolar fovea_disparity)
