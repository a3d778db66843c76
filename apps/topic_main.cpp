// helimap-topic: `ros2 topic` in spirit, for every helimap topic (docs/topic-tool.md).
// Printing and parsing come from helimap::introspect, which describes every IDL
// type from the IDL itself; nothing here is written per type.
#include "helimap/dds/dds.hpp"
#include "helimap/introspect/introspect.hpp"
#include "helimap/introspect/topics.hpp"
#include "helimap/io/files.hpp"

#include <dds/ddsi/ddsi_serdata.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using namespace helimap;
namespace is = helimap::introspect;
using Clock = std::chrono::steady_clock;

namespace {

const char* kUsage =
    "usage: helimap-topic COMMAND [ARGS] [OPTIONS]\n"
    "\n"
    "Commands (TOPIC: a helimap topic, e.g. helimap/nav, or nav for short):\n"
    "  list                      the topics seen on the domain: type, writers, readers, QoS\n"
    "  echo TOPIC                print the samples of TOPIC as they arrive (transient-local topics: the\n"
    "                            last ones kept for a late reader first)\n"
    "  hz TOPIC                  rate, interval jitter and bytes per second of TOPIC, printed every second\n"
    "  info TOPIC                type, QoS, members, and the writers and readers seen\n"
    "  pub TOPIC DATA            publish one sample given as YAML or JSON (@FILE: read it from FILE);\n"
    "                            members not given are 0 / \"\" / empty\n"
    "  types                     every IDL type and its members\n"
    "\n"
    "Options:\n"
    "  --vehicle N               echo, hz: only the samples of vehicle N (the topic's vehicle member)\n"
    "  --count N                 echo: stop after N samples; pub: publish N times (default 1)\n"
    "  --timeout S               echo: give up after S seconds (exit 1 if fewer than --count came)\n"
    "  --duration S              hz: stop after S seconds and print a summary line\n"
    "  --window N                hz: intervals the figures are over (default 1000)\n"
    "  --rate HZ                 pub: publish at HZ (with --count N: N times; without: until Ctrl-C)\n"
    "  --wait S                  list, info: discovery time (default 2); pub: time to wait for a reader\n"
    "                            before the first write (default 3)\n"
    "  --as-vehicle N            pub: write as vehicle N (its partition; with DDS Security its identity)\n"
    "  --json                    echo: one JSON object per sample and line; list, info: JSON\n"
    "  --max-elements N          echo (text): show at most N elements of each sequence (default 16, 0: all)\n"
    "  --domain D                DDS domain (default $HELIMAP_DOMAIN or 0)\n"
    "\n"
    "Set CYCLONEDDS_URI as the mission's; with DDS Security on, HELIMAP_IDENTITY names this tool's identity\n"
    "(helimap-pki: a reader role for list/echo/hz/info, a writer of the topic for pub).\n"
    "JSON: members in IDL order; NaN and infinities as \"NaN\", \"Infinity\", \"-Infinity\"; 64-bit integers\n"
    "with every digit. Exit: 0 ok, 1 nothing came (echo --timeout) or no reader (pub), 2 bad arguments or data,\n"
    "3 DDS refused (e.g. access control).\n";

std::atomic<bool> g_stop{false};
void onSignal(int) {
  g_stop = true;
}

[[noreturn]] void usageError(const std::string& msg) {
  std::cerr << "helimap-topic: " << msg << " (see --help)\n";
  std::exit(2);
}

struct Args {
  std::string command;
  std::vector<std::string> pos;
  std::map<std::string, std::string> opt;
  bool json = false;
};

Args parseArgs(int argc, char** argv) {
  static const std::set<std::string> kValued{"--vehicle", "--count", "--timeout",    "--duration",     "--window",
                                             "--rate",    "--wait",  "--as-vehicle", "--max-elements", "--domain"};
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--help" || s == "-h") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (s == "--json") {
      a.json = true;
    } else if (kValued.count(s)) {
      if (i + 1 >= argc) usageError(s + " needs a value");
      a.opt[s] = argv[++i];
    } else if (s.size() > 2 && s.compare(0, 2, "--") == 0) {
      usageError("unknown option " + s);
    } else if (a.command.empty()) {
      a.command = s;
    } else {
      a.pos.push_back(s);
    }
  }
  if (a.command.empty()) usageError("no command");
  return a;
}

double number(const Args& a, const std::string& k, double def, double lo, double hi) {
  const auto it = a.opt.find(k);
  if (it == a.opt.end()) return def;
  char* end = nullptr;
  const double v = std::strtod(it->second.c_str(), &end);
  if (it->second.empty() || *end != '\0' || !std::isfinite(v) || v < lo || v > hi)
    usageError(k + " expects a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + it->second +
               "'");
  return v;
}
int64_t integer(const Args& a, const std::string& k, int64_t def, int64_t lo, int64_t hi) {
  const double v = number(a, k, static_cast<double>(def), static_cast<double>(lo), static_cast<double>(hi));
  if (v != std::floor(v)) usageError(k + " expects a whole number");
  return static_cast<int64_t>(v);
}

dds_domainid_t domainOf(const Args& a) {
  const char* env = std::getenv("HELIMAP_DOMAIN");
  const int64_t def = env && *env ? std::atoll(env) : 0;
  return static_cast<dds_domainid_t>(integer(a, "--domain", def, 0, 229));
}

const is::TopicEntry& topicArg(const Args& a) {
  if (a.pos.empty()) usageError(a.command + " needs a TOPIC");
  const is::TopicEntry* t = is::findTopic(a.pos[0]);
  if (t == nullptr) {
    std::string names;
    for (const auto& e : is::helimapTopics()) names += "\n  " + e.name;
    std::cerr << "helimap-topic: no helimap topic '" << a.pos[0] << "'; the topics are:" << names << "\n";
    std::exit(2);
  }
  return *t;
}

// The participant of a reading tool: the site's partitions (every vehicle's).
dds::Participant readingParticipant(const Args& a) {
  return dds::processParticipant(domainOf(a), 0);
}

std::string qosText(const dds_qos_t* q) {
  std::string s;
  dds_reliability_kind_t rk;
  dds_duration_t blocking;
  if (dds_qget_reliability(q, &rk, &blocking)) s += rk == DDS_RELIABILITY_RELIABLE ? "reliable" : "best-effort";
  dds_durability_kind_t dk;
  if (dds_qget_durability(q, &dk)) {
    static const char* kNames[] = {"volatile", "transient-local", "transient", "persistent"};
    s += std::string(s.empty() ? "" : ", ") + kNames[std::min<int>(dk, 3)];
  }
  dds_history_kind_t hk;
  int32_t depth = 0;
  if (dds_qget_history(q, &hk, &depth))
    s += std::string(", ") + (hk == DDS_HISTORY_KEEP_ALL ? "keep-all" : "keep-last " + std::to_string(depth));
  dds_duration_t d;
  if (dds_qget_deadline(q, &d) && d != DDS_INFINITY) s += ", deadline " + std::to_string(d / 1000000) + " ms";
  dds_liveliness_kind_t lk;
  if (dds_qget_liveliness(q, &lk, &d) && d != DDS_INFINITY) s += ", liveliness " + std::to_string(d / 1000000) + " ms";
  uint32_t n = 0;
  char** ps = nullptr;
  if (dds_qget_partition(q, &n, &ps) && n > 0) {
    s += ", partitions";
    for (uint32_t i = 0; i < n; ++i) {
      s += std::string(i ? "," : "") + " \"" + ps[i] + "\"";
      dds_free(ps[i]);
    }
    dds_free(ps);
  }
  return s;
}

// ---- discovery: the endpoints of other participants, from the built-in topics

struct Endpoint {
  bool writer = false;
  std::string topic, type, qos, participant;
};

std::vector<Endpoint> discover(const dds::Participant& p, double wait_s) {
  dds::Entity pubs(dds::check(dds_create_reader(p.handle(), DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr),
                              "dds_create_reader"));
  dds::Entity subs(dds::check(dds_create_reader(p.handle(), DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, nullptr, nullptr),
                              "dds_create_reader"));
  dds_instance_handle_t self = 0;
  dds_get_instance_handle(p.handle(), &self);
  const auto end = Clock::now() + std::chrono::duration<double>(wait_s);
  while (Clock::now() < end && !g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::vector<Endpoint> out;
  for (const auto* r : {&pubs, &subs}) {
    constexpr int kMax = 256;
    for (;;) {
      void* buf[kMax] = {};
      dds_sample_info_t info[kMax];
      const dds_return_t n = dds::check(dds_take(r->handle(), buf, info, kMax, kMax), "dds_take");
      for (int i = 0; i < n; ++i) {
        if (!info[i].valid_data || info[i].instance_state != DDS_IST_ALIVE) continue;
        const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(buf[i]);
        if (ep->participant_instance_handle == self) continue;  // this tool's own readers
        Endpoint e;
        e.writer = r == &pubs;
        e.topic = ep->topic_name ? ep->topic_name : "";
        e.type = ep->type_name ? ep->type_name : "";
        e.qos = ep->qos ? qosText(ep->qos) : "";
        char guid[40];
        std::snprintf(guid, sizeof guid, "%02x%02x%02x%02x:%02x%02x%02x%02x", ep->participant_key.v[0],
                      ep->participant_key.v[1], ep->participant_key.v[2], ep->participant_key.v[3],
                      ep->participant_key.v[8], ep->participant_key.v[9], ep->participant_key.v[10],
                      ep->participant_key.v[11]);
        e.participant = guid;
        out.push_back(std::move(e));
      }
      if (n > 0) dds_return_loan(r->handle(), buf, n);
      if (n < kMax) break;
    }
  }
  return out;
}

int cmdList(const Args& a) {
  const auto p = readingParticipant(a);
  const auto eps = discover(p, number(a, "--wait", 2.0, 0.0, 3600.0));
  struct Row {
    std::string type;
    int writers = 0, readers = 0;
    std::set<std::string> writer_qos;
  };
  std::map<std::string, Row> rows;
  for (const auto& e : eps) {
    Row& r = rows[e.topic];
    r.type = e.type;
    (e.writer ? r.writers : r.readers) += 1;
    if (e.writer) r.writer_qos.insert(e.qos);
  }
  if (a.json) {
    std::string out = "[";
    bool first = true;
    for (const auto& [name, r] : rows) {
      out += std::string(first ? "" : ",") + "{\"topic\":" + is::jsonQuote(name) +
             ",\"type\":" + is::jsonQuote(r.type) + ",\"writers\":" + std::to_string(r.writers) +
             ",\"readers\":" + std::to_string(r.readers) + ",\"writer_qos\":[";
      bool fq = true;
      for (const auto& q : r.writer_qos) {
        out += std::string(fq ? "" : ",") + is::jsonQuote(q);
        fq = false;
      }
      out += "]}";
      first = false;
    }
    std::cout << out << "]\n";
    return 0;
  }
  size_t w = 5;
  for (const auto& [name, r] : rows) w = std::max(w, name.size());
  std::printf("%-*s  %-32s %7s %7s  %s\n", static_cast<int>(w), "TOPIC", "TYPE", "WRITERS", "READERS", "WRITER QOS");
  for (const auto& [name, r] : rows) {
    std::string q;
    for (const auto& s : r.writer_qos) q += (q.empty() ? "" : " | ") + s;
    std::printf("%-*s  %-32s %7d %7d  %s\n", static_cast<int>(w), name.c_str(), r.type.c_str(), r.writers, r.readers,
                q.c_str());
  }
  if (rows.empty()) std::fprintf(stderr, "helimap-topic: no topic seen (domain %d)\n", static_cast<int>(domainOf(a)));
  return 0;
}

int cmdInfo(const Args& a) {
  const is::TopicEntry& t = topicArg(a);
  const auto p = readingParticipant(a);
  const auto eps = discover(p, number(a, "--wait", 2.0, 0.0, 3600.0));
  std::vector<const Endpoint*> mine;
  for (const auto& e : eps)
    if (e.topic == t.name) mine.push_back(&e);
  const auto count = [&](bool w) {
    return std::count_if(mine.begin(), mine.end(), [&](auto* e) { return e->writer == w; });
  };
  if (a.json) {
    std::string out = "{\"topic\":" + is::jsonQuote(t.name) + ",\"type\":" + is::jsonQuote(t.type->name) +
                      ",\"qos\":" + is::jsonQuote(qosText(t.qos.get())) +
                      ",\"vehicle_member\":" + (t.vehicle_member ? is::jsonQuote(t.vehicle_member) : "null") +
                      ",\"writers\":" + std::to_string(count(true)) + ",\"readers\":" + std::to_string(count(false)) +
                      ",\"endpoints\":[";
    for (size_t i = 0; i < mine.size(); ++i)
      out += std::string(i ? "," : "") + "{\"kind\":\"" + (mine[i]->writer ? "writer" : "reader") +
             "\",\"participant\":" + is::jsonQuote(mine[i]->participant) + ",\"qos\":" + is::jsonQuote(mine[i]->qos) +
             "}";
    std::cout << out << "]}\n";
    return 0;
  }
  std::printf("Topic: %s\nType: %s\nQoS (helimap's profile): %s\n", t.name.c_str(), t.type->name,
              qosText(t.qos.get()).c_str());
  if (t.vehicle_member) std::printf("Vehicle member: %s\n", t.vehicle_member);
  std::printf("Members:\n%s", is::outline(*t.type).c_str());
  std::printf("Writers: %ld\n", static_cast<long>(count(true)));
  for (auto* e : mine)
    if (e->writer) std::printf("  participant %s  %s\n", e->participant.c_str(), e->qos.c_str());
  std::printf("Readers: %ld\n", static_cast<long>(count(false)));
  for (auto* e : mine)
    if (!e->writer) std::printf("  participant %s  %s\n", e->participant.c_str(), e->qos.c_str());
  return 0;
}

int cmdTypes() {
  for (const is::TypeDesc* t : is::allTypes()) std::printf("%s\n%s\n", t->name, is::outline(*t).c_str());
  std::printf("Topics:\n");
  for (const auto& e : is::helimapTopics()) std::printf("  %-32s %s\n", e.name.c_str(), e.type->name);
  return 0;
}

// ---- reading a topic

std::optional<uint32_t> vehicleFilter(const Args& a, const is::TopicEntry& t) {
  if (!a.opt.count("--vehicle")) return std::nullopt;
  if (t.vehicle_member == nullptr) usageError(t.name + " is not per vehicle: --vehicle does not apply");
  return static_cast<uint32_t>(integer(a, "--vehicle", 0, 0, UINT32_MAX));
}

int cmdEcho(const Args& a) {
  const is::TopicEntry& t = topicArg(a);
  const auto vehicle = vehicleFilter(a, t);
  const int64_t count = integer(a, "--count", 0, 0, INT64_MAX / 2);
  const double timeout = number(a, "--timeout", 0.0, 0.0, 1e7);
  const auto max_el = static_cast<size_t>(integer(a, "--max-elements", 16, 0, INT32_MAX));
  const auto p = readingParticipant(a);
  is::AnyReader r(p, t);
  std::fprintf(stderr, "helimap-topic: echoing %s (%s)\n", t.name.c_str(), t.type->name);
  std::fflush(stderr);
  const auto end = Clock::now() + std::chrono::duration<double>(timeout);
  int64_t shown = 0;
  while (!g_stop && (count == 0 || shown < count) && (timeout == 0 || Clock::now() < end)) {
    constexpr int kMax = 16;
    void* buf[kMax] = {};
    dds_sample_info_t info[kMax];
    const dds_return_t n = dds::check(dds_take(r.reader.handle(), buf, info, kMax, kMax), "dds_take");
    for (int i = 0; i < n; ++i) {
      if (!info[i].valid_data || (count && shown >= count)) continue;
      if (vehicle && is::memberU32(buf[i], *t.type, t.vehicle_member) != *vehicle) continue;
      if (a.json) {
        std::cout << is::toJson(buf[i], *t.type) << "\n";
      } else {
        std::cout << is::toText(buf[i], *t.type, max_el) << "---\n";
      }
      ++shown;
    }
    if (n > 0) {
      dds_return_loan(r.reader.handle(), buf, n);
      std::cout.flush();
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  std::cout.flush();
  if (count > 0 && shown < count) {
    std::fprintf(stderr, "helimap-topic: %lld of %lld samples of %s came\n", static_cast<long long>(shown),
                 static_cast<long long>(count), t.name.c_str());
    return 1;
  }
  return 0;
}

int cmdHz(const Args& a) {
  const is::TopicEntry& t = topicArg(a);
  const auto vehicle = vehicleFilter(a, t);
  // hz reads serialized samples and learns a sample's vehicle from its instance's key
  if (vehicle && !t.type->find(t.vehicle_member)->key)
    usageError(std::string("hz --vehicle needs a keyed vehicle member; ") + t.vehicle_member + " of " + t.name +
               " is not a key (echo --vehicle reads whole samples)");
  const double duration = number(a, "--duration", 0.0, 0.0, 1e7);
  const auto window = static_cast<size_t>(integer(a, "--window", 1000, 2, 10000000));
  const auto p = readingParticipant(a);
  is::AnyReader r(p, t);
  std::fprintf(stderr, "helimap-topic: measuring %s\n", t.name.c_str());
  std::fflush(stderr);
  struct Arrival {
    int64_t at;  // the writer's source timestamp (ns): one take brings several samples at once
    uint32_t bytes;
  };
  std::deque<Arrival> arr;
  std::map<dds_instance_handle_t, uint32_t> vehicle_of;  // instance -> its vehicle (key member)
  void* key_sample = dds_alloc(t.type->size);
  uint64_t total = 0;
  const auto start = Clock::now();
  auto next_report = start + std::chrono::seconds(1);
  const auto report = [&](const char* prefix) {
    if (arr.size() < 2) {
      std::printf("%sno rate yet (%llu samples)\n", prefix, static_cast<unsigned long long>(total));
    } else {
      std::vector<int64_t> at;
      for (const auto& x : arr) at.push_back(x.at);
      std::sort(at.begin(), at.end());  // several writers interleave
      std::vector<double> dt;
      for (size_t i = 1; i < at.size(); ++i) dt.push_back(static_cast<double>(at[i] - at[i - 1]) * 1e-9);
      double sum = 0, sq = 0;
      for (double d : dt) sum += d;
      const double mean = sum / static_cast<double>(dt.size());
      for (double d : dt) sq += (d - mean) * (d - mean);
      const double sd = std::sqrt(sq / static_cast<double>(dt.size()));
      double bytes = 0;
      for (size_t i = 1; i < arr.size(); ++i) bytes += arr[i].bytes;
      std::printf(
          "%srate %.3f Hz  interval mean %.4f s min %.4f s max %.4f s jitter(sd) %.4f s  %.0f B/s  mean %.0f B  "
          "window %zu  samples %llu\n",
          prefix, 1.0 / mean, mean, *std::min_element(dt.begin(), dt.end()), *std::max_element(dt.begin(), dt.end()),
          sd, bytes / sum, bytes / static_cast<double>(dt.size()), dt.size(), static_cast<unsigned long long>(total));
    }
    std::fflush(stdout);
  };
  while (!g_stop && (duration == 0 || Clock::now() < start + std::chrono::duration<double>(duration))) {
    constexpr uint32_t kMax = 64;
    ddsi_serdata* sd[kMax] = {};
    dds_sample_info_t info[kMax];
    const dds_return_t n = dds::check(dds_takecdr(r.reader.handle(), sd, kMax, info, DDS_ANY_STATE), "dds_takecdr");
    for (int i = 0; i < n; ++i) {
      const bool valid = info[i].valid_data;
      const uint32_t bytes = ddsi_serdata_size(sd[i]);
      ddsi_serdata_unref(sd[i]);
      if (!valid) continue;
      if (vehicle) {
        auto it = vehicle_of.find(info[i].instance_handle);
        if (it == vehicle_of.end()) {
          uint32_t v = 0;
          if (dds_instance_get_key(r.reader.handle(), info[i].instance_handle, key_sample) == DDS_RETCODE_OK)
            v = is::memberU32(key_sample, *t.type, t.vehicle_member);
          it = vehicle_of.emplace(info[i].instance_handle, v).first;
        }
        if (it->second != *vehicle) continue;
      }
      ++total;
      arr.push_back({info[i].source_timestamp, bytes});
      while (arr.size() > window + 1) arr.pop_front();
    }
    if (Clock::now() >= next_report) {
      report("");
      next_report += std::chrono::seconds(1);
    }
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  dds_sample_free(key_sample, t.descriptor, DDS_FREE_ALL);
  report("summary: ");
  return total >= 2 ? 0 : 1;
}

// ---- writing a topic

int cmdPub(const Args& a) {
  const is::TopicEntry& t = topicArg(a);
  if (a.pos.size() < 2) usageError("pub needs TOPIC and DATA (YAML or JSON, or @FILE)");
  std::string text = a.pos[1];
  if (!text.empty() && text[0] == '@') {
    const auto bytes = io::readFile(text.substr(1), size_t(16) << 20);
    if (!bytes) {
      std::cerr << "helimap-topic: cannot read " << text.substr(1)
                << " (missing, not a regular file, or over 16 MiB)\n";
      return 2;
    }
    text.assign(bytes->begin(), bytes->end());
  }
  void* sample = dds_alloc(t.type->size);
  try {
    is::fromText(text, sample, *t.type);
  } catch (const std::exception& e) {
    dds_sample_free(sample, t.descriptor, DDS_FREE_ALL);
    std::cerr << "helimap-topic: " << t.type->name << ": " << e.what() << "\n";
    return 2;
  }
  const double rate = number(a, "--rate", 0.0, 0.0, 1e6);
  const int64_t count = integer(a, "--count", rate > 0 ? 0 : 1, 0, INT64_MAX / 2);
  if (count == 0 && rate <= 0) usageError("pub --count 0 (until Ctrl-C) needs a --rate");
  const double wait_s = number(a, "--wait", 3.0, 0.0, 3600.0);
  int rc = 0;
  try {
    const bool as_vehicle = a.opt.count("--as-vehicle") > 0;
    const auto vid = static_cast<uint32_t>(integer(a, "--as-vehicle", 0, 0, UINT32_MAX));
    const char* id = std::getenv("HELIMAP_IDENTITY");
    // without an identity and a vehicle: a plain DDS peer (the default partition), as any DDS tool
    const dds::Participant p = (!as_vehicle && (id == nullptr || *id == 0)) ? dds::Participant(domainOf(a))
                                                                            : dds::processParticipant(domainOf(a), vid);
    const is::AnyWriter w(p, t);
    const dds::Entity& writer = w.writer;
    const auto matched = [&] { return w.matchedReaders(); };
    const auto wait_end = Clock::now() + std::chrono::duration<double>(wait_s);
    while (matched() == 0 && Clock::now() < wait_end && !g_stop)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (matched() == 0) {
      std::fprintf(stderr, "helimap-topic: no reader of %s matched within %.1f s; publishing anyway\n", t.name.c_str(),
                   wait_s);
      rc = 1;
    }
    const auto period = rate > 0 ? std::chrono::duration<double>(1.0 / rate) : std::chrono::duration<double>(0);
    auto next = Clock::now();
    int64_t sent = 0;
    while (!g_stop && (count == 0 || sent < count)) {
      dds::check(dds_write(writer.handle(), sample), "dds_write");
      ++sent;
      if (count != 0 && sent >= count) break;
      next += std::chrono::duration_cast<Clock::duration>(period);
      while (!g_stop && Clock::now() < next) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    dds_wait_for_acks(writer.handle(), DDS_SECS(3));
    std::fprintf(stderr, "helimap-topic: published %lld sample(s) of %s to %u reader(s)\n",
                 static_cast<long long>(sent), t.name.c_str(), matched());
  } catch (const dds::DdsError& e) {
    std::cerr << "helimap-topic: DDS refused: " << e.what() << "\n";
    rc = 3;
  } catch (const std::exception& e) {
    std::cerr << "helimap-topic: " << e.what() << "\n";
    rc = 3;
  }
  dds_sample_free(sample, t.descriptor, DDS_FREE_ALL);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  const Args a = parseArgs(argc, argv);
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    if (a.command == "list") return cmdList(a);
    if (a.command == "info") return cmdInfo(a);
    if (a.command == "echo") return cmdEcho(a);
    if (a.command == "hz") return cmdHz(a);
    if (a.command == "pub") return cmdPub(a);
    if (a.command == "types") return cmdTypes();
  } catch (const dds::DdsError& e) {
    std::cerr << "helimap-topic: DDS refused: " << e.what() << "\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << "helimap-topic: " << e.what() << "\n";
    return 3;
  }
  usageError("unknown command '" + a.command + "'");
}
