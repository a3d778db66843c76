# Pure core: the standard library and Eigen only. No DDS, YAML or I/O headers
# are reachable from here (the target links nothing else).
add_library(helimap_core STATIC
  src/geometry.cpp
  src/local_map.cpp
  src/kd_tree.cpp
  src/map_codec.cpp
  src/protocol.cpp
  src/world.cpp
  src/flight.cpp
  src/rangefinder.cpp
  src/lock_arbiter.cpp
  src/shared_map.cpp
  src/nav_log.cpp
  src/planner.cpp
  src/shared_map_codec.cpp
  src/window_frame.cpp
  src/pipeline.cpp
  src/delta_client.cpp
  src/input_checks.cpp
  src/map_query.cpp
  src/map_replica.cpp
  src/prior_verify.cpp
  src/link_budget.cpp
  src/journal.cpp
  src/merger_ha.cpp
  src/position_fix.cpp)
target_include_directories(helimap_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(helimap_core PUBLIC Eigen3::Eigen)
target_compile_options(helimap_core PRIVATE ${HELIMAP_WARNINGS})
set_target_properties(helimap_core PROPERTIES EXPORT_NAME core)
helimap_layer(helimap_core core)
# The hot paths (ray traversal, window moves, the kd-tree) are built with -O3
# whatever the build type's level: the loops there are meant to vectorize.
if(NOT CMAKE_BUILD_TYPE STREQUAL "Debug")
  set_source_files_properties(src/local_map.cpp src/kd_tree.cpp PROPERTIES COMPILE_OPTIONS "-O3")
endif()
