# Integration tests: real processes over Cyclone DDS on loopback, each test
# case in its own network namespace (see test_main.cpp) and DDS domain.
add_executable(helimap-test-probe probe_main.cpp)
target_link_libraries(helimap-test-probe PRIVATE helimap_dds)
helimap_layer(helimap-test-probe test)
target_compile_options(helimap-test-probe PRIVATE ${HELIMAP_WARNINGS})

# The next release's IDL: the current one with a member appended to NavState.
# A peer built from it must exchange samples with the current types both ways.
file(READ ${PROJECT_SOURCE_DIR}/idl/helimap.idl _idl)
string(REGEX REPLACE "(@appendable struct NavState {[^}]*)};" "\\1  uint32 next_field;  // appended by the next release\n};" _next "${_idl}")
if(_next STREQUAL _idl)
  message(FATAL_ERROR "tests/integration: could not append a member to NavState in idl/helimap.idl")
endif()
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/next_idl)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/next_idl/helimap.idl "${_next}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/idl/helimap.idl)
idlc_generate(TARGET helimap_idl_next FILES ${CMAKE_CURRENT_BINARY_DIR}/next_idl/helimap.idl DEFAULT_EXTENSIBILITY final)
add_executable(helimap-test-evolution-probe evolution_probe.cpp)
target_link_libraries(helimap-test-evolution-probe PRIVATE helimap_idl_next CycloneDDS::ddsc)
helimap_layer(helimap-test-evolution-probe test)

add_executable(helimap_integration_tests test_main.cpp test_dds.cpp test_processes.cpp test_mission.cpp
  test_evolution.cpp test_container.cpp test_live.cpp test_readback.cpp test_avoid.cpp test_security.cpp test_topic.cpp
  test_thesis_mission.cpp test_position_fix.cpp)
target_link_libraries(helimap_integration_tests PRIVATE helimap_testing helimap_introspect helimap_options
  helimap_thesis_setup helimap_live helimap_runtime helimap_dds helimap_core helimap_io helimap_mcap helimap_render Catch2::Catch2)
helimap_layer(helimap_integration_tests test)
target_compile_options(helimap_integration_tests PRIVATE ${HELIMAP_WARNINGS})
target_compile_definitions(helimap_integration_tests PRIVATE
  HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" HELIMAP_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
add_dependencies(helimap_integration_tests helimap-test-probe helimap-launch helimap-scanner-driver
  helimap-nav-source helimap-local-mapper helimap-global-mapper helimap-map-merger helimap-container helimap-mapctl helimap-test-evolution-probe helimap-map-replica
  helimap-example-live-query helimap-planner helimap-pki helimap-topic helimap-record helimap-replay
  helimap-position-fix helimap-sim-capture)
catch_discover_tests(helimap_integration_tests TEST_PREFIX "integration: "
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} EXTRA_ARGS --warn NoTests PROPERTIES LABELS integration TIMEOUT 400 SKIP_RETURN_CODE 77)
