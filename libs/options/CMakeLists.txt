# describe() of the core's option structs, and the loaders of the external
# YAML formats (calibration, world, flight plan).
add_library(helimap_options STATIC src/core_options.cpp)
target_include_directories(helimap_options PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(helimap_options PUBLIC helimap_core helimap_schema PRIVATE yaml-cpp)
target_compile_options(helimap_options PRIVATE ${HELIMAP_WARNINGS})
set_target_properties(helimap_options PROPERTIES EXPORT_NAME options)
helimap_layer(helimap_options options)
