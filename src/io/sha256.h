// SHA-256 (FIPS 180-4) of a byte string, for the provenance of evaluation results: the JSON of
// every `coamd eval` command names the checkpoints it read by the digest `sha256sum` prints.
#pragma once

#include <string>

namespace coamd::io {

// The 64 lowercase hex digits of the SHA-256 digest of `bytes`.
std::string sha256_hex(const std::string& bytes);

}  // namespace coamd::io
