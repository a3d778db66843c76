# The vehicle -> site link's wire form of a piece's leaves: byte-shuffled and
# zstd-compressed (Debian's libzstd). Not installed (the processes use it).
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
add_library(helimap_link STATIC src/leaf_pack.cpp)
target_include_directories(helimap_link PUBLIC include)
target_link_libraries(helimap_link PUBLIC helimap_core PRIVATE PkgConfig::ZSTD)
target_compile_options(helimap_link PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_link link)
