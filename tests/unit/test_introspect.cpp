// helimap::introspect: the description of every IDL type matches the C layout
// the compiler gave the generated structs (no member missing or out of order),
// and JSON / text / YAML round-trip every type exactly, with bad data refused
// naming the member.
#include "helimap/introspect/introspect.hpp"
#include "helimap/introspect/topics.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <set>

using namespace helimap;
namespace is = helimap::introspect;

namespace {

size_t alignOf(const is::Field& f);
size_t alignOf(const is::Element& e) {
  if (e.kind == is::Kind::kStruct) {
    size_t a = 1;
    for (const auto& f : e.type->fields) a = std::max(a, alignOf(f));
    return a;
  }
  return e.size;  // scalars and char*: their own size on the platforms helimap builds for
}
size_t alignOf(const is::Field& f) {
  return f.sequence ? alignof(dds_sequence_t) : alignOf(f.elem);
}
size_t spanOf(const is::Field& f) {
  if (f.sequence) return sizeof(dds_sequence_t);
  return f.elem.size * (f.array ? f.array : 1);
}

// Lays the members out as a C compiler does: a member missing from the
// description, or one out of order, moves every later offset or the size.
void checkLayout(const is::TypeDesc& t) {
  INFO(t.name);
  size_t off = 0, align = 1;
  for (const auto& f : t.fields) {
    INFO(f.name);
    const size_t a = alignOf(f);
    align = std::max(align, a);
    off = (off + a - 1) / a * a;
    CHECK(f.offset == off);
    off += spanOf(f);
  }
  off = (off + align - 1) / align * align;
  CHECK(t.size == off);
}

// ---- random samples, filled through the description

void fillRandom(char* p, const is::TypeDesc& t, std::mt19937_64& rng);

void fillElement(char* p, const is::Element& e, std::mt19937_64& rng) {
  std::uniform_int_distribution<uint64_t> u;
  const uint64_t r = u(rng);
  const auto pick = [&](auto v) { std::memcpy(p, &v, sizeof v); };
  switch (e.kind) {
    case is::Kind::kBool:
      pick(static_cast<bool>(r & 1));
      break;
    case is::Kind::kU8:
      pick(static_cast<uint8_t>(r));
      break;
    case is::Kind::kU16:
      pick(static_cast<uint16_t>(r));
      break;
    case is::Kind::kU32:
      pick(static_cast<uint32_t>(r));
      break;
    case is::Kind::kU64:
      pick(r % 4 == 0 ? std::numeric_limits<uint64_t>::max() : r);
      break;
    case is::Kind::kI8:
      pick(static_cast<int8_t>(r));
      break;
    case is::Kind::kI16:
      pick(static_cast<int16_t>(r));
      break;
    case is::Kind::kI32:
      pick(static_cast<int32_t>(r));
      break;
    case is::Kind::kI64:
      pick(r % 4 == 0 ? std::numeric_limits<int64_t>::min() : static_cast<int64_t>(r));
      break;
    case is::Kind::kF32: {
      const float specials[] = {0.1f, -0.0f, 1e-45f, std::numeric_limits<float>::max(), NAN, INFINITY, -INFINITY};
      float v;
      if (r % 3 == 0)
        v = specials[(r >> 8) % 7];
      else {
        const auto bits = static_cast<uint32_t>(r >> 16);
        std::memcpy(&v, &bits, sizeof v);
        if (std::isnan(v)) v = 1.5f;
      }
      pick(v);
      break;
    }
    case is::Kind::kF64: {
      double v;
      if (r % 3 == 0) {
        const double specials[] = {0.1, -0.0, 5e-324, std::numeric_limits<double>::max(), NAN, INFINITY, -INFINITY};
        v = specials[(r >> 8) % 7];
      } else {
        std::memcpy(&v, &r, sizeof v);
        if (std::isnan(v)) v = -2.25;
      }
      pick(v);
      break;
    }
    case is::Kind::kString: {
      static const std::string kChars = "abcXYZ019 _-/\"\\\n\t{}[]:,#'&*!|>%@`";
      std::string s;
      for (uint64_t i = 0, n = r % 12; i < n; ++i) s += kChars[(r >> (i * 5)) % kChars.size()];
      char* d = dds_string_dup(s.c_str());
      std::memcpy(p, &d, sizeof d);
      break;
    }
    case is::Kind::kStruct:
      fillRandom(p, *e.type, rng);
      break;
  }
}

void fillRandom(char* p, const is::TypeDesc& t, std::mt19937_64& rng) {
  for (const auto& f : t.fields) {
    char* m = p + f.offset;
    if (f.sequence) {
      auto* s = reinterpret_cast<dds_sequence_t*>(m);
      const uint32_t n = static_cast<uint32_t>(rng() % 5);
      s->_buffer = n ? static_cast<uint8_t*>(dds_alloc(n * f.elem.size)) : nullptr;
      s->_length = s->_maximum = n;
      s->_release = true;
      for (uint32_t i = 0; i < n; ++i) fillElement(reinterpret_cast<char*>(s->_buffer) + i * f.elem.size, f.elem, rng);
    } else {
      for (uint32_t i = 0; i < (f.array ? f.array : 1); ++i) fillElement(m + i * f.elem.size, f.elem, rng);
    }
  }
}

struct Sample {
  const is::TypeDesc& t;
  void* p;
  explicit Sample(const is::TypeDesc& td) : t(td), p(dds_alloc(td.size)) {}
  ~Sample() { dds_sample_free(p, t.descriptor, DDS_FREE_ALL); }
  Sample(const Sample&) = delete;
};

}  // namespace

TEST_CASE("introspect: every IDL struct is described, laid out as the compiler laid out the generated C",
          "[unit][introspect]") {
  const auto& all = is::allTypes();
  CHECK(all.size() == 29);
  std::set<std::string> names;
  for (const auto* t : all) {
    names.insert(t->name);
    REQUIRE(t->descriptor != nullptr);
    CHECK(t->size == t->descriptor->m_size);
    CHECK_FALSE(t->fields.empty());
    checkLayout(*t);
  }
  CHECK(names.size() == all.size());
  // spot checks against the IDL
  const auto& sb = is::typeOf<helimap_msg_ScanBatch>();
  std::vector<std::string> members;
  for (const auto& f : sb.fields) members.emplace_back(f.name);
  CHECK(members == std::vector<std::string>{"vehicle_id", "sensor_id", "seq", "first_stamp_ns", "sample_period_ns",
                                            "rejected", "mount", "min_range_m", "max_range_m", "samples"});
  CHECK(sb.find("vehicle_id")->key);
  CHECK(sb.find("sensor_id")->key);
  CHECK_FALSE(sb.find("seq")->key);
  CHECK(sb.find("samples")->sequence);
  CHECK(sb.find("samples")->elem.type == &is::typeOf<helimap_msg_ScanSample>());
  CHECK(sb.find("mount")->elem.kind == is::Kind::kStruct);
  CHECK(is::typeOf<helimap_msg_SensorMount>().find("rpy_rad")->array == 3);
  CHECK(is::typeOf<helimap_msg_Diagnostics>().find("component")->elem.kind == is::Kind::kString);
  CHECK(is::typeOf<helimap_msg_Diagnostics>().find("component")->key);
  CHECK(is::typeOf<helimap_msg_LockRequest>().find("renew")->elem.kind == is::Kind::kBool);
  CHECK(is::typeOf<helimap_msg_MapDelta>().find("packed_leaves")->elem.kind == is::Kind::kU8);
  CHECK(is::findType("NavState") == &is::typeOf<helimap_msg_NavState>());
  CHECK(is::findType("helimap::msg::NavState") == &is::typeOf<helimap_msg_NavState>());
  CHECK(is::findType("helimap_msg_NavState") == &is::typeOf<helimap_msg_NavState>());
  CHECK(is::findType("Nope") == nullptr);
  CHECK(is::outline(sb).find("  ScanSample[] samples\n    uint32 slot\n") != std::string::npos);
}

TEST_CASE("introspect: every helimap topic has its type, descriptor and vehicle member", "[unit][introspect]") {
  std::set<std::string> names;
  for (const auto& e : is::helimapTopics()) {
    INFO(e.name);
    names.insert(e.name);
    REQUIRE(e.type != nullptr);
    CHECK(e.descriptor == e.type->descriptor);
    if (e.vehicle_member) {
      const is::Field* f = e.type->find(e.vehicle_member);
      REQUIRE(f != nullptr);
      CHECK(f->elem.kind == is::Kind::kU32);
    }
  }
  CHECK(names.size() == 23);
  CHECK(is::findTopic("nav") == is::findTopic("helimap/nav"));
  CHECK(is::findTopic("helimap/nav")->type == &is::typeOf<helimap_msg_NavState>());
  CHECK(is::findTopic("nope") == nullptr);
}

TEST_CASE("introspect: random samples of every type round-trip through JSON and through the text form exactly",
          "[unit][introspect]") {
  std::mt19937_64 rng(20261220);
  for (const auto* t : is::allTypes()) {
    for (int trial = 0; trial < 40; ++trial) {
      INFO(t->name << " trial " << trial);
      Sample a(*t);
      fillRandom(static_cast<char*>(a.p), *t, rng);
      const std::string json = is::toJson(a.p, *t);
      Sample b(*t);
      is::fromText(json, b.p, *t);
      CHECK(is::toJson(b.p, *t) == json);
      const std::string text = is::toText(a.p, *t);
      Sample c(*t);
      INFO(text);
      is::fromText(text, c.p, *t);
      CHECK(is::toJson(c.p, *t) == json);
    }
  }
}

namespace {
// Does the JSON (read as YAML) have the shape the schema (read as YAML) describes? The keywords
// jsonSchema writes: type (one or a list), properties (all of them, no others), items, min/maxItems.
bool conforms(const YAML::Node& v, const YAML::Node& schema, std::string& why, const std::string& at) {
  std::vector<std::string> types;
  if (schema["type"].IsSequence())
    for (const auto& t : schema["type"]) types.push_back(t.as<std::string>());
  else
    types.push_back(schema["type"].as<std::string>());
  for (const auto& type : types) {
    if (type == "object" && v.IsMap()) {
      size_t n = 0;
      for (const auto& p : schema["properties"]) {
        ++n;
        const std::string k = p.first.as<std::string>();
        if (!v[k]) {
          why = at + "." + k + " missing";
          return false;
        }
        if (!conforms(v[k], p.second, why, at + "." + k)) return false;
      }
      if (v.size() != n) {
        why = at + ": members the schema does not name";
        return false;
      }
      return true;
    }
    if (type == "array" && v.IsSequence()) {
      if (schema["minItems"] && v.size() < schema["minItems"].as<size_t>()) break;
      if (schema["maxItems"] && v.size() > schema["maxItems"].as<size_t>()) break;
      for (size_t i = 0; i < v.size(); ++i)
        if (!conforms(v[i], schema["items"], why, at + "[" + std::to_string(i) + "]")) return false;
      return true;
    }
    if (!v.IsScalar()) continue;
    const std::string x = v.Scalar();
    if (type == "boolean" && (x == "true" || x == "false")) return true;
    if (type == "integer" && !x.empty() && x.find_first_not_of("-0123456789") == std::string::npos) return true;
    if (type == "number" && !x.empty() && x.find_first_not_of("-+.0123456789eE") == std::string::npos) return true;
    if (type == "string" && v.Tag() != "?") return true;  // a quoted scalar
  }
  why = at + ": not a " + YAML::Dump(schema["type"]);
  return false;
}
}  // namespace

TEST_CASE("introspect: the JSON Schema of every type describes the JSON of its samples", "[unit][introspect]") {
  std::mt19937_64 rng(20261221);
  for (const auto* t : is::allTypes()) {
    const YAML::Node schema = YAML::Load(is::jsonSchema(*t));
    CHECK(schema["title"].as<std::string>() == t->name);
    CHECK(schema["properties"].size() == t->fields.size());
    for (int trial = 0; trial < 10; ++trial) {
      Sample a(*t);
      fillRandom(static_cast<char*>(a.p), *t, rng);
      const std::string json = is::toJson(a.p, *t);
      std::string why;
      INFO(t->name << ": " << json);
      const bool ok = conforms(YAML::Load(json), schema, why, t->name);
      INFO(why);
      CHECK(ok);
    }
  }
}

TEST_CASE("introspect: numbers print exactly and read back bit for bit", "[unit][introspect]") {
  helimap_msg_NavState n{};
  n.vehicle_id = std::numeric_limits<uint32_t>::max();
  n.stamp_ns = std::numeric_limits<int64_t>::min();
  n.position_ned_m[0] = 0.1;
  n.position_ned_m[1] = -0.0;
  n.position_ned_m[2] = 5e-324;
  n.rpy_rad[0] = NAN;
  n.rpy_rad[1] = INFINITY;
  n.rpy_rad[2] = -INFINITY;
  n.velocity_ned_mps[0] = 0.1f;
  n.position_sigma_m = 3.4028235e38f;
  const auto& t = is::typeOf<helimap_msg_NavState>();
  const std::string json = is::toJson(&n, t);
  CHECK(json ==
        "{\"vehicle_id\":4294967295,\"stamp_ns\":-9223372036854775808,\"position_ned_m\":[0.1,-0,5e-324],"
        "\"rpy_rad\":[\"NaN\",\"Infinity\",\"-Infinity\"],\"velocity_ned_mps\":[0.1,0,0],"
        "\"position_sigma_m\":3.4028235e+38,\"quality\":0,\"fix_correction_ned_m\":[0,0,0]}");
  CHECK(is::toText(&n, t).find("rpy_rad: [.nan, .inf, -.inf]\n") != std::string::npos);
  helimap_msg_NavState back{};
  is::fromText(json, &back, t);
  CHECK(back.vehicle_id == n.vehicle_id);
  CHECK(back.stamp_ns == n.stamp_ns);
  CHECK(back.position_ned_m[0] == 0.1);
  CHECK(std::signbit(back.position_ned_m[1]));
  CHECK(back.position_ned_m[2] == 5e-324);
  CHECK(std::isnan(back.rpy_rad[0]));
  CHECK(back.rpy_rad[1] == INFINITY);
  CHECK(back.rpy_rad[2] == -INFINITY);
  CHECK(back.velocity_ned_mps[0] == 0.1f);
  CHECK(back.position_sigma_m == 3.4028235e38f);
  helimap_msg_DeltaAck ack{};
  is::fromText("{seq: 18446744073709551615, applied_version: +7}", &ack, is::typeOf<helimap_msg_DeltaAck>());
  CHECK(ack.seq == std::numeric_limits<uint64_t>::max());
  CHECK(ack.applied_version == 7);
}

TEST_CASE("introspect: bad data is refused naming the member and why", "[unit][introspect]") {
  const auto& t = is::typeOf<helimap_msg_ScanBatch>();
  const std::vector<std::pair<std::string, std::string>> cases{
      {"{vehicle_id: 4294967296}", "vehicle_id: '4294967296' is out of range for uint32"},
      {"{vehicle_id: -1}", "vehicle_id: expected uint32, got '-1'"},
      {"{vehicle_id: 1.0}", "vehicle_id: expected uint32, got '1.0'"},
      {"{vehicle_id: nan}", "vehicle_id: expected uint32, got 'nan'"},
      {"{vehicle_id: +-5}", "vehicle_id: expected uint32, got '+-5'"},
      {"{first_stamp_ns: +-5}", "first_stamp_ns: expected int64, got '+-5'"},
      {"{min_range_m: ' 1.5'}", "min_range_m: expected float, got ' 1.5'"},
      {"{vehicle_id: [1]}", "vehicle_id: expected uint32, got a list"},
      {"{seq: 18446744073709551616}", "seq: '18446744073709551616' is out of range for uint64"},
      {"{min_range_m: 1e39}", "min_range_m: '1e39' is out of range for float"},
      {"{min_range_m: fast}", "min_range_m: expected float, got 'fast'"},
      {"{mount: {rpy_rad: [0, 0]}}", "mount.rpy_rad: expected 3 elements, got 2"},
      {"{mount: {rpy: [0, 0, 0]}}", "mount.rpy: SensorMount has no member 'rpy'"},
      {"{mount: 3}", "mount: expected a map of SensorMount's members, got '3'"},
      {"{samples: [{slot: 1}, {status: 300}]}", "samples[1].status: '300' is out of range for uint8"},
      {"{samples: {slot: 1}}", "samples: expected a list of ScanSample, got a map"},
      {"{vehicle: 1}", "ScanBatch has no member 'vehicle' (members: vehicle_id, sensor_id"},
      {"[1, 2]", "expected a map of ScanBatch's members, got a list"},
      {"", "expected a map of ScanBatch's members, got nothing"},
      {"{a: 1, a: 2}", "appears twice"},
      {"{vehicle_id: 1", "the sample"},
  };
  for (const auto& [text, msg] : cases) {
    INFO(text);
    Sample s(t);
    try {
      is::fromText(text, s.p, t);
      FAIL("accepted");
    } catch (const is::ValueError& e) {
      INFO(e.what());
      CHECK(std::string(e.what()).find(msg) != std::string::npos);
    }
  }
  const auto& r = is::typeOf<helimap_msg_LockRequest>();
  Sample s(r);
  CHECK_THROWS_WITH(is::fromText("{renew: yes}", s.p, r), Catch::Contains("renew: expected boolean (true or false)"));
  const auto& d = is::typeOf<helimap_msg_Diagnostics>();
  Sample ds(d);
  CHECK_THROWS_WITH(is::fromText("{component: {a: 1}}", ds.p, d), Catch::Contains("component: expected string"));
}

TEST_CASE("introspect: the text form shows the first elements of a long sequence and counts the rest",
          "[unit][introspect]") {
  const auto& t = is::typeOf<helimap_msg_MapDelta>();
  Sample s(t);
  std::string text = "{vehicle_id: 1, leaves: [";
  for (int i = 0; i < 20; ++i) text += std::string(i ? "," : "") + "{value: " + std::to_string(i) + "}";
  text += "], packed_leaves: [1, 2, 3, 4, 5, 6]}";
  is::fromText(text, s.p, t);
  const std::string out = is::toText(s.p, t, 4);
  CHECK(out.find("    value: 3\n") != std::string::npos);
  CHECK(out.find("    value: 4\n") == std::string::npos);
  CHECK(out.find("  # ... (16 more)\n") != std::string::npos);
  CHECK(out.find("packed_leaves: [1, 2, 3, 4, ... (2 more)]\n") != std::string::npos);
  CHECK(out.find("version: 0\n") != std::string::npos);
  const std::string all = is::toText(s.p, t, 0);
  CHECK(all.find("    value: 19\n") != std::string::npos);
}
