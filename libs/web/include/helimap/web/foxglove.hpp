// The Foxglove WebSocket protocol, v1 (subprotocol "foxglove.websocket.v1"),
// as pure functions: the server's JSON messages, the binary Message Data
// frame, and the parse of what a client sends. helimap-ground speaks it so
// Foxglove (and helimap's own page, and the official @foxglove/ws-protocol
// client in the tests) connect to it directly. docs/ground-station.md has the
// channels and what helimap does with each client message.
//
// Supported from the protocol: serverInfo, status, advertise, unadvertise,
// Message Data (server -> client); subscribe and unsubscribe (client ->
// server). Everything else a client sends is answered with a warning status
// naming it, and counted — never a crash or a dropped connection.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace helimap::web::foxglove {

inline constexpr const char* kSubprotocol = "foxglove.websocket.v1";

struct Channel {
  uint32_t id = 0;
  std::string topic;            // e.g. "/helimap/map"
  std::string encoding;         // "json"
  std::string schema_name;      // e.g. "foxglove.SceneUpdate"
  std::string schema;           // a JSON Schema (text) for json channels
  std::string schema_encoding;  // "jsonschema"
};

enum class StatusLevel : uint8_t { kInfo = 0, kWarning = 1, kError = 2 };

// ---- server -> client (text) ----
std::string serverInfo(const std::string& name, const std::string& session_id,
                       const std::vector<std::pair<std::string, std::string>>& metadata = {});
std::string advertise(const std::vector<Channel>& channels);
std::string unadvertise(const std::vector<uint32_t>& channel_ids);
std::string status(StatusLevel level, const std::string& message);

// ---- server -> client (binary) ----
// Message Data: opcode 0x01, uint32 subscription id, uint64 log time (ns),
// payload; integers little-endian.
std::vector<uint8_t> messageData(uint32_t subscription_id, uint64_t log_time_ns, std::string_view payload);
inline constexpr uint8_t kOpMessageData = 0x01;

// ---- client -> server ----
struct Subscribe {
  std::vector<std::pair<uint32_t, uint32_t>> subscriptions;  // (subscription id, channel id)
};
struct Unsubscribe {
  std::vector<uint32_t> subscription_ids;
};
// A well-formed message of the protocol that helimap does not implement
// (getParameters, advertise from a client, ...): answered with a warning.
struct Unsupported {
  std::string op;
};
// Not a message of the protocol: not JSON, not an object, no "op", or a
// field of the wrong type. `what` names the fault.
struct Malformed {
  std::string what;
};
using ClientMessage = std::variant<Subscribe, Unsubscribe, Unsupported, Malformed>;

// Parses one text frame from a client. Never throws.
ClientMessage parseClient(std::string_view text);
// A binary frame from a client (Client Message Data, Service Call Request):
// helimap accepts none; this names the opcode for the warning.
std::string describeClientBinary(const uint8_t* data, size_t size);

}  // namespace helimap::web::foxglove
