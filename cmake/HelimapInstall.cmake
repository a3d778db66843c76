# cmake --install: the pure libraries (core, io, schema, options), their
# headers, and a package config so another project can
#   find_package(helimap REQUIRED)
#   target_link_libraries(app PRIVATE helimap::core)
# and use the mapping core without DDS.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(_helimap_installed helimap_core helimap_io helimap_schema helimap_options)
install(TARGETS ${_helimap_installed} EXPORT helimapTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
foreach(lib core io schema options)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/libs/${lib}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endforeach()
install(EXPORT helimapTargets NAMESPACE helimap:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/helimap)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/helimapConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/helimapConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/helimap)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/helimapConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/helimapConfig.cmake ${PROJECT_BINARY_DIR}/helimapConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/helimap)
install(PROGRAMS
        $<TARGET_FILE:helimap-scanner-driver> $<TARGET_FILE:helimap-nav-source> $<TARGET_FILE:helimap-local-mapper>
        $<TARGET_FILE:helimap-global-mapper> $<TARGET_FILE:helimap-map-merger> $<TARGET_FILE:helimap-launch>
        $<TARGET_FILE:helimap-container> $<TARGET_FILE:helimap-replay> $<TARGET_FILE:helimap-mapctl>
        $<TARGET_FILE:helimap-map-replica> $<TARGET_FILE:helimap-planner> $<TARGET_FILE:helimap-topic>
        ${PROJECT_SOURCE_DIR}/scripts/helimap-pki
        DESTINATION ${CMAKE_INSTALL_BINDIR})
