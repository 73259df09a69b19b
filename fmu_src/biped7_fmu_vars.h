/*
 * The variables of the Biped7 FMU, declared once. Everything about a variable is here: the
 * getters and setters (fmi2_common.c through biped7_fmu.c), the start values, modelDescription.xml
 * and documentation/index.html (gen_model_description.c, build_fmu.py) are all expanded from
 * these rows. Names, units and meanings are the contract of shared/INTERFACE.md.
 *
 * An X-macro file: define the macros you need, then #include it (it #undefs them at the end).
 *
 * B7_VAR(name, vr, type, causality, variability, initial, unit, start, min, max, deps, storage,
 *        description)
 *   type         REAL, INTEGER, BOOLEAN or the name of a value list below (B7_ENUM): an Integer
 *                whose values have names (the setters accept only listed values and name them in
 *                their messages). They are Integer, not Enumeration, in modelDescription.xml:
 *                co-simulation engines in use (libcosim, Ecos) ignore FMI 2.0 Enumerations.
 *   causality    PARAMETER, INPUT, OUTPUT, INDEPENDENT
 *   variability  FIXED, TUNABLE (parameters), CONTINUOUS, DISCRETE
 *   initial      EXACT, CALCULATED, NONE (time)
 *   unit         a unit of B7_UNIT below, or NOUNIT
 *   start        an expression in D, the core's defaults (D.p: b7_params_default, D.o:
 *                b7_sim_options_default, D.X/D.Xd: b7_default_state), or NOSTART
 *   min, max     bounds checked by the setters (and declared in the XML), or NOMIN/NOMAX: for a parameter
 *                exactly the range the core accepts for the value itself (the constants of biped7.h)
 *   deps         what the variable depends on (ModelStructure of modelDescription.xml):
 *                computed outputs: INPUTS if the value at a communication point depends
 *                directly on the inputs Gamma1..Gamma6 (accelerations and everything computed
 *                from the contact forces), STATE if only on the state (and the parameters);
 *                parameters: MODEL if the outputs depend on it, NUMERICS if it only steers the
 *                integration (no output at the start or at a communication point depends on it
 *                directly); NONE for time, inputs and states
 *   storage      member designator of the value in fmu_model_data (fmu_config.h)
 *
 * B7_STATE(state, derivative, nominal)
 *   Model Exchange: a continuous state (a row of B7_VAR) and its derivative (another row), in
 *   the order of the state vector; modelDescription.xml gives the derivative its derivative=
 *   attribute and a <Derivatives> entry. nominal: fmi2GetNominalsOfContinuousStates.
 *
 * Value references are unique (a duplicate is a compile error: they are case labels of a
 * switch in biped7_fmu.c), grouped by hundreds: 0 time, 1-99 parameters and inputs,
 * 100-199 states, 200-299 computed outputs, 400-499 the points of the stick figure.
 */

#ifndef B7_ENUM
#define B7_ENUM(name, description)
#endif
#ifndef B7_ITEM
#define B7_ITEM(type, name, value, description)
#endif
#ifndef B7_UNIT
#define B7_UNIT(name, kg, m, s, rad)
#endif
#ifndef B7_VAR
#define B7_VAR(name, vr, type, causality, variability, initial, unit, start, min, max, deps, storage, description)
#endif
#ifndef B7_STATE
#define B7_STATE(state, derivative, nominal)
#endif

/* ---- named Integer values ---------------------------------------------------------------- */
B7_ENUM(KneeType, "knee design")
B7_ITEM(KneeType, CK, 1, "conventional knee: a revolute joint")
B7_ITEM(KneeType, RK, 2, "rolling knee: thigh and shin roll on arcs of radii r2, r1, the motor drives a bar")
B7_ENUM(ContactKind, "contact of one foot with the ground")
B7_ITEM(ContactKind, none, 0, "no contact: the foot is free")
B7_ITEM(ContactKind, flat, 1, "sole flat on the ground: ankle x, ankle z and foot angle held")
B7_ITEM(ContactKind, heel, 2, "heel point held on the ground (a pin)")
B7_ITEM(ContactKind, toe, 3, "toe point held on the ground (a pin)")

/* ---- units (SI base-unit exponents kg, m, s, rad) --------------------------------------- */
B7_UNIT("1", 0, 0, 0, 0)          /* dimensionless (mu, solver_tolerance) */
B7_UNIT("s", 0, 0, 1, 0)
B7_UNIT("1/s", 0, 0, -1, 0)
B7_UNIT("1/s2", 0, 0, -2, 0)
B7_UNIT("kg", 1, 0, 0, 0)
B7_UNIT("kg.m2", 1, 2, 0, 0)
B7_UNIT("m", 0, 1, 0, 0)
B7_UNIT("m/s", 0, 1, -1, 0)
B7_UNIT("m/s2", 0, 1, -2, 0)
B7_UNIT("rad", 0, 0, 0, 1)
B7_UNIT("rad/s", 0, 0, -1, 1)
B7_UNIT("rad/s2", 0, 0, -2, 1)
B7_UNIT("N", 1, 1, -2, 0)
B7_UNIT("N.m", 1, 2, -2, 0)
B7_UNIT("N.s", 1, 1, -1, 0)
B7_UNIT("N.m.s", 1, 2, -1, 0)
B7_UNIT("J", 1, 2, -2, 0)

/* ---- time ------------------------------------------------------------------------------- */
B7_VAR(time, 0, REAL, INDEPENDENT, CONTINUOUS, NONE, "s", NOSTART, NOMIN, NOMAX, NONE, sim.t,
       "simulation time")

/* ---- parameters ------------------------------------------------------------------------- */
B7_VAR(knee, 1, KneeType, PARAMETER, FIXED, EXACT, NOUNIT, B7_RK, 1, 2, MODEL, knee,
       "knee design: CK (1) revolute knees, RK (2) rolling knees")
B7_VAR(contact_left, 2, ContactKind, PARAMETER, TUNABLE, EXACT, NOUNIT, B7_FLAT, 0, 3, MODEL, contact[0],
       "active contact of the left foot: none (0), flat (1), heel (2), toe (3); a change after initialisation is a mode switch at that communication point")
B7_VAR(contact_right, 3, ContactKind, PARAMETER, TUNABLE, EXACT, NOUNIT, B7_FLAT, 0, 3, MODEL, contact[1],
       "active contact of the right foot: none (0), flat (1), heel (2), toe (3); a change after initialisation is a mode switch at that communication point")

B7_VAR(m0, 10, REAL, PARAMETER, FIXED, EXACT, "kg", D.p.m0, B7_MASS_MIN, B7_MASS_MAX, MODEL, p.m0, "foot mass")
B7_VAR(I0, 11, REAL, PARAMETER, FIXED, EXACT, "kg.m2", D.p.I0, 0, B7_INERTIA_MAX, MODEL, p.I0, "foot inertia about its centre of mass")
B7_VAR(sx, 12, REAL, PARAMETER, FIXED, EXACT, "m", D.p.sx, -B7_LEN_MAX, B7_LEN_MAX, MODEL, p.sx, "foot centre of mass: offset forward from the ankle")
B7_VAR(sz, 13, REAL, PARAMETER, FIXED, EXACT, "m", D.p.sz, -B7_LEN_MAX, B7_LEN_MAX, MODEL, p.sz, "foot centre of mass: offset down from the ankle")
B7_VAR(hp, 14, REAL, PARAMETER, FIXED, EXACT, "m", D.p.hp, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.hp, "ankle height above the sole")
B7_VAR(lp, 15, REAL, PARAMETER, FIXED, EXACT, "m", D.p.lp, 0, B7_LEN_MAX, MODEL, p.lp, "heel behind the ankle")
B7_VAR(Lp, 16, REAL, PARAMETER, FIXED, EXACT, "m", D.p.Lp, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.Lp, "sole length (heel to toe)")
B7_VAR(m1, 17, REAL, PARAMETER, FIXED, EXACT, "kg", D.p.m1, B7_MASS_MIN, B7_MASS_MAX, MODEL, p.m1, "shin mass")
B7_VAR(I1, 18, REAL, PARAMETER, FIXED, EXACT, "kg.m2", D.p.I1, 0, B7_INERTIA_MAX, MODEL, p.I1, "shin inertia about its centre of mass")
B7_VAR(l1, 19, REAL, PARAMETER, FIXED, EXACT, "m", D.p.l1, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.l1, "shin length")
B7_VAR(s1, 20, REAL, PARAMETER, FIXED, EXACT, "m", D.p.s1, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.s1, "shin centre of mass: distance from the knee (RK: from the top of the shin)")
B7_VAR(m2, 21, REAL, PARAMETER, FIXED, EXACT, "kg", D.p.m2, B7_MASS_MIN, B7_MASS_MAX, MODEL, p.m2, "thigh mass")
B7_VAR(I2, 22, REAL, PARAMETER, FIXED, EXACT, "kg.m2", D.p.I2, 0, B7_INERTIA_MAX, MODEL, p.I2, "thigh inertia about its centre of mass")
B7_VAR(l2, 23, REAL, PARAMETER, FIXED, EXACT, "m", D.p.l2, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.l2, "thigh length")
B7_VAR(s2, 24, REAL, PARAMETER, FIXED, EXACT, "m", D.p.s2, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.s2, "thigh centre of mass: distance from the hip")
B7_VAR(m3, 25, REAL, PARAMETER, FIXED, EXACT, "kg", D.p.m3, B7_MASS_MIN, B7_MASS_MAX, MODEL, p.m3, "trunk mass")
B7_VAR(I3, 26, REAL, PARAMETER, FIXED, EXACT, "kg.m2", D.p.I3, 0, B7_INERTIA_MAX, MODEL, p.I3, "trunk inertia about its centre of mass")
B7_VAR(s3, 27, REAL, PARAMETER, FIXED, EXACT, "m", D.p.s3, B7_LEN_MIN, B7_LEN_MAX, MODEL, p.s3, "trunk centre of mass: height above the hip")
B7_VAR(r1, 28, REAL, PARAMETER, FIXED, EXACT, "m", D.p.r1, 0, B7_LEN_MAX, MODEL, p.r1, "RK rolling radius of the shin (ignored for CK)")
B7_VAR(r2, 29, REAL, PARAMETER, FIXED, EXACT, "m", D.p.r2, 0, B7_LEN_MAX, MODEL, p.r2, "RK rolling radius of the thigh (ignored for CK)")
B7_VAR(g, 30, REAL, PARAMETER, FIXED, EXACT, "m/s2", D.p.g, 0, B7_G_MAX, MODEL, p.g, "gravity")
B7_VAR(mu, 31, REAL, PARAMETER, FIXED, EXACT, "1", D.p.mu, 0, B7_MU_MAX, MODEL, p.mu,
       "Coulomb friction coefficient: with contact_auto the feet slide when |Fx| would exceed mu Fz (friction -mu Fz against the slip); otherwise used only by the contact validity outputs contact_ok_L, contact_ok_R")

B7_VAR(solver_tolerance, 40, REAL, PARAMETER, TUNABLE, EXACT, "1", D.o.tolerance, B7_MIN_TOLERANCE, B7_MAX_TOLERANCE, NUMERICS, o.tolerance,
       "local error tolerance of the DOPRI5 integrator (relative and absolute, on every coordinate and rate); fmi2SetupExperiment's tolerance, if defined, sets it too")
B7_VAR(solver_max_step, 41, REAL, PARAMETER, TUNABLE, EXACT, "s", D.o.max_step, B7_MIN_MAX_STEP, B7_MAX_MAX_STEP, NUMERICS, o.max_step,
       "largest internal step of the integrator, in [1e-9, 1] s")
B7_VAR(contact_tolerance, 42, REAL, PARAMETER, TUNABLE, EXACT, "m", D.o.ground_tol, B7_MIN_GROUND_TOL, B7_MAX_GROUND_TOL, NUMERICS, o.ground_tol,
       "a contact added by a mode switch must stand within this distance of the ground, in [1e-12, 1] m")

B7_VAR(contact_auto, 43, BOOLEAN, PARAMETER, FIXED, EXACT, NOUNIT, 0, NOMIN, NOMAX, MODEL, o.contact_auto,
       "true: the FMU decides each foot's contact itself (unilateral heel and toe corners, touchdown, lift-off and roll-over events located inside the step, plastic impacts); contact_left/contact_right are then only the initial modes")
B7_VAR(event_tolerance, 44, REAL, PARAMETER, TUNABLE, EXACT, "s", D.o.event_tol, B7_MIN_EVENT_TOL, B7_MAX_EVENT_TOL, NUMERICS, o.event_tol,
       "contact_auto: how closely the time of an event is located inside a step, in [1e-15, 1e-3] s")
B7_VAR(baumgarte_alpha, 45, REAL, PARAMETER, TUNABLE, EXACT, "1/s", 20, 0, 1e6, NUMERICS, baumgarte_alpha,
       "Model Exchange only: velocity gain of the Baumgarte stabilisation of the active contacts, c'' + alpha c' + beta (c - c*) = 0 (the importer's solver does not project onto the contacts; constraint_error shows the drift); 0 with baumgarte_beta = 0: none")
B7_VAR(baumgarte_beta, 46, REAL, PARAMETER, TUNABLE, EXACT, "1/s2", 100, 0, 1e12, NUMERICS, baumgarte_beta,
       "Model Exchange only: position gain of the Baumgarte stabilisation (see baumgarte_alpha); the default pair (20/s, 100/s2) is critically damped at 10 rad/s")

/* ---- inputs ----------------------------------------------------------------------------- */
B7_VAR(Gamma1, 50, REAL, INPUT, CONTINUOUS, EXACT, "N.m", 0, NOMIN, NOMAX, NONE, sim.Gamma[0], "torque on th1 (left ankle), held over a communication step")
B7_VAR(Gamma2, 51, REAL, INPUT, CONTINUOUS, EXACT, "N.m", 0, NOMIN, NOMAX, NONE, sim.Gamma[1], "torque on th2 (left knee), held over a communication step")
B7_VAR(Gamma3, 52, REAL, INPUT, CONTINUOUS, EXACT, "N.m", 0, NOMIN, NOMAX, NONE, sim.Gamma[2], "torque on th3 (left hip), held over a communication step")
B7_VAR(Gamma4, 53, REAL, INPUT, CONTINUOUS, EXACT, "N.m", 0, NOMIN, NOMAX, NONE, sim.Gamma[3], "torque on th4 (right hip), held over a communication step")
B7_VAR(Gamma5, 54, REAL, INPUT, CONTINUOUS, EXACT, "N.m", 0, NOMIN, NOMAX, NONE, sim.Gamma[4], "torque on th5 (right knee), held over a communication step")
B7_VAR(Gamma6, 55, REAL, INPUT, CONTINUOUS, EXACT, "N.m", 0, NOMIN, NOMAX, NONE, sim.Gamma[5], "torque on th6 (right ankle), held over a communication step")

/* ---- states: outputs with initial="exact", their start values are the initial state ------ */
B7_VAR(q0, 100, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[0], NOMIN, NOMAX, NONE, sim.X[0], "left foot angle from the horizontal")
B7_VAR(q1, 101, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[1], NOMIN, NOMAX, NONE, sim.X[1], "left shin angle from the downward vertical")
B7_VAR(q2, 102, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[2], NOMIN, NOMAX, NONE, sim.X[2], "left thigh angle from the downward vertical")
B7_VAR(q3, 103, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[3], NOMIN, NOMAX, NONE, sim.X[3], "right thigh angle from the downward vertical")
B7_VAR(q4, 104, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[4], NOMIN, NOMAX, NONE, sim.X[4], "right shin angle from the downward vertical")
B7_VAR(q5, 105, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[5], NOMIN, NOMAX, NONE, sim.X[5], "right foot angle from the horizontal")
B7_VAR(q6, 106, REAL, OUTPUT, CONTINUOUS, EXACT, "rad", D.X[6], NOMIN, NOMAX, NONE, sim.X[6], "trunk angle from the upward vertical")
B7_VAR(xH, 107, REAL, OUTPUT, CONTINUOUS, EXACT, "m", D.X[7], NOMIN, NOMAX, NONE, sim.X[7], "hip x (forward)")
B7_VAR(zH, 108, REAL, OUTPUT, CONTINUOUS, EXACT, "m", D.X[8], NOMIN, NOMAX, NONE, sim.X[8], "hip z (up); default hp + (l1 + l2) cos(0.1): straight legs, feet flat on the ground")
B7_VAR(dq0, 110, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[0], NOMIN, NOMAX, NONE, sim.Xd[0], "rate of q0")
B7_VAR(dq1, 111, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[1], NOMIN, NOMAX, NONE, sim.Xd[1], "rate of q1")
B7_VAR(dq2, 112, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[2], NOMIN, NOMAX, NONE, sim.Xd[2], "rate of q2")
B7_VAR(dq3, 113, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[3], NOMIN, NOMAX, NONE, sim.Xd[3], "rate of q3")
B7_VAR(dq4, 114, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[4], NOMIN, NOMAX, NONE, sim.Xd[4], "rate of q4")
B7_VAR(dq5, 115, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[5], NOMIN, NOMAX, NONE, sim.Xd[5], "rate of q5")
B7_VAR(dq6, 116, REAL, OUTPUT, CONTINUOUS, EXACT, "rad/s", D.Xd[6], NOMIN, NOMAX, NONE, sim.Xd[6], "rate of q6")
B7_VAR(dxH, 117, REAL, OUTPUT, CONTINUOUS, EXACT, "m/s", D.Xd[7], NOMIN, NOMAX, NONE, sim.Xd[7], "hip velocity x")
B7_VAR(dzH, 118, REAL, OUTPUT, CONTINUOUS, EXACT, "m/s", D.Xd[8], NOMIN, NOMAX, NONE, sim.Xd[8], "hip velocity z")

/* ---- Model Exchange: the continuous states (in the order of the state vector) and their
 * derivatives: der(q) = dq (a state itself), der(dq) = ddq (an output) ------------------- */
B7_STATE(q0, dq0, 1) B7_STATE(q1, dq1, 1) B7_STATE(q2, dq2, 1) B7_STATE(q3, dq3, 1) B7_STATE(q4, dq4, 1)
B7_STATE(q5, dq5, 1) B7_STATE(q6, dq6, 1) B7_STATE(xH, dxH, 1) B7_STATE(zH, dzH, 1)
B7_STATE(dq0, ddq0, 1) B7_STATE(dq1, ddq1, 1) B7_STATE(dq2, ddq2, 1) B7_STATE(dq3, ddq3, 1) B7_STATE(dq4, ddq4, 1)
B7_STATE(dq5, ddq5, 1) B7_STATE(dq6, ddq6, 1) B7_STATE(dxH, ddxH, 1) B7_STATE(dzH, ddzH, 1)

/* ---- outputs computed at the current state and inputs ----------------------------------- */
B7_VAR(ddq0, 200, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[0], "acceleration of q0 at the current state and inputs")
B7_VAR(ddq1, 201, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[1], "acceleration of q1 at the current state and inputs")
B7_VAR(ddq2, 202, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[2], "acceleration of q2 at the current state and inputs")
B7_VAR(ddq3, 203, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[3], "acceleration of q3 at the current state and inputs")
B7_VAR(ddq4, 204, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[4], "acceleration of q4 at the current state and inputs")
B7_VAR(ddq5, 205, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[5], "acceleration of q5 at the current state and inputs")
B7_VAR(ddq6, 206, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[6], "acceleration of q6 at the current state and inputs")
B7_VAR(ddxH, 207, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[7], "hip acceleration x at the current state and inputs")
B7_VAR(ddzH, 208, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m/s2", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.Xdd[8], "hip acceleration z at the current state and inputs")

B7_VAR(FxL, 210, REAL, OUTPUT, CONTINUOUS, CALCULATED, "N", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.F[0], "ground reaction on the left foot, x (the multiplier of its first contact row: at the ankle for flat, at the heel/toe point for heel/toe; 0 for none)")
B7_VAR(FzL, 211, REAL, OUTPUT, CONTINUOUS, CALCULATED, "N", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.F[1], "ground reaction on the left foot, z (0 for none)")
B7_VAR(MyL, 212, REAL, OUTPUT, CONTINUOUS, CALCULATED, "N.m", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.F[2], "ground moment on the left foot about the ankle, counter-clockwise (flat only; 0 for heel, toe, none)")
B7_VAR(FxR, 213, REAL, OUTPUT, CONTINUOUS, CALCULATED, "N", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.F[3], "ground reaction on the right foot, x (0 for none)")
B7_VAR(FzR, 214, REAL, OUTPUT, CONTINUOUS, CALCULATED, "N", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.F[4], "ground reaction on the right foot, z (0 for none)")
B7_VAR(MyR, 215, REAL, OUTPUT, CONTINUOUS, CALCULATED, "N.m", NOSTART, NOMIN, NOMAX, INPUTS, out.fd.F[5], "ground moment on the right foot about the ankle, counter-clockwise (flat only)")
B7_VAR(xCoPL, 216, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, INPUTS, out.xCoP[0], "centre of pressure of the left foot: flat: ankle x + (M - ankle z Fx)/Fz; heel/toe: the contact point; no contact or Fz <= 0: the ankle's (the point's) x")
B7_VAR(xCoPR, 217, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, INPUTS, out.xCoP[1], "centre of pressure of the right foot (as xCoPL)")

B7_VAR(th1, 220, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad", NOSTART, NOMIN, NOMAX, STATE, out.kin.th[0], "actuator coordinate 1, left ankle: q1 - q0")
B7_VAR(th2, 221, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad", NOSTART, NOMIN, NOMAX, STATE, out.kin.th[1], "actuator coordinate 2, left knee: CK q2 - q1, RK r1/(r1 + r2) (q2 - q1)")
B7_VAR(th3, 222, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad", NOSTART, NOMIN, NOMAX, STATE, out.kin.th[2], "actuator coordinate 3, left hip: q6 - q2")
B7_VAR(th4, 223, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad", NOSTART, NOMIN, NOMAX, STATE, out.kin.th[3], "actuator coordinate 4, right hip: q6 - q3")
B7_VAR(th5, 224, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad", NOSTART, NOMIN, NOMAX, STATE, out.kin.th[4], "actuator coordinate 5, right knee: CK q3 - q4, RK r1/(r1 + r2) (q3 - q4)")
B7_VAR(th6, 225, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad", NOSTART, NOMIN, NOMAX, STATE, out.kin.th[5], "actuator coordinate 6, right ankle: q4 - q5")
B7_VAR(dth1, 226, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.dth[0], "rate of th1 (actuator power = sum Gamma_i dth_i)")
B7_VAR(dth2, 227, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.dth[1], "rate of th2")
B7_VAR(dth3, 228, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.dth[2], "rate of th3")
B7_VAR(dth4, 229, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.dth[3], "rate of th4")
B7_VAR(dth5, 230, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.dth[4], "rate of th5")
B7_VAR(dth6, 231, REAL, OUTPUT, CONTINUOUS, CALCULATED, "rad/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.dth[5], "rate of th6")

B7_VAR(xCoM, 240, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com[0], "whole-body centre of mass, x")
B7_VAR(zCoM, 241, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com[1], "whole-body centre of mass, z")
B7_VAR(dxCoM, 242, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.vcom[0], "velocity of the whole-body centre of mass, x")
B7_VAR(dzCoM, 243, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m/s", NOSTART, NOMIN, NOMAX, STATE, out.kin.vcom[1], "velocity of the whole-body centre of mass, z")

B7_VAR(xHeelL, 250, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.heel[0][0], "left heel (rear sole corner), x")
B7_VAR(zHeelL, 251, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.heel[0][1], "left heel (rear sole corner), z")
B7_VAR(xToeL, 252, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.toe[0][0], "left toe (front sole corner), x")
B7_VAR(zToeL, 253, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.toe[0][1], "left toe (front sole corner), z")
B7_VAR(xHeelR, 254, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.heel[1][0], "right heel (rear sole corner), x")
B7_VAR(zHeelR, 255, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.heel[1][1], "right heel (rear sole corner), z")
B7_VAR(xToeR, 256, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.toe[1][0], "right toe (front sole corner), x")
B7_VAR(zToeR, 257, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.toe[1][1], "right toe (front sole corner), z")

B7_VAR(Ekin, 260, REAL, OUTPUT, CONTINUOUS, CALCULATED, "J", NOSTART, NOMIN, NOMAX, STATE, out.kin.Ekin, "kinetic energy X'^T D X' / 2")
B7_VAR(Epot, 261, REAL, OUTPUT, CONTINUOUS, CALCULATED, "J", NOSTART, NOMIN, NOMAX, STATE, out.kin.Epot, "potential energy g M zCoM (zero at z = 0)")
B7_VAR(constraint_error, 262, REAL, OUTPUT, CONTINUOUS, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, STATE, out.constraint_error,
       "largest position-level violation of the active contacts, in mixed units (so no unit is declared): m for a contact point's coordinates, rad for a flat foot's angle")

B7_VAR(contact_ok_L, 270, BOOLEAN, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, INPUTS, out.contact_ok[0],
       "the left contact is physically possible now: normal force >= 0, friction within mu, centre of pressure on the sole (always true for none)")
B7_VAR(contact_ok_R, 271, BOOLEAN, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, INPUTS, out.contact_ok[1],
       "the right contact is physically possible now (as contact_ok_L)")
B7_VAR(forces_unique, 272, BOOLEAN, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, STATE, forces_unique,
       "false where the active contact rows are dependent (e.g. double support with both legs vertical): the accelerations are unique but the forces are the minimum-norm split")

B7_VAR(impulse_xL, 280, REAL, OUTPUT, DISCRETE, CALCULATED, "N.s", NOSTART, NOMIN, NOMAX, STATE, impulse[0], "impulse of the last mode switch on the left foot, x (layout of FxL; 0 before any switch)")
B7_VAR(impulse_zL, 281, REAL, OUTPUT, DISCRETE, CALCULATED, "N.s", NOSTART, NOMIN, NOMAX, STATE, impulse[1], "impulse of the last mode switch on the left foot, z")
B7_VAR(impulse_MyL, 282, REAL, OUTPUT, DISCRETE, CALCULATED, "N.m.s", NOSTART, NOMIN, NOMAX, STATE, impulse[2], "angular impulse of the last mode switch on the left foot about the ankle")
B7_VAR(impulse_xR, 283, REAL, OUTPUT, DISCRETE, CALCULATED, "N.s", NOSTART, NOMIN, NOMAX, STATE, impulse[3], "impulse of the last mode switch on the right foot, x")
B7_VAR(impulse_zR, 284, REAL, OUTPUT, DISCRETE, CALCULATED, "N.s", NOSTART, NOMIN, NOMAX, STATE, impulse[4], "impulse of the last mode switch on the right foot, z")
B7_VAR(impulse_MyR, 285, REAL, OUTPUT, DISCRETE, CALCULATED, "N.m.s", NOSTART, NOMIN, NOMAX, STATE, impulse[5], "angular impulse of the last mode switch on the right foot about the ankle")

B7_VAR(solver_steps, 290, INTEGER, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, STATE, solver_steps, "accepted internal integrator steps since initialisation")
B7_VAR(solver_rejected, 291, INTEGER, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, STATE, solver_rejected, "rejected internal integrator steps since initialisation")

B7_VAR(mode_left, 292, ContactKind, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, 0, 3, STATE, sim.ct.kind[0],
       "the contact the left foot has now: none (0), flat (1), heel (2), toe (3) (equals contact_left when contact_auto is false)")
B7_VAR(mode_right, 293, ContactKind, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, 0, 3, STATE, sim.ct.kind[1],
       "the contact the right foot has now (as mode_left)")
B7_VAR(event_count, 294, INTEGER, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, NOMIN, NOMAX, STATE, event_count,
       "contact_auto: events since the start (touchdowns, lift-offs, roll-overs; the corners changing at one instant are one event)")
B7_VAR(last_event_time, 295, REAL, OUTPUT, DISCRETE, CALCULATED, "s", NOSTART, NOMIN, NOMAX, STATE, sim.last_event_time,
       "contact_auto: time of the latest event (the start time before the first)")
B7_VAR(slip_left, 300, INTEGER, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, -1, 1, STATE, out.slip[0],
       "contact_auto, Coulomb friction: 0 the left foot's touching corners stick (or the foot is free), +1 / -1 they slide forward / backward")
B7_VAR(slip_right, 301, INTEGER, OUTPUT, DISCRETE, CALCULATED, NOUNIT, NOSTART, -1, 1, STATE, out.slip[1],
       "contact_auto: the right foot's slip state (as slip_left)")
B7_VAR(vslip_left, 302, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m/s", NOSTART, NOMIN, NOMAX, STATE, out.vslip[0],
       "contact_auto: horizontal velocity of the left foot's touching corners while they slide (0 while sticking or free)")
B7_VAR(vslip_right, 303, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m/s", NOSTART, NOMIN, NOMAX, STATE, out.vslip[1],
       "contact_auto: the right foot's slip velocity (as vslip_left)")

/* ---- points of the stick figure: what a drawing needs beyond the states, the sole corners and the
 * whole-body CoM (the harness draws from the FMU alone) --------------------------------------- */
B7_VAR(xKneeL, 400, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.knee[0][0], "left knee point, x: CK the joint, RK the contact point of the two rolling arcs")
B7_VAR(zKneeL, 401, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.knee[0][1], "left knee point, z: CK the joint, RK the contact point of the two rolling arcs")
B7_VAR(xKneeR, 402, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.knee[1][0], "right knee point, x: CK the joint, RK the contact point of the two rolling arcs")
B7_VAR(zKneeR, 403, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.knee[1][1], "right knee point, z: CK the joint, RK the contact point of the two rolling arcs")
B7_VAR(xAnkleL, 404, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.ankle[0][0], "left ankle joint, x")
B7_VAR(zAnkleL, 405, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.ankle[0][1], "left ankle joint, z")
B7_VAR(xAnkleR, 406, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.ankle[1][0], "right ankle joint, x")
B7_VAR(zAnkleR, 407, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.ankle[1][1], "right ankle joint, z")
B7_VAR(xCoMFootL, 408, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_foot[0][0], "centre of mass of the left foot, x")
B7_VAR(zCoMFootL, 409, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_foot[0][1], "centre of mass of the left foot, z")
B7_VAR(xCoMFootR, 410, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_foot[1][0], "centre of mass of the right foot, x")
B7_VAR(zCoMFootR, 411, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_foot[1][1], "centre of mass of the right foot, z")
B7_VAR(xCoMShinL, 412, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_shin[0][0], "centre of mass of the left shin, x")
B7_VAR(zCoMShinL, 413, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_shin[0][1], "centre of mass of the left shin, z")
B7_VAR(xCoMShinR, 414, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_shin[1][0], "centre of mass of the right shin, x")
B7_VAR(zCoMShinR, 415, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_shin[1][1], "centre of mass of the right shin, z")
B7_VAR(xCoMThighL, 416, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_thigh[0][0], "centre of mass of the left thigh, x")
B7_VAR(zCoMThighL, 417, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_thigh[0][1], "centre of mass of the left thigh, z")
B7_VAR(xCoMThighR, 418, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_thigh[1][0], "centre of mass of the right thigh, x")
B7_VAR(zCoMThighR, 419, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_thigh[1][1], "centre of mass of the right thigh, z")
B7_VAR(xCoMTrunk, 420, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_trunk[0], "centre of mass of the trunk, x (s3 above the hip along the trunk)")
B7_VAR(zCoMTrunk, 421, REAL, OUTPUT, CONTINUOUS, CALCULATED, "m", NOSTART, NOMIN, NOMAX, STATE, out.kin.com_trunk[1], "centre of mass of the trunk, z (s3 above the hip along the trunk)")

#undef B7_ENUM
#undef B7_ITEM
#undef B7_UNIT
#undef B7_VAR
#undef B7_STATE
