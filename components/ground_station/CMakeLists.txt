add_library(helimap_ground_station STATIC src/ground_station.cpp)
target_include_directories(helimap_ground_station PUBLIC include)
target_link_libraries(helimap_ground_station PUBLIC helimap_web helimap_live helimap_runtime helimap_core helimap_io)
target_compile_options(helimap_ground_station PRIVATE ${HELIMAP_WARNINGS})
# the page, found in the source tree when run from a build, else installed beside the binaries
target_compile_definitions(helimap_ground_station PRIVATE HELIMAP_WEB_SOURCE_DIR="${PROJECT_SOURCE_DIR}/web"
                                                          HELIMAP_WEB_INSTALL_DIR="${CMAKE_INSTALL_PREFIX}/share/helimap/web")
helimap_layer(helimap_ground_station process)
