#include "helimap/web/server.hpp"

#include <civetweb.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>

namespace helimap::web {

namespace fg = foxglove;

namespace {
struct Frame {
  int opcode;  // MG_WEBSOCKET_OPCODE_TEXT / _BINARY / _CONNECTION_CLOSE
  std::string data;
};
struct Client {
  mg_connection* conn = nullptr;
  std::deque<Frame> queue;
  size_t queued_bytes = 0;
  bool writing = false, closed = false, dropped = false;
  std::map<uint32_t, uint32_t> subs;     // subscription id -> channel id (active ones)
  std::map<uint32_t, uint32_t> pending;  // being activated
};
// the files of libjs-three the page uses (nothing else of that directory is served)
const std::map<std::string, std::string> kThreeFiles = {
    {"/three/three.min.js", "three.min.js"}, {"/three/OrbitControls.js", "examples/js/controls/OrbitControls.js"}};
}  // namespace

struct FoxgloveServer::Impl {
  ServerOptions opt;
  std::vector<fg::Channel> channels;
  SubscribeFn on_subscribe;
  LogFn log;
  std::string session_id;
  mg_context* ctx = nullptr;
  int bound_port = 0;

  mutable std::mutex mu;
  std::condition_variable cv;       // sender: work or stop
  std::condition_variable idle_cv;  // a client's write finished
  std::map<mg_connection*, std::shared_ptr<Client>> clients;
  mg_connection* last_served = nullptr;
  ServerCounters counters;
  bool stopping = false;
  std::thread sender;

  void say(int level, const std::string& s) {
    if (log) log(level, s);
  }

  // under mu
  void enqueue(Client& c, int opcode, std::string data) {
    if (c.closed || c.dropped) return;
    if (c.queued_bytes + data.size() > opt.max_queue_bytes) {
      c.dropped = true;
      ++counters.clients_dropped;
      c.queue.clear();
      c.queued_bytes = 0;
      const std::string why =
          fg::status(fg::StatusLevel::kError, "helimap-ground: this client fell more than " +
                                                  std::to_string(opt.max_queue_bytes >> 20) +
                                                  " MiB behind and is disconnected; reconnect for a full state");
      c.queue.push_back({MG_WEBSOCKET_OPCODE_TEXT, why});
      c.queue.push_back({MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE, ""});
      cv.notify_all();
      return;
    }
    c.queued_bytes += data.size();
    c.queue.push_back({opcode, std::move(data)});
    cv.notify_all();
  }
  void enqueueMessage(Client& c, uint32_t sub, uint64_t stamp, std::string_view payload) {
    const auto f = fg::messageData(sub, stamp, payload);
    enqueue(c, MG_WEBSOCKET_OPCODE_BINARY, std::string(f.begin(), f.end()));
  }

  void senderLoop() {
    std::unique_lock lk(mu);
    for (;;) {
      // round robin: the first client with frames after the one served last
      std::shared_ptr<Client> next;
      auto at = clients.upper_bound(last_served);
      for (size_t n = 0; n < clients.size() && !next; ++n, ++at) {
        if (at == clients.end()) at = clients.begin();
        if (!at->second->queue.empty() && !at->second->closed) next = at->second;
      }
      if (next) last_served = next->conn;
      if (!next) {
        if (stopping) return;
        cv.wait(lk);
        continue;
      }
      // write up to a few frames of this client, then look at the others
      for (int i = 0; i < 8 && !next->queue.empty() && !next->closed; ++i) {
        Frame f = std::move(next->queue.front());
        next->queue.pop_front();
        next->queued_bytes -= std::min(next->queued_bytes, f.data.size());
        next->writing = true;
        lk.unlock();
        const int n = mg_websocket_write(next->conn, f.opcode, f.data.data(), f.data.size());
        lk.lock();
        next->writing = false;
        idle_cv.notify_all();
        if (n <= 0) {
          next->queue.clear();
          next->queued_bytes = 0;
          next->closed = true;  // the peer went away; its close handler removes it
          break;
        }
        ++counters.messages_sent;
        counters.bytes_sent += static_cast<uint64_t>(n);
      }
    }
  }

  // ---- civetweb callbacks (worker threads) ----
  static int onConnect(const mg_connection*, void*) { return 0; }  // accept

  static void onReady(mg_connection* conn, void* cb) {
    auto* im = static_cast<Impl*>(cb);
    auto c = std::make_shared<Client>();
    c->conn = conn;
    std::lock_guard lk(im->mu);
    im->clients[conn] = c;
    ++im->counters.connections;
    im->counters.clients_now = im->clients.size();
    im->enqueue(*c, MG_WEBSOCKET_OPCODE_TEXT, fg::serverInfo(im->opt.name, im->session_id, {{"map_frame", "ned"}}));
    im->enqueue(*c, MG_WEBSOCKET_OPCODE_TEXT, fg::advertise(im->channels));
  }

  static int onData(mg_connection* conn, int flags, char* data, size_t len, void* cb) {
    auto* im = static_cast<Impl*>(cb);
    const int opcode = flags & 0xf;
    if (opcode == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
    if (opcode == MG_WEBSOCKET_OPCODE_PING || opcode == MG_WEBSOCKET_OPCODE_PONG) return 1;
    std::shared_ptr<Client> c;
    {
      std::lock_guard lk(im->mu);
      auto it = im->clients.find(conn);
      if (it == im->clients.end()) return 1;
      c = it->second;
      if (c->closed || (c->dropped && c->queue.empty())) return 0;  // a write failed / it was dropped: close
    }
    auto warn = [&](fg::StatusLevel level, const std::string& text) {
      std::lock_guard lk(im->mu);
      im->enqueue(*c, MG_WEBSOCKET_OPCODE_TEXT, fg::status(level, text));
    };
    if (opcode == MG_WEBSOCKET_OPCODE_BINARY) {
      {
        std::lock_guard lk(im->mu);
        ++im->counters.client_unsupported;
      }
      warn(fg::StatusLevel::kWarning,
           "helimap-ground ignored " + fg::describeClientBinary(reinterpret_cast<const uint8_t*>(data), len));
      return 1;
    }
    if (opcode != MG_WEBSOCKET_OPCODE_TEXT || !(flags & 0x80)) {
      {
        std::lock_guard lk(im->mu);
        ++im->counters.client_malformed;
      }
      warn(fg::StatusLevel::kError, "helimap-ground: fragmented or unknown frames are not accepted");
      return 1;
    }
    if (len > im->opt.max_text_bytes) {
      {
        std::lock_guard lk(im->mu);
        ++im->counters.client_too_big;
      }
      warn(fg::StatusLevel::kError, "helimap-ground: a text message of " + std::to_string(len) + " bytes (more than " +
                                        std::to_string(im->opt.max_text_bytes) + ") was refused");
      return 1;
    }
    const auto msg = fg::parseClient(std::string_view(data, len));
    if (const auto* m = std::get_if<fg::Malformed>(&msg)) {
      {
        std::lock_guard lk(im->mu);
        ++im->counters.client_malformed;
      }
      im->say(1, "a client sent a malformed message: " + m->what);
      warn(fg::StatusLevel::kError, "helimap-ground: malformed message: " + m->what);
    } else if (const auto* u = std::get_if<fg::Unsupported>(&msg)) {
      {
        std::lock_guard lk(im->mu);
        ++im->counters.client_unsupported;
      }
      warn(fg::StatusLevel::kWarning, "helimap-ground does not support \"" + u->op + "\"");
    } else if (const auto* s = std::get_if<fg::Subscribe>(&msg)) {
      im->subscribe(c, *s);
    } else if (const auto* u2 = std::get_if<fg::Unsubscribe>(&msg)) {
      std::lock_guard lk(im->mu);
      for (uint32_t id : u2->subscription_ids) {
        c->subs.erase(id);
        c->pending.erase(id);
      }
      im->countSubs();
    }
    return 1;
  }

  void countSubs() {
    uint64_t n = 0;
    for (const auto& [k, c] : clients) n += c->subs.size();
    counters.subscriptions_now = n;
  }

  void subscribe(const std::shared_ptr<Client>& c, const fg::Subscribe& s) {
    for (const auto& [sub, channel] : s.subscriptions) {
      bool known = false;
      for (const auto& ch : channels) known = known || ch.id == channel;
      {
        std::lock_guard lk(mu);
        if (!known || c->subs.count(sub) || c->pending.count(sub)) {
          ++counters.client_malformed;
          enqueue(*c, MG_WEBSOCKET_OPCODE_TEXT,
                  fg::status(fg::StatusLevel::kError,
                             !known ? "helimap-ground: no channel " + std::to_string(channel)
                                    : "helimap-ground: subscription id " + std::to_string(sub) + " is in use"));
          continue;
        }
        c->pending[sub] = channel;
      }
      auto activate = [this, c, sub, channel](const std::vector<std::string>& payloads, uint64_t stamp) {
        std::lock_guard lk(mu);
        auto it = c->pending.find(sub);
        if (it == c->pending.end()) return;  // unsubscribed meanwhile
        c->pending.erase(it);
        for (const auto& p : payloads) enqueueMessage(*c, sub, stamp, p);
        c->subs[sub] = channel;
        countSubs();
      };
      if (on_subscribe)
        on_subscribe(channel, activate);
      else
        activate({}, 0);
    }
  }

  static void onClose(const mg_connection* conn, void* cb) {
    auto* im = static_cast<Impl*>(cb);
    std::unique_lock lk(im->mu);
    auto it = im->clients.find(const_cast<mg_connection*>(conn));
    if (it == im->clients.end()) return;
    auto c = it->second;
    c->closed = true;
    im->idle_cv.wait(lk, [&] { return !c->writing; });  // the connection is freed when we return
    im->clients.erase(const_cast<mg_connection*>(conn));
    im->counters.clients_now = im->clients.size();
    im->countSubs();
  }

  static int onThree(mg_connection* conn, void* cb) {
    auto* im = static_cast<Impl*>(cb);
    const mg_request_info* ri = mg_get_request_info(conn);
    const auto it = kThreeFiles.find(ri->local_uri ? ri->local_uri : "");
    if (it == kThreeFiles.end()) {
      mg_send_http_error(conn, 404, "%s", "not one of the three.js files helimap serves");
      return 404;
    }
    const std::string path = im->opt.three_dir + "/" + it->second;
    if (!std::filesystem::exists(path)) {
      mg_send_http_error(conn, 404, "%s missing: install Debian's libjs-three", path.c_str());
      return 404;
    }
    mg_send_file(conn, path.c_str());
    return 200;
  }
};

FoxgloveServer::FoxgloveServer(ServerOptions o, std::vector<foxglove::Channel> channels, SubscribeFn on_subscribe,
                               LogFn log)
    : impl_(std::make_unique<Impl>()) {
  auto& im = *impl_;
  im.opt = std::move(o);
  im.channels = std::move(channels);
  im.on_subscribe = std::move(on_subscribe);
  im.log = std::move(log);
  std::random_device rd;
  im.session_id = std::to_string((static_cast<uint64_t>(rd()) << 32) | rd());
  if (!im.opt.web_root.empty() && !std::filesystem::is_directory(im.opt.web_root))
    throw std::runtime_error("web_root " + im.opt.web_root + " is not a directory");
  static std::once_flag init;
  std::call_once(init, [] { mg_init_library(MG_FEATURES_WEBSOCKET); });
  if (!mg_check_feature(MG_FEATURES_WEBSOCKET)) throw std::runtime_error("this civetweb has no WebSocket support");

  const std::string ports = im.opt.bind + ":" + std::to_string(im.opt.port);
  const std::string threads = std::to_string(std::max(2, im.opt.threads));
  std::vector<const char*> options = {"listening_ports",
                                      ports.c_str(),
                                      "num_threads",
                                      threads.c_str(),
                                      "enable_directory_listing",
                                      "no",
                                      "websocket_timeout_ms",
                                      "10000",
                                      "request_timeout_ms",
                                      "5000",
                                      "enable_websocket_ping_pong",
                                      "yes"};
  if (!im.opt.web_root.empty()) {
    options.push_back("document_root");
    options.push_back(im.opt.web_root.c_str());
  }
  options.push_back(nullptr);
  mg_callbacks cbs{};
  im.ctx = mg_start(&cbs, &im, options.data());
  if (!im.ctx) throw std::runtime_error("cannot listen on " + ports + " (in use, or not an address of this host)");
  mg_server_port sp[4]{};
  const int n = mg_get_server_ports(im.ctx, 4, sp);
  im.bound_port = n > 0 ? sp[0].port : im.opt.port;
  static const char* protos[] = {fg::kSubprotocol};
  static mg_websocket_subprotocols sub{1, protos};
  mg_set_websocket_handler_with_subprotocols(im.ctx, "/", &sub, &Impl::onConnect, &Impl::onReady, &Impl::onData,
                                             &Impl::onClose, &im);
  mg_set_request_handler(im.ctx, "/three/", &Impl::onThree, &im);
  im.sender = std::thread([&im] { im.senderLoop(); });
}

FoxgloveServer::~FoxgloveServer() {
  auto& im = *impl_;
  {
    std::lock_guard lk(im.mu);
    for (auto& [conn, c] : im.clients)
      im.enqueue(*c, MG_WEBSOCKET_OPCODE_TEXT, fg::status(fg::StatusLevel::kInfo, "helimap-ground is stopping"));
  }
  // give the sender a moment to flush, then stop civetweb (closes every connection) and the sender
  for (int i = 0; i < 50; ++i) {
    std::unique_lock lk(im.mu);
    bool empty = true;
    for (auto& [conn, c] : im.clients) empty = empty && (c->queue.empty() || c->closed);
    if (empty) break;
    lk.unlock();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  {
    std::lock_guard lk(im.mu);
    for (auto& [conn, c] : im.clients) c->closed = true;  // the sender writes nothing more
  }
  mg_stop(im.ctx);
  {
    std::lock_guard lk(im.mu);
    im.stopping = true;
    im.cv.notify_all();
  }
  im.sender.join();
}

void FoxgloveServer::publish(uint32_t channel_id, uint64_t stamp_ns, std::string_view payload) {
  auto& im = *impl_;
  std::lock_guard lk(im.mu);
  for (auto& [conn, c] : im.clients)
    for (const auto& [sub, ch] : c->subs)
      if (ch == channel_id) im.enqueueMessage(*c, sub, stamp_ns, payload);
}

void FoxgloveServer::broadcastStatus(foxglove::StatusLevel level, const std::string& message) {
  auto& im = *impl_;
  std::lock_guard lk(im.mu);
  for (auto& [conn, c] : im.clients) im.enqueue(*c, MG_WEBSOCKET_OPCODE_TEXT, fg::status(level, message));
}

int FoxgloveServer::port() const {
  return impl_->bound_port;
}
std::string FoxgloveServer::url() const {
  return "http://" + impl_->opt.bind + ":" + std::to_string(impl_->bound_port) + "/";
}
ServerCounters FoxgloveServer::counters() const {
  std::lock_guard lk(impl_->mu);
  return impl_->counters;
}
size_t FoxgloveServer::subscribers(uint32_t channel_id) const {
  std::lock_guard lk(impl_->mu);
  size_t n = 0;
  for (const auto& [conn, c] : impl_->clients)
    for (const auto& [sub, ch] : c->subs) n += ch == channel_id;
  return n;
}

}  // namespace helimap::web
