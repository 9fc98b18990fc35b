/* A counter-based random-number generator and the force sensor's error drawn from it.
 *
 * Counter-based: the numbers are a pure function of (seed, counter), so a sample's noise does not depend on
 * the order runs or samples are computed in (threads, lanes, a resumed run).  Not generated: written by hand.
 */
#include <math.h>

#include "rng.h"

/* A counter-based generator (splitmix64's finalizer): the same numbers for the same (seed, counter), in any order. */
static unsigned long long mix(unsigned long long z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

static double uniform01(long long seed, unsigned long long counter) { /* in (0, 1] */
  return ((double)(mix((unsigned long long)seed ^ mix(counter)) >> 11) + 1.0) * 0x1.0p-53;
}

/* Component j of the force sensor's error at sample k: bias + white Gaussian noise (Box-Muller). */
static double sensor_component(long long seed, long long k, const double *std, const double *bias, int j) {
  double n = 0.0;
  if (std[j] != 0.0) {
    const unsigned long long c = 12ULL * (unsigned long long)k + 2ULL * (unsigned long long)j;
    n = sqrt(-2.0 * log(uniform01(seed, c))) * cos(6.283185307179586 * uniform01(seed, c + 1));
  }
  return bias[j] + std[j] * n;
}

/* The force sensor's error at sample k, per component of [force (3), torque (3)].  Shared with rigid_loop.c
 * and exported (spacemanip.run.native.sensor_offset). */
void sm_sensor_offset(long long seed, long long k, const double *std, const double *bias, double *out) {
  int j;
  for (j = 0; j < 6; ++j) out[j] = sensor_component(seed, k, std, bias, j);
}

/* The same error added to sum: each component added as it is made, not stored and loaded back as a vector
 * (six scalar stores read by one wide load cannot be forwarded: a stall at every sample). */
void sm_sensor_add(long long seed, long long k, const double *std, const double *bias, double *sum) {
  int j;
  for (j = 0; j < 6; ++j) sum[j] += sensor_component(seed, k, std, bias, j);
}
