// helimap-nav-source: Publishes the vehicle's NavState from a simulated flight or a recorded nav.csv.
#include "helimap/nav_source/nav_source.hpp"

int main(int argc, char** argv) {
  using namespace helimap;
  static nav_source::Options options;
  runtime::ComponentSpec spec;
  spec.name = "nav_source";
  spec.executable = "helimap-nav-source";
  spec.summary = "Publishes the vehicle's NavState from a simulated flight or a recorded nav.csv.";
  spec.needs_vehicle_id = true;
  spec.describe = [](config::Schema& s) { nav_source::describe(s, options); };
  spec.make = [](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    return std::make_unique<nav_source::NavSource>(ctx, options);
  };
  return runtime::runMain(argc, argv, spec);
}
