add_library(helimap_config STATIC src/schema.cpp src/core_options.cpp)
target_include_directories(helimap_config PUBLIC include)
target_link_libraries(helimap_config PUBLIC helimap_core PRIVATE yaml-cpp)
target_compile_options(helimap_config PRIVATE ${HELIMAP_WARNINGS})
