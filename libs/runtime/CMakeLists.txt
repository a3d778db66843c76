# The component base, the process runner and the container host.
add_library(helimap_runtime STATIC src/component.cpp)
target_include_directories(helimap_runtime PUBLIC include)
target_link_libraries(helimap_runtime PUBLIC helimap_dds helimap_schema helimap_io)
target_compile_options(helimap_runtime PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_runtime runtime)
