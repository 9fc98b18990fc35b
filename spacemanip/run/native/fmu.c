/* An FMI 2.0 co-simulation FMU of the plant (sm_plant.h): `make fmu` builds it with the generated C.
 *
 * Every Real of the FMU lives in one array indexed by its value reference; fmu_layout.h (written by
 * spacemanip/hil/fmu.py beside modelDescription.xml, from the same layout) gives each block's first
 * reference and the parameters' defaults:
 *   parameters  p (the robot, MANIFEST.json's order), surface (SURFACE_LAYOUT), x0 (the initial state), h_s
 *   inputs      command (5): τ0 (3, base frame), τ1, f2; reading (6): the measured wrench, table mode only
 *   outputs     x (NX), wrench (6, inertial), reading (6, foot frame), gap, foot (6)
 * Integers: n_sub (RK4 substeps per period) and table (1: the simulator table of the paper's Section 5).
 * A communication step is a whole number of periods h_s.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_layout.h"
#include "sm_plant.h"

typedef struct {
  double real[FMU_N_REAL];
  fmi2Integer n_sub, table;
  sm_model model;
  sm_sim sim;
  long long *iw;
  double *w;
  double event_t[FMU_MAX_EVENTS];
  long long event_kind[FMU_MAX_EVENTS], event_detail[FMU_MAX_EVENTS];
  int initialized, failed;
  fmi2CallbackFunctions cb;
  fmi2String name;
} instance;

static void say(instance *c, fmi2Status status, const char *msg) {
  if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, status, "error", "%s", msg);
}

static void defaults(instance *c) {
  static const double start[FMU_N_REAL] = FMU_REAL_START;
  memcpy(c->real, start, sizeof start);
  c->n_sub = FMU_N_SUB_START;
  c->table = 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
  (void)c, (void)on, (void)n, (void)cats;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
  instance *c;
  long long n_iw, n_w;
  (void)resources, (void)visible, (void)logging;
  if (type != fmi2CoSimulation || !guid || strcmp(guid, FMU_GUID) != 0) return NULL;
  if (!(c = calloc(1, sizeof *c))) return NULL;
  if (cb) c->cb = *cb;
  c->name = name;
  sm_work_size(&n_iw, &n_w);
  c->iw = calloc((size_t)n_iw + 1, sizeof *c->iw);
  c->w = calloc((size_t)n_w + 1, sizeof *c->w);
  if (!c->iw || !c->w) {
    free(c->iw), free(c->w), free(c);
    return NULL;
  }
  defaults(c);
  return c;
}

void fmi2FreeInstance(fmi2Component c_) {
  instance *c = c_;
  if (!c) return;
  free(c->iw);
  free(c->w);
  free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stop_defined, fmi2Real t_stop) {
  (void)tol_defined, (void)tol, (void)stop_defined, (void)t_stop;
  if (t0 != 0.0) {
    say(c, fmi2Error, "the plant starts at t = 0");
    return fmi2Error;
  }
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  (void)c;
  return fmi2OK;
}

/* The outputs from the plant's state. */
static void publish(instance *c) {
  const sm_sim *s = &c->sim;
  memcpy(c->real + FMU_VR_X, s->x, sizeof s->x);
  memcpy(c->real + FMU_VR_WRENCH, s->wrench, sizeof s->wrench);
  memcpy(c->real + FMU_VR_READING_OUT, s->reading, sizeof s->reading);
  c->real[FMU_VR_GAP] = s->gap;
  memcpy(c->real + FMU_VR_FOOT, s->foot, sizeof s->foot);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c_) {
  static const long long aligned_index[] = FMU_ALIGNED_INDEX;
  static const double aligned_value[] = FMU_ALIGNED_VALUE;
  instance *c = c_;
  sm_model *m = &c->model;
  sm_sim *s = &c->sim;
  size_t i;
  if (c->n_sub < 1 || !(c->real[FMU_VR_H_S] > 0.0)) {
    say(c, fmi2Error, "n_sub must be >= 1 and h_s > 0");
    return fmi2Error;
  }
  memset(m, 0, sizeof *m);
  m->n_sub = c->n_sub;
  m->h_s = c->real[FMU_VR_H_S];
  m->p = c->real + FMU_VR_P;
  m->surface = c->real + FMU_VR_SURFACE;
  memcpy(m->limits, c->real + FMU_VR_LIMITS, sizeof m->limits);
  m->aligned = 1; /* the specialized functions only where they are exact */
  for (i = 0; i < sizeof aligned_index / sizeof aligned_index[0]; ++i)
    if (m->p[aligned_index[i]] != aligned_value[i]) m->aligned = 0;
  m->max_events = FMU_MAX_EVENTS;
  memset(s, 0, sizeof *s);
  s->model = m;
  memcpy(s->x, c->real + FMU_VR_X0, sizeof s->x);
  s->event_t = c->event_t;
  s->event_kind = c->event_kind;
  s->event_detail = c->event_detail;
  s->iw = c->iw;
  s->w = c->w;
  if (!c->table && sm_plant_start(s) != 0) {
    say(c, fmi2Error, "the plant failed at its initial state");
    return fmi2Error;
  }
  publish(c);
  c->initialized = 1;
  return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real step, fmi2Boolean no_prior) {
  instance *c = c_;
  sm_sim *s = &c->sim;
  const double periods = step / s->model->h_s;
  const long long n = (long long)floor(periods + 0.5);
  long long i;
  (void)no_prior;
  if (!c->initialized || c->failed) return fmi2Error;
  if (n < 1 || fabs(periods - (double)n) > 1e-6 || fabs(t - (double)s->k * s->model->h_s) > 1e-6 * s->model->h_s) {
    say(c, fmi2Error, "a communication step is a whole number of periods h_s, from where the last one ended");
    return fmi2Error;
  }
  for (i = 0; i < n; ++i) {
    const double *command = c->real + FMU_VR_COMMAND;
    const int rc = c->table ? sm_table_step(s, command, c->real + FMU_VR_READING_IN) : sm_plant_step(s, command);
    if (rc != 0) {
      char msg[160];
      snprintf(msg, sizeof msg, "the plant stopped: code %d at t = %.6f s (%g)", rc, s->fail_t, s->fail_value);
      say(c, fmi2Error, msg);
      c->failed = 1;
      return fmi2Error;
    }
  }
  publish(c);
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
  (void)c;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c_) {
  instance *c = c_;
  defaults(c);
  c->initialized = c->failed = 0;
  return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
  instance *c = c_;
  size_t i;
  for (i = 0; i < n; ++i) {
    if (vr[i] >= FMU_N_REAL) return fmi2Error;
    value[i] = c->real[vr[i]];
  }
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
  static const double lo[FMU_N_REAL] = FMU_REAL_MIN, hi[FMU_N_REAL] = FMU_REAL_MAX;
  static const char *const names[FMU_N_REAL] = FMU_REAL_NAME;
  instance *c = c_;
  size_t i;
  for (i = 0; i < n; ++i) {
    if (vr[i] >= FMU_VR_X || (c->initialized && vr[i] < FMU_VR_COMMAND)) {
      say(c, fmi2Error, "not an input or parameter, or a fixed parameter after initialization");
      return fmi2Error;
    }
    if (!isfinite(value[i])) {
      say(c, fmi2Error, "a Real must be finite");
      return fmi2Error;
    }
    if (!(value[i] >= lo[vr[i]] && value[i] <= hi[vr[i]])) { /* a parameter's physical bound (data/bounds.toml) */
      char msg[256];
      snprintf(msg, sizeof msg, "%s: must be within [%g, %g] (modelDescription.xml's min and max), got %g",
               names[vr[i]], lo[vr[i]], hi[vr[i]], value[i]);
      say(c, fmi2Error, msg);
      return fmi2Error;
    }
    c->real[vr[i]] = value[i];
  }
  return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
  instance *c = c_;
  size_t i;
  for (i = 0; i < n; ++i) {
    if (vr[i] > 1) return fmi2Error;
    value[i] = vr[i] == 0 ? c->n_sub : c->table;
  }
  return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
  instance *c = c_;
  size_t i;
  for (i = 0; i < n; ++i) {
    if (vr[i] > 1 || c->initialized) return fmi2Error;
    if (vr[i] == 0 && (value[i] < 1 || value[i] > FMU_N_SUB_MAX)) { /* every division by n_sub stays defined */
      char msg[128];
      snprintf(msg, sizeof msg, "n_sub: must be within [1, %d] (modelDescription.xml's min and max), got %d",
               FMU_N_SUB_MAX, (int)value[i]);
      say(c, fmi2Error, msg);
      return fmi2Error;
    }
    if (vr[i] == 0) c->n_sub = value[i];
    else c->table = value[i] != 0;
  }
  return fmi2OK;
}

/* Nothing of the following is offered (modelDescription.xml says so): each refuses. */
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
  (void)c, (void)vr, (void)v;
  return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
  (void)c, (void)vr, (void)v;
  return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
  (void)c, (void)vr, (void)v;
  return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
  (void)c, (void)vr, (void)v;
  return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
  (void)c, (void)s;
  return fmi2Error;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
  (void)c, (void)s;
  return fmi2Error;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
  (void)c, (void)s;
  return fmi2Error;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
  (void)c, (void)s, (void)n;
  return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
  (void)c, (void)s, (void)b, (void)n;
  return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
  (void)c, (void)b, (void)n, (void)s;
  return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                        fmi2Real dz[]) {
  (void)c, (void)u, (void)nu, (void)z, (void)nz, (void)du, (void)dz;
  return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
  (void)c, (void)vr, (void)n, (void)order, (void)v;
  return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
  (void)c, (void)vr, (void)n, (void)order, (void)v;
  return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) {
  (void)c;
  return fmi2Error;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
  (void)c, (void)k, (void)v;
  return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
  (void)c, (void)k, (void)v;
  return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
  (void)c, (void)k, (void)v;
  return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
  (void)c, (void)k, (void)v;
  return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
  (void)c, (void)k, (void)v;
  return fmi2Discard;
}
