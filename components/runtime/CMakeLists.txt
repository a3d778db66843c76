add_library(helimap_runtime STATIC src/component.cpp src/files.cpp)
target_include_directories(helimap_runtime PUBLIC include)
target_link_libraries(helimap_runtime PUBLIC helimap_dds helimap_config)
target_compile_options(helimap_runtime PRIVATE ${HELIMAP_WARNINGS})
