/* C-level tests of libvom_joints.so (vom.occupant and vom.forcing), in the style of MuJoCo's
 * own plugin tests: load the plugin library, load a model, and check the engine-level
 * contracts that the Python tests cannot see directly.
 *
 *   determinism  steps, mj_copyData (into a new and into an existing mjData), steps the
 *                original and the copies: qpos, qvel, act, sensordata, qacc, actuator_force,
 *                plugin_state and time agree bit for bit, and with a replay from the start;
 *                each mjData has its own plugin_data; no warning is issued.
 *   fd           mjd_transitionFD (centred and forward; Euler, implicitfast and implicit, as it
 *                refuses RK4) leaves d->time, qpos, qvel, act and plugin_state unchanged bit
 *                for bit, gives finite A, B, C, D, and the next RK4 steps are those of an
 *                untouched copy.
 *   config       a bad config attribute of each plugin (non-numeric, wrong count, out of range,
 *                missing, bad base64; vom.occupant's optional neutral frames too) makes mj_loadXML return NULL with an error that names the
 *                attribute; and (with config) a new config 'revision' written into the
 *                model makes mj_resetData re-read both plugins' configs (bit-identical to a
 *                fresh load), the same revision does not, a bad one is refused at reset.
 *
 * Usage: test_plugins LIBRARY MODEL.xml [determinism|fd|config|all]
 *   MODEL.xml: an occupant with active Maxwell muscles, the occupant's moment and quantity
 *   sensors, and the forcing plugin, with a keyframe 0 on the prescription (tests/test_ctests.py
 *   writes one from the side-muscle scenario). The forcing tables must cover 0.006 s.
 * Exit status 0 when every check passes; the first failed check prints where and why, and
 * exits 1.
 */

#include "harness.h"

static void steps(const mjModel* m, mjData* d, int n) {
  for (int i = 0; i < n; i++) mj_step(m, d);
}

/* the model the tests need: both plugins, active muscles, sensors */
static void check_model(const mjModel* m) {
  CHECK(m->nplugin == 2, "nplugin = %d: expected vom.occupant and vom.forcing", (int)m->nplugin);
  int occupant = -1, forcing = -1;
  for (int i = 0; i < m->nplugin; i++) {
    const mjpPlugin* p = mjp_getPluginAtSlot(m->plugin[i]);
    if (!strcmp(p->name, "vom.occupant")) occupant = i;
    if (!strcmp(p->name, "vom.forcing")) forcing = i;
  }
  CHECK(occupant >= 0 && forcing >= 0, "the model needs both plugins");
  int muscles = 0, forcers = 0;
  for (int i = 0; i < m->nu; i++) {
    const char* name = mj_id2name(m, mjOBJ_ACTUATOR, i);
    if (m->actuator_plugin[i] == occupant && name && !strncmp(name, "muscle_", 7)) muscles++;
    if (m->actuator_plugin[i] == forcing) forcers++;
  }
  CHECK(muscles >= 1, "no active Maxwell muscle (muscle_* actuator) in the model");
  CHECK(forcers >= 1, "no forcing actuator in the model");
  CHECK(m->nsensordata > 0, "no sensors in the model");
}

/* ------------------------------------------------------------------------------------------ */
/* (1) determinism after mj_copyData */

static void test_determinism(const mjModel* m) {
  const int before = 20, after = 20;
  g_nwarning = 0;
  mjData* d = start(m);
  steps(m, d, before);

  mjData* fresh = mj_copyData(NULL, m, d);  /* into a new mjData */
  mjData* reused = start(m);                /* into one that has run already */
  steps(m, reused, 3);
  mj_copyData(reused, m, d);
  CHECK(fresh && reused, "mj_copyData failed");
  for (int i = 0; i < m->nplugin; i++) {
    CHECK(fresh->plugin_data[i] != d->plugin_data[i] && reused->plugin_data[i] != d->plugin_data[i],
          "plugin instance %d: a copy shares the original's plugin_data", i);
    CHECK(d->plugin_data[i] != 0, "plugin instance %d has no plugin_data", i);
  }
  check_same_data("right after mj_copyData (new)", m, d, fresh);

  for (int k = 0; k < after; k++) {
    mj_step(m, d);
    mj_step(m, fresh);
    mj_step(m, reused);
  }
  check_same_data("copy into a new mjData, then stepped", m, d, fresh);
  check_same_data("copy into an existing mjData, then stepped", m, d, reused);

  mjData* replay = start(m);
  steps(m, replay, before + after);
  check_same_data("replay from the keyframe", m, d, replay);

  CHECK(any_nonzero(d->act, m->na), "every act is 0 after %d steps: the muscles are idle",
        before + after);
  CHECK(any_nonzero(d->sensordata, m->nsensordata), "every sensor reads 0");
  check_finite("sensordata", d->sensordata, m->nsensordata);
  CHECK(g_nwarning == 0, "%d warnings, the last: %s", g_nwarning, g_warning);

  mj_deleteData(replay);
  mj_deleteData(reused);
  mj_deleteData(fresh);
  mj_deleteData(d);
  printf("ok determinism: %d steps, copied, %d more steps: bit-identical (new copy, reused "
         "copy, replay)\n", before, after);
}

/* ------------------------------------------------------------------------------------------ */
/* (2) finite differences leave the state alone */

static void test_fd(const mjModel* rk4) {
  int nu, ns;
  int nx = check_fd_leaves_state_alone(rk4, steps, &nu, &ns);
  printf("ok fd: mjd_transitionFD (forward, centred; Euler, implicitfast, implicit) leaves time, "
         "qpos, qvel, act, plugin_state unchanged; A, B, C, D finite (nx %d, nu %d, "
         "nsensordata %d)\n", nx, nu, ns);
}

/* ------------------------------------------------------------------------------------------ */
/* (3) invalid configs are refused, naming the attribute */

/* xml with config `key` of the instance of `plugin` set to `value` (added if absent; NULL: the
 * config removed) */
static char* with_config(const char* xml, const char* plugin, const char* key, const char* value) {
  char tag[128], pattern[128];
  snprintf(tag, sizeof(tag), "<plugin plugin=\"%s\">", plugin);
  const char* block = strstr(xml, tag);
  CHECK(block != NULL, "the model has no %s instance", plugin);
  const char* end_block = strstr(block, "</plugin>");
  const char* instance = strstr(block, "<instance");
  CHECK(end_block != NULL && instance != NULL && instance < end_block, "%s: no <instance>", plugin);
  snprintf(pattern, sizeof(pattern), "<config key=\"%s\" value=\"", key);
  const char* at = strstr(block, pattern);
  if (at && at > end_block) at = NULL;
  size_t n = strlen(xml) + strlen(pattern) + (value ? strlen(value) : 0) + 8;
  char* out = (char*)malloc(n);
  CHECK(out != NULL, "out of memory");
  if (!at) {  /* absent: add it as the instance's first config */
    CHECK(value != NULL, "%s has no config '%s' to remove", plugin, key);
    const char* after = strchr(instance, '>') + 1;
    snprintf(out, n, "%.*s%s%s\"/>%s", (int)(after - xml), xml, pattern, value, after);
    return out;
  }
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
  const char* plugin;
  const char* key;
  const char* value;  /* NULL: attribute missing */
  const char* why;
  const char* expect; /* the error must contain this, besides the attribute's name; NULL: a
                       * valid edit (a control: the model must still load) */
} BadConfig;

static void test_config(const char* xml) {
  static const BadConfig cases[] = {
    {"vom.occupant", "n", "three", "non-numeric", "not a number"},
    {"vom.occupant", "n", "0", "out of range", "allowed range"},
    {"vom.occupant", "n", "2.5", "not a whole number", "allowed range"},
    {"vom.occupant", "stop_front", "0.5 0.5", "wrong count", "expected"},
    {"vom.occupant", "element_length", "0.5 x 0.2", "non-numeric", "not a number"},
    {"vom.occupant", "ref_psi0", NULL, "missing", "0 numbers"},
    {"vom.occupant", "neck_muscle", "1 0 0 5", "out of range (active, k = 0)", "a2 + a3"},
    {"vom.occupant", "muscle_twist",
     "0 0 0 0  0 0 0 0  0 0 0 0  0 0 0 0  0.74 2.39 8.77 5.42", "kept", NULL},
    {"vom.occupant", "neck_muscle", "14.6 7414 173 0.5", "active without its actuator",
     "needs an actuator"},
    {"vom.occupant", "prefix", "nobody_", "names nothing", "'prefix' = 'nobody_'"},
    /* neutral frames (optional; the model, n = 3, has two torso joints: 6 angles) */
    {"vom.occupant", "neutral", "0 1.5 x 0 0 0", "non-numeric", "not a number"},
    {"vom.occupant", "neutral", "0 1.5 0", "wrong count", "expected 6"},
    {"vom.occupant", "neutral", "0 1.6 0 0 0 0", "out of range (pitch > 90 deg)",
     "allowed range"},
    {"vom.occupant", "neutral", "0 0 0 nan 0 0", "non-finite", "allowed range"},
    {"vom.occupant", "neutral", "0.1 -1.5 0.2 0 0.3 0", "kept", NULL},
    {"vom.forcing", "knots", "abc", "non-numeric", "not a number"},
    {"vom.forcing", "knots", "1 2", "wrong count", "forcing actuators"},
    {"vom.forcing", "knots", NULL, "missing", "0 values"},
    {"vom.forcing", "knots", "0 1 1 1 1 1", "out of range", "a whole number >= 1"},
    {"vom.forcing", "time", NULL, "missing", "values"},
    {"vom.forcing", "q", "base64:abc", "bad base64", "base64"},
    {"vom.forcing", "time", "numeric:nosuch", "a numeric element the model lacks",
     "no numeric element 'nosuch'"},
    {"vom.forcing", "qacc", "numeric:  ", "a numeric reference without a name",
     "needs the name of a numeric element"},
    {"vom.forcing", "qdot", "1 2 3", "wrong count", "sums to"},
    {"vom.forcing", "tolerance", "-1", "out of range", ">= 0"},
    {"vom.forcing", "tolerance", "1 2", "wrong count", "one number"},
    {"vom.forcing", "qpos_offset", "0 inf 0", "non-finite", "finite"},
  };
  int ncase = (int)(sizeof(cases) / sizeof(cases[0])), nbad = 0;
  char error[1024];

  /* the unchanged model loads (so a failure below is the attribute's) */
  mjModel* good = load_string(xml, error, sizeof(error));
  CHECK(good != NULL, "the unchanged model does not load: %s", error);
  mj_deleteModel(good);

  for (int i = 0; i < ncase; i++) {
    const BadConfig* c = cases + i;
    char* bad = with_config(xml, c->plugin, c->key, c->value);
    mjModel* m = load_string(bad, error, sizeof(error));
    if (!c->expect) {
      CHECK(m != NULL, "%s config %s = \"%s\" (%s) was refused: %s", c->plugin, c->key,
            c->value, c->why, error);
      mj_deleteModel(m);
      free(bad);
      continue;
    }
    nbad++;
    char quoted[96];
    snprintf(quoted, sizeof(quoted), "'%s'", c->key);
    CHECK(m == NULL, "%s config %s = %s%s%s (%s) was accepted", c->plugin, c->key,
          c->value ? "\"" : "", c->value ? c->value : "(missing)", c->value ? "\"" : "", c->why);
    CHECK(strstr(error, quoted) != NULL, "%s config %s (%s): the error does not name %s: %s",
          c->plugin, c->key, c->why, quoted, error);
    CHECK(strstr(error, c->plugin) != NULL, "%s config %s (%s): the error does not name the "
          "plugin: %s", c->plugin, c->key, c->why, error);
    CHECK(strstr(error, c->expect) != NULL, "%s config %s (%s): expected '%s' in: %s",
          c->plugin, c->key, c->why, c->expect, error);
    printf("  refused %s %s (%s): %s\n", c->plugin, c->key, c->why, error);
    free(bad);
  }
  printf("ok config: %d invalid configs refused, each error naming its attribute\n", nbad);
}


/* ------------------------------------------------------------------------------------------ */
/* (4) a changed config 'revision' makes a reset re-read the config (what a compile-once sweep
 * does: rewrite m->plugin_attr in place, then mj_resetData the same mjData) */

static char g_error[1024] = "";
static void on_error(const char* msg) { snprintf(g_error, sizeof(g_error), "%s", msg); }

/* overwrite config `key` of plugin instance `instance` in place with `value` padded with spaces
 * to the slot's length (the value must fit) */
static void overwrite(const mjModel* m, int instance, const char* key, const char* value) {
  char* slot = (char*)mj_getPluginConfig(m, instance, key);
  CHECK(slot != NULL, "no config '%s'", key);
  size_t n = strlen(slot), k = strlen(value);
  CHECK(k <= n, "config '%s': '%s' does not fit in %zu characters", key, value, n);
  memcpy(slot, value, k);
  memset(slot + k, ' ', n - k);
}

static int instance_of(const mjModel* m, const char* name) {
  for (int i = 0; i < m->nplugin; i++) {
    if (!strcmp(mjp_getPluginAtSlot(m->plugin[i])->name, name)) return i;
  }
  CHECK(0, "no %s instance", name);
  return -1;
}

/* a new copy of value padded with spaces to at least `width` characters */
static char* padded(const char* value, int width) {
  size_t n = strlen(value) > (size_t)width ? strlen(value) : (size_t)width;
  char* out = (char*)malloc(n + 1);
  CHECK(out != NULL, "out of memory");
  snprintf(out, n + 1, "%-*s", width, value);
  return out;
}

static void test_revision(const char* xml) {
  char error[1024];
  mjModel* base = load_string(xml, error, sizeof(error));
  CHECK(base != NULL, "%s", error);
  int occ = instance_of(base, "vom.occupant");
  double k[3];
  CHECK(sscanf(mj_getPluginConfig(base, occ, "neck_k"), "%lf %lf %lf", k, k + 1, k + 2) == 3,
        "neck_k");
  mj_deleteModel(base);
  char old_k[128], new_k[128];
  snprintf(old_k, sizeof(old_k), "%.17g %.17g %.17g", k[0], k[1], k[2]);
  snprintf(new_k, sizeof(new_k), "%.17g %.17g %.17g", 3 * k[0], 0.5 * k[1], k[2]);
  char* pk_old = padded(old_k, 100);
  char* pk_new = padded(new_k, 100);
  char* r0 = padded("r0", 20);
  char* r1 = padded("r1", 20);
  /* A: the old neck stiffness, revision r0; B: the new one, revision r1 (a fresh load) */
  char* a1 = with_config(xml, "vom.occupant", "neck_k", pk_old);
  char* a2 = with_config(a1, "vom.occupant", "revision", r0);
  char* xa = with_config(a2, "vom.forcing", "revision", r0);
  char* b1 = with_config(xml, "vom.occupant", "neck_k", pk_new);
  char* b2 = with_config(b1, "vom.occupant", "revision", r1);
  char* xb = with_config(b2, "vom.forcing", "revision", r1);
  mjModel* ma = load_string(xa, error, sizeof(error));
  CHECK(ma != NULL, "%s", error);
  mjModel* mb = load_string(xb, error, sizeof(error));
  CHECK(mb != NULL, "%s", error);
  int fa = instance_of(ma, "vom.forcing");
  const int n = 30;

  mjData* old_run = start(ma);
  steps(ma, old_run, n);
  mjData* fresh = start(mb);
  steps(mb, fresh, n);
  CHECK(memcmp(old_run->qpos, fresh->qpos, sizeof(mjtNum) * (size_t)ma->nq) ||
        memcmp(old_run->act, fresh->act, sizeof(mjtNum) * (size_t)ma->na),
        "the new neck stiffness changes nothing: the test cannot tell the configs apart");

  /* the same config text, revision unchanged: a reset keeps the config read at init */
  mjData* d = start(ma);
  steps(ma, d, 7);
  overwrite(ma, occ, "neck_k", new_k);
  mj_resetDataKeyframe(ma, d, 0);
  steps(ma, d, n);
  check_same_data("new text, same revision: the old config", ma, d, old_run);

  /* new revision (both plugins): the reset re-reads both configs; bit-identical to a fresh load */
  overwrite(ma, occ, "revision", "r1");
  overwrite(ma, fa, "revision", "r1");
  mj_resetDataKeyframe(ma, d, 0);
  steps(ma, d, n);
  check_same_data("new text, new revision: the new config", ma, d, fresh);

  /* a bad config with a new revision is refused naming the attribute; the instance keeps its
   * config (restored text, a reset of the same revision as read: same run) */
  mju_user_error = on_error;
  static const struct { const char* plugin; const char* key; const char* value; } bad[] = {
    {"vom.occupant", "neck_k", "1 2"},
    {"vom.forcing", "knots", "x"},
  };
  for (int i = 0; i < 2; i++) {
    int inst = instance_of(ma, bad[i].plugin);
    char* keep = padded(mj_getPluginConfig(ma, inst, bad[i].key), 0);
    char* keep_rev = padded(mj_getPluginConfig(ma, inst, "revision"), 0);
    overwrite(ma, inst, bad[i].key, bad[i].value);
    overwrite(ma, inst, "revision", "r2");
    g_error[0] = '\0';
    mj_resetData(ma, d);
    char quoted[64];
    snprintf(quoted, sizeof(quoted), "'%s'", bad[i].key);
    CHECK(strstr(g_error, quoted) && strstr(g_error, bad[i].plugin), "%s %s = '%s' with a new "
          "revision: expected an error naming %s, got '%s'", bad[i].plugin, bad[i].key,
          bad[i].value, quoted, g_error);
    printf("  refused at reset: %s\n", g_error);
    overwrite(ma, inst, bad[i].key, keep);
    overwrite(ma, inst, "revision", keep_rev);
    free(keep);
    free(keep_rev);
  }
  mju_user_error = NULL;
  mj_resetDataKeyframe(ma, d, 0);
  steps(ma, d, n);
  check_same_data("after the refused configs", ma, d, fresh);

  mj_deleteData(d);
  mj_deleteData(fresh);
  mj_deleteData(old_run);
  mj_deleteModel(mb);
  mj_deleteModel(ma);
  free(a1); free(a2); free(xa); free(b1); free(b2); free(xb);
  free(pk_old); free(pk_new); free(r0); free(r1);
  printf("ok revision: a new config revision is read at reset (bit-identical to a fresh load), "
         "the same one is not, a bad one is refused naming the attribute\n");
}

/* ------------------------------------------------------------------------------------------ */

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

  int before = mjp_pluginCount();
  mj_loadPluginLibrary(argv[1]);
  CHECK(mjp_pluginCount() == before + 3, "%s registered %d plugins, expected 3 (vom.occupant, "
        "vom.contact, vom.forcing)", argv[1], mjp_pluginCount() - before);
  CHECK(mjp_getPlugin("vom.occupant", NULL) != NULL, "vom.occupant is not registered");
  CHECK(mjp_getPlugin("vom.forcing", NULL) != NULL, "vom.forcing is not registered");

  char* xml = read_text(argv[2]);
  char error[1024];
  mjModel* m = load_string(xml, error, sizeof(error));
  CHECK(m != NULL, "%s: %s", argv[2], error);
  check_model(m);

  if (all || !strcmp(which, "determinism")) test_determinism(m);
  if (all || !strcmp(which, "fd")) test_fd(m);
  if (all || !strcmp(which, "config")) {
    test_config(xml);
    test_revision(xml);
  }

  mj_deleteModel(m);
  free(xml);
  printf("%d checks passed\n", g_checks);
  return 0;
}
