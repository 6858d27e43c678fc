/*
 * drives.h - the rules of Cobot7Dynamics' drive-train parameters (docs/model.md#drives) that
 * involve more than one of them: every number derived from them must be finite, as the model
 * file requires of cobot7_env.model.params.Model (cobot7_env/model/derived.py): the armature
 * gear_ratio^2 x rotor_inertia, the damping sum damping + gear_viscous and the Coulomb law's slope
 * at rest gear_coulomb / coulomb_velocity (it enters the partial derivatives). Each parameter's
 * own rule (finite, its range) is model.c's, checked by the setter; these are checked when
 * initialization mode is left (the parameters are set one at a time, in any order) and on a
 * deserialised state.
 */
#ifndef DRIVES_H
#define DRIVES_H

#include <stddef.h>

#include "model.h"

/* The first joint (0-based) of md whose derived drive numbers are not all finite, or -1; then
 * message (of size bytes) says which number, from which parameters, and the rule. */
int firstInvalidDrive(const ModelData *md, char *message, size_t size);

#endif /* DRIVES_H */
