# Every IDL type described once, from the IDL (cmake/HelimapReflect.cmake), and
# generic JSON / text / YAML on top; the helimap topics as data. For the tools
# that work on any topic (helimap-topic); no process links it.
add_library(helimap_introspect STATIC src/introspect.cpp src/topics.cpp)
target_include_directories(helimap_introspect PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                     $<INSTALL_INTERFACE:include>)
set_target_properties(helimap_introspect PROPERTIES EXPORT_NAME introspect)
target_link_libraries(helimap_introspect PUBLIC helimap_dds yaml-cpp PRIVATE helimap_schema)
target_compile_options(helimap_introspect PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_introspect introspect)
add_dependencies(helimap_introspect helimap_reflect)
