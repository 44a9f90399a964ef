/*
 * model.h - the contract between the model-agnostic FMI 2.0 wrapper (fmi2.c) and one model.
 *
 * A model is ONE CasADi-generated function
 *
 *     <id>_model(p[NP], t, x[NX], u[NU]) -> (dx[NX], y[NY], z[NZ])
 *
 * p: parameters, t: time, x: continuous states, u: inputs; dx: state derivatives, y: outputs,
 * z: event indicators. Any of NX, NU, NY, NZ may be 0. The wrapper never knows what the
 * model computes; everything model-specific comes from a generated "config.h", included at
 * the end of this header, that must define:
 *
 *   MODEL_IDENTIFIER        "<id>", the FMI modelIdentifier (string literal)
 *   MODEL_GUID              the GUID of modelDescription.xml (string literal)
 *   MODEL_KIND              MODEL_KIND_CS, MODEL_KIND_ME or MODEL_KIND_CONTROLLER
 *   MODEL_NP, MODEL_NX, MODEL_NU, MODEL_NY, MODEL_NZ    the sizes above (integer literals)
 *   MODEL_NPOSITIVE         how many parameters must be > 0
 *   MODEL_STEP_DEFAULT      (MODEL_KIND_CS only) the default RK4 substep, s
 *   MODEL_EVAL, MODEL_WORK, MODEL_CHECKOUT, MODEL_RELEASE, MODEL_INCREF, MODEL_DECREF
 *                           the CasADi entry points <id>_model, <id>_model_work, ... declared
 *                           by the CasADi header that config.h includes
 *   and these tables (C99 has no empty arrays: MODEL_LEN(n) gives an empty table one unused
 *   element):
 *   model_parameter_default[MODEL_LEN(MODEL_NP)]   default parameter values
 *   model_positive[MODEL_LEN(MODEL_NPOSITIVE)]     indices of the parameters that must be > 0
 *   model_state_start[MODEL_LEN(MODEL_NX)]         per state: index of the parameter holding its
 *                                                  initial value, or -1 for 0.0
 *   model_input_start[MODEL_LEN(MODEL_NU)]         start values of the inputs
 *   model_variable_name[MODEL_NVR]                 variable names by value reference, for messages
 *
 * Kinds:
 *   MODEL_KIND_CS          Co-Simulation; the FMU integrates x with classical RK4 and a fixed
 *                          substep `step` (a parameter); inputs held over a communication step.
 *   MODEL_KIND_ME          Model Exchange; the importer integrates x.
 *   MODEL_KIND_CONTROLLER  Co-Simulation with NX == 0: y is a function of (p, t, u) only;
 *                          fmi2DoStep advances time, outputs follow the current inputs.
 *
 * Value references (fmi2Real; there are no Integer, Boolean or String variables): one block
 * after the other, in this order, each block empty when its size is 0:
 *
 *   [VR_P,    VR_P + NP)     parameters       causality=parameter variability=fixed
 *   VR_STEP                  (CS only) step   causality=parameter variability=fixed, > 0
 *   [VR_X,    VR_X + NX)     states           local continuous, initial=calculated
 *   [VR_DX,   VR_DX + NX)    derivatives      local continuous, initial=calculated
 *   [VR_U,    VR_U + NU)     inputs           causality=input
 *   [VR_Y,    VR_Y + NY)     outputs          causality=output, initial=calculated
 *
 * The same order is the order of ModelVariables in modelDescription.xml, so variable index
 * (1-based, used by ModelStructure) = value reference + 1.
 *
 * States start from parameters: at the end of initialization x[i] = p[model_state_start[i]]
 * (0.0 where the entry is -1); until then reading a state gives that value too.
 */
#ifndef GPLC_MODEL_H
#define GPLC_MODEL_H

#define MODEL_KIND_CS 1
#define MODEL_KIND_ME 2
#define MODEL_KIND_CONTROLLER 3

#define MODEL_LEN(n) ((n) > 0 ? (n) : 1)

/* Macros expand where they are used, so these may refer to the sizes config.h defines. */

#define MODEL_HAS_STEP (MODEL_KIND == MODEL_KIND_CS)

#define VR_P 0
#define VR_STEP (VR_P + MODEL_NP)
#define VR_X (VR_STEP + MODEL_HAS_STEP)
#define VR_DX (VR_X + MODEL_NX)
#define VR_U (VR_DX + MODEL_NX)
#define VR_Y (VR_U + MODEL_NU)
#define MODEL_NVR (VR_Y + MODEL_NY)

#include "config.h"

#endif
