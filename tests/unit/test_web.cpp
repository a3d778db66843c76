// The ground link's pure parts: the Foxglove WebSocket protocol codec and the
// map as scene tiles kept by deltas (libs/web).
#include "helimap/web/foxglove.hpp"
#include "helimap/web/scene.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <random>

using namespace helimap;
namespace fg = web::foxglove;
using nlohmann::json;

TEST_CASE("foxglove: server messages are the protocol's JSON and the Message Data frame is little-endian") {
  const json info = json::parse(fg::serverInfo("helimap-ground", "42", {{"map_frame", "ned"}}));
  CHECK(info["op"] == "serverInfo");
  CHECK(info["name"] == "helimap-ground");
  CHECK(info["capabilities"].is_array());
  CHECK(info["sessionId"] == "42");
  CHECK(info["metadata"]["map_frame"] == "ned");

  const json adv =
      json::parse(fg::advertise({{7, "/helimap/map", "json", "foxglove.SceneUpdate", "{}", "jsonschema"}}));
  REQUIRE(adv["channels"].size() == 1);
  CHECK(adv["channels"][0]["id"] == 7);
  CHECK(adv["channels"][0]["topic"] == "/helimap/map");
  CHECK(adv["channels"][0]["schemaName"] == "foxglove.SceneUpdate");
  CHECK(adv["channels"][0]["schemaEncoding"] == "jsonschema");

  CHECK(json::parse(fg::status(fg::StatusLevel::kWarning, "x\"y"))["message"] == "x\"y");
  CHECK(json::parse(fg::unadvertise({1, 2}))["channelIds"] == json::array({1, 2}));

  const auto f = fg::messageData(0x01020304u, 0x1122334455667788ull, "ab");
  REQUIRE(f.size() == 15);
  CHECK(f[0] == 0x01);
  CHECK(f[1] == 0x04);
  CHECK(f[4] == 0x01);
  CHECK(f[5] == 0x88);
  CHECK(f[12] == 0x11);
  CHECK(f[13] == 'a');
  CHECK(f[14] == 'b');
}

TEST_CASE("foxglove: subscribe and unsubscribe are parsed, anything else is named and never thrown") {
  auto m = fg::parseClient(R"({"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":5}]})");
  REQUIRE(std::holds_alternative<fg::Subscribe>(m));
  const auto& s = std::get<fg::Subscribe>(m);
  REQUIRE(s.subscriptions.size() == 2);
  CHECK(s.subscriptions[1] == std::pair<uint32_t, uint32_t>{1, 5});

  m = fg::parseClient(R"({"op":"unsubscribe","subscriptionIds":[0, 1]})");
  REQUIRE(std::holds_alternative<fg::Unsubscribe>(m));
  CHECK(std::get<fg::Unsubscribe>(m).subscription_ids == std::vector<uint32_t>{0, 1});

  m = fg::parseClient(R"({"op":"getParameters","parameterNames":[]})");
  REQUIRE(std::holds_alternative<fg::Unsupported>(m));
  CHECK(std::get<fg::Unsupported>(m).op == "getParameters");

  const std::pair<const char*, const char*> bad[] = {
      {"not json at all", "not JSON"},
      {"[1,2]", "not a JSON object"},
      {R"({"op":5})", "\"op\""},
      {R"({"op":"subscribe"})", "subscriptions"},
      {R"({"op":"subscribe","subscriptions":[{"id":-1,"channelId":3}]})", "unsigned 32-bit"},
      {R"({"op":"subscribe","subscriptions":[{"id":1.5,"channelId":3}]})", "unsigned 32-bit"},
      {R"({"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":3}]})", "unsigned 32-bit"},
      {R"({"op":"unsubscribe","subscriptionIds":["a"]})", "unsigned 32-bit"},
      {"{\"op\":\"subscribe\",\"subscriptions\":[", "not JSON"},
  };
  for (const auto& [text, what] : bad) {
    INFO(text);
    const auto r = fg::parseClient(text);
    REQUIRE(std::holds_alternative<fg::Malformed>(r));
    CHECK_THAT(std::get<fg::Malformed>(r).what, Catch::Contains(what));
  }
  // random bytes: always an answer, never an exception
  std::mt19937 rng(7);
  for (int i = 0; i < 2000; ++i) {
    std::string junk(rng() % 64, '\0');
    for (auto& c : junk) c = static_cast<char>(rng());
    if (i % 3 == 0) junk = "{\"op\":\"subscribe\",\"subscriptions\":[{\"id\":" + junk;
    CHECK_NOTHROW(fg::parseClient(junk));
  }
  CHECK_THAT(fg::describeClientBinary(reinterpret_cast<const uint8_t*>("\x01zz"), 3), Catch::Contains("publishing"));
  CHECK_THAT(fg::describeClientBinary(reinterpret_cast<const uint8_t*>("\x09"), 1), Catch::Contains("opcode 9"));
}

namespace {
core::KdTree tree() {
  core::KdTreeOptions o;
  o.initial_box = {core::Vec3(-64, -64, -32), core::Vec3(64, 64, 32)};  // halves down to 0.5 m exactly
  o.min_cell_size_m = 0.5;
  o.add_mode = core::AddMode::kSet;
  o.merge_across_sign = false;
  core::KdTree t(o);
  t.addBox({core::Vec3(-64, -64, -32), core::Vec3(64, 64, 4)}, -1);  // free space everywhere
  return t;
}
// what a client holds after applying SceneUpdates in order
struct Client {
  std::map<std::string, json> entities;
  void apply(const std::string& u) {
    if (u.empty()) return;
    const json j = json::parse(u);
    for (const auto& d : j["deletions"]) entities.erase(d["id"].get<std::string>());
    for (const auto& e : j["entities"]) entities[e["id"].get<std::string>()] = e;
  }
  size_t cubes() const {
    size_t n = 0;
    for (const auto& [id, e] : entities) n += e["cubes"].size();
    return n;
  }
  double volume() const {
    double v = 0;
    for (const auto& [id, e] : entities)
      for (const auto& c : e["cubes"])
        v += c["size"]["x"].get<double>() * c["size"]["y"].get<double>() * c["size"]["z"].get<double>();
    return v;
  }
};
size_t occupiedLeaves(const core::KdTree& t, double* volume) {
  size_t n = 0;
  *volume = 0;
  t.forEachLeaf([&](const core::Leaf& l) {
    if (l.value > 0) {
      ++n;
      *volume += l.box.volume();
    }
  });
  return n;
}
}  // namespace

TEST_CASE("scene: a client applying the tile updates holds exactly the tree's occupied leaves") {
  core::KdTree t = tree();
  web::MapScene scene(web::SceneOptions{16, 0, "ned", 0, 30});
  Client live;
  scene.markAll();
  live.apply(scene.update(t, 1));
  CHECK(live.cubes() == 0);

  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-60, 56);
  std::vector<core::Box> placed;
  for (int step = 0; step < 60; ++step) {
    const uint32_t before = t.version();
    // a wall, a cell cleared again, a big block (spanning tiles) now and then
    const core::Vec3 lo(std::floor(u(rng)), std::floor(u(rng)), -std::floor(std::abs(u(rng)) / 4) - 1);
    const core::Box b{lo, lo + core::Vec3(step % 7 == 0 ? 20 : 1, 0.5, 3)};
    t.addBox(b, 5);
    placed.push_back(b);
    if (step % 5 == 4) t.addBox(placed[rng() % placed.size()], -2);
    t.conglomerate();
    t.changedSince(before, [&](const core::Leaf& l) { scene.mark(l.box); });
    live.apply(scene.update(t, 100 + step));
    double vol = 0;
    const size_t n = occupiedLeaves(t, &vol);
    REQUIRE(live.cubes() == n);
    REQUIRE(scene.cubes() == n);
    REQUIRE(live.volume() == Approx(vol).epsilon(1e-3));  // sizes are printed to 0.1 mm
  }
  // a late joiner from full() holds the same
  Client late;
  late.apply(scene.full(999));
  CHECK(late.cubes() == live.cubes());
  CHECK(late.entities.size() == live.entities.size());
  // clearing everything deletes every tile
  const uint32_t before = t.version();
  t.addBox({core::Vec3(-64, -64, -32), core::Vec3(64, 64, 4)}, -1);
  t.changedSince(before, [&](const core::Leaf& l) { scene.mark(l.box); });
  live.apply(scene.update(t, 2000));
  CHECK(live.entities.empty());
  CHECK(scene.tiles() == 0);
}

TEST_CASE("scene: cubes are coloured by height and an update carries its source stamp") {
  core::KdTree t = tree();
  t.addBox({core::Vec3(0, 0, -0.5), core::Vec3(0.5, 0.5, 0)}, 3);     // at the ground
  t.addBox({core::Vec3(0, 0, -29.5), core::Vec3(0.5, 0.5, -29)}, 3);  // 29 m up
  web::MapScene scene(web::SceneOptions{16, 0, "ned", 0, 30});
  scene.markAll();
  const json u = json::parse(scene.update(t, 5));
  REQUIRE(u["entities"].size() == 1);
  const auto& cubes = u["entities"][0]["cubes"];
  REQUIRE(cubes.size() == 2);
  const auto low = cubes[0]["pose"]["position"]["z"].get<double>() > -10 ? cubes[0] : cubes[1];
  const auto high = cubes[0]["pose"]["position"]["z"].get<double>() > -10 ? cubes[1] : cubes[0];
  CHECK(low["color"]["b"].get<double>() > low["color"]["r"].get<double>());    // blue end of the ramp
  CHECK(high["color"]["r"].get<double>() > high["color"]["b"].get<double>());  // red end
  CHECK(u["entities"][0]["frame_id"] == "ned");

  const uint32_t before = t.version();
  t.addBox({core::Vec3(4, 4, -2), core::Vec3(4.5, 4.5, -1.5)}, 3);
  t.changedSince(before, [&](const core::Leaf& l) { scene.mark(l.box); });
  const json v = json::parse(scene.update(t, 6, 1234567));
  REQUIRE(v["entities"].size() == 1);
  bool found = false;
  for (const auto& kv : v["entities"][0]["metadata"])
    found = found || (kv["key"] == "source_unix_ns" && kv["value"] == "1234567");
  CHECK(found);
  // nothing changed: no update at all
  CHECK(scene.update(t, 7).empty());
}

TEST_CASE("scene: free space goes coarse, cubes only where the leaves are free and none is occupied") {
  core::KdTreeOptions o;
  o.initial_box = {core::Vec3(-64, -64, -32), core::Vec3(64, 64, 32)};
  o.min_cell_size_m = 0.5;
  o.add_mode = core::AddMode::kSet;
  o.merge_across_sign = false;
  core::KdTree t(o);
  t.addBox({core::Vec3(0, 0, -8), core::Vec3(8, 8, 0)}, -400);        // 8 free cells of 4 m
  t.addBox({core::Vec3(1, 1, -2), core::Vec3(1.5, 1.5, -1.5)}, 900);  // one occupied cell in one of them
  web::SceneOptions so;
  so.content = web::SceneOptions::Content::kFreeCoarse;
  so.free_cell_m = 4;
  so.id_prefix = "free";
  web::MapScene free(so);
  free.markAll();
  const json u = json::parse(free.update(t, 1));
  size_t cubes = 0;
  for (const auto& e : u["entities"]) {
    CHECK(e["id"].get<std::string>().rfind("free/", 0) == 0);
    for (const auto& c : e["cubes"]) {
      ++cubes;
      CHECK(c["size"]["x"].get<double>() == Approx(4));
      CHECK(c["color"]["a"].get<double>() < 0.5);  // faint
      // never the cell with the occupied leaf
      const double x = c["pose"]["position"]["x"], y = c["pose"]["position"]["y"], z = c["pose"]["position"]["z"];
      CHECK_FALSE((x == Approx(2) && y == Approx(2) && z == Approx(-2)));
    }
  }
  CHECK(cubes == 7);
  // the occupied cell cleared: its coarse cell turns free on the next update
  const uint32_t before = t.version();
  t.addBox({core::Vec3(1, 1, -2), core::Vec3(1.5, 1.5, -1.5)}, -400);
  t.changedSince(before, [&](const core::Leaf& l) { free.mark(l.box); });
  const json v = json::parse(free.update(t, 2));
  REQUIRE(v["entities"].size() == 1);
  CHECK(free.cubes() == 8);
}
