# The generated C is compiled once, into this static library; only the DDS
# adapters (components/dds and the process components) link it.
idlc_generate(TARGET helimap_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/helimap.idl DEFAULT_EXTENSIBILITY final)
add_library(helimap_msgs STATIC ${CMAKE_CURRENT_SOURCE_DIR}/msgs_anchor.c)
target_link_libraries(helimap_msgs PRIVATE $<BUILD_INTERFACE:helimap_idl> PUBLIC CycloneDDS::ddsc)
# installed: the generated header (and the member lists) in include/helimap/msgs
target_include_directories(helimap_msgs PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>
                                               $<INSTALL_INTERFACE:include/helimap/msgs>)
set_target_properties(helimap_msgs PROPERTIES EXPORT_NAME msgs)
set_target_properties(helimap_msgs PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The member lists of every struct, for helimap::introspect (libs/introspect):
# written from the IDL at build time, so the description cannot drift from it.
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/helimap_reflect.inc
  COMMAND ${CMAKE_COMMAND} -DIDL=${CMAKE_CURRENT_SOURCE_DIR}/helimap.idl -DOUT=${CMAKE_CURRENT_BINARY_DIR}/helimap_reflect.inc
          -P ${PROJECT_SOURCE_DIR}/cmake/HelimapReflect.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/helimap.idl ${PROJECT_SOURCE_DIR}/cmake/HelimapReflect.cmake
  COMMENT "Describing the IDL types (helimap_reflect.inc)" VERBATIM)
add_custom_target(helimap_reflect DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/helimap_reflect.inc)
