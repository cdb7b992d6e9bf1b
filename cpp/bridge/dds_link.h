// Cyclone DDS (C API, 0.10) plumbing for the G1's two topics, shared by g1_bridge, g1_sim --dds
// and g1_bridge_probe: one participant on a domain and interface, a reader that wakes a poll()
// loop through an eventfd (Cyclone's listener thread only writes the eventfd; samples are taken
// on the caller's thread), and a writer. No CRC or mapping here (hg_wire.h, bridge_core.h).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include <dds/dds.h>

namespace g1::bridge {

inline constexpr char kTopicLowState[] = "rt/lowstate";
inline constexpr char kTopicLowCmd[] = "rt/lowcmd";

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Cyclone's configuration for a network interface: that interface only; on the loopback `lo`
// (where multicast may be unavailable, as in scripts/netns.sh) unicast discovery of the
// participants on 127.0.0.1. Empty interface: "" (Cyclone's defaults and $CYCLONEDDS_URI).
std::string CycloneConfigFor(const std::string& network_interface);

class DdsParticipant {
 public:
  // Throws DdsError naming the domain and interface when Cyclone refuses.
  DdsParticipant(int domain, const std::string& network_interface);
  ~DdsParticipant();
  DdsParticipant(const DdsParticipant&) = delete;
  DdsParticipant& operator=(const DdsParticipant&) = delete;
  dds_entity_t handle() const { return participant_; }

 private:
  dds_entity_t participant_ = 0;
};

// A reader of one topic; fd() becomes readable when samples may be waiting.
class DdsReader {
 public:
  DdsReader(const DdsParticipant& p, const dds_topic_descriptor_t* desc, const char* topic, int depth);
  ~DdsReader();
  DdsReader(const DdsReader&) = delete;
  DdsReader& operator=(const DdsReader&) = delete;
  int fd() const { return event_fd_; }
  // Clears the wake-up (call before draining with Take).
  void ClearWake();
  // Takes one sample into *sample (a fixed-size type of this topic): true if one was valid.
  bool Take(void* sample);

 private:
  dds_entity_t topic_ = 0;
  dds_entity_t reader_ = 0;
  int event_fd_ = -1;
};

class DdsWriter {
 public:
  DdsWriter(const DdsParticipant& p, const dds_topic_descriptor_t* desc, const char* topic);
  // False on a DDS error.
  bool Write(const void* sample);
  // Matched readers right now.
  int matched() const;

 private:
  dds_entity_t topic_ = 0;
  dds_entity_t writer_ = 0;
};

}  // namespace g1::bridge
