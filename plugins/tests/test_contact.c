/* C-level tests of vom.contact (plugins/contact/), in the style of test_plugins.c: load the
 * plugin library, load a contact model, and check the engine-level contracts.
 *
 *   determinism  steps, mj_copyData (into a new and into an existing mjData), steps the original
 *                and the copies: qpos, qvel, act, sensordata, qacc, act_dot, qfrc_passive,
 *                plugin_state (the largest depths) and time agree bit for bit, and with a replay
 *                from the keyframe; the contacts carry load, the largest depths and the
 *                dissipated energy have grown; no warning; d->nefc stays 0.
 *   fd           mjd_transitionFD (centred and forward; Euler, implicitfast, implicit) leaves
 *                time, qpos, qvel, act and plugin_state unchanged bit for bit (advance, which
 *                raises the largest depths and adds the hysteresis loss to act, runs inside it),
 *                gives finite A, B, C, D, and the next RK4 steps are those of an untouched copy.
 *   config       a bad config attribute (negative semi-axis, zero normal, no stiffness, mu < 0,
 *                unknown body, wrong count, non-numeric, bad base64, ...) makes mj_loadXML return
 *                NULL with an error that names the attribute and the plugin.
 *
 * Usage: test_contact LIBRARY MODEL.xml [determinism|fd|config|all]
 *   MODEL.xml: a vom.contact instance with hysteresis, damping and friction, its dissipation
 *   actuator and sensors, a keyframe 0 from which the contacts load within 20 steps
 *   (tests/test_ctests.py writes one).
 */

#include "harness.h"

static void steps(const mjModel* m, mjData* d, int n) {
  for (int i = 0; i < n; i++) {
    mj_step(m, d);
    CHECK(d->nefc == 0, "%d constraints after step %d: the contacts must make none", d->nefc, i);
  }
}

static int contact_instance(const mjModel* m) {
  for (int i = 0; i < m->nplugin; i++) {
    if (!strcmp(mjp_getPluginAtSlot(m->plugin[i])->name, "vom.contact")) return i;
  }
  return -1;
}

static void check_model(const mjModel* m) {
  int c = contact_instance(m);
  CHECK(c >= 0, "the model has no vom.contact instance");
  CHECK(m->plugin_statenum[c] >= 2, "expected at least 2 pairs (plugin state %d)",
        (int)m->plugin_statenum[c]);
  CHECK(m->na >= 1 && m->nsensordata >= 8, "expected the dissipation actuator and the sensors");
}

/* (1) determinism after mj_copyData */
static void test_determinism(const mjModel* m) {
  const int before = 40, after = 40;
  g_nwarning = 0;
  mjData* d = start(m);
  steps(m, d, before);
  mjData* fresh = mj_copyData(NULL, m, d);
  mjData* reused = start(m);
  steps(m, reused, 3);
  mj_copyData(reused, m, d);
  CHECK(fresh && reused, "mj_copyData failed");
  int c = contact_instance(m);
  CHECK(d->plugin_data[c] != 0 && fresh->plugin_data[c] != d->plugin_data[c] &&
        reused->plugin_data[c] != d->plugin_data[c], "a copy shares the original's plugin_data");
  check_same_data("right after mj_copyData (new)", m, d, fresh);
  for (int k = 0; k < after; k++) {
    mj_step(m, d);
    mj_step(m, fresh);
    mj_step(m, reused);
  }
  mj_forward(m, d);
  mj_forward(m, fresh);
  mj_forward(m, reused);
  check_same_data("copy into a new mjData, then stepped", m, d, fresh);
  check_same_data("copy into an existing mjData, then stepped", m, d, reused);
  mjData* replay = start(m);
  steps(m, replay, before + after);
  mj_forward(m, replay);
  check_same_data("replay from the keyframe", m, d, replay);

  int adr = m->plugin_stateadr[c], n = m->plugin_statenum[c];
  CHECK(any_nonzero(d->plugin_state + adr, n), "no largest depth recorded after %d steps",
        before + after);
  CHECK(any_nonzero(d->act, m->na), "no energy dissipated after %d steps", before + after);
  CHECK(any_nonzero(d->sensordata, m->nsensordata), "every contact sensor reads 0");
  CHECK(any_nonzero(d->qfrc_passive, m->nv), "no contact force");
  check_finite("sensordata", d->sensordata, m->nsensordata);
  CHECK(g_nwarning == 0, "%d warnings, the last: %s", g_nwarning, g_warning);
  mj_deleteData(replay);
  mj_deleteData(reused);
  mj_deleteData(fresh);
  mj_deleteData(d);
  printf("ok determinism: %d steps, copied, %d more steps: bit-identical (new copy, reused copy, "
         "replay); nefc 0 throughout\n", before, after);
}

/* (2) finite differences leave the state alone */
static void test_fd(const mjModel* rk4) {
  int nu, ns;
  int nx = check_fd_leaves_state_alone(rk4, steps, &nu, &ns);
  (void)nu;
  printf("ok fd: mjd_transitionFD (forward, centred; Euler, implicitfast, implicit) leaves time, "
         "qpos, qvel, act, plugin_state unchanged; A, B, C, D finite (nx %d, nsensordata %d)\n",
         nx, ns);
}

/* (3) invalid configs are refused, naming the attribute */

/* xml with config `key` of the vom.contact instance set to `value` (NULL: removed) */
static char* with_config(const char* xml, const char* key, const char* value) {
  char pattern[128];
  const char* block = strstr(xml, "<plugin plugin=\"vom.contact\">");
  CHECK(block != NULL, "the model has no vom.contact instance");
  const char* end_block = strstr(block, "</plugin>");
  snprintf(pattern, sizeof(pattern), "<config key=\"%s\" value=\"", key);
  const char* at = strstr(block, pattern);
  CHECK(at != NULL && at < end_block, "vom.contact has no config '%s'", key);
  size_t n = strlen(xml) + (value ? strlen(value) : 0) + 8;
  char* out = (char*)malloc(n);
  CHECK(out != NULL, "out of memory");
  const char* value_at = at + strlen(pattern);
  const char* value_end = strchr(value_at, '"');
  const char* element_end = strstr(value_end, "/>") + 2;
  if (value) {
    snprintf(out, n, "%.*s%s%s", (int)(value_at - xml), xml, value, value_end);
  } else {
    snprintf(out, n, "%.*s%s", (int)(at - xml), xml, element_end);
  }
  return out;
}

typedef struct {
  const char* key;
  const char* value;   /* NULL: attribute missing */
  const char* why;
  const char* expect;  /* the error contains this besides the attribute; NULL: must load */
} BadConfig;

static void test_config(const char* xml) {
  static const BadConfig cases[] = {
    {"semi_axes", "0.1 -0.08 0.05  0.05 0.05 0.05", "negative semi-axis", "each must be > 0"},
    {"normal", "0 0 0  0 0 1", "zero normal", "non-zero vector"},
    {"stiffness", "0 0 0  1e4 0 0", "k1 = k2 = k3 = 0", "not all 0"},
    {"stiffness", "-1e4 0 0  1e4 0 0", "k1 < 0", "must be >= 0"},
    {"friction", "-0.2 0.3", "mu < 0", "mu must be >= 0"},
    {"plane_body", "nowhere world", "unknown body", "no body named 'nowhere'"},
    {"ellipsoid_body", "ball", "one body for two pairs", "2 pairs"},
    {"axis", "0 0 1  1 0 0", "axis along the normal", "not parallel"},
    {"slip_velocity", "0 0.01", "v0 = 0", "> 0 m/s"},
    {"set_fraction", "1 0", "set fraction 1", "[0, 1)"},
    {"unload_exponent", "2 3", "exponent below the law's degree", "degree"},
    {"extent", "0.3 -1 0 0", "negative extent", "half extent"},
    {"center", "0 0 0", "wrong count", "expected 6"},
    {"damping", "x 1", "non-numeric", "not a number"},
    {"quat", "base64:abc", "bad base64", "base64"},
    {"point", "0 0 inf 0 0 0", "non-finite", "finite"},
    {"names", "a a", "duplicate pair name", "twice"},
    {"names", NULL, "missing", "names no pair"},
    {"damping", "0 0", "kept (no damping)", NULL},
  };
  int ncase = (int)(sizeof(cases) / sizeof(cases[0])), nbad = 0;
  char error[1024];
  mjModel* good = load_string(xml, error, sizeof(error));
  CHECK(good != NULL, "the unchanged model does not load: %s", error);
  mj_deleteModel(good);
  for (int i = 0; i < ncase; i++) {
    const BadConfig* c = cases + i;
    char* bad = with_config(xml, c->key, c->value);
    mjModel* m = load_string(bad, error, sizeof(error));
    mjData* d = m ? mj_makeData(m) : NULL;  /* the config is read when an mjData is made */
    free(bad);
    if (!c->expect) {
      CHECK(m != NULL && d != NULL, "config %s = \"%s\" (%s) was refused: %s", c->key, c->value,
            c->why, error);
      mj_deleteData(d);
      mj_deleteModel(m);
      continue;
    }
    nbad++;
    CHECK(m == NULL, "config %s = %s (%s) was accepted", c->key,
          c->value ? c->value : "(missing)", c->why);
    char quoted[96];
    snprintf(quoted, sizeof(quoted), "'%s'", c->key);
    CHECK(strstr(error, quoted) != NULL, "config %s (%s): the error does not name %s: %s", c->key,
          c->why, quoted, error);
    CHECK(strstr(error, "vom.contact") != NULL, "config %s (%s): the error does not name the "
          "plugin: %s", c->key, c->why, error);
    CHECK(strstr(error, c->expect) != NULL, "config %s (%s): expected '%s' in: %s", c->key,
          c->why, c->expect, error);
    printf("  refused %s (%s): %s\n", c->key, c->why, error);
  }
  printf("ok config: %d invalid configs refused, each error naming its attribute\n", nbad);
}

int main(int argc, char** argv) {
  if (argc < 3 || argc > 4) {
    fprintf(stderr, "usage: %s LIBRARY MODEL.xml [determinism|fd|config|all]\n", argv[0]);
    return 2;
  }
  const char* which = argc == 4 ? argv[3] : "all";
  int all = !strcmp(which, "all");
  if (!all && strcmp(which, "determinism") && strcmp(which, "fd") && strcmp(which, "config")) {
    fprintf(stderr, "unknown test '%s'\n", which);
    return 2;
  }
  mju_user_warning = on_warning;
  mj_loadPluginLibrary(argv[1]);
  CHECK(mjp_getPlugin("vom.contact", NULL) != NULL, "vom.contact is not registered");
  char* xml = read_text(argv[2]);
  char error[1024];
  mjModel* m = load_string(xml, error, sizeof(error));
  CHECK(m != NULL, "%s: %s", argv[2], error);
  check_model(m);
  if (all || !strcmp(which, "determinism")) test_determinism(m);
  if (all || !strcmp(which, "fd")) test_fd(m);
  if (all || !strcmp(which, "config")) test_config(xml);
  mj_deleteModel(m);
  free(xml);
  printf("%d checks passed\n", g_checks);
  return 0;
}
