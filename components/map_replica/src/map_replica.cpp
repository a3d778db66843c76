#include "helimap/map_replica/map_replica.hpp"

#include "helimap/config/schema.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/io/files.hpp"

namespace helimap::map_replica {

void describe(config::Schema& s, Options& o) {
  s.field("map_id", o.map_id, "the map replicated (0: the shared map)", {0, 1e6});
  s.field("save_file", o.save_file, "save the replica here at shutdown (and every save_interval_s); empty: never");
  s.field("save_interval_s", o.save_interval_s, "save this often (0: only at shutdown)", {0, 1e6});
  s.field("serve_queries", o.serve_queries, "answer map queries on the replica");
  s.field("query_cpu_share", o.query_cpu_share,
          "share of a core one peer (a participant) may use for its map queries, averaged over 0.5 s; more are "
          "answered MAP_ERROR_BUSY (0: no limit)",
          {0, 1});
  s.field("serve_map_id", o.serve_map_id, "the map id whose queries it answers", {0, 1e6});
  s.field("snapshot_timeout_s", o.snapshot_timeout_s, "ask again for a snapshot not complete in this time", {0.1, 600});
}

MapReplica::MapReplica(runtime::Context ctx, Options o) : Component(std::move(ctx)), opt_(std::move(o)) {}

void MapReplica::configure(dds::Executor& exec) {
  live::ReplicaOptions ro;
  ro.map_id = opt_.map_id;
  ro.snapshot_timeout = std::chrono::milliseconds(static_cast<int64_t>(opt_.snapshot_timeout_s * 1000));
  client_ = std::make_unique<live::ReplicaClient>(ctx_.participant, exec, ro);
  client_->onSnapshot([this] {
    const auto& c = client_->counters();
    char b[200];
    std::snprintf(b, sizeof b, "snapshot loaded: %llu bytes, version %llu, %.1f ms from the request",
                  static_cast<unsigned long long>(c.last_snapshot_bytes),
                  static_cast<unsigned long long>(client_->replica().version()), c.last_snapshot_ms);
    ctx_.log.info(b);
  });
  client_->onChange([this] {
    const auto& r = client_->replica();
    health_.set("version", r.version());
    health_.set("leaves", r.ready() ? r.tree().leafCount() : 0);
  });
  if (opt_.serve_queries)
    queries_ = std::make_unique<live::QueryServer>(
        ctx_.participant, exec, opt_.serve_map_id,
        [this](const core::QueryRequest& q) {
          if (!client_->ready()) {
            core::QueryAnswer a;
            a.error = core::QueryError::kNotReady;
            a.error_text = "the replica has no snapshot yet";
            return a;
          }
          return core::answer(client_->replica().tree(), q);
        },
        [this] { return client_->replica().version(); }, live::QueryBudget{opt_.query_cpu_share});
  exec.every(std::chrono::seconds(1), [this] {
    const auto& c = client_->counters();
    const auto& s = client_->replica().stats();
    health_.set("snapshot_requests", c.snapshot_requests);
    health_.set("snapshots_loaded", c.snapshots_loaded);
    health_.set("bad_snapshots", c.bad_snapshots);
    health_.set("bad_deltas", c.bad_deltas);
    health_.set("foreign_deltas", c.foreign_deltas);
    health_.set("foreign_chunks", c.foreign_chunks);
    health_.set("resyncs", c.resyncs);
    health_.set("deltas_applied", s.applied);
    health_.set("deltas_stale", s.stale);
    health_.status(client_->ready() ? 0 : 1, client_->ready() ? "ok" : "waiting for a snapshot");
    if (opt_.save_interval_s > 0 && !opt_.save_file.empty()) save();
  });
}

void MapReplica::save() {
  if (opt_.save_file.empty() || !client_->ready() || client_->replica().version() == saved_version_) return;
  try {
    const auto& r = client_->replica();
    io::atomicWriteFile(opt_.save_file,
                        core::encodeMap(r.tree(), "replica_version=" + std::to_string(r.version()) + "\n"));
    saved_version_ = r.version();
  } catch (const std::exception& e) {
    ctx_.log.throttled(runtime::LogLevel::kError, "save", std::string("cannot save the replica: ") + e.what());
  }
}

void MapReplica::deactivate() {
  const auto& r = client_->replica();
  ctx_.log.info(
      std::string("replica ") + (r.ready() ? "at version " + std::to_string(r.version()) : "without a snapshot") +
      ": " + std::to_string(client_->counters().snapshots_loaded) + " snapshots, " + std::to_string(r.stats().applied) +
      " deltas applied, " + std::to_string(client_->counters().resyncs) + " resyncs");
  save();
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<MapReplica, Options>(
      "map_replica", "helimap-map-replica",
      "An exact replica of the shared map from a snapshot plus the delta stream; serves queries on it.", false,
      &describe);
}

}  // namespace helimap::map_replica
