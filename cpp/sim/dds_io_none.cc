#include "dds_io.h"

namespace g1::sim {

bool DdsPort::Built() { return false; }

std::unique_ptr<DdsPort> DdsPort::Open(const DdsArgs&, std::string* error) {
  *error = "--dds: this g1_sim was built without DDS (configure with -DSDAMP_WITH_DDS=ON and "
           "cyclonedds-dev, cyclonedds-tools installed: make setup)";
  return nullptr;
}

}  // namespace g1::sim
