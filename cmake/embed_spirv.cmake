# Compiles GLSL compute shaders to SPIR-V at build time and embeds the words in a C++ source,
# so no .spv file is committed or looked up at run time.
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

# penumbra_embed_shaders(TARGET name SOURCES a.comp b.comp INCLUDE_DIR dir)
function(penumbra_embed_shaders)
  cmake_parse_arguments(ARG "" "TARGET;INCLUDE_DIR" "SOURCES;DEPENDS" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/spirv)
  file(MAKE_DIRECTORY ${out_dir})
  set(generated)
  foreach(src ${ARG_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    set(spv ${out_dir}/${name}.spv)
    set(cpp ${out_dir}/${name}_spv.cpp)
    add_custom_command(
      OUTPUT ${cpp}
      COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.1 -I${ARG_INCLUDE_DIR} -o ${spv}
              ${CMAKE_CURRENT_SOURCE_DIR}/${src}
      COMMAND ${CMAKE_COMMAND} -DSPV=${spv} -DOUT=${cpp} -DNAME=${name}
              -P ${PROJECT_SOURCE_DIR}/cmake/spirv_to_cpp.cmake
      DEPENDS ${src} ${ARG_DEPENDS} ${PROJECT_SOURCE_DIR}/cmake/spirv_to_cpp.cmake
      COMMENT "glslang ${src}"
      VERBATIM)
    list(APPEND generated ${cpp})
  endforeach()
  add_library(${ARG_TARGET} STATIC ${generated})
endfunction()
