# cmake --install: the pure libraries (core, io, schema, options), their
# headers, and a package config so another project can
#   find_package(helimap REQUIRED)
#   target_link_libraries(app PRIVATE helimap::core)
# and use the mapping core without DDS; and the DDS side for testing a system
# with helimap in it (docs/testing.md): helimap::testing (the harness), with
# helimap::dds, helimap::msgs (the generated types), helimap::introspect,
# helimap::live; the executables in bin/ and the data they run on (config/:
# DDS profiles, component configs, missions, flights, worlds) in share/helimap.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(_helimap_installed helimap_core helimap_io helimap_schema helimap_options helimap_msgs helimap_dds
                       helimap_introspect helimap_live helimap_testing)
install(TARGETS ${_helimap_installed} EXPORT helimapTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
foreach(lib core io schema options dds introspect live testing)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/libs/${lib}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/idl/helimap.h ${PROJECT_BINARY_DIR}/idl/helimap_reflect.inc
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/helimap/msgs)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config DESTINATION ${CMAKE_INSTALL_DATADIR}/helimap)
install(EXPORT helimapTargets NAMESPACE helimap:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/helimap)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/helimapConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/helimapConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/helimap
                              PATH_VARS CMAKE_INSTALL_BINDIR CMAKE_INSTALL_DATADIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/helimapConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/helimapConfig.cmake ${PROJECT_BINARY_DIR}/helimapConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/helimap)
install(PROGRAMS
        $<TARGET_FILE:helimap-scanner-driver> $<TARGET_FILE:helimap-nav-source> $<TARGET_FILE:helimap-local-mapper>
        $<TARGET_FILE:helimap-global-mapper> $<TARGET_FILE:helimap-map-merger> $<TARGET_FILE:helimap-launch>
        $<TARGET_FILE:helimap-container> $<TARGET_FILE:helimap-replay> $<TARGET_FILE:helimap-mapctl>
        $<TARGET_FILE:helimap-map-replica> $<TARGET_FILE:helimap-planner> $<TARGET_FILE:helimap-topic> $<TARGET_FILE:helimap-record> $<TARGET_FILE:helimap-ground>
        ${PROJECT_SOURCE_DIR}/scripts/helimap-pki
        DESTINATION ${CMAKE_INSTALL_BINDIR})
