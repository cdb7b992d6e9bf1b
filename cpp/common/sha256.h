// SHA-256 (FIPS 180-4), used to check the bundle's ONNX file.
#pragma once

#include <string>

namespace g1::common {

// Lowercase hex digest (64 characters) of bytes.
std::string Sha256Hex(const std::string& bytes);

}  // namespace g1::common
