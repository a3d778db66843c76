add_library(helimap_tools STATIC src/tools.cpp)
target_include_directories(helimap_tools PUBLIC include)
target_link_libraries(helimap_tools PUBLIC helimap_core helimap_runtime helimap_map_merger)
target_compile_options(helimap_tools PRIVATE ${HELIMAP_WARNINGS})
