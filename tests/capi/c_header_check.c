/* Compiled as C: the public header must be valid C89-style C, and link against the library. */
#include <stdio.h>

#include "coamd/coamd.h"

int main(void) {
  int count = 0;
  coamd_status status = coamd_device_count(&count);
  /* The options struct by value, as C89 takes it. */
  coamd_generate_options options = coamd_generate_options_default();
  if (options.steps < 1 || options.ode_steps < 1) {
    fprintf(stderr, "coamd_generate_options_default: steps %d, ode_steps %d\n", options.steps, options.ode_steps);
    return 1;
  }
  if (status != COAMD_OK) {
    fprintf(stderr, "coamd_device_count: %s: %s\n", coamd_status_name(status), coamd_last_error());
    return 1;
  }
  printf("coamd %s sees %d device(s)\n", coamd_version(), count);
  return count > 0 ? 0 : 1;
}
