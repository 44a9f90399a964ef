/*
 * model.h - the contract between the model-agnostic FMU core (engine.c, behind the FMI 2.0
 * front end fmi2.c) and one model. Only engine.c includes it.
 *
 * A model is ONE CasADi-generated function
 *
 *     <id>_model(p[NP], t, x[NX], u[NU]) -> (dx[NX], y[NY], z[NZ])               (NM == 0)
 *     <id>_model(p[NP], t, x[NX], u[NU], m[NM]) -> (dx[NX], y[NY], z[NZ], r[NM])  (NM > 0)
 *
 * p: parameters, t: time, x: continuous states, u: inputs; dx: state derivatives, y: outputs,
 * z: event indicators; m: latched relation values, r: live relation values (see "Latched
 * relations" below). Any of NX, NU, NY, NZ may be 0. The core never knows what the
 * model computes; everything model-specific comes from a generated "config.h", included at
 * the end of this header, that must define:
 *
 *   MODEL_IDENTIFIER        "<id>", the FMI modelIdentifier (string literal)
 *   MODEL_GUID              the GUID of modelDescription.xml (string literal)
 *   MODEL_KIND              MODEL_KIND_CS, MODEL_KIND_ME or MODEL_KIND_CONTROLLER
 *   MODEL_NP, MODEL_NX, MODEL_NU, MODEL_NY, MODEL_NZ, MODEL_NM
 *                           the sizes above (integer literals)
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
 *                          One communication step (fmi2DoStep) takes at most MODEL_MAX_SUBSTEPS
 *                          substeps: a longer one, or one whose substep count is not finite
 *                          (1e300 s, an overflowing end time), is refused with an error before
 *                          any substep runs, so the call always returns.
 *   MODEL_KIND_ME          Model Exchange; the importer integrates x.
 *   MODEL_KIND_CONTROLLER  Co-Simulation with NX == 0: y is a function of (p, t, u) only;
 *                          fmi2DoStep advances time, outputs follow the current inputs.
 *
 * Value references (fmi2Real; there are no Integer, Boolean or String variables): one block
 * after the other, in this order, each block empty when its size is 0:
 *
 *   [VR_P,    VR_P + NP)     parameters       causality=parameter variability=fixed
 *   VR_STEP                  (CS only) step   causality=parameter variability=fixed, > 0
 *   [VR_X,    VR_X + NX)     states           causality=output continuous, initial=calculated
 *   [VR_DX,   VR_DX + NX)    derivatives      local continuous, initial=calculated
 *   [VR_U,    VR_U + NU)     inputs           causality=input
 *   [VR_Y,    VR_Y + NY)     outputs          causality=output, initial=calculated
 *
 * The same order is the order of ModelVariables in modelDescription.xml, so variable index
 * (1-based, used by ModelStructure) = value reference + 1. States are outputs (FMI 2.0 allows
 * a continuous state with causality output) so that importers record and connect them; they
 * still cannot be set with fmi2SetReal, only in Model Exchange with fmi2SetContinuousStates.
 *
 * States start from parameters: at the end of initialization x[i] = p[model_state_start[i]]
 * (0.0 where the entry is -1); until then reading a state gives that value too.
 *
 * Latched relations (NM > 0, MODEL_KIND_ME only), Modelica's semantics for a discontinuous
 * right-hand side. A relation is a 0.0/1.0 value (dp_y <= 0, |dp_x| < r, ...) that selects
 * a branch of the model. The model reads its relations from m and reports in r the same
 * relations evaluated on the current (p, t, x, u). The core latches them: it holds m[NM]
 * and feeds it to every evaluation, so dx, y and z always use the latched values, and it
 * changes m only where the importer expects discontinuities:
 *   - initialization: starting from m = 0 each time, evaluate and set m = r until m stops
 *     changing (at most NM + 1 evaluations, enough for a relation that depends on the
 *     latched value of another, NM deep; more is an error, "relations do not settle");
 *   - fmi2NewDiscreteStates: evaluate and set m = r; if m changed, newDiscreteStatesNeeded,
 *     so the importer calls again until m is stable (again at most NM + 1 calls in a row),
 *     and valuesOfContinuousStatesChanged: x did not jump, but the right-hand side switched,
 *     and strict importers restart their solver only on that flag.
 * In continuous-time mode m never changes: a relation that flips with solver noise on a
 * switching surface cannot make the right-hand side chatter. The first NM event indicators
 * are the relations' switching functions, z[i] for relation i (dp_y for dp_y <= 0), so that
 * the importer stops at each real crossing and the relation is re-evaluated there. On the
 * surface itself (z[i] == 0.0 exactly): at initialization the relation's own value decides
 * (dp_y <= 0 holds at dp_y == 0); at an event the state is crossing from the side it was
 * latched on, so the relation takes the other side's value (1 - m[i]), unless it was already
 * on the surface when last latched. A z that leaves 0 without changing sign causes no event,
 * so a state starting on a surface leaves it in the direction its initial relations decide.
 * m is internal: it has no FMI variable.
 */
#ifndef GPLC_MODEL_H
#define GPLC_MODEL_H

#define MODEL_KIND_CS 1
#define MODEL_KIND_ME 2
#define MODEL_KIND_CONTROLLER 3

#define MODEL_LEN(n) ((n) > 0 ? (n) : 1)

/* The most RK4 substeps one Co-Simulation communication step may take (10^6: 5000 s at the
   default 0.005 s substep, four million model evaluations, seconds for the paper's laws). */
#define MODEL_MAX_SUBSTEPS 1000000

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
