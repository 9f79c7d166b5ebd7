// Uses the installed C++ header: a context through coamd_cpp::ContextPtr on the default device.
#include <coamd/coamd.hpp>

#include <cstdio>
#include <cstring>

int main() {
  if (std::strcmp(coamd_version(), EXPECTED_VERSION) != 0) {
    std::fprintf(stderr, "coamd_version() is %s, the package says %s\n", coamd_version(),
                 EXPECTED_VERSION);
    return 1;
  }
  coamd_context* raw = nullptr;
  const coamd_status status = coamd_context_init(nullptr, &raw);
  coamd_cpp::ContextPtr context(raw);
  if (status != COAMD_OK) {
    std::fprintf(stderr, "coamd_context_init: %s: %s\n", coamd_status_name(status),
                 coamd_last_error());
    return 1;
  }
  char name[256];
  if (coamd_context_device_name(context.get(), name, sizeof name, nullptr) != COAMD_OK ||
      name[0] == '\0') {
    std::fprintf(stderr, "coamd_context_device_name: %s\n", coamd_last_error());
    return 1;
  }
  std::printf("coamd %s: context on %s\n", coamd_version(), name);
  return 0;
}
