# The live map over DDS: query client and server, snapshot server, replica client.
add_library(helimap_live STATIC src/live.cpp)
target_include_directories(helimap_live PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(helimap_live PROPERTIES EXPORT_NAME live)
target_link_libraries(helimap_live PUBLIC helimap_dds helimap_core)
target_compile_options(helimap_live PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_live live)
