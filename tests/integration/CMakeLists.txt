# Integration tests: real processes over Cyclone DDS on loopback, each test
# case in its own network namespace (see test_main.cpp) and DDS domain.
add_executable(helimap-test-probe probe_main.cpp)
target_link_libraries(helimap-test-probe PRIVATE helimap_dds)
helimap_layer(helimap-test-probe test)
target_compile_options(helimap-test-probe PRIVATE ${HELIMAP_WARNINGS})

add_executable(helimap_integration_tests test_main.cpp test_dds.cpp test_processes.cpp test_mission.cpp)
target_link_libraries(helimap_integration_tests PRIVATE helimap_runtime helimap_dds helimap_core helimap_io Catch2::Catch2)
helimap_layer(helimap_integration_tests test)
target_compile_options(helimap_integration_tests PRIVATE ${HELIMAP_WARNINGS})
target_compile_definitions(helimap_integration_tests PRIVATE
  HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" HELIMAP_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
add_dependencies(helimap_integration_tests helimap-test-probe helimap-launch helimap-scanner-driver
  helimap-nav-source helimap-local-mapper helimap-global-mapper helimap-map-merger helimap-container helimap-mapctl)
catch_discover_tests(helimap_integration_tests TEST_PREFIX "integration: "
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} EXTRA_ARGS --warn NoTests PROPERTIES LABELS integration TIMEOUT 400)
