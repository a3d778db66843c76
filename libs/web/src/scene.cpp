#include "helimap/web/scene.hpp"

#include "helimap/io/colour.hpp"

#include <cmath>
#include <cstdio>

namespace helimap::web {

namespace {
// More tiles than this in one box (a root-sized leaf): rebuild everything.
constexpr int64_t kMaxMarkedPerBox = 4096;

void appendf(std::string& out, const char* fmt, double a, double b, double c) {
  char buf[96];
  const int n = std::snprintf(buf, sizeof buf, fmt, a, b, c);
  if (n > 0) out.append(buf, static_cast<size_t>(std::min<int>(n, sizeof buf - 1)));
}
}  // namespace

std::string stampJson(uint64_t ns) {
  return "{\"sec\":" + std::to_string(ns / 1'000'000'000ull) + ",\"nsec\":" + std::to_string(ns % 1'000'000'000ull) +
         "}";
}

MapScene::MapScene(SceneOptions o) : opt_(std::move(o)) {
  if (!(opt_.tile_m > 0)) opt_.tile_m = 16;
  if (!(opt_.colour_span_m > 0)) opt_.colour_span_m = 30;
}

MapScene::Key MapScene::keyOf(double north, double east) const {
  return {static_cast<int32_t>(std::floor(north / opt_.tile_m)), static_cast<int32_t>(std::floor(east / opt_.tile_m))};
}

void MapScene::mark(const core::Box& b) {
  if (all_) return;
  if (!b.lo.allFinite() || !b.hi.allFinite()) return;
  const double t = opt_.tile_m;
  const double x0 = std::floor(b.lo.x() / t), x1 = std::floor(std::nextafter(b.hi.x(), b.lo.x()) / t);
  const double y0 = std::floor(b.lo.y() / t), y1 = std::floor(std::nextafter(b.hi.y(), b.lo.y()) / t);
  if ((x1 - x0 + 1) * (y1 - y0 + 1) > kMaxMarkedPerBox || std::abs(x0) > 1e6 || std::abs(y0) > 1e6) {
    markAll();
    return;
  }
  for (auto ix = static_cast<int32_t>(x0); ix <= static_cast<int32_t>(x1); ++ix)
    for (auto iy = static_cast<int32_t>(y0); iy <= static_cast<int32_t>(y1); ++iy) marked_.insert({ix, iy});
}

void MapScene::markAll() {
  all_ = true;
  marked_.clear();
}

void MapScene::appendCube(std::string& out, const core::Box& b) const {
  const core::Vec3 c = b.center(), s = b.size();
  if (!out.empty()) out += ',';
  appendf(out, "{\"pose\":{\"position\":{\"x\":%.4f,\"y\":%.4f,\"z\":%.4f}", c.x(), c.y(), c.z());
  out += ",\"orientation\":{\"x\":0,\"y\":0,\"z\":0,\"w\":1}}";
  appendf(out, ",\"size\":{\"x\":%.4f,\"y\":%.4f,\"z\":%.4f}", s.x(), s.y(), s.z());
  if (opt_.content == SceneOptions::Content::kFreeCoarse) {
    out += ",\"color\":{\"r\":0.55,\"g\":0.75,\"b\":0.95,\"a\":0.08}}";  // free: a faint blue
    return;
  }
  const double height = opt_.ground_down_m - c.z();
  const io::Rgb rgb = io::ramp(height / opt_.colour_span_m);
  appendf(out, ",\"color\":{\"r\":%.3f,\"g\":%.3f,\"b\":%.3f,\"a\":1}}", rgb.r / 255.0, rgb.g / 255.0, rgb.b / 255.0);
}

MapScene::Tile MapScene::build(const core::KdTree& tree, const Key& k) const {
  const core::Box root = tree.rootBox();
  const core::Box tb{core::Vec3(k.first * opt_.tile_m, k.second * opt_.tile_m, root.lo.z()),
                     core::Vec3((k.first + 1) * opt_.tile_m, (k.second + 1) * opt_.tile_m, root.hi.z())};
  Tile t;
  if (opt_.content == SceneOptions::Content::kFreeCoarse) {
    const double c = opt_.free_cell_m;
    for (double x = tb.lo.x(); x < tb.hi.x() - 1e-9; x += c)
      for (double y = tb.lo.y(); y < tb.hi.y() - 1e-9; y += c)
        for (double z = std::floor(root.lo.z() / c) * c; z < root.hi.z() - 1e-9; z += c) {
          const core::Box cell{core::Vec3(x, y, z), core::Vec3(x + c, y + c, z + c)};
          const auto st = tree.statsInBox(cell);
          if (!st || st->max > opt_.occupied_above || st->mean >= 0 || st->covered_volume < 0.5 * cell.volume())
            continue;
          appendCube(t.cubes_json, cell);
          ++t.cubes;
          t.volume += cell.volume();
        }
    return t;
  }
  tree.leavesInBox(tb, [&](const core::Leaf& l) {
    if (l.value <= opt_.occupied_above) return;
    const core::Vec3 ctr = l.box.center();
    if (keyOf(ctr.x(), ctr.y()) != k) return;  // a leaf belongs to the tile of its centre
    appendCube(t.cubes_json, l.box);
    ++t.cubes;
    t.volume += l.box.volume();
  });
  return t;
}

std::string MapScene::entity(const Key& k, const Tile& t, uint64_t stamp_ns, int64_t source_unix_ns) const {
  std::string e;
  e.reserve(t.cubes_json.size() + 320);
  e += "{\"timestamp\":" + stampJson(stamp_ns) + ",\"frame_id\":\"" + opt_.frame_id + "\",\"id\":\"" + opt_.id_prefix +
       "/" + std::to_string(k.first) + "_" + std::to_string(k.second) +
       "\",\"lifetime\":{\"sec\":0,\"nsec\":0},\"frame_locked\":false,\"metadata\":[{\"key\":\"cubes\",\"value\":\"" +
       std::to_string(t.cubes) + "\"}" +
       (source_unix_ns > 0 ? ",{\"key\":\"source_unix_ns\",\"value\":\"" + std::to_string(source_unix_ns) + "\"}"
                           : std::string()) +
       "],\"arrows\":[],\"cubes\":[";
  e += t.cubes_json;
  e += "],\"spheres\":[],\"cylinders\":[],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]}";
  return e;
}

std::string MapScene::update(const core::KdTree& tree, uint64_t stamp_ns, int64_t source_unix_ns) {
  std::vector<Key> changed, deleted;
  if (all_ && opt_.content == SceneOptions::Content::kFreeCoarse) {
    // every tile of the tree's extent, rebuilt as if marked
    const core::Box root = tree.rootBox();
    const Key lo = keyOf(root.lo.x(), root.lo.y()),
              hi = keyOf(std::nextafter(root.hi.x(), root.lo.x()), std::nextafter(root.hi.y(), root.lo.y()));
    for (auto& [k, t] : tiles_) marked_.insert(k);
    for (int32_t x = lo.first; x <= hi.first; ++x)
      for (int32_t y = lo.second; y <= hi.second; ++y) marked_.insert({x, y});
    all_ = false;
  }
  if (all_) {
    std::map<Key, Tile> fresh;
    tree.forEachLeaf([&](const core::Leaf& l) {
      if (l.value <= opt_.occupied_above) return;
      const core::Vec3 c = l.box.center();
      auto& t = fresh[keyOf(c.x(), c.y())];
      appendCube(t.cubes_json, l.box);
      ++t.cubes;
      t.volume += l.box.volume();
    });
    for (const auto& [k, t] : tiles_)
      if (!fresh.count(k)) deleted.push_back(k);
    for (const auto& [k, t] : fresh) changed.push_back(k);
    tiles_ = std::move(fresh);
    all_ = false;
  } else {
    for (const Key& k : marked_) {
      Tile t = build(tree, k);
      auto it = tiles_.find(k);
      if (t.cubes == 0) {
        if (it != tiles_.end()) {
          tiles_.erase(it);
          deleted.push_back(k);
        }
        continue;
      }
      if (it != tiles_.end() && it->second.cubes_json == t.cubes_json) continue;  // unchanged
      tiles_[k] = std::move(t);
      changed.push_back(k);
    }
  }
  marked_.clear();
  cubes_ = 0;
  volume_ = 0;
  for (const auto& [k, t] : tiles_) {
    cubes_ += t.cubes;
    volume_ += t.volume;
  }
  if (changed.empty() && deleted.empty()) return "";
  std::string out = "{\"deletions\":[";
  for (size_t i = 0; i < deleted.size(); ++i) {
    if (i) out += ',';
    out += "{\"timestamp\":" + stampJson(stamp_ns) + ",\"type\":0,\"id\":\"" + opt_.id_prefix + "/" +
           std::to_string(deleted[i].first) + "_" + std::to_string(deleted[i].second) + "\"}";
  }
  out += "],\"entities\":[";
  for (size_t i = 0; i < changed.size(); ++i) {
    if (i) out += ',';
    out += entity(changed[i], tiles_.at(changed[i]), stamp_ns, source_unix_ns);
  }
  out += "]}";
  return out;
}

std::string MapScene::full(uint64_t stamp_ns) const {
  std::string out = "{\"deletions\":[],\"entities\":[";
  bool first = true;
  for (const auto& [k, t] : tiles_) {
    if (!first) out += ',';
    first = false;
    out += entity(k, t, stamp_ns);
  }
  out += "]}";
  return out;
}

}  // namespace helimap::web
