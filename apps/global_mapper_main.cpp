// helimap-global-mapper: Keeps the vehicle's kd-tree global map, saves it, and sends MapDelta to the merger under a lease.
#include "helimap/global_mapper/global_mapper.hpp"

int main(int argc, char** argv) {
  using namespace helimap;
  static global_mapper::Options options;
  runtime::ComponentSpec spec;
  spec.name = "global_mapper";
  spec.executable = "helimap-global-mapper";
  spec.summary = "Keeps the vehicle's kd-tree global map, saves it, and sends MapDelta to the merger under a lease.";
  spec.needs_vehicle_id = true;
  spec.describe = [](config::Schema& s) { global_mapper::describe(s, options); };
  spec.make = [](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    return std::make_unique<global_mapper::GlobalMapper>(ctx, options);
  };
  return runtime::runMain(argc, argv, spec);
}
