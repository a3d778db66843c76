# Pictures of maps and of local-window frames (PNG through libpng).
find_package(PNG REQUIRED)
add_library(helimap_render STATIC src/image.cpp)
target_include_directories(helimap_render PUBLIC include)
target_link_libraries(helimap_render PUBLIC helimap_core helimap_io PRIVATE PNG::PNG)
target_compile_options(helimap_render PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_render render)
