/* Number arrays of the plugins' config (vom.forcing, vom.contact): decimal text, or "base64:"
 * and the base64 of little-endian IEEE-754 doubles (exact, and fast to read for tables of tens
 * of thousands of values; vom_mj/model/plugin.py writes it for arrays longer than 16), or
 * "numeric:" and the name of one of the model's numeric elements, whose doubles are copied (a
 * sweep's compiled-once model writes each case's tables into m->numeric_data: no text to
 * build or decode; vom_mj/crash/sweep/compiled.py). Every error names the attribute and the
 * plugin that reads it.
 */

#include "arrays.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>


/* base64 alphabet value of each byte; -1: not in the alphabet */
static signed char kB64[256];  /* filled once when the library is loaded (base64_init) */

void base64_init(void) {
  static const char* const alphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  for (int i = 0; i < 256; i++) kB64[i] = -1;
  for (int i = 0; i < 64; i++) kB64[(unsigned char)alphabet[i]] = (signed char)i;
}

static int little_endian(void) {
  const uint16_t one = 1;
  unsigned char first;
  memcpy(&first, &one, 1);
  return first == 1;
}

/* The length of text without its trailing blanks (config slots are padded with spaces). */
static size_t trimmed_length(const char* text) {
  size_t len = strlen(text);
  while (len && (text[len - 1] == ' ' || text[len - 1] == '\n' || text[len - 1] == '\t' ||
                 text[len - 1] == '\r')) len--;
  return len;
}

/* Decode base64 text (no whitespace inside, '=' padding at the end) of little-endian doubles
 * into a new array; returns the number of doubles or -1 (message in err). */
static long decode_base64(const char* text, double** out, char* err, size_t nerr,
                          const char* who, const char* key) {
  size_t len = trimmed_length(text);
  size_t pad = 0;
  while (pad < 2 && len > pad && text[len - 1 - pad] == '=') pad++;
  if (len % 4) {
    snprintf(err, nerr, "%s: config '%s': base64 text of %zu characters is not a "
             "multiple of 4", who, key, len);
    return -1;
  }
  size_t nbytes = len / 4 * 3 - pad;
  if (nbytes % 8) {
    snprintf(err, nerr, "%s: config '%s': %zu bytes of base64 data is not a whole "
             "number of 8-byte doubles", who, key, nbytes);
    return -1;
  }
  unsigned char* bytes = (unsigned char*)malloc(len / 4 * 3 + 8);
  if (!bytes) {
    snprintf(err, nerr, "%s: out of memory reading '%s'", who, key);
    return -1;
  }
  const unsigned char* p = (const unsigned char*)text;
  size_t o = 0;
  for (size_t i = 0; i < len; i += 4) {
    int v[4];
    for (int c = 0; c < 4; c++) {
      unsigned char ch = p[i + c];
      v[c] = (ch == '=' && i + c >= len - pad) ? 0 : kB64[ch];
      if (v[c] < 0) {
        snprintf(err, nerr, "%s: config '%s': invalid base64 character '%c' at %zu", who,
                 key, ch, i + c);
        free(bytes);
        return -1;
      }
    }
    unsigned int w = ((unsigned)v[0] << 18) | ((unsigned)v[1] << 12) | ((unsigned)v[2] << 6) |
                     (unsigned)v[3];
    bytes[o++] = (unsigned char)(w >> 16);
    bytes[o++] = (unsigned char)(w >> 8);
    bytes[o++] = (unsigned char)w;
  }
  long n = (long)(nbytes / 8);
  if (!little_endian()) {
    for (long k = 0; k < n; k++) {
      for (int b = 0; b < 4; b++) {
        unsigned char t = bytes[8 * k + b];
        bytes[8 * k + b] = bytes[8 * k + 7 - b];
        bytes[8 * k + 7 - b] = t;
      }
    }
  }
  *out = (double*)malloc(sizeof(double) * (size_t)(n + 1));
  if (!*out) {
    free(bytes);
    snprintf(err, nerr, "%s: out of memory reading '%s'", who, key);
    return -1;
  }
  memcpy(*out, bytes, sizeof(double) * (size_t)n);
  free(bytes);
  return n;
}

/* Copy the data of the model's numeric element `name` (trailing blanks ignored) into a new
 * array; returns the number of doubles or -1 (message in err). */
static long copy_numeric(const mjModel* m, const char* name, double** out, char* err,
                         size_t nerr, const char* who, const char* key) {
  char id[128];
  size_t len = trimmed_length(name);
  if (len == 0 || len >= sizeof(id)) {
    snprintf(err, nerr, "%s: config '%s': 'numeric:' needs the name of a numeric element "
             "(1 to %zu characters)", who, key, sizeof(id) - 1);
    return -1;
  }
  memcpy(id, name, len);
  id[len] = '\0';
  int k = mj_name2id(m, mjOBJ_NUMERIC, id);
  if (k < 0) {
    snprintf(err, nerr, "%s: config '%s': the model has no numeric element '%s'", who, key, id);
    return -1;
  }
  long n = (long)m->numeric_size[k];
  *out = (double*)malloc(sizeof(double) * (size_t)(n + 1));
  if (!*out) {
    snprintf(err, nerr, "%s: out of memory reading '%s'", who, key);
    return -1;
  }
  memcpy(*out, m->numeric_data + m->numeric_adr[k], sizeof(double) * (size_t)n);
  return n;
}

static long parse_decimal(const char* text, double* out, long cap, char* err, size_t nerr,
                          const char* who, const char* key) {
  const char* p = text;
  long got = 0;
  for (;;) {
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r' || *p == ',') p++;
    if (!*p) break;
    char* end;
    double v = strtod(p, &end);
    if (end == p) {
      snprintf(err, nerr, "%s: config '%s': not a number at '%.20s'", who, key, p);
      return -1;
    }
    if (out && got < cap) out[got] = v;
    got++;
    p = end;
  }
  return got;
}

/* Read attribute `key` into a new array (*out, *count); absent: count 0. 0 on success. */
int read_array(const mjModel* m, int instance, const char* key, double** out, long* count,
               char* err, size_t nerr) {
  const char* text = mj_getPluginConfig(m, instance, key);
  const mjpPlugin* plugin = mjp_getPluginAtSlot(m->plugin[instance]);
  const char* who = plugin && plugin->name ? plugin->name : "vom";
  *out = NULL;
  *count = 0;
  if (!text) return 0;
  while (*text == ' ' || *text == '\t' || *text == '\n' || *text == '\r') text++;
  long n;
  if (!strncmp(text, "base64:", 7)) {
    n = decode_base64(text + 7, out, err, nerr, who, key);
    if (n < 0) return -1;
  } else if (!strncmp(text, "numeric:", 8)) {
    n = copy_numeric(m, text + 8, out, err, nerr, who, key);
    if (n < 0) return -1;
  } else {
    n = parse_decimal(text, NULL, 0, err, nerr, who, key);
    if (n < 0) return -1;
    *out = (double*)malloc(sizeof(double) * (size_t)(n + 1));
    if (!*out) {
      snprintf(err, nerr, "%s: out of memory reading '%s'", who, key);
      return -1;
    }
    parse_decimal(text, *out, n, err, nerr, who, key);
  }
  for (long i = 0; i < n; i++) {
    if (!isfinite((*out)[i])) {
      snprintf(err, nerr, "%s: config '%s'[%ld] = %g: values must be finite", who, key, i,
               (*out)[i]);
      return -1;
    }
  }
  *count = n;
  return 0;
}
