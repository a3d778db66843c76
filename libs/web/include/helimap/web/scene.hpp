// The shared map as Foxglove scene entities, kept by deltas (pure).
//
// The world is cut into square tiles (tile_m, all heights in one tile); each
// tile is one SceneEntity "map/<ix>_<iy>" whose cubes are the occupied leaves
// whose centre lies in the tile, coloured by height (io::ramp, the colour of
// every helimap picture). A delta marks the tiles its leaves touch; update()
// rebuilds only those and returns a foxglove.SceneUpdate (JSON) with them,
// and a deletion for each tile that became empty. A client that applies the
// updates in order holds the map; full() gives a new one every tile at once.
// Foxglove replaces an entity by id, so its 3D panel shows the same map.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace helimap::web {

struct SceneOptions {
  // kOccupied: the occupied leaves as they are. kFreeCoarse: free space as
  // cubes of free_cell_m, each where the leaves inside are free on average and
  // none is occupied (a coarse view: free space has too many leaves to send).
  enum class Content : uint8_t { kOccupied, kFreeCoarse };
  double tile_m = 16;            // tile edge along north and east
  int32_t occupied_above = 0;    // a leaf is occupied when its value is above this
  std::string frame_id = "ned";  // the frame every entity is in
  double ground_down_m = 0;      // the colour scale's height 0 (NED down of the ground)
  double colour_span_m = 30;     // height above ground at the top of the colour scale
  Content content = Content::kOccupied;
  double free_cell_m = 4;         // kFreeCoarse: the cube edge (tile_m a multiple of it)
  std::string id_prefix = "map";  // entity ids: "<prefix>/<ix>_<iy>"
};

// {"sec":..,"nsec":..} of a ns stamp.
std::string stampJson(uint64_t ns);

class MapScene {
 public:
  explicit MapScene(SceneOptions o = {});

  // The tiles that `box` touches must be rebuilt at the next update().
  void mark(const core::Box& box);
  // Every tile must be rebuilt (after a snapshot): tiles no longer holding a
  // cube are deleted by the next update().
  void markAll();
  [[nodiscard]] bool pending() const { return all_ || !marked_.empty(); }

  // Rebuilds the marked tiles from `tree`; the SceneUpdate of what changed
  // ("" when nothing did). Clears the marks. source_unix_ns > 0: every entity
  // of it carries metadata source_unix_ns (the oldest vehicle change in it,
  // Unix time), so a client can measure change -> pixels.
  std::string update(const core::KdTree& tree, uint64_t stamp_ns, int64_t source_unix_ns = 0);
  // Every tile as one SceneUpdate (for a client that just subscribed).
  [[nodiscard]] std::string full(uint64_t stamp_ns) const;

  [[nodiscard]] size_t tiles() const { return tiles_.size(); }
  [[nodiscard]] size_t cubes() const { return cubes_; }
  [[nodiscard]] double occupiedVolume() const { return volume_; }
  [[nodiscard]] const SceneOptions& options() const { return opt_; }

 private:
  using Key = std::pair<int32_t, int32_t>;
  struct Tile {
    std::string cubes_json;  // the entity's "cubes" array, without brackets
    size_t cubes = 0;
    double volume = 0;
  };
  [[nodiscard]] Key keyOf(double north, double east) const;
  [[nodiscard]] std::string entity(const Key& k, const Tile& t, uint64_t stamp_ns, int64_t source_unix_ns = 0) const;
  void appendCube(std::string& out, const core::Box& b) const;
  // the tile's content from the tree (either kind)
  [[nodiscard]] Tile build(const core::KdTree& tree, const Key& k) const;

  SceneOptions opt_;
  std::map<Key, Tile> tiles_;
  std::set<Key> marked_;
  bool all_ = false;
  size_t cubes_ = 0;
  double volume_ = 0;
};

}  // namespace helimap::web
