/* rng.c: the counter-based generator and the force sensor's error drawn from it.  It includes rng.c, for its
 * static generator, so links nothing more.
 * sources: - */
#include <string.h>

#include "rng.c"
#include "check.h"

#define GAMMA 0x9e3779b97f4a7c15ULL

int main(void) {
  static const double zero[6] = {0}, bias[6] = {0.1, -0.2, 0.3, -0.4, 0.5, -0.6}, unit[6] = {1, 1, 1, 1, 1, 1};
  double out[6], again[6], sum[6], mean = 0.0, var = 0.0, inside = 0.0;
  const long long n = 200000;
  long long k;
  int j;

  /* splitmix64's published outputs from seed 0: mix(z) is its finalizer of z + gamma */
  CHECK(mix(0 * GAMMA) == 0xe220a8397b1dcdafULL);
  CHECK(mix(1 * GAMMA) == 0x6e789e6aa1b965f4ULL);
  CHECK(mix(2 * GAMMA) == 0x06c45d188009454fULL);
  CHECK(mix(3 * GAMMA) == 0xf88bb8a8724c81ecULL);

  /* uniform01 is in (0, 1]: never 0, so the Box-Muller log is finite */
  for (k = 0; k < 100000; ++k) {
    const double u = uniform01(7, (unsigned long long)k);
    if (!(u > 0.0 && u <= 1.0)) break;
  }
  CHECK(k == 100000);

  /* no noise: the error is the bias, exactly */
  sm_sensor_offset(42, 123, zero, bias, out);
  CHECK(memcmp(out, bias, sizeof out) == 0);

  /* a pure function of (seed, sample, component): the same in any order, another for another seed or sample */
  sm_sensor_offset(42, 1000, unit, zero, out);
  for (k = 999; k >= 0; --k) sm_sensor_offset(42, k, unit, zero, again);
  sm_sensor_offset(42, 1000, unit, zero, again);
  CHECK(memcmp(out, again, sizeof out) == 0);
  sm_sensor_offset(43, 1000, unit, zero, again);
  CHECK(memcmp(out, again, sizeof out) != 0);
  sm_sensor_offset(42, 1001, unit, zero, again);
  CHECK(memcmp(out, again, sizeof out) != 0);

  /* the sum adds each component as the offset makes it */
  for (j = 0; j < 6; ++j) sum[j] = 10.0 * j;
  sm_sensor_offset(5, 77, unit, bias, out);
  sm_sensor_add(5, 77, unit, bias, sum);
  for (j = 0; j < 6; ++j) CHECK(sum[j] == 10.0 * j + out[j]);

  /* white Gaussian noise of the std given: mean 0, variance 1, 68.27 % within one std (200,000 draws: the
   * bounds are 5 standard errors) */
  for (k = 0; k < n / 6; ++k) {
    sm_sensor_offset(2024, k, unit, zero, out);
    for (j = 0; j < 6; ++j) mean += out[j], var += out[j] * out[j], inside += fabs(out[j]) <= 1.0;
  }
  mean /= (double)(6 * (n / 6)), var = var / (double)(6 * (n / 6)) - mean * mean, inside /= (double)(6 * (n / 6));
  CHECK(fabs(mean) < 5.0 / sqrt((double)n));
  CHECK(fabs(var - 1.0) < 5.0 * sqrt(2.0 / (double)n));
  CHECK(fabs(inside - 0.682689492) < 5.0 * sqrt(0.2166 / (double)n));

  /* std scales the noise: component j of std s is s times that of std 1 (the same draw) */
  {
    const double s[6] = {0.5, 2.0, 0.0, 1.0, 3.0, 1e-3};
    sm_sensor_offset(9, 31, unit, zero, out);
    sm_sensor_offset(9, 31, s, zero, again);
    for (j = 0; j < 6; ++j) CHECK(again[j] == s[j] * out[j]);
  }
  return report();
}
