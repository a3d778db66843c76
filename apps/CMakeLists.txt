# One short main per process, and the tools. Every executable is an app
# (cmake/HelimapLayers.cmake): the top layer.
function(helimap_app name)
  cmake_parse_arguments(A "" "" "SOURCES;LINKS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LINKS})
  target_compile_options(${name} PRIVATE ${HELIMAP_WARNINGS})
  helimap_layer(${name} app)
endfunction()

foreach(app scanner_driver nav_source local_mapper global_mapper map_merger map_replica planner position_fix)
  string(REPLACE "_" "-" exe "helimap-${app}")
  helimap_app(${exe} SOURCES ${app}_main.cpp LINKS helimap_${app})
endforeach()
helimap_app(helimap-ground SOURCES ground_main.cpp LINKS helimap_ground_station)

# the launcher: a pure mission plan (library, unit-tested), the supervisor and its main
add_library(helimap_launch STATIC launch/mission.cpp)
target_include_directories(helimap_launch PUBLIC launch)
target_link_libraries(helimap_launch PRIVATE helimap_schema yaml-cpp)
target_compile_options(helimap_launch PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_launch applib)
helimap_app(helimap-launch SOURCES launch/launch_main.cpp launch/supervisor.cpp LINKS helimap_launch helimap_dds)

# the deployment's PKI (docs/security.md): a script, next to the executables so that
# helimap-launch finds it in its own folder
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/bin/helimap-pki
  COMMAND ${CMAKE_COMMAND} -E copy ${PROJECT_SOURCE_DIR}/scripts/helimap-pki ${CMAKE_BINARY_DIR}/bin/helimap-pki
  DEPENDS ${PROJECT_SOURCE_DIR}/scripts/helimap-pki VERBATIM)
add_custom_target(helimap-pki ALL DEPENDS ${CMAKE_BINARY_DIR}/bin/helimap-pki)
add_dependencies(helimap-launch helimap-pki)

if(HELIMAP_BUILD_BENCH)
  find_package(octomap REQUIRED)
  helimap_app(helimap-bench SOURCES bench_main.cpp LINKS helimap_options helimap_core helimap_replay ${OCTOMAP_LIBRARIES})
  target_include_directories(helimap-bench SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  target_compile_definitions(helimap-bench PRIVATE HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

helimap_app(helimap-replay SOURCES replay_main.cpp replay_mcap.cpp LINKS helimap_replay helimap_options helimap_io helimap_render
  helimap_introspect helimap_mcap helimap_runtime)
helimap_app(helimap-sim-capture SOURCES sim_capture_main.cpp LINKS helimap_replay helimap_options helimap_io)
helimap_app(helimap-mapctl SOURCES mapctl_main.cpp mapctl_report.cpp
            LINKS helimap_io helimap_interchange helimap_render helimap_options helimap_live helimap_runtime)
helimap_app(helimap-container SOURCES container_main.cpp
            LINKS helimap_scanner_driver helimap_nav_source helimap_local_mapper helimap_global_mapper helimap_map_merger
                  helimap_map_replica helimap_planner helimap_ground_station helimap_position_fix)
# The user guide's example of a planner asking the live map (run by tests/integration/test_live.cpp).
helimap_app(helimap-example-live-query SOURCES ${PROJECT_SOURCE_DIR}/examples/live_query.cpp LINKS helimap_live)
# ros2 topic in spirit, for every helimap topic (docs/topic-tool.md)
helimap_app(helimap-topic SOURCES topic_main.cpp LINKS helimap_introspect helimap_io)
# helimap-record: the IDL text goes into each recording as its schema
file(READ ${PROJECT_SOURCE_DIR}/idl/helimap.idl _helimap_idl)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/generated/helimap_idl_text.inc "R\"HELIMAPIDL(${_helimap_idl})HELIMAPIDL\"\n")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/idl/helimap.idl)
helimap_app(helimap-record SOURCES record_main.cpp LINKS helimap_introspect helimap_mcap helimap_runtime)
target_include_directories(helimap-record PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
# The thesis' results on helimap's pipeline (docs/thesis-reproduction.md): the scene and the
# missions (header only) shared by helimap-thesis and the thesis tests
add_library(helimap_thesis_setup INTERFACE)
target_include_directories(helimap_thesis_setup INTERFACE thesis)
helimap_layer(helimap_thesis_setup applib)
target_link_libraries(helimap_thesis_setup INTERFACE helimap_replay helimap_local_mapper helimap_global_mapper
                                                     helimap_options)
helimap_app(helimap-thesis SOURCES thesis_main.cpp LINKS helimap_thesis_setup helimap_render)
target_compile_definitions(helimap-thesis PRIVATE HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
