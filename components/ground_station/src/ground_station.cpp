#include "helimap/ground_station/ground_station.hpp"

#include "helimap/config/schema.hpp"
#include "helimap/core/input_checks.hpp"
#include "helimap/io/colour.hpp"
#include "helimap/io/files.hpp"
#include "helimap/runtime/mission_clock.hpp"
#include "helimap/web/scene.hpp"
#include "helimap/web/server.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <deque>
#include <filesystem>
#include <map>
#include <mutex>

namespace helimap::ground_station {

using nlohmann::json;
namespace fg = web::foxglove;

void describe(config::Schema& s, Options& o) {
  s.field("bind", o.bind, "address to serve on (127.0.0.1: this host only; 0.0.0.0: every interface)");
  s.field("port", o.port, "HTTP and WebSocket port (Foxglove's default 8765; 0: any free port)", {0, 65535});
  s.field("web_root", o.web_root, "the page's directory (empty: the one built or installed with helimap)");
  s.field("three_dir", o.three_dir, "three.js (Debian's libjs-three)");
  s.field("url_file", o.url_file, "write the URL here once serving (empty: no file)");
  s.field("publish_period_s", o.publish_period_s, "send map updates, vehicles and status this often", {0.02, 60});
  s.field("tile_m", o.tile_m, "edge of the map's scene tiles (north x east)", {1, 1000});
  s.field("ground_down_m", o.ground_down_m, "colour scale: height 0 at this NED down", {-1e4, 1e4});
  s.field("colour_span_m", o.colour_span_m, "colour scale: the height at its top", {0.1, 1e4});
  s.field("free_cell_m", o.free_cell_m, "free space sent coarse, as cubes of this edge (0: not sent)", {0, 1000});
  s.field("trail_spacing_m", o.trail_spacing_m, "a trail point every this far", {0.01, 1000});
  s.field("trail_points", o.trail_points, "trail points kept per vehicle (the newest)", {2, 1000000});
  s.field("recent_changes", o.recent_changes, "change events a client is sent when it subscribes", {0, 100000});
  s.field("snapshot_timeout_s", o.snapshot_timeout_s, "ask again for a snapshot not complete in this time", {0.1, 600});
}

namespace {
enum ChannelId : uint32_t { kMap = 1, kVehicles = 2, kStatus = 3, kChanges = 4, kTf = 5, kFree = 6 };

std::vector<fg::Channel> channels() {
  const std::string obj = R"({"type":"object"})";
  return {
      {kMap, "/helimap/map", "json", "foxglove.SceneUpdate", obj, "jsonschema"},
      {kVehicles, "/helimap/vehicles", "json", "foxglove.SceneUpdate", obj, "jsonschema"},
      {kStatus, "/helimap/status", "json", "helimap.GroundStatus", obj, "jsonschema"},
      {kChanges, "/helimap/changes", "json", "helimap.MapChangeEvent", obj, "jsonschema"},
      {kTf, "/tf", "json", "foxglove.FrameTransform", obj, "jsonschema"},
      {kFree, "/helimap/free", "json", "foxglove.SceneUpdate", obj, "jsonschema"},
  };
}

json vec(const core::Vec3& v) {
  return {{"x", v.x()}, {"y", v.y()}, {"z", v.z()}};
}
json rgba(double r, double g, double b, double a = 1) {
  return {{"r", r}, {"g", g}, {"b", b}, {"a", a}};
}
json identity() {
  return {{"x", 0}, {"y", 0}, {"z", 0}, {"w", 1}};
}
json stamp(uint64_t ns) {
  return {{"sec", ns / 1'000'000'000ull}, {"nsec", ns % 1'000'000'000ull}};
}
// body -> NED = Rz(yaw) Ry(pitch) Rx(roll), as a quaternion
json quat(double roll, double pitch, double yaw) {
  const double cr = std::cos(roll / 2), sr = std::sin(roll / 2), cp = std::cos(pitch / 2), sp = std::sin(pitch / 2),
               cy = std::cos(yaw / 2), sy = std::sin(yaw / 2);
  return {{"w", cr * cp * cy + sr * sp * sy},
          {"x", sr * cp * cy - cr * sp * sy},
          {"y", cr * sp * cy + sr * cp * sy},
          {"z", cr * cp * sy - sr * sp * cy}};
}
const std::array<std::array<double, 3>, 6> kPalette = {
    {{0.95, 0.35, 0.2}, {0.2, 0.6, 1.0}, {0.3, 0.85, 0.3}, {0.9, 0.8, 0.2}, {0.8, 0.4, 0.9}, {0.2, 0.9, 0.9}}};

int64_t toInt(uint64_t v) {
  return static_cast<int64_t>(v);
}  // the window counters are two's complement

std::string findWebRoot(const std::string& configured) {
  if (!configured.empty()) return configured;
  for (const char* d : {HELIMAP_WEB_SOURCE_DIR, HELIMAP_WEB_INSTALL_DIR})
    if (std::filesystem::exists(std::string(d) + "/index.html")) return d;
  throw std::runtime_error(std::string("no web page found (looked in ") + HELIMAP_WEB_SOURCE_DIR + " and " +
                           HELIMAP_WEB_INSTALL_DIR + "); set web_root");
}
}  // namespace

struct GroundStation::Impl {
  struct Diag {
    uint8_t level = 0;
    std::string message;
    uint64_t samples_in = 0, samples_out = 0;
    std::map<std::string, uint64_t> counters;
  };
  struct Vehicle {
    bool has_pose = false;
    core::Vec3 pos = core::Vec3::Zero(), rpy = core::Vec3::Zero();
    uint8_t quality = 0;
    float sigma = 0;
    std::chrono::steady_clock::time_point pose_at{};
    std::deque<core::Vec3> trail;
    std::vector<core::Vec3> route;
    uint64_t route_seq = 0;
    std::map<std::string, Diag> diag;  // by component
    uint64_t map_leaves = 0;
    uint64_t deltas_applied = 0;
    std::chrono::steady_clock::time_point delta_at{};
    bool has_delta = false;
    // rates from the diagnostics counters
    uint64_t last_samples = 0, last_leaves_sent = 0, last_payload = 0;
    double payload_per_s = 0;
    uint64_t budget = 0;
    std::chrono::steady_clock::time_point payload_at{};
    std::chrono::steady_clock::time_point samples_at{}, leaves_at{};
    double samples_per_s = 0, leaves_per_s = 0;
    bool waiting_lock = false;
  };

  runtime::Context& ctx;
  runtime::Health& health;
  Options opt;
  std::mutex mu;  // the state below; the server's subscribe handler runs on its threads
  web::MapScene scene, free_scene;
  std::map<uint32_t, Vehicle> vehicles;
  std::deque<std::string> changes;
  uint32_t lock_holder = 0;
  uint64_t lock_token = 0;
  uint64_t shared_leaves = 0, shared_memory = 0, shared_version_stats = 0;
  std::map<std::string, Diag> site_diag;
  uint64_t change_events = 0;
  int64_t pending_source_ns = 0;  // the oldest vehicle change not yet in a map update (mission clock)

  std::unique_ptr<live::ReplicaClient> replica;
  std::unique_ptr<web::FoxgloveServer> server;
  std::unique_ptr<dds::Subscription<helimap_msg_NavState>> nav_reader;
  std::unique_ptr<dds::Subscription<helimap_msg_Route>> route_reader;
  std::unique_ptr<dds::Subscription<helimap_msg_MapChangeEvent>> change_reader;
  std::unique_ptr<dds::Subscription<helimap_msg_Diagnostics>> diag_reader;
  std::unique_ptr<dds::Subscription<helimap_msg_MapStats>> stats_reader;
  std::unique_ptr<dds::Subscription<helimap_msg_LockGrant>> grant_reader;

  Impl(runtime::Context& c, runtime::Health& h, Options o)
      : ctx(c),
        health(h),
        opt(std::move(o)),
        scene(web::SceneOptions{opt.tile_m, 0, "ned", opt.ground_down_m, opt.colour_span_m}),
        free_scene(web::SceneOptions{opt.tile_m, 0, "ned", opt.ground_down_m, opt.colour_span_m,
                                     web::SceneOptions::Content::kFreeCoarse, opt.free_cell_m, "free"}) {}

  static uint64_t nowNs() { return static_cast<uint64_t>(std::max<int64_t>(0, dds::nowNs())); }

  // the replica's figures, copied on the executor thread: status() also runs on the server's threads
  bool rep_ready = false;
  uint64_t rep_version = 0, rep_leaves = 0, rep_memory = 0;
  void cacheReplica() {
    rep_ready = replica && replica->ready();
    rep_version = rep_ready ? replica->replica().version() : 0;
    rep_leaves = rep_ready ? replica->replica().tree().leafCount() : 0;
    rep_memory = rep_ready ? replica->replica().tree().memoryBytes() : 0;
  }

  // ---- what the channels carry (under mu) ----
  std::string tf(uint64_t ns) const {
    // NED seen from a z-up (ENU) frame: x_enu = y_ned, y_enu = x_ned, z_enu = -z_ned
    const double h = std::sqrt(0.5);
    return json{{"timestamp", stamp(ns)},
                {"parent_frame_id", "enu"},
                {"child_frame_id", "ned"},
                {"translation", {{"x", 0}, {"y", 0}, {"z", 0}}},
                {"rotation", {{"x", h}, {"y", h}, {"z", 0}, {"w", 0}}}}
        .dump();
  }

  json windowOf(const Vehicle& v) const {
    auto it = v.diag.find("local_mapper");
    if (it == v.diag.end()) return nullptr;
    const auto& c = it->second.counters;
    static const char* kLo[3] = {"window_lo_n_mm", "window_lo_e_mm", "window_lo_d_mm"};
    static const char* kHi[3] = {"window_hi_n_mm", "window_hi_e_mm", "window_hi_d_mm"};
    json lo = json::array(), hi = json::array();
    for (int i = 0; i < 3; ++i) {
      auto a = c.find(kLo[i]), b = c.find(kHi[i]);
      if (a == c.end() || b == c.end()) return nullptr;
      lo.push_back(toInt(a->second) / 1000.0);
      hi.push_back(toInt(b->second) / 1000.0);
    }
    return {{"lo", lo}, {"hi", hi}};
  }

  std::string vehiclesScene(uint64_t ns) const {
    json ents = json::array();
    for (const auto& [id, v] : vehicles) {
      const auto& col = kPalette[(id - 1) % kPalette.size()];
      json lines = json::array(), arrows = json::array(), texts = json::array();
      if (v.trail.size() >= 2) {
        json pts = json::array();
        for (const auto& p : v.trail) pts.push_back(vec(p));
        lines.push_back({{"type", 0},
                         {"pose", {{"position", vec(core::Vec3::Zero())}, {"orientation", identity()}}},
                         {"thickness", 2},
                         {"scale_invariant", true},
                         {"points", pts},
                         {"color", rgba(col[0], col[1], col[2], 0.9)},
                         {"colors", json::array()},
                         {"indices", json::array()}});
      }
      if (v.route.size() >= 1 && v.has_pose) {
        json pts = json::array();
        pts.push_back(vec(v.pos));
        for (const auto& p : v.route) pts.push_back(vec(p));
        lines.push_back({{"type", 0},
                         {"pose", {{"position", vec(core::Vec3::Zero())}, {"orientation", identity()}}},
                         {"thickness", 1},
                         {"scale_invariant", true},
                         {"points", pts},
                         {"color", rgba(1, 1, 1, 0.6)},
                         {"colors", json::array()},
                         {"indices", json::array()}});
      }
      const json w = windowOf(v);
      if (!w.is_null()) {
        const core::Vec3 lo(w["lo"][0], w["lo"][1], w["lo"][2]), hi(w["hi"][0], w["hi"][1], w["hi"][2]);
        json pts = json::array();
        auto corner = [&](int i) {
          return core::Vec3(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
        };
        for (int a = 0; a < 8; ++a)
          for (int bit = 1; bit < 8; bit <<= 1)
            if (!(a & bit)) {
              pts.push_back(vec(corner(a)));
              pts.push_back(vec(corner(a | bit)));
            }
        lines.push_back({{"type", 2},
                         {"pose", {{"position", vec(core::Vec3::Zero())}, {"orientation", identity()}}},
                         {"thickness", 1},
                         {"scale_invariant", true},
                         {"points", pts},
                         {"color", rgba(col[0], col[1], col[2], 0.5)},
                         {"colors", json::array()},
                         {"indices", json::array()}});
      }
      if (v.has_pose) {
        arrows.push_back({{"pose", {{"position", vec(v.pos)}, {"orientation", quat(v.rpy.x(), v.rpy.y(), v.rpy.z())}}},
                          {"shaft_length", 3.0},
                          {"shaft_diameter", 0.8},
                          {"head_length", 2.0},
                          {"head_diameter", 2.0},
                          {"color", rgba(col[0], col[1], col[2])}});
        texts.push_back({{"pose", {{"position", vec(v.pos - core::Vec3(0, 0, 4))}, {"orientation", identity()}}},
                         {"billboard", true},
                         {"font_size", 14},
                         {"scale_invariant", true},
                         {"color", rgba(1, 1, 1)},
                         {"text", "heli " + std::to_string(id)}});
      }
      ents.push_back({{"timestamp", stamp(ns)},
                      {"frame_id", "ned"},
                      {"id", "vehicle/" + std::to_string(id)},
                      {"lifetime", {{"sec", 0}, {"nsec", 0}}},
                      {"frame_locked", false},
                      {"metadata", json::array({{{"key", "vehicle_id"}, {"value", std::to_string(id)}}})},
                      {"arrows", arrows},
                      {"cubes", json::array()},
                      {"spheres", json::array()},
                      {"cylinders", json::array()},
                      {"lines", lines},
                      {"triangles", json::array()},
                      {"texts", texts},
                      {"models", json::array()}});
    }
    return json{{"deletions", json::array()}, {"entities", ents}}.dump();
  }

  static uint8_t worst(const std::map<std::string, Diag>& d, std::string* msg) {
    uint8_t l = 0;
    for (const auto& [name, x] : d)
      if (x.level > l || (msg->empty() && x.level == l && x.level > 0)) {
        l = x.level;
        *msg = name + ": " + x.message;
      }
    return l;
  }

  std::string status(uint64_t ns) const {
    const auto now = std::chrono::steady_clock::now();
    const bool ready = rep_ready;
    const uint64_t version = rep_version;
    json vs = json::array();
    for (const auto& [id, v] : vehicles) {
      std::string msg;
      const uint8_t level = worst(v.diag, &msg);
      json o{{"id", id},
             {"has_pose", v.has_pose},
             {"position_ned_m", {v.pos.x(), v.pos.y(), v.pos.z()}},
             {"rpy_rad", {v.rpy.x(), v.rpy.y(), v.rpy.z()}},
             {"nav_quality", v.quality},
             {"position_sigma_m", v.sigma},
             {"pose_age_s", v.has_pose ? std::chrono::duration<double>(now - v.pose_at).count() : -1.0},
             {"samples_per_s", v.samples_per_s},
             {"map_leaves", v.map_leaves},
             {"deltas_applied", v.deltas_applied},
             {"delta_age_s", v.has_delta ? std::chrono::duration<double>(now - v.delta_at).count() : -1.0},
             {"delta_leaves_per_s", v.leaves_per_s},
             // the deltas' payload (packed or 28-byte MapBox records), before headers
             {"delta_bytes_per_s", v.last_payload ? v.payload_per_s : v.leaves_per_s * 28},
             {"link_budget_bytes_per_s", v.budget},
             {"lock", lock_holder == id ? "holds" : (v.waiting_lock ? "waiting" : "idle")},
             {"diag_level", level},
             {"diag_message", msg},
             {"route_points", v.route.size()},
             {"window", windowOf(v)}};
      vs.push_back(o);
    }
    std::string site_msg;
    const uint8_t site_level = worst(site_diag, &site_msg);
    json stops = json::array();
    for (int i = 0; i <= 4; ++i) {
      const auto c = io::ramp(i / 4.0);
      stops.push_back({c.r, c.g, c.b});
    }
    const auto sc = server ? server->counters() : web::ServerCounters{};
    return json{
        {"stamp_ns", ns},
        {"mission_s", runtime::missionNowNs() / 1e9},
        {"shared",
         {{"ready", ready},
          {"version", version},
          {"epoch", version >> 32},
          {"tree_version", version & 0xffffffffu},
          {"leaves", rep_leaves},
          {"memory_bytes", rep_memory},
          {"merger_leaves", shared_leaves},
          {"merger_memory_bytes", shared_memory},
          {"occupied_cubes", scene.cubes()},
          {"occupied_m3", scene.occupiedVolume()},
          {"tiles", scene.tiles()}}},
        {"lock", {{"holder", lock_holder}, {"token", lock_token}}},
        {"site", {{"diag_level", site_level}, {"diag_message", site_msg}}},
        {"legend",
         {{"height_min_m", 0.0},
          {"height_max_m", opt.colour_span_m},
          {"ground_down_m", opt.ground_down_m},
          {"stops", stops}}},
        {"vehicles", vs},
        {"ground", {{"clients", sc.clients_now}, {"bytes_sent", sc.bytes_sent}, {"change_events", change_events}}}}
        .dump();
  }

  // ---- inputs (executor thread) ----
  void onNav() {
    nav_reader->take([&](const helimap_msg_NavState& m, const dds_sample_info_t& info) {
      // a vehicle speaks only for itself (and cannot grow the vehicle table with made-up ids)
      if (!dds::writerMayClaim(*nav_reader, info, m.vehicle_id, ctx.participant.secure())) {
        health.reject("nav_wrong_vehicle");
        return;
      }
      const core::Vec3 p(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
      const core::Vec3 r(m.rpy_rad[0], m.rpy_rad[1], m.rpy_rad[2]);
      if (!p.allFinite() || !r.allFinite() || p.cwiseAbs().maxCoeff() > 1e6 || m.vehicle_id == 0) {
        health.reject("bad_nav");
        return;
      }
      std::lock_guard lk(mu);
      auto& v = vehicles[m.vehicle_id];
      v.has_pose = true;
      v.pos = p;
      v.rpy = r;
      v.quality = m.quality;
      v.sigma = m.position_sigma_m;
      v.pose_at = std::chrono::steady_clock::now();
      if (v.trail.empty() || (v.trail.back() - p).norm() >= opt.trail_spacing_m) {
        v.trail.push_back(p);
        while (v.trail.size() > static_cast<size_t>(opt.trail_points)) v.trail.pop_front();
      }
      health.in();
    });
  }
  void onRoute() {
    route_reader->take([&](const helimap_msg_Route& m, const dds_sample_info_t& info) {
      if (!fromOwner(*route_reader, info, m.vehicle_id, "route")) return;
      auto r = live::routeFromWire(m);
      if (!r) {
        health.reject("bad_route");
        return;
      }
      std::lock_guard lk(mu);
      auto& v = vehicles[r->vehicle_id];
      v.route = r->waypoints;
      v.route_seq = r->seq;
    });
  }
  void onChange() {
    change_reader->take([&](const helimap_msg_MapChangeEvent& m, const dds_sample_info_t& info) {
      if (!fromOwner(*change_reader, info, m.vehicle_id, "change_event")) return;
      const core::Box b = live::coreBox(m.cell);
      if (!b.lo.allFinite() || !b.hi.allFinite() || (b.hi - b.lo).minCoeff() <= 0) {
        health.reject("bad_change_event");
        return;
      }
      const std::string e = json{
          {"vehicle_id", m.vehicle_id},
          {"seq", m.seq},
          {"stamp_ns", m.stamp_ns},
          {"kind", m.kind == 0 ? "new" : "vanished"},
          {"lo", {b.lo.x(), b.lo.y(), b.lo.z()}},
          {"hi", {b.hi.x(), b.hi.y(), b.hi.z()}},
          {"value", m.cell.value},
          {"prior_value",
           m.prior_value}}.dump();
      std::lock_guard lk(mu);
      ++change_events;
      changes.push_back(e);
      while (changes.size() > static_cast<size_t>(opt.recent_changes)) changes.pop_front();
      if (server) server->publish(kChanges, nowNs(), e);
    });
  }
  void onDiag() {
    diag_reader->take([&](const helimap_msg_Diagnostics& m, const dds_sample_info_t& info) {
      if (!fromOwner(*diag_reader, info, m.vehicle_id, "diagnostics")) return;
      // bounded: a component's few dozen counters, short names; a vehicle's few components
      if (const std::string why = core::checkDiagnostics(m.component, m.message, m.counters._length,
                                                         dds::view<helimap_msg_Counter>(m.counters));
          !why.empty()) {
        health.reject("diagnostics_" + why.substr(0, why.find(':')));
        ctx.log.throttled(runtime::LogLevel::kWarn, "diagnostics_check", "a Diagnostics sample refused: " + why);
        return;
      }
      Diag d;
      d.level = m.level;
      d.message = m.message ? m.message : "";
      d.samples_in = m.samples_in;
      d.samples_out = m.samples_out;
      for (const auto& c : dds::view<helimap_msg_Counter>(m.counters))
        if (c.name) d.counters[c.name] = c.value;
      const std::string comp = m.component ? m.component : "?";
      std::lock_guard lk(mu);
      if (m.vehicle_id == 0) {
        if (!site_diag.count(comp) && site_diag.size() >= core::DiagnosticsLimits{}.max_components) {
          health.reject("diagnostics_too_many_components");
          return;
        }
        site_diag[comp] = std::move(d);
        return;
      }
      auto& v = vehicles[m.vehicle_id];
      if (!v.diag.count(comp) && v.diag.size() >= core::DiagnosticsLimits{}.max_components) {
        health.reject("diagnostics_too_many_components");
        return;
      }
      const auto now = std::chrono::steady_clock::now();
      // a rate from two diagnostics of the same component (each has its own clock here)
      auto rate = [&](uint64_t cur, uint64_t& last, std::chrono::steady_clock::time_point& at, double& out) {
        const double dt = std::chrono::duration<double>(now - at).count();
        if (last && cur >= last && dt > 0 && dt < 10) out = (cur - last) / dt;
        last = cur;
        at = now;
      };
      if (comp == "scanner_driver") rate(d.samples_out, v.last_samples, v.samples_at, v.samples_per_s);
      if (comp == "global_mapper") {
        rate(d.counters["leaves_sent"], v.last_leaves_sent, v.leaves_at, v.leaves_per_s);
        if (d.counters.count("link_payload_bytes"))
          rate(d.counters["link_payload_bytes"], v.last_payload, v.payload_at, v.payload_per_s);
        v.budget = d.counters["link_budget_bytes_per_s"];
      }
      v.diag[comp] = std::move(d);
    });
  }
  // A sample about vehicle `id` (0: the site) only from a writer that may speak for it: a vehicle's
  // own partition, the site's for 0 (docs/security.md); else refused and counted
  template <class R>
  bool fromOwner(const R& r, const dds_sample_info_t& info, uint32_t id, const char* what) {
    bool ok = false;
    if (id == 0) {
      ok = dds::writerIsSite(r, info, ctx.participant.secure());
    } else {
      ok = dds::writerMayClaim(r, info, id, ctx.participant.secure());
    }
    if (!ok) health.reject(std::string(what) + "_wrong_vehicle");
    return ok;
  }

  void onStats() {
    stats_reader->take([&](const helimap_msg_MapStats& m, const dds_sample_info_t& info) {
      if (!fromOwner(*stats_reader, info, m.map_id < 1'000'000 ? m.map_id : 1'000'000, "stats")) return;
      std::lock_guard lk(mu);
      if (m.map_id == 0) {
        shared_leaves = m.leaves;
        shared_memory = m.memory_bytes;
        shared_version_stats = m.version;
        const auto now = std::chrono::steady_clock::now();
        for (const auto& c : dds::view<helimap_msg_VehicleContribution>(m.contributions)) {
          auto& v = vehicles[c.vehicle_id];
          if (!v.has_delta || c.deltas_applied != v.deltas_applied) {
            v.has_delta = true;
            v.delta_at = now;
          }
          v.deltas_applied = c.deltas_applied;
        }
      } else if (m.map_id < 1'000'000) {
        vehicles[m.map_id].map_leaves = m.leaves;
      }
    });
  }
  void onGrant() {
    grant_reader->take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
      std::lock_guard lk(mu);
      auto& v = vehicles[g.requester_id];
      switch (g.status) {
        case helimap_msg_LOCK_GRANTED:
          lock_holder = g.requester_id;
          lock_token = g.token;
          v.waiting_lock = false;
          break;
        case helimap_msg_LOCK_QUEUED:
          v.waiting_lock = true;
          break;
        default:
          v.waiting_lock = false;
          if (lock_holder == g.requester_id) lock_holder = 0;
          break;
      }
    });
  }

  void tick() {
    std::lock_guard lk(mu);
    if (!server) return;  // deactivated (in a container, other components' timers may still run us)
    cacheReplica();
    const uint64_t ns = nowNs();
    if (replica->ready() && scene.pending()) {
      const auto t0 = std::chrono::steady_clock::now();
      const int64_t src =
          pending_source_ns > 0
              ? runtime::missionEpochNs() + runtime::toReal(std::chrono::nanoseconds(pending_source_ns)).count()
              : 0;
      const std::string u = scene.update(replica->replica().tree(), ns, src);
      pending_source_ns = 0;
      if (!u.empty()) {
        server->publish(kMap, ns, u);
        health.out();
        health.count("map_update_bytes", u.size());
      }
      health.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    if (replica->ready() && opt.free_cell_m > 0 && free_scene.pending()) {
      const std::string u = free_scene.update(replica->replica().tree(), ns);
      if (!u.empty()) server->publish(kFree, ns, u);
    }
    server->publish(kVehicles, ns, vehiclesScene(ns));
    server->publish(kStatus, ns, status(ns));
    const auto c = server->counters();
    health.set("clients", c.clients_now);
    health.set("connections", c.connections);
    health.set("subscriptions", c.subscriptions_now);
    health.set("ws_messages_sent", c.messages_sent);
    health.set("ws_bytes_sent", c.bytes_sent);
    health.set("clients_dropped", c.clients_dropped);
    health.set("client_malformed", c.client_malformed);
    health.set("client_unsupported", c.client_unsupported);
    health.set("client_too_big", c.client_too_big);
    health.set("map_version", replica->ready() ? replica->replica().version() : 0);
    health.set("map_cubes", scene.cubes());
    health.status(replica->ready() ? 0 : 1, replica->ready() ? "serving " + server->url() : "waiting for a snapshot");
  }

  // a client subscribed: its first message is the channel's whole state (server thread)
  void onSubscribe(uint32_t channel, const web::FoxgloveServer::Activate& activate) {
    std::lock_guard lk(mu);
    const uint64_t ns = nowNs();
    switch (channel) {
      case kMap:
        activate({scene.full(ns)}, ns);
        break;
      case kVehicles:
        activate({vehiclesScene(ns)}, ns);
        break;
      case kStatus:
        activate({status(ns)}, ns);
        break;
      case kChanges:
        activate({changes.begin(), changes.end()}, ns);
        break;
      case kTf:
        activate({tf(ns)}, ns);
        break;
      case kFree:
        activate({free_scene.full(ns)}, ns);
        break;
      default:
        activate({}, ns);
    }
  }
};

GroundStation::GroundStation(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), impl_(std::make_unique<Impl>(ctx_, health_, std::move(o))) {}
GroundStation::~GroundStation() = default;

void GroundStation::configure(dds::Executor& exec) {
  auto& im = *impl_;
  auto& p = ctx_.participant;
  live::ReplicaOptions ro;
  ro.map_id = 0;
  ro.snapshot_timeout = std::chrono::milliseconds(static_cast<int64_t>(im.opt.snapshot_timeout_s * 1000));
  im.replica = std::make_unique<live::ReplicaClient>(p, exec, ro);
  im.replica->onApplied([this](std::span<const core::DeltaLeaf> leaves) {
    std::lock_guard lk(impl_->mu);
    impl_->cacheReplica();
    for (const auto& l : leaves) {
      impl_->scene.mark(l.box);
      if (impl_->opt.free_cell_m > 0) impl_->free_scene.mark(l.box);
    }
    const int64_t src = impl_->replica->lastSourceStampNs();
    if (src > 0 && (impl_->pending_source_ns <= 0 || src < impl_->pending_source_ns)) impl_->pending_source_ns = src;
  });
  im.replica->onSnapshot([this] {
    std::lock_guard lk(impl_->mu);
    impl_->cacheReplica();
    impl_->scene.markAll();
    impl_->free_scene.markAll();
    ctx_.log.info("shared map snapshot loaded: version " + std::to_string(impl_->replica->replica().version()) + ", " +
                  std::to_string(impl_->replica->replica().tree().leafCount()) + " leaves");
  });
  im.nav_reader = std::make_unique<dds::Subscription<helimap_msg_NavState>>(
      p, dds::topics::kNavState, dds::profiles::nav(), dds::profiles::nav(16));
  im.route_reader =
      std::make_unique<dds::Subscription<helimap_msg_Route>>(p, dds::topics::kRoute, dds::profiles::route());
  im.change_reader = std::make_unique<dds::Subscription<helimap_msg_MapChangeEvent>>(p, dds::topics::kMapChanges,
                                                                                     dds::profiles::delta());
  im.diag_reader = std::make_unique<dds::Subscription<helimap_msg_Diagnostics>>(p, dds::topics::kDiagnostics,
                                                                                dds::Qos::diagnostics());
  im.stats_reader =
      std::make_unique<dds::Subscription<helimap_msg_MapStats>>(p, dds::topics::kMapStats, dds::profiles::stats());
  im.grant_reader =
      std::make_unique<dds::Subscription<helimap_msg_LockGrant>>(p, dds::topics::kLockGrant, dds::profiles::lock());
  exec.add(*im.nav_reader, {[this] { impl_->onNav(); }, nullptr, nullptr});
  exec.add(*im.route_reader, {[this] { impl_->onRoute(); }, nullptr, nullptr});
  exec.add(*im.change_reader, {[this] { impl_->onChange(); }, nullptr, nullptr});
  exec.add(*im.diag_reader, {[this] { impl_->onDiag(); }, nullptr, nullptr});
  exec.add(*im.stats_reader, {[this] { impl_->onStats(); }, nullptr, nullptr});
  exec.add(*im.grant_reader, {[this] { impl_->onGrant(); }, nullptr, nullptr});

  web::ServerOptions so;
  so.bind = im.opt.bind;
  so.port = im.opt.port;
  so.web_root = findWebRoot(im.opt.web_root);
  so.three_dir = im.opt.three_dir;
  if (!std::filesystem::exists(so.three_dir + "/three.min.js"))
    ctx_.log.warn(so.three_dir + "/three.min.js is missing (install Debian's libjs-three): the page will not draw");
  im.server = std::make_unique<web::FoxgloveServer>(
      so, channels(), [this](uint32_t ch, const web::FoxgloveServer::Activate& a) { impl_->onSubscribe(ch, a); },
      [this](int level, const std::string& s) {
        ctx_.log.throttled(level >= 2 ? runtime::LogLevel::kError : runtime::LogLevel::kWarn, "client", s);
      });
  const std::string url = im.server->url();
  ctx_.log.info("live view at " + url + " (Foxglove: ws://" + im.opt.bind + ":" + std::to_string(im.server->port()) +
                "/)");
  if (!im.opt.url_file.empty()) io::atomicWriteFile(im.opt.url_file, url + "\n");
  exec.every(std::chrono::milliseconds(static_cast<int64_t>(im.opt.publish_period_s * 1000)),
             [this] { impl_->tick(); });
}

void GroundStation::deactivate() {
  auto& im = *impl_;
  if (im.server) im.server->broadcastStatus(fg::StatusLevel::kInfo, "helimap-ground is stopping");
  const auto c = im.server ? im.server->counters() : web::ServerCounters{};
  ctx_.log.info("served " + std::to_string(c.connections) + " connections, " + std::to_string(c.messages_sent) +
                " messages, " + std::to_string(c.bytes_sent) + " bytes");
  im.server.reset();
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<GroundStation, Options>(
      "ground_station", "helimap-ground",
      "The ground station: a replica of the shared map, the vehicles and diagnostics, served as a live web view "
      "and over the Foxglove WebSocket protocol.",
      false, &describe);
}

}  // namespace helimap::ground_station
