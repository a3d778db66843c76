// The helimap topics as data: name, IDL type, the type's description and
// descriptor, and the QoS profile its writers and readers use
// (docs/architecture.md), for tools that work on any topic (helimap-topic).
#pragma once

#include "helimap/dds/dds.hpp"
#include "helimap/introspect/introspect.hpp"

#include <string>
#include <vector>

namespace helimap::introspect {

struct TopicEntry {
  std::string name;                // e.g. "helimap/scan"
  const TypeDesc* type = nullptr;  // its IDL type
  const dds_topic_descriptor_t* descriptor = nullptr;
  dds::Qos qos;                          // the profile helimap's own writers and readers use
  const char* vehicle_member = nullptr;  // the member naming the vehicle, or nullptr (site topics)
  // The profile relaxed for a reader that must match every helimap writer of
  // the topic: no deadline, no liveliness requirement (helimap-topic, the harness).
  [[nodiscard]] dds::Qos anyWriterReaderQos() const;
};

// A reader of any helimap topic with helimap's QoS, relaxed so that it matches every helimap writer
// (anyWriterReaderQos), on p's partitions: the tools' generic reader (helimap-topic, helimap-record).
struct AnyReader {
  dds::Entity topic, reader;
  AnyReader(const dds::Participant& p, const TopicEntry& t);
};
// A writer of any helimap topic with the topic's own profile, in p's partition (helimap-topic pub,
// helimap-replay --mcap).
struct AnyWriter {
  dds::Entity topic, writer;
  AnyWriter(const dds::Participant& p, const TopicEntry& t);
  [[nodiscard]] int32_t matchedReaders() const;
};

// Every topic helimap's components write or read, in the order of
// docs/architecture.md's table.
const std::vector<TopicEntry>& helimapTopics();
// The topic `name` ("helimap/nav", or "nav" for short), or nullptr.
const TopicEntry* findTopic(const std::string& name);

}  // namespace helimap::introspect
