/* The library's entry: libvom_joints.so registers its two engine plugins with MuJoCo when it
 * is loaded (mj_loadPluginLibrary, or `import mujoco` through vom_mj.model.registration), as
 * MuJoCo's own plugin libraries do in their register.cc:
 *
 *   vom.occupant  the occupant's joint laws (passive forces, Maxwell muscle states, sensors):
 *                 occupant/ (occupant.c the plugin; quantities.c, laws.c, evaluate.c)
 *   vom.contact   ellipsoid-plane penalty contact (passive forces, dissipated energy, sensors,
 *                 the largest depth as plugin state): contact/ (contact.c; laws.c)
 *   vom.forcing   exact forced motion (actuator forces): forcing/ (forcing.c; arrays.c)
 *
 * vom.occupant is registered first, then vom.contact, then vom.forcing (the order of the two
 * library constructors before the split into one file per concern, the contact between). The
 * registration order is not the instances' order in a model: vom.forcing needs its instance
 * after every other actuator-plugin instance (vom.contact's too: it binds its dissipation
 * actuator), which the model builders keep by adding the forcing last.
 */

#include <mujoco/mjplugin.h>

#include "contact/contact.h"
#include "forcing/forcing.h"
#include "occupant/occupant.h"

mjPLUGIN_LIB_INIT(vom_plugins) {
  vom_occupant_register();
  vom_contact_register();
  vom_forcing_register();
}
