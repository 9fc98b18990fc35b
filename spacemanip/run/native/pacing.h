/* Real-time pacing of a horizon run (pacing.c): absolute deadlines every h_s on CLOCK_MONOTONIC. */
#ifndef SM_PACING_H
#define SM_PACING_H

#include "sm_sim.h"

/* Close sample k - 1's compute time, sleep to sample k's deadline (rt_t0 + k h_s), record how late it woke. */
void sm_pace(sm_sim *s, long long k);
/* The last sample k recorded: in real time, its compute time closed. */
void sm_run_done(sm_sim *s, long long k);

#endif
