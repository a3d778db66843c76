// helimap-replay --mcap FILE: an MCAP recording (helimap-record, cdr channels)
// published into a running mission, at the recorded pace (or --speed X, or
// --full), as a vehicle's processes would have published it.
#include "replay_mcap.hpp"

#include "helimap/dds/dds.hpp"
#include "helimap/dds/types.hpp"
#include "helimap/introspect/introspect.hpp"
#include "helimap/introspect/topics.hpp"
#include "helimap/mcap/mcap.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <dds/ddsi/ddsi_cdrstream.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <thread>
#include <vector>

namespace helimap::apps {
namespace {

namespace is = helimap::introspect;

std::atomic<bool> g_stop{false};
void onSignal(int) {
  g_stop = true;
}

// The stamp members of a type (int64 *stamp_ns at the top level: mission time, docs/conventions.md).
std::vector<size_t> stampOffsets(const is::TypeDesc& t) {
  std::vector<size_t> out;
  for (const auto& f : t.fields) {
    const std::string n = f.name;
    if (f.elem.kind == is::Kind::kI64 && !f.array && !f.sequence && n.size() >= 8 &&
        n.compare(n.size() - 8, 8, "stamp_ns") == 0)
      out.push_back(f.offset);
  }
  return out;
}

struct Out {
  Out(const dds::Participant& p, const is::TopicEntry& t) : dds(p, t) {}
  is::AnyWriter dds;
  uint64_t written = 0;
  std::vector<size_t> stamps;
};

}  // namespace

int replayMcap(const McapReplayArgs& a) {
  mcap::File f;
  try {
    f = mcap::read(a.file);
  } catch (const std::exception& e) {
    std::cerr << "helimap-replay: " << e.what() << "\n";
    return 1;
  }
  if (!f.summary)
    std::cerr << "helimap-replay: " << a.file << " has no summary (a recording cut short): replaying its "
              << f.messages.size() << " whole messages\n";
  // the channels to replay: cdr channels of helimap topics, the chosen ones
  std::map<uint16_t, const is::TopicEntry*> chosen;
  std::set<std::string> seen;
  for (const auto& [id, ch] : f.channels) {
    const is::TopicEntry* t = is::findTopic(ch.topic);
    if (t == nullptr) {
      std::cerr << "helimap-replay: channel " << ch.topic << " is not a helimap topic: skipped\n";
      continue;
    }
    if (ch.message_encoding != "cdr") {
      std::cerr << "helimap-replay: channel " << ch.topic << " is " << ch.message_encoding
                << ", not cdr (record without --encoding json to replay): skipped\n";
      continue;
    }
    bool want = a.topics.empty();
    for (const auto& n : a.topics) want = want || is::findTopic(n) == t;
    if (want) chosen[id] = t;
    seen.insert(t->name);
  }
  for (const auto& n : a.topics)
    if (is::findTopic(n) == nullptr || !seen.count(is::findTopic(n)->name)) {
      std::cerr << "helimap-replay: topic '" << n << "' is not in " << a.file << "\n";
      return 2;
    }
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    const auto p = dds::processParticipant(a.domain, a.vehicle);
    std::map<const is::TopicEntry*, std::unique_ptr<Out>> outs;
    for (const auto& [id, t] : chosen) {
      if (outs.count(t)) continue;
      outs[t] = std::make_unique<Out>(p, *t);
    }
    // wait for the readers (the mission's processes) to match, as long as --wait allows
    const auto wait_until = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.wait_s);
    for (auto& [t, o] : outs) {
      while (!g_stop && std::chrono::steady_clock::now() < wait_until && o->dds.matchedReaders() == 0)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (o->dds.matchedReaders() == 0)
        std::cerr << "helimap-replay: no reader of " << t->name << " after " << a.wait_s << " s; publishing anyway\n";
    }
    // the running mission's clock (helimap/clock), which the recorded stamps are moved onto
    helimap_msg_MissionClock clock{};
    bool have_clock = false;
    if (a.restamp) {
      dds::Subscription<helimap_msg_MissionClock> sub(p, dds::topics::kClock, dds::profiles::clock());
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.wait_s);
      while (!g_stop && !have_clock && std::chrono::steady_clock::now() < until) {
        sub.take([&](const helimap_msg_MissionClock& c, const dds_sample_info_t&) {
          clock = c;
          have_clock = true;
        });
        if (!have_clock) std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      if (!have_clock) {
        std::cerr << "helimap-replay: no mission clock (helimap/clock) within " << a.wait_s
                  << " s; without one the stamps cannot be moved onto the mission's time (--keep-stamps keeps them)\n";
        return 1;
      }
      for (auto& [t, o] : outs) o->stamps = stampOffsets(*t->type);
    }
    const auto missionNow = [&] {
      return static_cast<int64_t>(static_cast<double>(runtime::realtimeNs() - clock.epoch_realtime_ns) * clock.speed);
    };
    std::fprintf(stderr, "helimap-replay: replaying %zu topic(s) of %s%s%s\n", outs.size(), a.file.c_str(),
                 a.full ? " at full speed" : "", have_clock ? ", stamps moved onto the mission clock" : "");
    int64_t shift = 0;
    bool shifted = false;
    uint64_t last_log = 0, bad = 0, other_vehicle = 0;
    double paced = 0;  // s after t0 at which the current message is due
    bool started = false;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<char> buf, sample;
    for (const auto& m : f.messages) {
      if (g_stop) break;
      const auto it = chosen.find(m.channel_id);
      if (it == chosen.end()) continue;
      const is::TopicEntry* t = it->second;
      if (!started) {
        last_log = m.log_time;
        started = true;
      }
      if (!a.full) {
        // due from the recording's start; a gap of more than a minute between two messages (a clock
        // stepped while recording, a damaged stamp) is replayed as a minute, and Ctrl-C ends any wait
        const uint64_t gap = m.log_time - std::min(m.log_time, last_log);
        paced += std::min(static_cast<double>(gap) * 1e-9 / a.speed, 60.0);
        last_log = std::max(last_log, m.log_time);
        const auto due =
            t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(paced));
        while (!g_stop && std::chrono::steady_clock::now() < due)
          std::this_thread::sleep_until(
              std::min(due, std::chrono::steady_clock::now() + std::chrono::milliseconds(100)));
        if (g_stop) break;
      }
      // the CDR checked against the type before it is read (a damaged or hostile sample is counted, never read)
      const std::string& d = m.data;
      if (d.size() < 8 || d[0] != 0 || (d[1] != 0x07 && d[1] != 0x09) || d.size() > (size_t(1) << 30)) {
        ++bad;
        continue;
      }
      buf.assign(d.begin() + 4, d.end());
      uint32_t off = 0;
      if (dds_stream_normalize_data(buf.data(), &off, static_cast<uint32_t>(buf.size()), false, CDR_ENC_VERSION_2,
                                    t->descriptor->m_ops) == nullptr) {
        ++bad;
        continue;
      }
      sample.assign(t->type->size, 0);
      dds_istream_t in;
      dds_istream_init(&in, static_cast<uint32_t>(buf.size()), buf.data(), CDR_ENC_VERSION_2);
      dds_stream_read(&in, sample.data(), t->descriptor->m_ops);
      dds_istream_fini(&in);
      const bool mine = a.vehicle == 0 || t->vehicle_member == nullptr ||
                        is::memberU32(sample.data(), *t->type, t->vehicle_member) == a.vehicle;
      bool overflow = false;
      if (mine && have_clock) {
        for (size_t at : outs[t]->stamps) {
          int64_t v;
          std::memcpy(&v, sample.data() + at, sizeof v);
          if (v == 0) continue;  // 0: "unknown" in every stamp member
          if (!shifted) {
            // the first stamp replayed is "now" on the mission's clock
            overflow = __builtin_sub_overflow(missionNow(), v, &shift);
            shifted = !overflow;
          }
          overflow = overflow || __builtin_add_overflow(v, shift, &v);
          std::memcpy(sample.data() + at, &v, sizeof v);
        }
      }
      if (overflow) {
        ++bad;  // a stamp that cannot be moved (near the int64 limits): damaged
      } else if (mine) {
        dds::check(dds_write(outs[t]->dds.writer.handle(), sample.data()), "dds_write");
        ++outs[t]->written;
      } else {
        ++other_vehicle;
      }
      dds_sample_free(sample.data(), t->descriptor, DDS_FREE_CONTENTS);
    }
    // reliable topics: let the readers have the last samples before the writers go
    for (auto& [t, o] : outs) dds_wait_for_acks(o->dds.writer.handle(), DDS_SECS(5));
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (const auto& [t, o] : outs)
      std::fprintf(stderr, "  %-32s %8llu samples\n", t->name.c_str(), static_cast<unsigned long long>(o->written));
    std::fprintf(stderr, "helimap-replay: done in %.1f s", secs);
    if (other_vehicle)
      std::fprintf(stderr, "; %llu samples of other vehicles left out (--vehicle %u)",
                   static_cast<unsigned long long>(other_vehicle), a.vehicle);
    if (bad) std::fprintf(stderr, "; %llu damaged samples refused", static_cast<unsigned long long>(bad));
    if (shifted) std::fprintf(stderr, "; stamps moved by %+.3f s", static_cast<double>(shift) * 1e-9);
    std::fprintf(stderr, "\n");
    return bad ? 1 : 0;
  } catch (const dds::DdsError& e) {
    std::cerr << "helimap-replay: DDS refused: " << e.what() << "\n";
    return 3;
  }
}

}  // namespace helimap::apps
