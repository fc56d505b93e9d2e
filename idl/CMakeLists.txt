# IDL message types. C++ is generated at build time by fastddsgen (with -typeobject, so DDS tools
# can discover the types at run time) into one shared library, fovea_msgs. Nothing generated is committed.
find_program(FASTDDSGEN fastddsgen REQUIRED)

set(FOVEA_IDL_FILES common image vision control system sim)
set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen/fovea/msg)
set(idl_dir ${CMAKE_CURRENT_SOURCE_DIR}/fovea/msg)
file(MAKE_DIRECTORY ${gen_dir})

# One fastddsgen run for every file, with a temporary folder of this tree's own. Run once per file,
# ninja -j2 ran two at a time, and they raced: a file that includes common.idl also writes
# common.{h,cxx,...} (truncating them while the other run wrote them), and each run preprocesses
# into TEMP/<file>.idl.cc, by default in /tmp, shared with every other build on the machine (an
# ASan build once read an empty common.idl: "mismatched input '<EOF>'").
set(generated)
set(idl_paths)
foreach(f ${FOVEA_IDL_FILES})
  list(APPEND idl_paths ${idl_dir}/${f}.idl)
  list(APPEND generated ${gen_dir}/${f}.h ${gen_dir}/${f}.cxx
                        ${gen_dir}/${f}PubSubTypes.h ${gen_dir}/${f}PubSubTypes.cxx
                        ${gen_dir}/${f}TypeObject.h ${gen_dir}/${f}TypeObject.cxx)
endforeach()
set(gen_tmp ${CMAKE_CURRENT_BINARY_DIR}/gen-tmp)
string(REPLACE ";" " " idl_names "${FOVEA_IDL_FILES}")
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_tmp}
  COMMAND ${FASTDDSGEN} -typeobject -replace -t ${gen_tmp} -d ${gen_dir} -I ${idl_dir} ${idl_paths}
  # fastddsgen exits 0 on some parse errors; the missing outputs then fail the build.
  DEPENDS ${idl_paths}
  COMMENT "fastddsgen ${idl_names}"
  VERBATIM)

add_library(fovea_msgs SHARED ${generated} registry.cpp cdr.cpp validate.cpp)
target_include_directories(fovea_msgs PUBLIC
  ${CMAKE_CURRENT_BINARY_DIR}/gen
  ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fovea_msgs PUBLIC fastrtps fastcdr)
# registry.cpp and cdr.cpp are ours and warning-clean; the generated files are not ours to fix.
set_source_files_properties(registry.cpp cdr.cpp validate.cpp PROPERTIES COMPILE_OPTIONS "${FOVEA_WARNINGS}")
