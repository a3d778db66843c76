// Composition: several components in one process on one participant
// (runtime::runHosted, helimap-container), and the call-order contract of
// runtime/component.hpp.
#include "helpers.hpp"

#include "helimap/config/schema.hpp"
#include "helimap/runtime/component.hpp"

#include <catch2/catch.hpp>

#include <atomic>
#include <filesystem>
#include <iostream>
#include <set>
#include <thread>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;
namespace fs = std::filesystem;

namespace {

std::vector<std::string>& calls() {
  static std::vector<std::string> c;
  return c;
}

class Recorder : public runtime::Component {
 public:
  Recorder(runtime::Context ctx, std::string name, bool ends)
      : Component(std::move(ctx)), name_(std::move(name)), ends_(ends) {
    calls().push_back("construct " + name_);
  }
  ~Recorder() override { calls().push_back("destruct " + name_); }
  void configure(dds::Executor& exec) override {
    calls().push_back("configure " + name_);
    // both components share the participant and the executor
    calls().push_back("participant " + std::to_string(ctx_.participant.handle() != 0));
    if (ends_)
      exec.every(50ms, [this] {
        if (++ticks_ == 3) ctx_.request_exit(0);
      });
  }
  void activate() override { calls().push_back("activate " + name_); }
  void deactivate() override { calls().push_back("deactivate " + name_); }
  void shutdown() override { calls().push_back("shutdown " + name_); }

 private:
  std::string name_;
  bool ends_;
  int ticks_ = 0;
};

runtime::ComponentSpec recorder(const std::string& name, bool ends) {
  runtime::ComponentSpec s;
  s.name = name;
  s.executable = "test";
  s.needs_vehicle_id = false;
  s.describe = [](config::Schema&) {};
  s.make = [name, ends](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    return std::make_unique<Recorder>(ctx, name, ends);
  };
  return s;
}

}  // namespace

TEST_CASE("container: components are constructed, configured and activated in order, stopped in reverse",
          "[integration][container]") {
  calls().clear();
  runtime::HostOptions ho;
  ho.domain = testing::testDomain();
  const int code = runtime::runHosted({recorder("a", false), recorder("b", true)}, ho);
  CHECK(code == 0);
  const std::vector<std::string> expected{
      "construct a", "construct b",  "configure a",  "participant 1", "configure b", "participant 1", "activate a",
      "activate b",  "deactivate b", "deactivate a", "shutdown b",    "shutdown a",  "destruct b",    "destruct a"};
  CHECK(calls() == expected);
}

TEST_CASE("container: a component whose configure throws stops the host with exit 1, nothing activated",
          "[integration][container]") {
  calls().clear();
  runtime::ComponentSpec bad = recorder("bad", false);
  bad.make = [](runtime::Context& ctx) -> std::unique_ptr<runtime::Component> {
    struct Bad : Recorder {
      using Recorder::Recorder;
      void configure(dds::Executor&) override { throw std::runtime_error("no such device"); }
    };
    return std::make_unique<Bad>(ctx, "bad", false);
  };
  runtime::HostOptions ho;
  ho.domain = testing::testDomain();
  CHECK(runtime::runHosted({recorder("a", false), bad}, ho) == 1);
  CHECK(std::find(calls().begin(), calls().end(), "activate a") == calls().end());
  CHECK(std::find(calls().begin(), calls().end(), "destruct a") != calls().end());
}

TEST_CASE("helimap-container: bad command lines are refused with exit 2 and a message", "[integration][container]") {
  auto run = [](std::vector<std::string> args) {
    args.insert(args.begin(), testing::binDir() + "/helimap-container");
    Child c(args);
    const int st = c.wait(10s);
    return std::make_pair(st, c.output());
  };
  auto [st, out] = run({"--components", "local_mapper,nope", "--vehicle-id", "1"});
  CHECK(WEXITSTATUS(st) == 2);
  CHECK_THAT(out, Catch::Contains("unknown component 'nope'"));
  std::tie(st, out) = run({"--components", "local_mapper"});
  CHECK(WEXITSTATUS(st) == 2);
  CHECK_THAT(out, Catch::Contains("--vehicle-id"));
  std::tie(st, out) = run({"--components", "local_mapper", "--vehicle-id", "1", "--set", "global_mapper.lease_s=1"});
  CHECK(WEXITSTATUS(st) == 2);
  CHECK_THAT(out, Catch::Contains("not in --components"));
  std::tie(st, out) =
      run({"--components", "local_mapper,global_mapper", "--vehicle-id", "1", "--set", "global_mapper.lease_s=-4"});
  CHECK(WEXITSTATUS(st) == 2);
  CHECK_THAT(out, Catch::Contains("global_mapper") && Catch::Contains("lease_s"));
  std::tie(st, out) = run({"--list"});
  CHECK(WEXITSTATUS(st) == 0);
  CHECK_THAT(out, Catch::Contains("map_merger") && Catch::Contains("scanner_driver"));
}

TEST_CASE("executor: post() from another thread wakes the waitset and runs on the executor's thread",
          "[integration][container]") {
  dds::Participant p(testing::testDomain());
  dds::Executor exec(p);
  std::atomic<int> ran{0};
  std::thread::id ran_on{};
  const auto spinner = std::this_thread::get_id();
  std::thread poster([&] {
    for (int i = 0; i < 100; ++i) {
      exec.post([&] {
        ran_on = std::this_thread::get_id();
        ++ran;
      });
      std::this_thread::sleep_for(1ms);
    }
  });
  // no timer and no reader: only the posts wake it (a post that did not wake the waitset would leave
  // spinFor asleep for its whole 60 s)
  const auto t0 = std::chrono::steady_clock::now();
  std::thread stopper([&] {
    while (ran.load() < 100) std::this_thread::sleep_for(1ms);
    exec.post([&] { exec.requestStop(); });
  });
  exec.spinFor(60s);
  poster.join();
  stopper.join();
  CHECK(ran.load() == 100);
  CHECK(ran_on == spinner);
  CHECK(std::chrono::steady_clock::now() - t0 < 30s);
}

TEST_CASE("executor: a timer with slack rides on another timer's wake-up, and reschedule() moves a timer's next call",
          "[integration][container]") {
  dds::Participant p(testing::testDomain());
  dds::Executor exec(p);
  std::set<uint64_t> pace_wakes;
  std::vector<uint64_t> house_wakes, plain_wakes;
  // a pacing clock (20 ms, no slack), a housekeeping clock (25 ms, 10 ms slack: any 20 ms window holds
  // a pacing tick, so it never needs a wake-up of its own) and one without slack (its own wake-ups)
  exec.every(20ms, [&] { pace_wakes.insert(exec.wakeups()); });
  exec.every(
      25ms, [&] { house_wakes.push_back(exec.wakeups()); }, 10ms);
  const size_t plain = exec.every(25ms, [&] { plain_wakes.push_back(exec.wakeups()); });
  exec.reschedule(plain, std::chrono::steady_clock::now() + 37ms);  // 12 ms after the housekeeping clock's ticks
  // a clock of 10 s moved to 100 ms from now: it fires then, not after 10 s
  std::chrono::steady_clock::time_point moved_at{};
  const auto t0 = std::chrono::steady_clock::now();
  const size_t slow = exec.every(10s, [&] {
    if (moved_at == std::chrono::steady_clock::time_point{}) moved_at = std::chrono::steady_clock::now();
  });
  exec.reschedule(slow, t0 + 100ms);
  exec.spinFor(1s);
  auto shared = [&](const std::vector<uint64_t>& w) {
    size_t n = 0;
    for (const uint64_t x : w) n += pace_wakes.count(x);
    return n;
  };
  std::cout << "pacing calls " << pace_wakes.size() << ", housekeeping " << house_wakes.size() << " ("
            << shared(house_wakes) << " on a pacing wake-up), plain " << plain_wakes.size() << " ("
            << shared(plain_wakes) << "), wake-ups " << exec.wakeups() << std::endl;
  CHECK(house_wakes.size() >= 30);  // ~40 in 1 s: the period holds on average
  CHECK(shared(house_wakes) >= house_wakes.size() * 9 / 10);
  CHECK(shared(plain_wakes) <= plain_wakes.size() / 2);  // 25 ms against 20 ms: one in five coincide
  REQUIRE(moved_at != std::chrono::steady_clock::time_point{});
  CHECK(moved_at - t0 >= 99ms);  // (a timer may fire 0.2 ms early, with another one due then)
  CHECK(moved_at - t0 < 900ms);
}
