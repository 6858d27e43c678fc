/*
 * drives.c - the drive-train parameters' rules across parameters (drives.h).
 */
#include <stdio.h>

#include "c7dyn.h"
#include "drives.h"

int firstInvalidDrive(const ModelData *md, char *message, size_t size)
{
    int i;
    for (i = 0; i < C7_NJ; ++i) {
        const double n = md->gear_ratio[i], armature = n * n * md->rotor_inertia[i];
        const double damping = md->damping[i] + md->gear_viscous[i];
        const double slope = md->gear_coulomb[i] / md->coulomb_velocity;
        if (!isFiniteReal(armature)) {
            snprintf(message, size, "the armature gear_ratio[%d]^2 x rotor_inertia[%d] = %g^2 x %g "
                     "kg.m2 = %g is not finite (every number derived from the drives must be "
                     "finite)", i + 1, i + 1, n, md->rotor_inertia[i], armature);
            return i;
        }
        if (!isFiniteReal(damping)) {
            snprintf(message, size, "the damping sum damping[%d] + gear_viscous[%d] = %g + %g "
                     "N.m.s/rad = %g is not finite (every number derived from the drives must be "
                     "finite)", i + 1, i + 1, md->damping[i], md->gear_viscous[i], damping);
            return i;
        }
        if (!isFiniteReal(slope)) {
            snprintf(message, size, "the Coulomb slope gear_coulomb[%d] / coulomb_velocity = %g "
                     "N.m / %g rad/s = %g is not finite (gear_coulomb / coulomb_velocity enters "
                     "the partial derivatives: it must be finite for every joint)", i + 1,
                     md->gear_coulomb[i], md->coulomb_velocity, slope);
            return i;
        }
    }
    return -1;
}
