/* vom.occupant's configuration (config.c): making, clearing and freeing the instance from the
 * model's config, the sensors' dimensions, the attribute list and the report sizes per block
 * kind (KIND_*, occupant.h). */

#ifndef VOM_OCCUPANT_CONFIG_H_
#define VOM_OCCUPANT_CONFIG_H_

#include <stddef.h>

#include <mujoco/mujoco.h>

#include "occupant.h"

/* report sizes per block kind: moments, values, rates (see SENSORS in occupant.h) */
extern const int vom_report_moments[];
extern const int vom_report_values[];
extern const int vom_report_rates[];

/* the config attributes the plugin declares */
extern const char* const vom_occupant_attributes[];
extern const int vom_occupant_nattribute;

/* A new instance from the model's config for plugin `instance`; NULL with a message in err. */
Occupant* occupant_new(const mjModel* m, int instance, char* err, size_t nerr);

/* Free what the instance owns, not the struct itself. */
void occupant_clear(Occupant* o);

/* Free the instance and what it owns (NULL: nothing). */
void occupant_free(Occupant* o);

/* The dimension of one of the instance's sensors, from its name; -1 with a message in err. */
int occupant_sensor_dim(const mjModel* m, int instance, int sensor_id, char* err, size_t nerr);

#endif  /* VOM_OCCUPANT_CONFIG_H_ */
