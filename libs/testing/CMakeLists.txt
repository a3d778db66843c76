# The harness for testing a system with helimap in it over DDS (docs/testing.md):
# processes, private network, missions, topic waits, maps through the live map,
# faults. Installed as helimap::testing; helimap's own integration tests use it.
add_library(helimap_testing STATIC src/harness.cpp)
target_include_directories(helimap_testing PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                  $<INSTALL_INTERFACE:include>)
target_link_libraries(helimap_testing PUBLIC helimap_dds helimap_introspect helimap_core PRIVATE helimap_live)
target_compile_options(helimap_testing PRIVATE ${HELIMAP_WARNINGS})
set_target_properties(helimap_testing PROPERTIES EXPORT_NAME testing)
helimap_layer(helimap_testing testing)
