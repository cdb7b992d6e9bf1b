#include "dds_link.h"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace g1::bridge {
namespace {

void OnDataAvailable(dds_entity_t /*reader*/, void* arg) {
  const int fd = *static_cast<int*>(arg);
  const uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = write(fd, &one, sizeof(one));
}

std::string Why(dds_return_t rc) { return dds_strretcode(rc); }

}  // namespace

std::string CycloneConfigFor(const std::string& iface) {
  if (iface.empty()) return "";
  std::string xml = "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"" +
                    iface + "\"/></Interfaces>";
  if (iface == "lo") {
    xml += "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto"
           "</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers>"
           "<Peer address=\"127.0.0.1\"/></Peers></Discovery>";
  } else {
    xml += "</General>";
  }
  xml += "</Domain></CycloneDDS>";
  return xml;
}

DdsParticipant::DdsParticipant(int domain, const std::string& iface) {
  if (domain < 0 || domain > 232) throw DdsError("DDS domain " + std::to_string(domain) + " is not in 0..232");
  if (!iface.empty()) {
    const std::string xml = CycloneConfigFor(iface);
    const dds_entity_t d = dds_create_domain(static_cast<dds_domainid_t>(domain), xml.c_str());
    if (d < 0) {
      throw DdsError("cannot create DDS domain " + std::to_string(domain) + " on interface '" + iface +
                     "': " + Why(d));
    }
  }
  participant_ = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  if (participant_ < 0) {
    const std::string why = Why(participant_);
    participant_ = 0;
    throw DdsError("cannot create a DDS participant on domain " + std::to_string(domain) +
                   (iface.empty() ? "" : " interface '" + iface + "'") + ": " + why +
                   " (is the interface up? see docs/robot.md)");
  }
}

DdsParticipant::~DdsParticipant() {
  if (participant_ > 0) dds_delete(participant_);
}

DdsReader::DdsReader(const DdsParticipant& p, const dds_topic_descriptor_t* desc, const char* topic, int depth) {
  event_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (event_fd_ < 0) throw DdsError(std::string("eventfd: ") + std::strerror(errno));
  topic_ = dds_create_topic(p.handle(), desc, topic, nullptr, nullptr);
  if (topic_ < 0) throw DdsError(std::string("cannot create DDS topic ") + topic + ": " + Why(topic_));
  dds_qos_t* qos = dds_create_qos();
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, depth);
  dds_listener_t* listener = dds_create_listener(&event_fd_);
  dds_lset_data_available(listener, OnDataAvailable);
  reader_ = dds_create_reader(p.handle(), topic_, qos, listener);
  dds_delete_listener(listener);
  dds_delete_qos(qos);
  if (reader_ < 0) throw DdsError(std::string("cannot create a DDS reader of ") + topic + ": " + Why(reader_));
}

DdsReader::~DdsReader() {
  if (reader_ > 0) dds_delete(reader_);
  if (event_fd_ >= 0) close(event_fd_);
}

void DdsReader::ClearWake() {
  uint64_t v;
  while (read(event_fd_, &v, sizeof(v)) > 0) {
  }
}

bool DdsReader::Take(void* sample) {
  void* samples[1] = {sample};
  dds_sample_info_t info[1];
  for (;;) {
    const dds_return_t n = dds_take(reader_, samples, info, 1, 1);
    if (n <= 0) return false;
    if (info[0].valid_data) return true;
  }
}

DdsWriter::DdsWriter(const DdsParticipant& p, const dds_topic_descriptor_t* desc, const char* topic) {
  topic_ = dds_create_topic(p.handle(), desc, topic, nullptr, nullptr);
  if (topic_ < 0) throw DdsError(std::string("cannot create DDS topic ") + topic + ": " + Why(topic_));
  writer_ = dds_create_writer(p.handle(), topic_, nullptr, nullptr);
  if (writer_ < 0) throw DdsError(std::string("cannot create a DDS writer of ") + topic + ": " + Why(writer_));
}

bool DdsWriter::Write(const void* sample) { return dds_write(writer_, sample) == DDS_RETCODE_OK; }

int DdsWriter::matched() const {
  dds_publication_matched_status_t st;
  if (dds_get_publication_matched_status(writer_, &st) != DDS_RETCODE_OK) return 0;
  return static_cast<int>(st.current_count);
}

}  // namespace g1::bridge
