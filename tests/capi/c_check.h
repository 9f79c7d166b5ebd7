/* A minimal check harness for the C API tests written in C: each failed check prints where, what
 * and the library's last error, and counts; main returns c_check_exit(). */
#ifndef COAMD_TESTS_C_CHECK_H
#define COAMD_TESTS_C_CHECK_H

#include <stdio.h>
#include <string.h>

#include "coamd/coamd.h"

static int c_check_failures = 0;

#define CHECK(cond)                                                                                  \
  do {                                                                                               \
    if (!(cond)) {                                                                                   \
      fprintf(stderr, "%s:%d: CHECK(%s) failed (last error: '%s')\n", __FILE__, __LINE__, #cond,     \
              coamd_last_error());                                                                   \
      ++c_check_failures;                                                                            \
    }                                                                                                \
  } while (0)

/* call must return status `want`, and on failure leave a message containing `part`. */
#define CHECK_STATUS(call, want, part)                                                               \
  do {                                                                                               \
    coamd_status got_ = (call);                                                                      \
    if (got_ != (want)) {                                                                            \
      fprintf(stderr, "%s:%d: %s returned %s, expected %s (last error: '%s')\n", __FILE__, __LINE__, \
              #call, coamd_status_name(got_), coamd_status_name(want), coamd_last_error());          \
      ++c_check_failures;                                                                            \
    } else if (strstr(coamd_last_error(), (part)) == NULL) {                                         \
      fprintf(stderr, "%s:%d: %s: the message '%s' does not mention '%s'\n", __FILE__, __LINE__,     \
              #call, coamd_last_error(), (part));                                                    \
      ++c_check_failures;                                                                            \
    }                                                                                                \
  } while (0)

#define CHECK_OK(call) CHECK_STATUS(call, COAMD_OK, "")

/* Stops the test when a step that the rest needs fails. */
#define REQUIRE_OK(call)                                                                             \
  do {                                                                                               \
    coamd_status got_ = (call);                                                                      \
    if (got_ != COAMD_OK) {                                                                          \
      fprintf(stderr, "%s:%d: %s: %s: %s\n", __FILE__, __LINE__, #call, coamd_status_name(got_),     \
              coamd_last_error());                                                                   \
      return 1;                                                                                      \
    }                                                                                                \
  } while (0)

static int c_check_exit(const char* name) {
  if (c_check_failures) fprintf(stderr, "%s: %d check(s) failed\n", name, c_check_failures);
  else printf("%s: all checks passed\n", name);
  return c_check_failures ? 1 : 0;
}

#endif
