// helimap-local-mapper: Integrates ScanBatch samples into the local certainty grid with per-sample poses; publishes LocalMapSnapshot.
#include "helimap/local_mapper/local_mapper.hpp"

int main(int argc, char** argv) {
  using namespace helimap;
  static local_mapper::Options options;
  runtime::ComponentSpec spec;
  spec.name = "local_mapper";
  spec.executable = "helimap-local-mapper";
  spec.summary = "Integrates ScanBatch samples into the local certainty grid with per-sample poses; publishes LocalMapSnapshot.";
  spec.needs_vehicle_id = true;
  spec.describe = [](config::Schema& s) { local_mapper::describe(s, options); };
  spec.make = [](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    return std::make_unique<local_mapper::LocalMapper>(ctx, options);
  };
  return runtime::runMain(argc, argv, spec);
}
