// An HTTP + WebSocket server speaking the Foxglove WebSocket protocol, on
// civetweb (Debian's libcivetweb): the page and three.js over HTTP, the
// channels over WebSocket (subprotocol foxglove.websocket.v1) at "/".
//
// Threads: civetweb's workers run the connections; one sender thread writes
// each client's queue in order. publish() never blocks on a client: a client
// whose queue grows past max_queue_bytes is told why and disconnected (it
// reconnects and starts from a full state). Bound to 127.0.0.1 by default.
//
// Ordering: a subscription becomes active inside the owner's subscribe
// handler, under the owner's own lock, together with the full state it must
// start from; every publish() after that reaches it after the full state.
#pragma once

#include "helimap/web/foxglove.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace helimap::web {

struct ServerOptions {
  std::string bind = "127.0.0.1";
  int port = 8765;                                        // 0: any free port (port() tells which)
  std::string web_root;                                   // the page's directory (served at /)
  std::string three_dir = "/usr/share/javascript/three";  // Debian's libjs-three (served at /three/)
  std::string name = "helimap-ground";
  size_t max_queue_bytes = size_t(64) << 20;  // per client
  size_t max_text_bytes = size_t(64) << 10;   // a bigger client text frame is refused
  int threads = 16;                           // civetweb workers (one per open WebSocket)
};

struct ServerCounters {
  uint64_t connections = 0, clients_now = 0, messages_sent = 0, bytes_sent = 0;
  uint64_t client_malformed = 0, client_unsupported = 0, client_too_big = 0, clients_dropped = 0;
  uint64_t subscriptions_now = 0;
};

class FoxgloveServer {
 public:
  // activate(payloads): makes the subscription live, after sending it these
  // payloads (the channel's full state). Called by the subscribe handler.
  using Activate = std::function<void(const std::vector<std::string>& payloads, uint64_t stamp_ns)>;
  using SubscribeFn = std::function<void(uint32_t channel_id, const Activate& activate)>;
  using LogFn = std::function<void(int level, const std::string& text)>;  // 0 info, 1 warn, 2 error

  // Starts serving; throws std::runtime_error naming the cause when it cannot
  // (port taken, bad web_root).
  FoxgloveServer(ServerOptions o, std::vector<foxglove::Channel> channels, SubscribeFn on_subscribe, LogFn log);
  ~FoxgloveServer();
  FoxgloveServer(const FoxgloveServer&) = delete;
  FoxgloveServer& operator=(const FoxgloveServer&) = delete;

  // Sends payload on the channel to every active subscription of it.
  void publish(uint32_t channel_id, uint64_t stamp_ns, std::string_view payload);
  // A status message to every client (e.g. before shutting down).
  void broadcastStatus(foxglove::StatusLevel level, const std::string& message);

  [[nodiscard]] int port() const;
  [[nodiscard]] std::string url() const;  // http://bind:port/
  [[nodiscard]] ServerCounters counters() const;
  [[nodiscard]] size_t subscribers(uint32_t channel_id) const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace helimap::web
