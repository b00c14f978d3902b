# `penumbra`: the command line (render, info, ...).
add_executable(penumbra main.cpp mie_command.cpp)
target_link_libraries(penumbra PRIVATE penumbra::render penumbra::scene penumbra::image penumbra::protocol penumbra::mie penumbra::warnings)
set_target_properties(penumbra PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
