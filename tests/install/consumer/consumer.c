/* Uses the installed C API: the version, the devices, and an error that crosses the boundary as a
 * status and a message. Exits 0 when every answer is what the header promises. */
#include <stdio.h>
#include <string.h>

#include <coamd/coamd.h>

int main(void) {
  int count = -1;
  size_t needed = 0;
  char description[256];
  coamd_status status;
  if (strcmp(coamd_version(), EXPECTED_VERSION) != 0) {
    fprintf(stderr, "coamd_version() is %s, the package says %s\n", coamd_version(),
            EXPECTED_VERSION);
    return 1;
  }
  status = coamd_device_count(&count);
  if (status != COAMD_OK || count < 0) {
    fprintf(stderr, "coamd_device_count: %s: %s\n", coamd_status_name(status), coamd_last_error());
    return 1;
  }
  status = coamd_device_describe(count, description, sizeof description, &needed);
  if (status != COAMD_DEVICE_NOT_FOUND || coamd_last_error()[0] == '\0') {
    fprintf(stderr, "coamd_device_describe(%d) of %d devices gave %s\n", count, count,
            coamd_status_name(status));
    return 1;
  }
  printf("coamd %s: %d device(s); describe(%d): %s\n", coamd_version(), count, count,
         coamd_status_name(status));
  return 0;
}
