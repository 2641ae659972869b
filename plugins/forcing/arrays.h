/* Number arrays of the plugins' config (vom.forcing, vom.contact): decimal text or base64 of
 * little-endian doubles; messages name the attribute and the reading plugin. */

#ifndef VOM_FORCING_ARRAYS_H_
#define VOM_FORCING_ARRAYS_H_

#include <stddef.h>

#include <mujoco/mujoco.h>

/* Fill the base64 decoding table (once, when the library registers its plugins). */
void base64_init(void);

/* Read config attribute `key` of plugin instance `instance` into a new array (*out, *count;
 * the caller frees *out): whitespace- or comma-separated decimal numbers, "base64:" and
 * the base64 of little-endian doubles, or "numeric:" and the name of a numeric element of the
 * model (its data copied). Absent: count 0, *out NULL. Every value must be
 * finite. 0 on success; -1 with a message naming the attribute in err. */
int read_array(const mjModel* m, int instance, const char* key, double** out, long* count,
               char* err, size_t nerr);

#endif  /* VOM_FORCING_ARRAYS_H_ */
