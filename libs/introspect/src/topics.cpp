#include "helimap/introspect/topics.hpp"

#include "helimap/dds/types.hpp"

namespace helimap::introspect {

namespace {
template <class T>
TopicEntry entry(const char* name, dds::Qos qos, const char* vehicle_member) {
  return {name, &typeOf<T>(), dds::TopicTraits<T>::descriptor(), std::move(qos), vehicle_member};
}
}  // namespace

const std::vector<TopicEntry>& helimapTopics() {
  namespace t = dds::topics;
  namespace p = dds::profiles;
  static const std::vector<TopicEntry> all{
      entry<helimap_msg_ScanBatch>(t::kScanBatch, p::scan(), "vehicle_id"),
      entry<helimap_msg_NavState>(t::kNavState, p::nav(), "vehicle_id"),
      entry<helimap_msg_LocalMapSnapshot>(t::kLocalMap, p::snapshot(), "vehicle_id"),
      entry<helimap_msg_MapDelta>(t::kMapDelta, p::delta(), "vehicle_id"),
      entry<helimap_msg_DeltaAck>(t::kDeltaAck, p::delta(), "vehicle_id"),
      entry<helimap_msg_LockRequest>(t::kLockRequest, p::lock(), "requester_id"),
      entry<helimap_msg_LockGrant>(t::kLockGrant, p::lock(), "requester_id"),
      entry<helimap_msg_LockRelease>(t::kLockRelease, p::lock(), "requester_id"),
      entry<helimap_msg_SharedMapDelta>(t::kSharedMapDelta, p::sharedDelta(), nullptr),
      entry<helimap_msg_MapStats>(t::kMapStats, p::stats(), "map_id"),
      entry<helimap_msg_Diagnostics>(t::kDiagnostics, dds::Qos::diagnostics(), "vehicle_id"),
      entry<helimap_msg_MapSnapshotRequest>(t::kSnapshotRequest, p::service(), "map_id"),
      entry<helimap_msg_MapSnapshotChunk>(t::kSnapshotReply, p::service(), "map_id"),
      entry<helimap_msg_MapQueryRequest>(t::kQueryRequest, p::service(), "map_id"),
      entry<helimap_msg_MapQueryReply>(t::kQueryReply, p::service(), "map_id"),
      entry<helimap_msg_Route>(t::kRoute, p::route(), "vehicle_id"),
      entry<helimap_msg_MapChangeEvent>(t::kMapChanges, p::delta(), "vehicle_id"),
      entry<helimap_msg_MissionClock>(t::kClock, p::clock(), nullptr),
      entry<helimap_msg_MergerHeartbeat>(t::kMergerHeartbeat, p::mergerHeartbeat(), nullptr),
      entry<helimap_msg_MergerLog>(t::kMergerLog, p::mergerLog(), nullptr),
      entry<helimap_msg_MergerLogAck>(t::kMergerLogAck, p::mergerLog(1), nullptr),
      entry<helimap_msg_MergerState>(t::kMergerState, p::mergerLog(1), nullptr),
      entry<helimap_msg_PositionFix>(t::kPositionFix, p::positionFix(), "vehicle_id"),
  };
  return all;
}

dds::Qos TopicEntry::anyWriterReaderQos() const {
  dds::Qos q = qos;
  q.deadline(std::chrono::nanoseconds(DDS_INFINITY));
  q.livelinessAutomatic(std::chrono::nanoseconds(DDS_INFINITY));
  return q;
}

AnyReader::AnyReader(const dds::Participant& p, const TopicEntry& t)
    : topic(dds::check(dds_create_topic(p.handle(), t.descriptor, t.name.c_str(), t.qos.get(), nullptr),
                       "dds_create_topic")),
      reader(
          dds::check(dds_create_reader(p.handle(), topic.handle(), p.readerQos(t.anyWriterReaderQos()).get(), nullptr),
                     "dds_create_reader")) {}

AnyWriter::AnyWriter(const dds::Participant& p, const TopicEntry& t)
    : topic(dds::check(dds_create_topic(p.handle(), t.descriptor, t.name.c_str(), t.qos.get(), nullptr),
                       "dds_create_topic")),
      writer(dds::check(dds_create_writer(p.handle(), topic.handle(), p.writerQos(t.qos).get(), nullptr),
                        "dds_create_writer")) {}

int32_t AnyWriter::matchedReaders() const {
  dds_publication_matched_status_t st{};
  dds_get_publication_matched_status(writer.handle(), &st);
  return static_cast<int32_t>(st.current_count);
}

const TopicEntry* findTopic(const std::string& name) {
  for (const TopicEntry& e : helimapTopics())
    if (name == e.name || "helimap/" + name == e.name) return &e;
  return nullptr;
}

}  // namespace helimap::introspect
