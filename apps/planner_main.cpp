// helimap-planner: flies its vehicle to a goal on the live shared map.
#include "helimap/planner/planner.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::planner::spec());
}
