add_subdirectory(scene)
add_subdirectory(image)
add_subdirectory(reference)
add_subdirectory(render)
