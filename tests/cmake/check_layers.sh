#!/usr/bin/env bash
# The layering check (cmake/HelimapLayers.cmake) refuses an upward link and a
# process that links picture code, and accepts the tree as it is.
# usage: check_layers.sh SOURCE_DIR WORK_DIR
set -u
src=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
configure() {  # dir extra-cmake-file
  cmake -S "$src" -B "$work/$1" -G Ninja -DHELIMAP_BUILD_TESTS=OFF -DHELIMAP_BUILD_BENCH=OFF \
        ${2:+-DHELIMAP_EXTRA_CMAKE=$2} > "$work/$1.log" 2>&1
}
fail=0
if ! configure ok ""; then echo "FAIL: the tree as it is does not configure:"; tail -20 "$work/ok.log"; fail=1; fi
grep -q "helimap: layering of .* targets checked" "$work/ok.log" || { echo "FAIL: no layering check ran"; fail=1; }
for case in upward_link:"helimap_core (core, rank 0) links helimap_runtime" \
            process_links_render:"helimap_local_mapper (process) reaches helimap_render (render)"; do
  name=${case%%:*} want=${case#*:}
  if configure "$name" "$src/tests/cmake/$name.cmake"; then
    echo "FAIL: $name configured"; fail=1
  elif ! grep -qF "$want" "$work/$name.log"; then
    echo "FAIL: $name failed without naming the link ('$want'):"; tail -20 "$work/$name.log"; fail=1
  else
    echo "ok: $name refused: $want"
  fi
done
rm -rf "$work"
exit $fail
