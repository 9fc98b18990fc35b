/* The force sensor's error from a counter-based generator (rng.c): the same numbers for the same (seed, sample,
 * component), in any order.  Exported: spacemanip.run.native.sensor_offset calls it. */
#ifndef SM_RNG_H
#define SM_RNG_H

/* The force sensor's error at sample k: bias + white Gaussian noise of std, per component of
 * [force (3), torque (3)], into out. */
void sm_sensor_offset(long long seed, long long k, const double *std, const double *bias, double *out);
/* The same error added to sum (the six components of a sample's sensor sum). */
void sm_sensor_add(long long seed, long long k, const double *std, const double *bias, double *sum);

#endif
