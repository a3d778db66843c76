# The generic options schema: typed fields, ranges, YAML files and --set
# overrides, with errors naming the file and key. Knows nothing of the core.
add_library(helimap_schema STATIC src/schema.cpp)
target_include_directories(helimap_schema PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(helimap_schema PRIVATE yaml-cpp)
target_compile_options(helimap_schema PRIVATE ${HELIMAP_WARNINGS})
set_target_properties(helimap_schema PROPERTIES EXPORT_NAME schema)
helimap_layer(helimap_schema schema)
