/* Compiled as C: the public header must be valid C89-style C, and link against the library. */
#include <stdio.h>

#include "coamd/coamd.h"

int main(void) {
  int count = 0;
  coamd_status status = coamd_device_count(&count);
  if (status != COAMD_OK) {
    fprintf(stderr, "coamd_device_count: %s: %s\n", coamd_status_name(status), coamd_last_error());
    return 1;
  }
  printf("coamd %s sees %d device(s)\n", coamd_version(), count);
  return count > 0 ? 0 : 1;
}
