// helimap-map-merger: The site's shared map of all vehicles and the locking arbiter that guards it.
#include "helimap/map_merger/map_merger.hpp"

int main(int argc, char** argv) {
  using namespace helimap;
  static map_merger::Options options;
  runtime::ComponentSpec spec;
  spec.name = "map_merger";
  spec.executable = "helimap-map-merger";
  spec.summary = "The site's shared map of all vehicles and the locking arbiter that guards it.";
  spec.needs_vehicle_id = false;
  spec.describe = [](config::Schema& s) { map_merger::describe(s, options); };
  spec.make = [](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    return std::make_unique<map_merger::MapMerger>(ctx, options);
  };
  return runtime::runMain(argc, argv, spec);
}
