# The generated C is compiled once, into this static library; only the DDS
# adapters (components/dds and the process components) link it.
idlc_generate(TARGET helimap_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/helimap.idl DEFAULT_EXTENSIBILITY final)
add_library(helimap_msgs STATIC ${CMAKE_CURRENT_SOURCE_DIR}/msgs_anchor.c)
target_link_libraries(helimap_msgs PRIVATE helimap_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(helimap_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(helimap_msgs PROPERTIES POSITION_INDEPENDENT_CODE ON)
