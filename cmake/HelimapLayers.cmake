# Layering of helimap's targets: every dependency arrow points down.
#
#   rank 0  core                          pure algorithms (std + Eigen)
#   rank 1  schema, dds, io, link         YAML schema; the Cyclone wrapper; files; the link's packed leaves (zstd)
#   rank 2  options, interchange, render, replay
#   rank 3  runtime, live, web            component base, process host; the live map over DDS;
#                                         the ground link's web server (Foxglove WebSocket protocol)
#   rank 4  process                       scanner_driver, nav_source, local_mapper, ...
#   rank 5  applib                        libraries of the tools (the launcher's mission plan)
#   rank 6  app                           executables
#   rank 7  test
#
# A target may link only helimap targets of a lower rank (so a process never
# links another process), and a process never links picture or interchange
# code (render, interchange), directly or through another library.
# helimap_check_layers() runs at the end of the top-level CMakeLists and stops
# the configure with a message naming both targets.

set(_HELIMAP_RANK_core 0)
set(_HELIMAP_RANK_schema 1)
set(_HELIMAP_RANK_dds 1)
set(_HELIMAP_RANK_io 1)
set(_HELIMAP_RANK_link 1)
set(_HELIMAP_RANK_options 2)
set(_HELIMAP_RANK_interchange 2)
set(_HELIMAP_RANK_render 2)
set(_HELIMAP_RANK_replay 2)
set(_HELIMAP_RANK_runtime 3)
set(_HELIMAP_RANK_live 3)
set(_HELIMAP_RANK_web 3)
set(_HELIMAP_RANK_process 4)
set(_HELIMAP_RANK_applib 5)
set(_HELIMAP_RANK_app 6)
set(_HELIMAP_RANK_test 7)
set(_HELIMAP_FORBIDDEN_process render interchange)

# helimap_layer(<target> <layer>)
function(helimap_layer target layer)
  if(NOT DEFINED _HELIMAP_RANK_${layer})
    message(FATAL_ERROR "helimap_layer(${target} ${layer}): unknown layer")
  endif()
  set_property(TARGET ${target} PROPERTY HELIMAP_LAYER ${layer})
  set_property(GLOBAL APPEND PROPERTY HELIMAP_LAYERED_TARGETS ${target})
endfunction()

# The helimap targets `target` links, directly and through other targets.
function(_helimap_links target out)
  set(seen "")
  set(todo ${target})
  while(todo)
    list(POP_FRONT todo t)
    if(NOT TARGET ${t})
      continue()
    endif()
    get_target_property(libs ${t} LINK_LIBRARIES)
    get_target_property(ilibs ${t} INTERFACE_LINK_LIBRARIES)
    foreach(l IN LISTS libs ilibs)
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" l "${l}")
      if(TARGET ${l} AND NOT l IN_LIST seen)
        list(APPEND seen ${l})
        list(APPEND todo ${l})
      endif()
    endforeach()
  endwhile()
  set(${out} ${seen} PARENT_SCOPE)
endfunction()

function(helimap_check_layers)
  get_property(targets GLOBAL PROPERTY HELIMAP_LAYERED_TARGETS)
  set(errors "")
  foreach(t IN LISTS targets)
    get_target_property(layer ${t} HELIMAP_LAYER)
    set(rank ${_HELIMAP_RANK_${layer}})
    # direct links: strictly lower rank
    get_target_property(libs ${t} LINK_LIBRARIES)
    foreach(l IN LISTS libs)
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" l "${l}")
      if(NOT TARGET ${l})
        continue()
      endif()
      get_target_property(ll ${l} HELIMAP_LAYER)
      if(ll AND NOT ${_HELIMAP_RANK_${ll}} LESS ${rank})
        string(APPEND errors "\n  ${t} (${layer}, rank ${rank}) links ${l} (${ll}, rank ${_HELIMAP_RANK_${ll}}): an upward or sideways link")
      endif()
    endforeach()
    # forbidden layers, also through other libraries
    if(DEFINED _HELIMAP_FORBIDDEN_${layer})
      _helimap_links(${t} all)
      foreach(l IN LISTS all)
        get_target_property(ll ${l} HELIMAP_LAYER)
        if(ll AND ll IN_LIST _HELIMAP_FORBIDDEN_${layer})
          string(APPEND errors "\n  ${t} (${layer}) reaches ${l} (${ll}): a ${layer} never links ${ll} code")
        endif()
      endforeach()
    endif()
  endforeach()
  if(errors)
    message(FATAL_ERROR "helimap: dependency arrows must point down (cmake/HelimapLayers.cmake):${errors}")
  endif()
  list(LENGTH targets n)
  message(STATUS "helimap: layering of ${n} targets checked")
endfunction()
