// helimap-scanner-driver: Reads the laser rangefinder (PIC ASCII or binary frames; serial, pty, capture or simulated) and publishes ScanBatch.
#include "helimap/scanner_driver/scanner_driver.hpp"

int main(int argc, char** argv) {
  using namespace helimap;
  static scanner_driver::Options options;
  runtime::ComponentSpec spec;
  spec.name = "scanner_driver";
  spec.executable = "helimap-scanner-driver";
  spec.summary = "Reads the laser rangefinder (PIC ASCII or binary frames; serial, pty, capture or simulated) and publishes ScanBatch.";
  spec.needs_vehicle_id = true;
  spec.describe = [](config::Schema& s) { scanner_driver::describe(s, options); };
  spec.make = [](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    return std::make_unique<scanner_driver::ScannerDriver>(ctx, options);
  };
  return runtime::runMain(argc, argv, spec);
}
