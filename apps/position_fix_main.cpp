// helimap-position-fix: position fixes from the map while GPS is out.
#include "helimap/position_fix/position_fix.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::position_fix::spec());
}
