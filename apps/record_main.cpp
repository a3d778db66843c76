// helimap-record: a running mission's topics into an MCAP file (docs/formats.md,
// "MCAP recordings"): each topic a channel, the IDL as its schema (encoding
// omgidl), the samples as the CDR they travel as, with their receive (log) and
// source (publish) stamps; chunked, zstd-compressed, indexed.
#include "helimap/dds/dds.hpp"
#include "helimap/introspect/introspect.hpp"
#include "helimap/introspect/topics.hpp"
#include "helimap/mcap/mcap.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <dds/ddsi/ddsi_serdata.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

using namespace helimap;
namespace is = helimap::introspect;

namespace {

const char* kIdl =
#include "helimap_idl_text.inc"
    ;

const char* kUsage =
    "usage: helimap-record --out FILE.mcap [TOPIC ...] [--encoding cdr|json] [--duration S] [--chunk-s S]\n"
    "                      [--domain D]\n"
    "\n"
    "Records the helimap topics of a running mission (TOPIC: e.g. helimap/nav or nav; default: all of them)\n"
    "into an MCAP file until SIGINT or SIGTERM (or --duration S seconds): one channel per topic (message\n"
    "encoding cdr, as the samples travel: the 4-byte encapsulation header and XCDR2), one schema per IDL type\n"
    "(encoding omgidl: idl/helimap.idl, the type's name helimap::msg::T), log time = when this process received\n"
    "the sample, publish time = the writer's source timestamp (both ns since the Unix epoch).\n"
    "--encoding json: each sample decoded (by Cyclone) and written as the JSON helimap-topic echo --json prints,\n"
    "one schema per type as JSON Schema (encoding jsonschema): what Foxglove opens whole (its XCDR2 reader does\n"
    "not read the length header XCDR2 puts before a sequence of structs; docs/formats.md).\n"
    "Chunks of 1 MiB or --chunk-s seconds (default 1), zstd; each is written and flushed when closed, so a\n"
    "crash loses at most the open chunk. Samples of every vehicle's partition are recorded.\n"
    "Set CYCLONEDDS_URI as the mission's; with DDS Security on, HELIMAP_IDENTITY names this tool's identity\n"
    "(a reader role from helimap-pki).\n"
    "Exit: 0 recorded, 2 bad arguments, 3 DDS refused or the file could not be written.\n";

std::atomic<bool> g_stop{false};
void onSignal(int) {
  g_stop = true;
}

[[noreturn]] void usageError(const std::string& msg) {
  std::cerr << "helimap-record: " << msg << " (see --help)\n";
  std::exit(2);
}

double number(const std::string& flag, const std::string& v, double lo, double hi) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || *end || !(x >= lo && x <= hi))
    usageError(flag + " expects a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
  return x;
}

struct Recorded {
  Recorded(const dds::Participant& p, const is::TopicEntry& t) : topic(&t), dds(p, t) {}
  const is::TopicEntry* topic;
  is::AnyReader dds;
  uint16_t channel = 0;
  uint64_t samples = 0, bytes = 0;
};

}  // namespace

int main(int argc, char** argv) {
  std::string out;
  std::vector<std::string> names;
  double duration = 0, chunk_s = 1.0;
  std::string encoding = "cdr";
  const char* env = std::getenv("HELIMAP_DOMAIN");
  double domain = env && *env ? std::atof(env) : 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) usageError(a + " needs a value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--out") {
      out = val();
    } else if (a == "--encoding") {
      encoding = val();
      if (encoding != "cdr" && encoding != "json") usageError("--encoding takes cdr or json, got '" + encoding + "'");
    } else if (a == "--duration") {
      duration = number(a, val(), 0, 1e7);
    } else if (a == "--chunk-s") {
      chunk_s = number(a, val(), 0.01, 3600);
    } else if (a == "--domain") {
      domain = number(a, val(), 0, 229);
    } else if (!a.empty() && a[0] == '-') {
      usageError("unknown option '" + a + "'");
    } else {
      names.push_back(a);
    }
  }
  if (out.empty()) usageError("--out FILE.mcap is required");
  std::vector<const is::TopicEntry*> topics;
  if (names.empty())
    for (const auto& t : is::helimapTopics()) topics.push_back(&t);
  for (const auto& n : names) {
    const is::TopicEntry* t = is::findTopic(n);
    if (t == nullptr) {
      std::string all;
      for (const auto& e : is::helimapTopics()) all += "\n  " + e.name;
      std::cerr << "helimap-record: no helimap topic '" << n << "'; the topics are:" << all << "\n";
      return 2;
    }
    topics.push_back(t);
  }
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    const bool json = encoding == "json";
    mcap::WriterOptions wo;
    wo.chunk_s = chunk_s;
    mcap::Writer w(out, wo);
    const auto p = dds::processParticipant(static_cast<dds_domainid_t>(domain), 0);
    std::vector<std::unique_ptr<Recorded>> rec;
    std::map<std::string, uint16_t> schema_of;
    dds::Entity ws(dds::check(dds_create_waitset(p.handle()), "dds_create_waitset"));
    for (const auto* t : topics) {
      auto r = std::make_unique<Recorded>(p, *t);
      dds::check(dds_set_status_mask(r->dds.reader.handle(), DDS_DATA_AVAILABLE_STATUS), "dds_set_status_mask");
      dds::check(dds_waitset_attach(ws.handle(), r->dds.reader.handle(), static_cast<dds_attach_t>(rec.size())),
                 "dds_waitset_attach");
      auto it = schema_of.find(t->type->name);
      if (it == schema_of.end())
        it = schema_of
                 .emplace(t->type->name, json ? w.addSchema(t->type->name, "jsonschema", is::jsonSchema(*t->type))
                                              : w.addSchema(t->type->name, "omgidl", kIdl))
                 .first;
      r->channel = w.addChannel(it->second, t->name, encoding, {{"dds_type", t->type->name}});
      rec.push_back(std::move(r));
    }
    std::fprintf(stderr, "helimap-record: recording %zu topic(s) into %s\n", rec.size(), out.c_str());
    const auto start = std::chrono::steady_clock::now();
    std::vector<char> buf;
    std::vector<char> sample;
    uint64_t undecodable = 0;
    bool last = false;  // after the stop, one more take of what has arrived
    while (!last) {
      last = g_stop ||
             (duration > 0 && std::chrono::steady_clock::now() - start >= std::chrono::duration<double>(duration));
      dds_attach_t trig[64];
      if (!last) dds::check(dds_waitset_wait(ws.handle(), trig, 64, DDS_MSECS(100)), "dds_waitset_wait");
      for (auto& r : rec) {
        constexpr uint32_t kMax = 64;
        // take until the reader is empty (after the stop too: nothing that arrived is left behind)
        for (dds_return_t n = kMax; n == static_cast<dds_return_t>(kMax);) {
          struct Taken {  // every sample of a take is given back, also when a write throws
            ddsi_serdata* sd[kMax] = {};
            dds_return_t n = 0;
            ~Taken() {
              for (dds_return_t i = 0; i < n; ++i) ddsi_serdata_unref(sd[i]);
            }
          } tk;
          dds_sample_info_t info[kMax];
          n = tk.n = dds::check(dds_takecdr(r->dds.reader.handle(), tk.sd, kMax, info, DDS_ANY_STATE), "dds_takecdr");
          const auto now = static_cast<uint64_t>(runtime::realtimeNs());
          for (int i = 0; i < n; ++i) {
            if (!info[i].valid_data) continue;
            const auto published = static_cast<uint64_t>(std::max<int64_t>(0, info[i].source_timestamp));
            if (!json) {
              const uint32_t size = ddsi_serdata_size(tk.sd[i]);
              buf.resize(size);
              ddsi_serdata_to_ser(tk.sd[i], 0, size, buf.data());
              w.write(r->channel, now, published, buf.data(), size);
              ++r->samples;
              r->bytes += size;
              continue;
            }
            sample.assign(r->topic->type->size, 0);
            if (!ddsi_serdata_to_sample(tk.sd[i], sample.data(), nullptr, nullptr)) {
              ++undecodable;
              continue;
            }
            const std::string j = is::toJson(sample.data(), *r->topic->type);
            dds_sample_free(sample.data(), r->topic->descriptor, DDS_FREE_CONTENTS);
            w.write(r->channel, now, published, j.data(), j.size());
            ++r->samples;
            r->bytes += j.size();
          }
        }
      }
    }
    w.close();
    uint64_t total = 0;
    for (const auto& r : rec) {
      total += r->samples;
      if (r->samples)
        std::fprintf(stderr, "  %-32s %8llu samples %10llu bytes\n", r->topic->name.c_str(),
                     static_cast<unsigned long long>(r->samples), static_cast<unsigned long long>(r->bytes));
    }
    if (undecodable)
      std::fprintf(stderr, "helimap-record: %llu sample(s) Cyclone could not decode, not recorded\n",
                   static_cast<unsigned long long>(undecodable));
    std::fprintf(stderr, "helimap-record: %llu samples in %u chunk(s), %llu bytes written to %s\n",
                 static_cast<unsigned long long>(total), w.chunks(), static_cast<unsigned long long>(w.bytesWritten()),
                 out.c_str());
  } catch (const dds::DdsError& e) {
    std::cerr << "helimap-record: DDS refused: " << e.what() << "\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << "helimap-record: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
