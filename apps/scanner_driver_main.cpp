// helimap-scanner-driver: Reads the laser rangefinder (PIC ASCII or binary frames; serial, pty, capture or simulated)
// and publishes ScanBatch.
#include "helimap/scanner_driver/scanner_driver.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::scanner_driver::spec());
}
