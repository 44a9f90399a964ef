/*
 * model.h - the contract between the model-agnostic FMU core (engine.c, behind the FMI 2.0
 * front end fmi2.c) and one model. Only engine.c includes it.
 *
 * A model is ONE CasADi-generated function
 *
 *     <id>_model(p[NP], t, x[NX], u[NU]) -> (dx[NX], y[NY], z[NZ])               (NM == 0)
 *     <id>_model(p[NP], t, x[NX], u[NU], m[NM]) -> (dx[NX], y[NY], z[NZ], r[NM])  (NM > 0)
 *
 * and, for a model with noise (NW > 0), the same with one more input last, w[NW]:
 *
 *     <id>_model(p, t, x, u[, m], w[NW]) -> (dx, y, z[, r])
 *
 * p: parameters, t: time, x: continuous states, u: inputs; dx: state derivatives, y: outputs,
 * z: event indicators; m: latched relation values, r: live relation values (see "Latched
 * relations" below); w: the standard-normal draws of the current integration step (see
 * "Noise" below). Any of NX, NU, NY, NZ may be 0. The core never knows what the
 * model computes; everything model-specific comes from a generated "config.h", included at
 * the end of this header, that must define:
 *
 *   MODEL_IDENTIFIER        "<id>", the FMI modelIdentifier (string literal)
 *   MODEL_GUID              the GUID of modelDescription.xml (string literal)
 *   MODEL_KIND              MODEL_KIND_CS, MODEL_KIND_ME or MODEL_KIND_CONTROLLER
 *   MODEL_NP, MODEL_NX, MODEL_NU, MODEL_NY, MODEL_NZ, MODEL_NM
 *                           the sizes above (integer literals)
 *   MODEL_STEP_DEFAULT      (MODEL_KIND_CS only) the default RK4 substep, s
 *   MODEL_NW                how many standard-normal draws the model takes per integration
 *                           step (0: no noise, no input w)
 *   MODEL_NOISE_SEED        index into p of the seed parameter (-1 when MODEL_NW == 0)
 *   MODEL_NOISE_STEP        index into p of the parameter holding the noise step h, for
 *                           MODEL_KIND_ME and MODEL_KIND_CONTROLLER with MODEL_NW > 0; -1
 *                           otherwise (MODEL_KIND_CS: h is the FMU's own `step`)
 *   MODEL_EVAL, MODEL_WORK, MODEL_CHECKOUT, MODEL_RELEASE, MODEL_INCREF, MODEL_DECREF
 *                           the CasADi entry points <id>_model, <id>_model_work, ... declared
 *                           by the CasADi header that config.h includes
 *   MODEL_FAILURE           optional: const char *(int status), what a non-zero status of
 *                           MODEL_EVAL means (a driver's, e.g. the crowd engine's capacities)
 *   and these tables, run-length encoded so that their size follows the model's structure, not
 *   its number of agents (the names of 10 000 agents' variables are a few dozen runs); a table
 *   with nothing to say holds one run of count 0 (C99 has no empty arrays):
 *   ModelRealRun model_parameter_default[]   default parameter values, in order: each run is
 *                                            `count` times `value`
 *   ModelIntRun model_positive[]             indices of the parameters that must be > 0
 *   ModelIntRun model_state_start[]          per state: index of the parameter holding its
 *                                            initial value, or -1 for 0.0
 *   ModelRealRun model_input_start[]         start values of the inputs
 *   ModelNameRun model_variable_name[]       variable names by value reference, for messages
 *   An integer run is the arithmetic progression first, first + step, ... of `count` terms.
 *   A name run gives the names of the value references first_vr + j vr_step (j < count):
 *   its pattern with the k-th '\001' replaced by the decimal first[k] + j step[k] (k < fields;
 *   a '\001' beyond `fields` stays as it is).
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
 * States start from parameters: at the end of initialization x[i] = p[s_i], s_i the i-th term
 * of model_state_start (0.0 where it is -1); until then reading a state gives that value too.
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
 *
 * Noise (NW > 0; SPEC section 9's counter-based generator, in uint64_t arithmetic that wraps):
 *
 *   splitmix64(x): x += 0x9E3779B97F4A7C15; z = x; z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9;
 *                  z = (z ^ (z >> 27)) * 0x94D049BB133111EB; return z ^ (z >> 31)
 *   uniform(seed, c) = ((double)(splitmix64(splitmix64(seed) + c) >> 11) + 0.5) * 2^-53
 *   normal(seed, c)  = sqrt(-2 * log(uniform(seed, 2c))) * cos(2 * pi * uniform(seed, 2c + 1))
 *
 * Before every evaluation the core fills w with the draws of the current integration step k:
 * w[i] = normal(seed, k * NW + i), i = 0..NW-1, seed = p[MODEL_NOISE_SEED] converted to
 * uint64_t. The seed parameter must hold an integer in [0, 2^53) (it is refused otherwise, when
 * set and at the end of initialization) and the step h must be > 0 (like the positive
 * parameters). With t_start the experiment's start time, the step of time t is
 *
 *     step(t) = floor((t - t_start) / h + tol),  tol = min(0.5, 1e-9 + 1e-9 * max(1, |t|) / h)
 *
 * (a time within 1e-9 steps, or within the 1e-9 relative error the FMU allows an importer's
 * communication points, of t_start + k h is in step k: at every point of that grid step(t)
 * = round((t - t_start) / h)), and the integration step k whose draws the model sees is
 *   - MODEL_KIND_CS: the index of the RK4 substep, counted from t_start: a communication step
 *     from the FMU's time t0 has k0 = step(t0) and its substep j is step k0 + j, for all four
 *     RK4 stages of it, wherever they place t; values read at a communication point t use
 *     step(t), the substep that starts there;
 *   - MODEL_KIND_ME: a discrete state, latched like the relations: k = step(t) at
 *     initialization and at every fmi2NewDiscreteStates, held in continuous-time mode (the
 *     right-hand side at the end of step k, t_start + (k + 1) h, still uses step k's draws,
 *     its left limit). The model has a time event at every t_start + (k + 1) h:
 *     fmi2NewDiscreteStates reports it as the next event time and, when k changed,
 *     valuesOfContinuousStatesChanged (the right-hand side jumped, as for a relation). Should
 *     an importer's step pass such a time anyway, fmi2CompletedIntegratorStep asks for an event;
 *   - MODEL_KIND_CONTROLLER: k = step(t) at every evaluation, t the FMU's time (the last
 *     communication point).
 * A k below 0 or at 2^62 or beyond (a time before the start, a tiny h) is an error. The draws
 * of one k are computed once and kept until k changes. w is internal: it has no FMI variable.
 */
#ifndef GPLC_MODEL_H
#define GPLC_MODEL_H

#define MODEL_KIND_CS 1
#define MODEL_KIND_ME 2
#define MODEL_KIND_CONTROLLER 3

#define MODEL_NAME_FIELDS 3

typedef struct {
    double value;
    long count;
} ModelRealRun;

typedef struct {
    long first, step, count;
} ModelIntRun;

typedef struct {
    const char *pattern;
    long first_vr, vr_step, count;
    int fields;
    long first[MODEL_NAME_FIELDS], step[MODEL_NAME_FIELDS];
} ModelNameRun;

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
