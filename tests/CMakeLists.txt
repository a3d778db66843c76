# Unit tests link only the core (deterministic, fixed seeds, fast).
add_executable(helimap_unit_tests
  unit/test_local_map.cpp
  unit/test_thesis_reproduction.cpp
  unit/test_thesis_global_map.cpp
  unit/test_kd_tree.cpp
  unit/test_map_codec.cpp
  unit/test_protocol.cpp
  unit/test_simulation.cpp
  unit/test_geometry.cpp
  unit/test_planner.cpp
  unit/test_lock_arbiter.cpp
  unit/test_delta_client.cpp
  unit/test_merger_ha.cpp
  unit/test_pipeline.cpp
  unit/test_input_checks.cpp
  unit/test_position_fix.cpp)
target_link_libraries(helimap_unit_tests PRIVATE helimap_core Catch2::Catch2WithMain)
helimap_layer(helimap_unit_tests test)
target_compile_options(helimap_unit_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_unit_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# The launcher's mission plan (no processes started).
add_executable(helimap_launch_tests unit/test_launch.cpp)
target_link_libraries(helimap_launch_tests PRIVATE helimap_launch Catch2::Catch2WithMain)
target_compile_options(helimap_launch_tests PRIVATE ${HELIMAP_WARNINGS})
target_compile_definitions(helimap_launch_tests PRIVATE HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
helimap_layer(helimap_launch_tests test)
catch_discover_tests(helimap_launch_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# The ground link's pure parts (Foxglove protocol codec, scene tiles): libs/web.
add_executable(helimap_web_tests unit/test_web.cpp)
target_link_libraries(helimap_web_tests PRIVATE helimap_web Catch2::Catch2WithMain)
helimap_layer(helimap_web_tests test)
target_compile_options(helimap_web_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_web_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# The budgeted link: the planner, the bucket (core) and the packed leaves (zstd).
add_executable(helimap_link_tests unit/test_link.cpp)
target_link_libraries(helimap_link_tests PRIVATE helimap_link helimap_core Catch2::Catch2WithMain)
helimap_layer(helimap_link_tests test)
target_compile_options(helimap_link_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_link_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# MCAP recordings (libs/mcap): writer and checking reader, no DDS.
add_executable(helimap_mcap_tests unit/test_mcap.cpp)
target_link_libraries(helimap_mcap_tests PRIVATE helimap_mcap Catch2::Catch2WithMain)
helimap_layer(helimap_mcap_tests test)
target_compile_options(helimap_mcap_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_mcap_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# The pictures and animations (libs/render: cairo, pango, giflib), no DDS.
add_executable(helimap_render_tests unit/test_render.cpp)
target_link_libraries(helimap_render_tests PRIVATE helimap_render Catch2::Catch2WithMain)
helimap_layer(helimap_render_tests test)
target_compile_options(helimap_render_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_render_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# Config tests link the config library (YAML) but no DDS.
add_executable(helimap_config_tests unit/test_config.cpp)
target_link_libraries(helimap_config_tests PRIVATE helimap_options Catch2::Catch2WithMain)
helimap_layer(helimap_config_tests test)
target_compile_options(helimap_config_tests PRIVATE ${HELIMAP_WARNINGS})
target_compile_definitions(helimap_config_tests PRIVATE HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
catch_discover_tests(helimap_config_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# The IDL types as data (libs/introspect): layout, JSON / text / YAML.
add_executable(helimap_introspect_tests unit/test_introspect.cpp)
target_link_libraries(helimap_introspect_tests PRIVATE helimap_introspect Catch2::Catch2WithMain)
helimap_layer(helimap_introspect_tests test)
target_compile_options(helimap_introspect_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_introspect_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# The Python module (python/, docs/python.md) under Debian's pytest; it also asks helimap-mapctl.
if(TARGET helimap_python)
  add_test(NAME "unit: python: the helimap module maps rays, answers as helimap-mapctl does and refuses bad input"
           COMMAND ${HELIMAP_PYTHON} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties("unit: python: the helimap module maps rays, answers as helimap-mapctl does and refuses bad input"
                       PROPERTIES LABELS unit ENVIRONMENT "PYTHONPATH=${HELIMAP_PYTHON_MODULE_DIR};HELIMAP_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endif()

add_subdirectory(integration)

# Accuracy against ground truth (links liboctomap for the comparison).
find_package(octomap REQUIRED)
add_executable(helimap_accuracy_tests accuracy/test_accuracy.cpp)
target_include_directories(helimap_accuracy_tests SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(helimap_accuracy_tests PRIVATE helimap_replay helimap_options ${OCTOMAP_LIBRARIES} Catch2::Catch2WithMain)
helimap_layer(helimap_accuracy_tests test)
target_compile_definitions(helimap_accuracy_tests PRIVATE HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(helimap_accuracy_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_accuracy_tests TEST_PREFIX "accuracy: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS "accuracy;slow")

# Tools: helimap-mapctl and the interchange formats (liboctomap for .bt checks).
add_executable(helimap_tools_tests tools/test_mapctl.cpp)
target_include_directories(helimap_tools_tests SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(helimap_tools_tests PRIVATE helimap_interchange helimap_io ${OCTOMAP_LIBRARIES} Catch2::Catch2WithMain)
helimap_layer(helimap_tools_tests test)
target_compile_definitions(helimap_tools_tests PRIVATE HELIMAP_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
                                                   HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(helimap_tools_tests PRIVATE ${HELIMAP_WARNINGS})
add_dependencies(helimap_tools_tests helimap-mapctl helimap-replay helimap-sim-capture)
catch_discover_tests(helimap_tools_tests TEST_PREFIX "tools: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# catch_discover_tests splits a test name at ';' (a CMake list separator) and
# the pieces match no test: refuse such names at configure time.
file(GLOB_RECURSE _helimap_test_sources ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(_f ${_helimap_test_sources})
  file(STRINGS ${_f} _bad REGEX "TEST_CASE\\(\"[^\"]*;[^\"]*\"")
  if(_bad)
    message(FATAL_ERROR "${_f}: a TEST_CASE name contains ';' (ctest would split it): ${_bad}")
  endif()
endforeach()

# The build itself: layering refused at configure time, the installed package
# usable by another project, every source clang-formatted.
add_test(NAME "build: the layering check refuses an upward link and a process linking picture code"
         COMMAND ${PROJECT_SOURCE_DIR}/tests/cmake/check_layers.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/layer_check)
add_test(NAME "build: an installed helimap is found by find_package and its core used without DDS"
         COMMAND ${PROJECT_SOURCE_DIR}/tests/cmake/check_consumer.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/consumer_check)
add_test(NAME "build: every C++ source and header is formatted by .clang-format"
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/format.sh --check)
add_test(NAME "build: each component README lists the options its --print-config prints"
         COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/readme_options.py --check ${CMAKE_BINARY_DIR}/bin)
set_tests_properties("build: the layering check refuses an upward link and a process linking picture code"
                     "build: an installed helimap is found by find_package and its core used without DDS"
                     "build: every C++ source and header is formatted by .clang-format"
                     "build: each component README lists the options its --print-config prints"
                     PROPERTIES LABELS build RUN_SERIAL TRUE)

# A user's project on the installed harness (examples/mission_test, docs/testing.md).
add_test(NAME "integration: the example project builds against an installed helimap::testing and its mission test passes"
         COMMAND ${PROJECT_SOURCE_DIR}/tests/cmake/check_example.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/example_check)
set_tests_properties("integration: the example project builds against an installed helimap::testing and its mission test passes"
                     PROPERTIES LABELS integration TIMEOUT 600 RUN_SERIAL TRUE)

# The ground station with real clients: the official Foxglove WebSocket client
# (Node, npm) and the page in Debian's Chromium, headless (tests/web/).
add_test(NAME "integration:helimap-ground serves the shared map to the Foxglove client and to headless Chromium"
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/web/ground_test.sh ${CMAKE_BINARY_DIR}/bin ${PROJECT_SOURCE_DIR})
set_tests_properties("integration:helimap-ground serves the shared map to the Foxglove client and to headless Chromium"
                     PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 420 RUN_SERIAL TRUE)

# The write-ahead journal and crash recovery (core + io).
add_executable(helimap_journal_tests unit/test_journal.cpp)
target_link_libraries(helimap_journal_tests PRIVATE helimap_io helimap_core Catch2::Catch2WithMain)
helimap_layer(helimap_journal_tests test)
target_compile_options(helimap_journal_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_journal_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)

# Fuzz smoke (docs/reliability.md): every libFuzzer target for 10 s from its seeds, its corpus and
# its kept regression inputs. Needs Debian's clang and libFuzzer (scripts/setup.sh --tests installs
# them); scripts/fuzz.sh builds the targets into build-fuzz/ once.
find_program(HELIMAP_CLANGXX clang++)
if(HELIMAP_CLANGXX)
  add_test(NAME "fuzz: build" COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh --build)
  set_tests_properties("fuzz: build" PROPERTIES FIXTURES_SETUP fuzz_build LABELS fuzz TIMEOUT 1200)
  foreach(t ascii binary map_codec journal bt nav_log calibration config world_flight mission packed_leaves delta)
    add_test(NAME "fuzz: ${t} 10 s" COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh ${t} 10)
    set_tests_properties("fuzz: ${t} 10 s" PROPERTIES FIXTURES_REQUIRED fuzz_build LABELS fuzz TIMEOUT 300)
  endforeach()
endif()

# The thesis' §8.2 results and figures on helimap's pipeline, configured by the components' own
# option descriptions from config/thesis.yaml (docs/thesis-reproduction.md).
add_executable(helimap_thesis_tests unit/test_thesis_figures.cpp)
target_link_libraries(helimap_thesis_tests PRIVATE helimap_thesis_setup Catch2::Catch2WithMain)
helimap_layer(helimap_thesis_tests test)
target_compile_definitions(helimap_thesis_tests PRIVATE HELIMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(helimap_thesis_tests PRIVATE ${HELIMAP_WARNINGS})
catch_discover_tests(helimap_thesis_tests TEST_PREFIX "unit: " EXTRA_ARGS --warn NoTests PROPERTIES LABELS unit)
