/* What the C-level tests of the engine plugins share (test_plugins.c, test_contact.c): an
 * assert that stays in release builds, counted warnings, loading a model from text, bit-for-bit
 * comparisons of everything a run's outcome is made of, and a start from keyframe 0. Header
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

#endif  /* VOM_TESTS_HARNESS_H_ */
