/* The C unit tests' harness (tests/test_native_units.py compiles each test_*.c with the files its "sources:"
 * line names and runs it): CHECK counts a failed condition and says where; main returns the count. */
#ifndef SM_CHECK_H
#define SM_CHECK_H

#include <math.h>
#include <stdio.h>

static int failures, checks;

#define CHECK(cond)                                                        \
  do {                                                                     \
    ++checks;                                                              \
    if (!(cond)) {                                                         \
      ++failures;                                                          \
      fprintf(stderr, "%s:%d: failed: %s\n", __FILE__, __LINE__, #cond); \
    }                                                                      \
  } while (0)

/* Equal to within tol (absolute), or both NaN. */
#define CHECK_NEAR(a, b, tol) CHECK((isnan(a) && isnan(b)) || fabs((a) - (b)) <= (tol))

static int report(void) {
  printf("%d checks, %d failed\n", checks, failures);
  return failures != 0;
}

#endif
