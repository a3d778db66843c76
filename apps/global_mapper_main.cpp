// helimap-global-mapper: Keeps the vehicle's kd-tree global map, saves it, and sends MapDelta to the merger under a
// lease.
#include "helimap/global_mapper/global_mapper.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::global_mapper::spec());
}
