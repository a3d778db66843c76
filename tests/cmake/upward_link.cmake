# Included by the layering test through -DHELIMAP_EXTRA_CMAKE: an upward link
# (the pure core linking the DDS runtime). The configure must fail.
target_link_libraries(helimap_core PRIVATE helimap_runtime)
