/* What the C-level tests of the engine plugins share (test_plugins.c, test_contact.c): an
 * assert that stays in release builds, counted warnings, loading a model from text, bit-for-bit
 * comparisons of everything a run's outcome is made of, a start from keyframe 0, and the check
 * that finite differences leave a run alone. Header
 * only: each test program includes it once. */

#ifndef VOM_TESTS_HARNESS_H_
#define VOM_TESTS_HARNESS_H_

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

static int g_checks = 0;

/* an assert that stays in release builds: prints the failed check and exits non-zero */
#define CHECK(cond, ...)                                                            \
  do {                                                                              \
    g_checks++;                                                                     \
    if (!(cond)) {                                                                  \
      fflush(stdout);                                                               \
      fprintf(stderr, "%s:%d: FAILED: %s\n  ", __FILE__, __LINE__, #cond);         \
      fprintf(stderr, __VA_ARGS__);                                                 \
      fprintf(stderr, "\n");                                                        \
      exit(1);                                                                      \
    }                                                                               \
  } while (0)

/* ------------------------------------------------------------------------------------------ */
/* warnings: counted (a plugin warns through mju_warning) */

static int g_nwarning = 0;
static char g_warning[1024] = "";

static void on_warning(const char* msg) {
  g_nwarning++;
  snprintf(g_warning, sizeof(g_warning), "%s", msg);
}

/* ------------------------------------------------------------------------------------------ */
/* helpers */

static char* read_text(const char* path) {
  FILE* f = fopen(path, "rb");
  CHECK(f != NULL, "cannot open %s", path);
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char* text = (char*)malloc((size_t)n + 1);
  CHECK(text != NULL, "out of memory");
  CHECK(fread(text, 1, (size_t)n, f) == (size_t)n, "cannot read %s", path);
  text[n] = '\0';
  fclose(f);
  return text;
}

static mjModel* load_string(const char* xml, char* error, int nerror) {
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  CHECK(mj_addBufferVFS(&vfs, "model.xml", xml, (int)strlen(xml)) == 0, "VFS");
  error[0] = '\0';
  mjModel* m = mj_loadXML("model.xml", &vfs, error, nerror);
  mj_deleteVFS(&vfs);
  return m;
}

/* n values, a and b, the same bit for bit; else report the first difference */
static void check_same(const char* what, const mjtNum* a, const mjtNum* b, int n) {
  for (int i = 0; i < n; i++) {
    CHECK(!memcmp(a + i, b + i, sizeof(mjtNum)), "%s[%d]: %.17g != %.17g (of %d values)", what,
          i, a[i], b[i], n);
  }
}

static void check_finite(const char* what, const mjtNum* a, int n) {
  for (int i = 0; i < n; i++) CHECK(isfinite(a[i]), "%s[%d] = %g", what, i, a[i]);
}

static int any_nonzero(const mjtNum* a, int n) {
  for (int i = 0; i < n; i++) {
    if (a[i] != 0.0) return 1;
  }
  return 0;
}

/* everything a run's outcome is made of */
static void check_same_data(const char* what, const mjModel* m, const mjData* a, const mjData* b) {
  char name[128];
#define SAME(field, n)                                          \
  snprintf(name, sizeof(name), "%s: " #field, what);            \
  check_same(name, a->field, b->field, (int)(n));
  SAME(qpos, m->nq)
  SAME(qvel, m->nv)
  SAME(act, m->na)
  SAME(sensordata, m->nsensordata)
  SAME(qacc, m->nv)
  SAME(act_dot, m->na)
  SAME(actuator_force, m->nu)
  SAME(qfrc_passive, m->nv)
  SAME(plugin_state, m->npluginstate)
#undef SAME
  snprintf(name, sizeof(name), "%s: time", what);
  check_same(name, &a->time, &b->time, 1);
}

static mjData* start(const mjModel* m) {
  mjData* d = mj_makeData(m);
  CHECK(d != NULL, "mj_makeData failed");
  CHECK(m->nkey >= 1, "the model needs a keyframe 0 (on the forcing's prescription, if any)");
  mj_resetDataKeyframe(m, d, 0);
  return d;
}

/* mjd_transitionFD leaves the run alone: from keyframe 0 and 30 steps (`step`: the test's own
 * stepping), finite differences under each integrator the transition supports (it refuses RK4,
 * the model's; the plugins do not depend on the integrator), forward and centred, leave time,
 * qpos, qvel, act and plugin_state bit for bit, give finite A, B, C, D with A and C not all
 * zero, and the next steps (and a forward after them) are those of an untouched copy. Returns
 * nx, and sets *nu_out and *ns_out, for the caller's report line. */
static int check_fd_leaves_state_alone(const mjModel* rk4,
                                       void (*step)(const mjModel*, mjData*, int), int* nu_out,
                                       int* ns_out) {
  /* mjd_transitionFD refuses RK4 (the model's integrator): differentiate the same model under
   * each integrator it supports; the plugins do not depend on the integrator */
  static const int integrators[] = {mjINT_EULER, mjINT_IMPLICITFAST, mjINT_IMPLICIT};
  static const char* const names[] = {"Euler", "implicitfast", "implicit"};
  mjModel* m = mj_copyModel(NULL, rk4);
  CHECK(m != NULL, "mj_copyModel failed");
  int nx = 2 * m->nv + m->na, nu = m->nu, ns = m->nsensordata;
  mjtNum* A = (mjtNum*)calloc((size_t)(nx * nx), sizeof(mjtNum));
  mjtNum* B = (mjtNum*)calloc((size_t)(nx * nu) + 1, sizeof(mjtNum));
  mjtNum* C = (mjtNum*)calloc((size_t)(ns * nx) + 1, sizeof(mjtNum));
  mjtNum* D = (mjtNum*)calloc((size_t)(ns * nu) + 1, sizeof(mjtNum));
  CHECK(A && B && C && D, "out of memory");
  g_nwarning = 0;

  mjData* d = start(rk4);
  step(rk4, d, 30);  /* away from the tables' first time (the forcing's initial-state check) */
  mjData* twin = mj_copyData(NULL, m, d);

  for (int run = 0; run < 6; run++) {
    int centred = run % 2;
    m->opt.integrator = integrators[run / 2];
    mj_forward(m, d);
    mjData* before = mj_copyData(NULL, m, d);
    mjd_transitionFD(m, d, 1e-6, (mjtByte)centred, A, B, C, D);
    char what[96];
    snprintf(what, sizeof(what), "mjd_transitionFD (%s, %s)", names[run / 2],
             centred ? "centred" : "forward");
    char name[128];
#define UNCHANGED(field, n)                                     \
    snprintf(name, sizeof(name), "%s changed " #field, what);   \
    check_same(name, before->field, d->field, (int)(n));
    UNCHANGED(qpos, m->nq)
    UNCHANGED(qvel, m->nv)
    UNCHANGED(act, m->na)
    UNCHANGED(plugin_state, m->npluginstate)
#undef UNCHANGED
    snprintf(name, sizeof(name), "%s changed time", what);
    check_same(name, &before->time, &d->time, 1);
    check_finite("A", A, nx * nx);
    check_finite("B", B, nx * nu);
    check_finite("C", C, ns * nx);
    check_finite("D", D, ns * nu);
    CHECK(any_nonzero(A, nx * nx), "%s: A is all zero", what);
    CHECK(any_nonzero(C, ns * nx), "%s: C is all zero", what);
    mj_deleteData(before);
  }

  /* no trace left in the plugins' caches either: the next steps are those of the twin */
  step(rk4, d, 5);
  step(rk4, twin, 5);
  check_same_data("stepped after mjd_transitionFD vs an untouched copy", m, d, twin);
  mj_forward(rk4, d);
  mj_forward(rk4, twin);
  check_same_data("forward after mjd_transitionFD vs an untouched copy", rk4, d, twin);
  CHECK(g_nwarning == 0, "%d warnings, the last: %s", g_nwarning, g_warning);

  mj_deleteData(twin);
  mj_deleteData(d);
  free(A);
  free(B);
  free(C);
  free(D);
  mj_deleteModel(m);
  *nu_out = nu;
  *ns_out = ns;
  return nx;
}

#endif  /* VOM_TESTS_HARNESS_H_ */
