#include "helimap/web/foxglove.hpp"

#include <nlohmann/json.hpp>

namespace helimap::web::foxglove {

using nlohmann::json;

namespace {
// At most this many ids in one subscribe / unsubscribe: a client asking for
// more is malformed (helimap advertises a handful of channels).
constexpr size_t kMaxIds = 1024;

std::string dump(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

bool asU32(const json& j, uint32_t& out) {
  if (!j.is_number_integer() && !j.is_number_unsigned()) return false;
  if (j.is_number_unsigned()) {
    const auto v = j.get<uint64_t>();
    if (v > 0xFFFFFFFFull) return false;
    out = static_cast<uint32_t>(v);
    return true;
  }
  const auto v = j.get<int64_t>();
  if (v < 0 || v > 0xFFFFFFFFll) return false;
  out = static_cast<uint32_t>(v);
  return true;
}
}  // namespace

std::string serverInfo(const std::string& name, const std::string& session_id,
                       const std::vector<std::pair<std::string, std::string>>& metadata) {
  json m = json::object();
  for (const auto& [k, v] : metadata) m[k] = v;
  return dump({{"op", "serverInfo"},
               {"name", name},
               {"capabilities", json::array()},
               {"supportedEncodings", json::array()},
               {"metadata", m},
               {"sessionId", session_id}});
}

std::string advertise(const std::vector<Channel>& channels) {
  json a = json::array();
  for (const auto& c : channels)
    a.push_back({{"id", c.id},
                 {"topic", c.topic},
                 {"encoding", c.encoding},
                 {"schemaName", c.schema_name},
                 {"schema", c.schema},
                 {"schemaEncoding", c.schema_encoding}});
  return dump({{"op", "advertise"}, {"channels", a}});
}

std::string unadvertise(const std::vector<uint32_t>& channel_ids) {
  return dump({{"op", "unadvertise"}, {"channelIds", channel_ids}});
}

std::string status(StatusLevel level, const std::string& message) {
  return dump({{"op", "status"}, {"level", static_cast<int>(level)}, {"message", message}});
}

std::vector<uint8_t> messageData(uint32_t subscription_id, uint64_t log_time_ns, std::string_view payload) {
  std::vector<uint8_t> out(1 + 4 + 8 + payload.size());
  out[0] = kOpMessageData;
  for (int i = 0; i < 4; ++i) out[1 + i] = static_cast<uint8_t>(subscription_id >> (8 * i));
  for (int i = 0; i < 8; ++i) out[5 + i] = static_cast<uint8_t>(log_time_ns >> (8 * i));
  std::copy(payload.begin(), payload.end(), out.begin() + 13);
  return out;
}

ClientMessage parseClient(std::string_view text) {
  json j = json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded()) return Malformed{"not JSON"};
  if (!j.is_object()) return Malformed{"not a JSON object"};
  const auto op = j.find("op");
  if (op == j.end() || !op->is_string()) return Malformed{"no string field \"op\""};
  const auto name = op->get<std::string>();
  if (name == "subscribe") {
    const auto s = j.find("subscriptions");
    if (s == j.end() || !s->is_array()) return Malformed{"subscribe: no array \"subscriptions\""};
    if (s->size() > kMaxIds) return Malformed{"subscribe: more than 1024 subscriptions"};
    Subscribe out;
    for (const auto& e : *s) {
      uint32_t id = 0, ch = 0;
      if (!e.is_object() || !e.contains("id") || !e.contains("channelId") || !asU32(e["id"], id) ||
          !asU32(e["channelId"], ch))
        return Malformed{"subscribe: an entry without unsigned 32-bit \"id\" and \"channelId\""};
      out.subscriptions.emplace_back(id, ch);
    }
    return out;
  }
  if (name == "unsubscribe") {
    const auto s = j.find("subscriptionIds");
    if (s == j.end() || !s->is_array()) return Malformed{"unsubscribe: no array \"subscriptionIds\""};
    if (s->size() > kMaxIds) return Malformed{"unsubscribe: more than 1024 ids"};
    Unsubscribe out;
    for (const auto& e : *s) {
      uint32_t id = 0;
      if (!asU32(e, id)) return Malformed{"unsubscribe: an id that is not an unsigned 32-bit number"};
      out.subscription_ids.push_back(id);
    }
    return out;
  }
  // printable, bounded: it goes into a status message and a log line
  std::string shown;
  for (char c : name.substr(0, 64)) shown += (c >= 0x20 && c < 0x7f) ? c : '?';
  return Unsupported{shown};
}

std::string describeClientBinary(const uint8_t* data, size_t size) {
  if (size == 0) return "an empty binary frame";
  switch (data[0]) {
    case 0x01:
      return "Client Message Data (client publishing is not supported)";
    case 0x02:
      return "Service Call Request (no services are offered)";
    default:
      return "a binary frame with unknown opcode " + std::to_string(data[0]);
  }
}

}  // namespace helimap::web::foxglove
