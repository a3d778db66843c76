# MCAP recordings (docs/formats.md, "MCAP recordings"): a chunked, zstd-compressed,
# indexed writer and a checking reader, no DDS. Not installed (the tools use it).
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
add_library(helimap_mcap STATIC src/mcap.cpp)
target_include_directories(helimap_mcap PUBLIC include)
target_link_libraries(helimap_mcap PRIVATE helimap_core PkgConfig::ZSTD)
target_compile_options(helimap_mcap PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_mcap mcap)
