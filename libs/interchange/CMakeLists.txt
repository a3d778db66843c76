# PLY and OctoMap .bt (written by liboctomap; read by our own validating parser).
find_package(octomap REQUIRED)
add_library(helimap_interchange STATIC src/interchange.cpp)
target_include_directories(helimap_interchange PUBLIC include)
target_include_directories(helimap_interchange SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(helimap_interchange PUBLIC helimap_core helimap_io PRIVATE ${OCTOMAP_LIBRARIES})
target_compile_options(helimap_interchange PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_interchange interchange)
