/*
 * biped7: dynamic model of the 7-body planar biped of Hobon, Lakbakbi Elyaaqoubi and Abba,
 * "Modeling of Rolling Knee Biped Robot" (2013), for both knee designs (CK: revolute knees,
 * RK: rolling knees driven through a bar) and every foot/ground contact.
 *
 * Physics core: C99, libc/libm only, no FMI, no globals, no allocation. Every function is
 * reentrant: constants live in a b7_model (built once by b7_model_init), everything that
 * changes lives in the caller's arrays or in a b7_sim.
 *
 * Coordinates X = [q0 q1 q2 q3 q4 q5 q6 xH zH] (rad, m): q0/q5 left/right foot from the
 * horizontal, q1/q4 shins and q2/q3 thighs from the downward vertical, q6 trunk from the upward
 * vertical, (xH, zH) the hip. x forward, z up, ground z = 0, angles counter-clockwise.
 * Equation of motion (the seed's eq. 1 with contacts):
 *     D(X) X'' + H(X, X') + Q(X) = B Gamma + A_cL^T F_L + A_cR^T F_R,   A_c X'' + A_c' X' = 0.
 * Matrices are row-major: D[9*i + j] is D_(i+1)(j+1) in the seed's 1-based names.
 */
#ifndef BIPED7_H
#define BIPED7_H

#include <limits.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define B7_NX 9         /* generalised coordinates */
#define B7_NU 6         /* joint torques Gamma1..Gamma6 */
#define B7_MAXROWS 6    /* contact rows: at most 3 per foot */
#define B7_REASON_LEN 512

typedef enum { B7_CK = 1, B7_RK = 2 } b7_knee;
typedef enum { B7_NONE = 0, B7_FLAT = 1, B7_HEEL = 2, B7_TOE = 3 } b7_contact;
enum { B7_LEFT = 0, B7_RIGHT = 1 };

typedef enum {
    B7_OK = 0,
    B7_ERR_PARAM = 1,     /* a parameter is out of its range */
    B7_ERR_INPUT = 2,     /* a state or input is NaN/Inf, or an argument is out of range */
    B7_ERR_SINGULAR = 3,  /* the constrained dynamics have no (unique) solution */
    B7_ERR_CONTACT = 4,   /* a contact cannot be made or held (off the ground, no convergence) */
    B7_ERR_STEP = 5       /* the integrator could not meet its tolerance */
} b7_status;

/* Physical parameters, SI units (names and defaults as in shared/INTERFACE.md). */
typedef struct {
    double m0, I0, sx, sz, hp, lp, Lp;   /* foot: mass, inertia at CoM, CoM offset fwd/down from ankle, ankle height, heel behind ankle, sole length */
    double m1, I1, l1, s1;               /* shin: mass, inertia, length, CoM distance from the knee */
    double m2, I2, l2, s2;               /* thigh: mass, inertia, length, CoM distance from the hip */
    double m3, I3, s3;                   /* trunk: mass, inertia, CoM height above the hip */
    double r1, r2;                       /* RK rolling radii of shin and thigh (ignored for CK) */
    double g;                            /* gravity */
    double mu;                           /* friction coefficient (contact validity only) */
} b7_params;

/* Model constants: the parameters and the sub-expressions of model_spec section 3.
 * CK is stored as RK with r1 = r2 = 0 (model_spec section 2: D, H, Q and A_c of CK are those of
 * RK at r = 0), except for the knee transmission c of B. */
typedef struct {
    b7_knee knee;
    b7_params p;
    double M;            /* total mass */
    double J0, J3;       /* foot inertia about the ankle, trunk inertia about the hip */
    double lp1;          /* toe ahead of the ankle, Lp - lp */
    double r1, r2;       /* effective rolling radii: p.r1, p.r2 for RK, 0 for CK */
    double l1p, l2p;     /* l1' = l1 - r1, l2' = l2 - r2 */
    double rho;          /* r1 + r2 */
    double w1, w2;       /* gamma = w1 q_shin + w2 q_thigh (r1/rho, r2/rho; CK: 1, 0) */
    double c;            /* knee transmission in B: r1/(r1 + r2) for RK, 1 for CK */
    double mk;           /* mass below the knee, m0 + m1 */
    double b1, b2;       /* first moments (CK: a1, a2) */
    double K1, K2;       /* inertias (CK: J1, J2) */
    double B[B7_NX * B7_NU];  /* input matrix, row-major (b7_input_matrix) */
} b7_model;

/* ---- parameters and model ---------------------------------------------------------------- */
void b7_params_default(b7_params *p);
/* Checks every parameter; on failure writes "parameter <name> = <value>: <why>" into reason. */
b7_status b7_params_check(b7_knee knee, const b7_params *p, char *reason, size_t reason_len);
b7_status b7_model_init(b7_model *m, b7_knee knee, const b7_params *p, char *reason, size_t reason_len);
/* The default start of INTERFACE.md: double support, straight legs apart, feet flat, at rest. */
void b7_default_state(const b7_model *m, double X[B7_NX], double Xd[B7_NX]);
const char *b7_contact_name(b7_contact k);
const char *b7_knee_name(b7_knee k);

/* ---- the paper's matrices ---------------------------------------------------------------- */
/* D (9x9, row-major), H (9), Q (9). Any output pointer may be NULL. One evaluation of the
 * trigonometry serves all three. */
void b7_dynamics_terms(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                       double D[B7_NX * B7_NX], double H[B7_NX], double Q[B7_NX]);
/* B (9x6, row-major): B = (d th / d X)^T, constant. */
void b7_input_matrix(const b7_model *m, double B[B7_NX * B7_NU]);

/* Contact rows of one foot: flat (ankle x, ankle z, foot angle), heel or toe (point x, z).
 * A (rows x 9, row-major) = d c/dX, adot = A_c' X' (the velocity-product part of c''), c = the
 * constrained coordinates themselves. Returns the number of rows (0, 2 or 3); NULL outputs skipped. */
int b7_contact_rows(const b7_model *m, int foot, b7_contact kind, const double X[B7_NX],
                    const double Xd[B7_NX], double *A, double *adot, double *c);

/* ---- kinematics -------------------------------------------------------------------------- */
typedef struct {
    double hip[2];
    double knee[2][2];      /* [foot][x,z]; RK: the rolling contact point of the two arcs */
    double ankle[2][2], heel[2][2], toe[2][2];
    double com_foot[2][2], com_shin[2][2], com_thigh[2][2], com_trunk[2];
    double com[2];          /* whole-body centre of mass */
    double vcom[2];         /* its velocity */
    double th[B7_NU], dth[B7_NU];   /* actuator coordinates th1..th6 and rates */
    double Ekin, Epot;      /* X'^T D X' / 2 and g M zCoM */
} b7_kinematics;
void b7_kinematics_eval(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], b7_kinematics *k);

/* ---- constrained forward dynamics --------------------------------------------------------- */
typedef struct {
    double Xdd[B7_NX];
    double F[B7_MAXROWS];   /* FxL FzL MyL FxR FzR MyR (heel/toe: My = 0; no contact: 0) */
    int nrows;              /* active contact rows */
    int rank;               /* rank of the stacked A_c */
    int redundant;          /* 1: rows dependent, F is the minimum-norm multiplier (not unique) */
} b7_fd_result;
b7_status b7_forward_dynamics(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                              const double Gamma[B7_NU], b7_contact left, b7_contact right,
                              b7_fd_result *out, char *reason, size_t reason_len);

/* ---- inverse dynamics ------------------------------------------------------------------- */
typedef struct {
    double Gamma[B7_NU];    /* torques; least Euclidean norm where not unique */
    double F[B7_MAXROWS];   /* contact wrenches at those torques (layout of b7_fd_result.F) */
    double residual[B7_NX]; /* X''(Gamma) - X''_wanted: the part no torque can produce */
    int torque_rank;        /* rank of the torque-to-acceleration map in this mode */
    int unique;             /* 1 if the torques are unique */
} b7_id_result;
/* The torques that produce X'' (consistent with the contacts) at (X, X'): those that minimise
 * the kinetic-metric norm of the acceleration error (X''(G) - X'')^T D (X''(G) - X''), and of
 * these the least |Gamma|. */
b7_status b7_inverse_dynamics(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                              const double Xdd[B7_NX], b7_contact left, b7_contact right,
                              b7_id_result *out, char *reason, size_t reason_len);

/* ---- impact and projection ---------------------------------------------------------------- */
/* Plastic impact onto the contact set (left, right): Xd_plus = the D-metric projection of Xd_minus
 * onto A_c Xd = 0, impulse = the multipliers (N.s, N.m.s; layout of F). Xd_plus may alias Xd_minus. */
b7_status b7_impact(const b7_model *m, const double X[B7_NX], const double Xd_minus[B7_NX],
                    b7_contact left, b7_contact right, double Xd_plus[B7_NX],
                    double impulse[B7_MAXROWS], char *reason, size_t reason_len);

/* Where an active contact is held: anchor_x is the x of the ankle (flat) or of the contact point
 * (heel, toe); the targets are z = hp and foot angle 0 (flat) or z = 0 (heel, toe). */
/* slip (contact_auto, Coulomb friction, biped7_contact.c): 0 the foot's touching corners stick (all the
 * kind's rows), +1 / -1 they slide forward / backward: the x row is dropped (anchor_x then follows the
 * foot) and the friction force Fx = -slip mu Fz acts at the sole. contact_auto off: always 0. */
typedef struct { b7_contact kind[2]; double anchor_x[2]; int slip[2]; } b7_contacts;
/* Largest violation of the active contacts (m, rad). */
double b7_constraint_error(const b7_model *m, const double X[B7_NX], const b7_contacts *ct);
/* Moves X (D-metric least change, Gauss-Newton) onto the contacts, to |error| <= tol. */
b7_status b7_project_position(const b7_model *m, double X[B7_NX], const b7_contacts *ct, double tol,
                              char *reason, size_t reason_len);

/* Centre of pressure of a foot on the ground from its wrench (F of one foot): flat:
 * x = ankle x + (M - ankle z * Fx)/Fz; heel/toe: the point's x. Returns 0 if Fz <= 0 (no CoP;
 * *x is then the ankle's or the point's x). */
int b7_center_of_pressure(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind,
                          const double F_foot[3], double *x);
/* The contact is physically possible: Fz >= 0, |Fx| <= mu Fz, CoP on the sole (flat). */
int b7_contact_ok(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind, const double F_foot[3]);

/* Physical range of every parameter (b7_params_check; README_FMU.md, "Limits"; the FMU's variable table
 * declares them as min/max): wide enough for any walking robot
 * from a toy to a heavy exoskeleton, narrow enough that the model's numbers stay far from overflow
 * and D stays numerically positive definite, so that a value outside is named here and never shows
 * up later as a derived NaN or a singular matrix. */
#define B7_MASS_MIN 1e-6      /* kg */
#define B7_MASS_MAX 1e4
#define B7_LEN_MIN 1e-6       /* m: lengths and CoM distances that must be > 0 */
#define B7_LEN_MAX 10.0       /* m: every length, offset and radius */
#define B7_INERTIA_MAX 1e4    /* kg m^2 */
#define B7_G_MAX 100.0        /* m/s^2 */
#define B7_MU_MAX 100.0
#define B7_J0_MIN 1e-12       /* kg m^2: the foot's inertia about the ankle, I0 + m0 (sx^2 + sz^2) */

/* Accepted ranges of the solver options (b7_sim_options_check; the FMU's variable table declares them
 * as min/max), inclusive. */
#define B7_MIN_TOLERANCE 1e-14  /* solver_tolerance */
#define B7_MAX_TOLERANCE 1e-2
#define B7_MAX_MAX_STEP 1.0     /* solver_max_step, s (B7_MIN_MAX_STEP below) */
#define B7_MIN_GROUND_TOL 1e-12 /* contact_tolerance, m: above the projection's 1e-13 */
#define B7_MAX_GROUND_TOL 1.0
#define B7_MIN_EVENT_TOL 1e-15  /* event_tolerance, s */
#define B7_MAX_EVENT_TOL 1e-3

/* ---- simulation ------------------------------------------------------------------------- */
typedef struct {
    double tolerance;  /* DOPRI5 local error tolerance, relative and absolute (default 1e-10) */
    double max_step;   /* largest internal step, s (default 1e-3) */
    double ground_tol; /* a contact added must be on the ground within this, m (default 1e-6) */
    double event_tol;  /* contact_auto: events located to within this, s (default 1e-10) */
    int contact_auto;  /* 1: the contacts are decided by the rules of biped7_contact.c (default 0) */
} b7_sim_options;

/* Work bound of one b7_sim_step call (issue 10): at most B7_MAX_STEPS_PER_CALL internal steps
 * (accepted + rejected); a communication step longer than B7_MAX_STEPS_PER_CALL * max_step is
 * refused up front. At most B7_MAX_EVENTS_PER_CALL contact events per call, and at most
 * B7_MAX_CLOSE_EVENTS consecutive events each closer than 10 event_tol to the previous one (a
 * cascade that does not end): both are an error naming foot, corner, time and count. */
#define B7_MAX_STEPS_PER_CALL 100000L
#define B7_MAX_EVENTS_PER_CALL 1000
#define B7_MAX_CLOSE_EVENTS 8
#define B7_MIN_MAX_STEP 1e-9    /* smallest solver_max_step accepted, s */
void b7_sim_options_default(b7_sim_options *o);
/* Rejects an option out of its range, naming it (solver_tolerance, solver_max_step, contact_tolerance). */
b7_status b7_sim_options_check(const b7_sim_options *o, char *reason, size_t reason_len);

/* The sole corners (automatic contact, biped7_contact.c): index c 0 heel, 1 toe; 2 foot + c overall. */
enum { B7_CORNER_HEEL = 0, B7_CORNER_TOE = 1, B7_NCORNERS = 4 };
/* Integrator state: X, X', the held torques and the contacts with their anchors. */
typedef struct {
    double t;
    double X[B7_NX], Xd[B7_NX];
    double Gamma[B7_NU];
    b7_contacts ct;
    double h;                   /* last accepted internal step (warm start) */
    long n_steps, n_rejected, n_eval;   /* accepted, rejected internal steps; forward dynamics evaluated */
    /* contact_auto bookkeeping */
    long event_count;           /* events since the start */
    double last_event_time;     /* time of the latest event (start time before the first) */
    double impulse[B7_MAXROWS]; /* impulses of the latest impact (layout of F) */
    double ind[B7_NCORNERS];   /* event indicators at the end of the last call (with its torques) */
    int ind_valid;              /* ind may serve as the start values of the next call */
    /* The forward dynamics at (fd_X, fd_Xd, fd_Gamma) in mode fd_kind, kept while those are the
     * state's (b7_sim_forward_dynamics): the last DOPRI5 stage of a step whose end state no projection
     * moved is the first stage of the next step and the outputs' dynamics (bit-identical reuse). A
     * cache only: fd_valid = 0 is always correct (a restored FMU state clears it). */
    b7_fd_result fd;
    double fd_X[B7_NX], fd_Xd[B7_NX], fd_Gamma[B7_NU];
    int fd_kind[2];
    int fd_valid;
} b7_sim;

/* Outputs at the current state (INTERFACE.md "Outputs"). */
typedef struct {
    b7_fd_result fd;
    b7_kinematics kin;
    double xCoP[2];
    int cop_defined[2];
    int contact_ok[2];
    double constraint_error;
    int slip[2];            /* the feet's slip state (b7_contacts.slip) */
    double vslip[2];        /* horizontal velocity of a foot's touching corners, m/s (0 while sticking or free) */
} b7_outputs;

/* Starts at (X, Xd) with the given contacts: positions projected onto the ground (least change in
 * the D metric, so a light foot turns before the body moves), velocities onto the contacts; the
 * torques start at zero. *correction (may be NULL) receives the largest position change made. */
b7_status b7_sim_init(const b7_model *m, b7_sim *s, const b7_sim_options *o, double t0,
                      const double X[B7_NX], const double Xd[B7_NX], b7_contact left, b7_contact right,
                      double *correction, char *reason, size_t reason_len);
/* Mode switch: an added contact must stand within o->ground_tol of the ground, is anchored there
 * and the plastic impact map is applied (impulse written, layout of F, may be NULL). */
b7_status b7_sim_set_contacts(const b7_model *m, b7_sim *s, const b7_sim_options *o,
                              b7_contact left, b7_contact right, double impulse[B7_MAXROWS],
                              char *reason, size_t reason_len);
/* Integrates over [t, t + h] with the torques held at s->Gamma. On error s is left unchanged; on
 * success s->fd holds the forward dynamics at the new state (b7_sim_forward_dynamics reads them). */
b7_status b7_sim_step(const b7_model *m, b7_sim *s, const b7_sim_options *o, double h,
                      char *reason, size_t reason_len);
/* The outputs at s (the forward dynamics from s's cache when it holds them). */
b7_status b7_sim_outputs(const b7_model *m, const b7_sim *s, b7_outputs *out, char *reason, size_t reason_len);
/* The integrator's own bookkeeping of s (what no state variable shows), for a state restored from
 * outside: event_count in [0, B7_EVENT_COUNT_MAX], last_event_time finite and not after s->t, the
 * impulses finite, ind_valid 0 or 1, the stored event indicators finite, and those of the free
 * corners (their heights) within o->ground_tol of the state's; with integrated set (a state of
 * b7_sim_step, not one an outside solver integrated) and o->contact_auto, the check of a start
 * (b7_sim_init): no corner more than o->ground_tol below the ground. The forward dynamics cache is
 * cleared (never trusted). */
b7_status b7_sim_check_restored(const b7_model *m, b7_sim *s, const b7_sim_options *o, int integrated, char *reason,
                                size_t reason_len);
/* The largest event_count a restored state may hold: half the range of the counter, so that no run
 * from a restored state overflows it (at most B7_MAX_EVENTS_PER_CALL events per call; with a 64-bit
 * long, 4.6e18 events). */
#define B7_EVENT_COUNT_MAX (LONG_MAX / 2)
/* b7_forward_dynamics at s's state, torques and mode: from s's cache when it holds that evaluation
 * (after a step in flight, always), else evaluated and cached in s. */
b7_status b7_sim_forward_dynamics(const b7_model *m, b7_sim *s, b7_fd_result *out, char *reason, size_t reason_len);

/* ---- automatic contact (biped7_contact.c) ------------------------------------------------ */
/* A foot's mode is its set of active sole corners: flat = heel + toe, heel, toe, none (corner and
 * indicator index 2 foot + c, B7_NCORNERS above). */
#define B7_TOUCH_TOL 1e-9   /* m: at an event, a corner this close to the ground touches it */

/* Heights z (m) and, if Xd is given, vertical velocities vz (m/s) of the four corners. */
void b7_corners(const b7_model *m, const double X[B7_NX], const double *Xd, double z[B7_NCORNERS],
                double *vz);
/* Normal forces (N) of the active corners of a foot from its wrench (Fx, Fz, My): heel, toe: Fz;
 * flat: the statics of the sole, Nh + Nt = Fz, moments about the ankle; inactive corners 0. */
void b7_corner_forces(const b7_model *m, const double X[B7_NX], int foot, b7_contact kind,
                      const double F_foot[3], double N[2]);
/* Event indicators z[2 foot + c]: the height (m) of a free corner, the normal force (N) of an
 * active one, from the wrenches F (layout of b7_fd_result.F) of the current mode. An event is an
 * indicator turning negative. */
void b7_event_indicators_F(const b7_model *m, const double X[B7_NX], const b7_contacts *ct,
                           const double F[B7_MAXROWS], double z[B7_NCORNERS]);
/* The same from the state and torques (one forward dynamics in the current mode). */
b7_status b7_event_indicators(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                              const double Gamma[B7_NU], const b7_contacts *ct, double z[B7_NCORNERS],
                              char *reason, size_t reason_len);

/* ---- Coulomb friction (contact_auto) ---------------------------------------------------------- */
/* Indicators of the feet's friction events, index 2 (one per foot, after the four corners): a sticking
 * foot in contact mu Fz - |Fx| (N; slip onset when it turns negative), a sliding one slip * vslip
 * (m/s; stick when it reaches 0), a free foot 1. */
#define B7_NFRICTION 2
#define B7_SLIP_TOL 1e-9    /* m/s: a foot that starts to slide this slowly sticks once it goes this much backwards */
#define B7_NIND (B7_NCORNERS + B7_NFRICTION)
/* Horizontal velocity of the touching corners of each foot in its contact kind (the ankle's for flat,
 * where heel and toe share it; 0 for a free foot). */
void b7_slip_velocity(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                      double v[2]);
void b7_friction_indicators(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                            const double F[B7_MAXROWS], double g[B7_NFRICTION]);
/* The constrained forward dynamics of the contacts ct with their slip states: b7_forward_dynamics when
 * no foot slides (bit for bit); else the sliding feet's x rows dropped and their friction -slip mu Fz
 * applied at the sole (a non-symmetric KKT system, linear in the multipliers). F in the layout of
 * b7_fd_result (a sliding foot's Fx is its friction force, My includes its moment). */
b7_status b7_forward_dynamics_ct(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                 const double Gamma[B7_NU], const b7_contacts *ct, b7_fd_result *out,
                                 char *reason, size_t reason_len);
/* Onto the contacts ct: positions (a sliding foot's anchor moved to where it is, so only its normal
 * rows pull), then velocities: the plastic impact map b7_impact when no foot slides, else the D-metric
 * projection onto the kept rows (the slip velocity stays). ct->anchor_x of sliding feet updated. */
b7_status b7_project_ct(const b7_model *m, double X[B7_NX], double Xd[B7_NX], b7_contacts *ct, double tol,
                        char *reason, size_t reason_len);

/* What happened at one event instant, corner by corner. */
typedef enum { B7_EV_NONE = 0, B7_EV_TOUCHDOWN = 1, B7_EV_LIFTOFF = 2 } b7_event_kind;
typedef struct {
    double t;
    b7_contact before[2], after[2];     /* modes before and after */
    b7_event_kind what[B7_NCORNERS];    /* per corner: touchdown, lift-off or nothing */
    double impulse_n[B7_NCORNERS];      /* normal impulse of each corner in the impact (N.s) */
    double impulse[B7_MAXROWS];         /* the impact's impulses (layout of F) */
    int impact;                         /* an impact was applied */
    int policy;                         /* 0 well posed; else B7_POLICY_* (an ill-posed case resolved) */
    int policy_corner;                  /* the corner (2 foot + c) the policy concerned */
    double Ekin_before, Ekin_after;
    int slip_before[2], slip_after[2];  /* the feet's slip states (b7_contacts.slip) before and after */
} b7_event;
enum {
    B7_POLICY_FORCES_SEVERAL = 1,   /* several consistent modes: the deterministic choice was made */
    B7_POLICY_FORCES_NONE = 2,      /* no consistent mode: the pull-free mode nearest consistency */
    B7_POLICY_IMPACT_SEVERAL = 3,   /* several consistent impact sets: the largest */
    B7_POLICY_IMPACT_NONE = 4,      /* no consistent impact set: sequential pull-free impacts */
    B7_POLICY_ZENO = 5              /* the Zeno rule: corners the impact would leave slowly are held (B7_ZENO_VELOCITY) */
};
/* The Zeno rule's parameter (biped7_contact.c, zeno_hold): a touching corner that an impact leaves
 * with an upward velocity below this is held in the impact (m/s). */
#define B7_ZENO_VELOCITY 1e-3
const char *b7_policy_text(int policy);

/* At an event (or at the start): the unilateral plastic impact on the touching corners (if any
 * approaches the ground), then the new consistent mode (the complementarity problem of the
 * normal forces, by enumeration), the new corners anchored where they touch, X and Xd projected
 * onto the new mode. trigger: mask (bit 2 foot + c) of the indicators whose crossing located
 * this event (0 at the start): a triggered free corner touches, a triggered active corner's
 * force counts as negative (the state is at the crossing, where its sign is round-off).
 * ct, X, Xd updated in place; ev (may be NULL) says what happened. */
b7_status b7_contact_resolve(const b7_model *m, double t, double X[B7_NX], double Xd[B7_NX],
                             const double Gamma[B7_NU], b7_contacts *ct, int trigger, b7_event *ev,
                             char *reason, size_t reason_len);

/* ---- Model Exchange (the importer integrates; fmu_src/biped7_fmu.c) ------------------------ */
/* Baumgarte stabilisation of the active rows of the mode ct, for an integrator that does not
 * project: the rows obey  c'' + alpha c' + beta (c - c*) = 0  instead of c'' = 0 (alpha 1/s, beta
 * 1/s2, both >= 0; c - c* the residuals of b7_constraint_error). Applied to a result of
 * b7_forward_dynamics at (X, Xd) in that mode: X'' changes by the least D-norm change,
 * D^-1 A^T mu with (A D^-1 A^T) mu = -(alpha c' + beta (c - c*)), and mu is added to the
 * multipliers F; dependent rows (redundant contacts) take mu = 0. On the manifold (c = c*,
 * c' = 0) out is left as it is, bit for bit. */
b7_status b7_baumgarte_apply(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const b7_contacts *ct,
                             double alpha, double beta, b7_fd_result *out, char *reason, size_t reason_len);
/* b7_forward_dynamics in the mode ct followed by b7_baumgarte_apply. */
b7_status b7_forward_dynamics_stabilized(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                         const double Gamma[B7_NU], const b7_contacts *ct, double alpha, double beta,
                                         b7_fd_result *out, char *reason, size_t reason_len);
/* The thresholds the event indicators are measured from (indicator = b7_event_indicators - thr),
 * the integrator's rule of b7_sim_step_events: a free corner that rests within B7_TOUCH_TOL of
 * the ground (just released) touches down when it goes B7_TOUCH_TOL below where it is (and below
 * 0): thr = min(z, 0) - B7_TOUCH_TOL; 0 for every other corner; likewise a sliding foot whose slip
 * velocity is within B7_SLIP_TOL of 0 (Xd given; NULL: friction thresholds 0). at_event 1: set them
 * (after an event, at the start); 0: after an integrator step, only clear those that have risen clear
 * (the indicator keeps its sign). thr has B7_NIND entries (corners, then the feet's friction). */
void b7_event_thresholds(const b7_model *m, const double X[B7_NX], const double *Xd, const b7_contacts *ct, int at_event,
                         double thr[B7_NIND]);
/* The indicators g (thresholds subtracted) that trigger an event at this instant, as a mask for
 * b7_contact_resolve: g <= B7_TOUCH_TOL of a free corner, g <= the mode selection's force
 * tolerance (1e-10 M g) of an active one (an importer's root finder may stop a hair before the
 * crossing); friction (bits 4, 5): a sticking foot's mu Fz - |Fx| <= that force tolerance, a sliding
 * foot's slip * vslip <= B7_SLIP_TOL / 2. */
int b7_event_trigger(const b7_model *m, const b7_contacts *ct, const double g[B7_NIND]);
/* All B7_NIND indicators (the corners', then the feet's friction indicators) at (X, Xd, Gamma) in ct. */
b7_status b7_event_indicators_all(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                  const double Gamma[B7_NU], const b7_contacts *ct, double g[B7_NIND],
                                  char *reason, size_t reason_len);

/* The events of one b7_sim_step_events call (in time order; n_lost counts those beyond cap). */
typedef struct {
    int n, n_lost;
    b7_event ev[64];
} b7_event_log;
/* b7_sim_step with the events recorded (log may be NULL). b7_sim_step = this with NULL. */
b7_status b7_sim_step_events(const b7_model *m, b7_sim *s, const b7_sim_options *o, double h,
                             b7_event_log *log, char *reason, size_t reason_len);

/* sizeof of the public structs, in the order b7_params, b7_model, b7_kinematics, b7_fd_result,
 * b7_id_result, b7_contacts, b7_sim_options, b7_sim, b7_outputs: lets a binding check its mirrors. */
void b7_struct_sizes(size_t sizes[9]);

/* ---- limits (README_FMU.md, "Limits") --------------------------------------------------- */
#define B7_MAX_COORD 1e6    /* |q_i| rad, |xH|, |zH| m: every state entering the model (start, mode switch,
                               projection, a restored FMU state) */
#define B7_MAX_RATE 1e4     /* |dq_i| rad/s, |dxH|, |dzH| m/s */
/* X (and Xd if not NULL) finite and within the limits above; the reason names the coordinate. */
b7_status b7_state_check(const double X[B7_NX], const double *Xd, char *reason, size_t reason_len);


/* ---- exact derivatives (biped7_derivatives.c) ------------------------------------------- */
/* Exact to round-off, no finite differences: the term functions are polynomials in the trigonometry
 * (see the file comment), differentiated by an exact central stencil along the chain-rule line, and
 * the KKT system of the mode differentiated analytically. Bad input (NaN, bad mode) is named.
 * Directional derivative of the constrained forward dynamics of mode (left, right) at (X, Xd, Gamma)
 * along (dX, dXd, dGamma): dXdd (9) and dF (6, layout of b7_fd_result.F); NULL outputs skipped.
 * Redundant contacts: dXdd unique; dF the minimum-norm solution of the differentiated KKT system. */
b7_status b7_forward_dynamics_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                  const double Gamma[B7_NU], b7_contact left, b7_contact right,
                                  const double dX[B7_NX], const double dXd[B7_NX], const double dGamma[B7_NU],
                                  double dXdd[B7_NX], double dF[B7_MAXROWS], char *reason, size_t reason_len);
/* Full Jacobians, row-major: dXdd_dX, dXdd_dXd (9x9), dXdd_dGamma (9x6), dF_dX, dF_dXd (6x9),
 * dF_dGamma (6x6); NULL skipped. One factorisation serves every column. */
b7_status b7_forward_dynamics_jac(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                  const double Gamma[B7_NU], b7_contact left, b7_contact right,
                                  double *dXdd_dX, double *dXdd_dXd, double *dXdd_dGamma,
                                  double *dF_dX, double *dF_dXd, double *dF_dGamma,
                                  char *reason, size_t reason_len);
/* Directional derivatives of D, H, Q along (dX, dXd) by the central stencil of npoints (2, 4, 6 or 8;
 * exact for polynomials of degree <= npoints: 6 is what the functions above use; the others let a
 * test check the degree claim). NULL outputs skipped. */
b7_status b7_dynamics_terms_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                                const double dX[B7_NX], const double dXd[B7_NX], int npoints,
                                double dD[B7_NX * B7_NX], double dH[B7_NX], double dQ[B7_NX],
                                char *reason, size_t reason_len);
/* Directional derivatives of b7_contact_rows' A, adot, c (Xd, dXd may be NULL: zero). Returns the rows. */
int b7_contact_rows_dir(const b7_model *m, int foot, b7_contact kind, const double X[B7_NX],
                        const double Xd[B7_NX], const double dX[B7_NX], const double dXd[B7_NX],
                        double *dA, double *dadot, double *dc);
/* Directional derivative of every field of b7_kinematics_eval along (dX, dXd), written into dk. */
b7_status b7_kinematics_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX],
                            const double dX[B7_NX], const double dXd[B7_NX], b7_kinematics *dk,
                            char *reason, size_t reason_len);

/* Directional derivative of every continuous output of b7_sim_outputs at (X, Xd, Gamma) in the mode and
 * anchors ct, written into d: fd.Xdd, fd.F, kin, xCoP, constraint_error (of its largest row; the integer
 * fields of d->fd are the mode's counts, cop_defined the mode's, contact_ok 0), and of the event
 * indicators of b7_event_indicators_F into dind (may be NULL). alpha, beta > 0: of the Baumgarte-
 * stabilised dynamics (b7_forward_dynamics_stabilized, Model Exchange); 0, 0: of b7_forward_dynamics. */
b7_status b7_outputs_dir(const b7_model *m, const double X[B7_NX], const double Xd[B7_NX], const double Gamma[B7_NU],
                         const b7_contacts *ct, double alpha, double beta, const double dX[B7_NX], const double dXd[B7_NX],
                         const double dGamma[B7_NU], b7_outputs *d, double dind[B7_NCORNERS],
                         char *reason, size_t reason_len);

/* ==== gait optimiser (biped7_gait_derivatives.c; issue 16) ================================== */
/* The stance-flat point of a gait (left foot flat, ankle at (0, hp), q0 = 0) from the independent
 * coordinates p = q1..q6, p', p'': out = X (9), X' (9), X'' (9), Gamma (6), F (3: FxL FzL MyL), the
 * right heel (x, z), toe (x, z), heel velocity, toe velocity (8): B7_GAIT_NV values. jac (may be
 * NULL): their Jacobian (B7_GAIT_NV x 18, row-major) with respect to (p, p', p''), exact to
 * round-off; the corner velocities' rows only when corner_rates != 0 (else zero). */
#define B7_GAIT_NV 44
b7_status b7_gait_point(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                        int corner_rates, double out[B7_GAIT_NV], double *jac, char *reason, size_t reason_len);
/* b7_gait_point at n points in one call (P, dP, ddP n x 6; out n x B7_GAIT_NV; jac n x B7_GAIT_NV x 18
 * or NULL); corner_rates 0 none, 1 all, 2 the last point only. */
b7_status b7_gait_points(const b7_model *m, int n, const double *P, const double *dP, const double *ddP,
                         int corner_rates, double *out, double *jac, char *reason, size_t reason_len);
/* The Hessian (n x 18 x 18) in (p, p', p'') of nu_i . values_i at each point (nu n x B7_GAIT_NV),
 * corner velocities excluded: the (p, .) columns forward differences (step h) of the exact Jacobian,
 * the (p', p') block exact second differences (V is quadratic in p'), the p'' blocks from linearity. */
b7_status b7_gait_hessian(const b7_model *m, int n, const double *P, const double *dP, const double *ddP,
                          const double *nu, double h, double *H, char *reason, size_t reason_len);
/* The touchdown rows of a gait at its end point (p, p', p'' as b7_gait_point; the right foot about
 * to land flat), unscaled: right heel and toe -vz, -vz, vx, vx; heel and toe shares of the impulse
 * onto the right foot flat (left released); the left heel's and toe's z velocity after it; the
 * normal impulses onto the right heel alone and the toe alone; the right ankle's x and z - hp; the
 * relabelled post-impact rates on q1..q6 (18). jac (may be NULL): their exact Jacobian (18 x 18,
 * row-major) with respect to (p, p', p''). */
b7_status b7_gait_touchdown(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                            double rows[18], double *jac, char *reason, size_t reason_len);
/* The Hessian (18 x 18) in (p, p', p'') of w . rows of b7_gait_touchdown: forward differences (step h)
 * of the exact Jacobian along p; the blocks that vanish (rows linear in p' at fixed p, free of p'')
 * set to 0. */
b7_status b7_gait_touchdown_hessian(const b7_model *m, const double p[6], const double dp[6], const double ddp[6],
                                    const double w[18], double h, double *H, char *reason, size_t reason_len);
/* ==== end of the gait optimiser's block ====================================================== */

#ifdef __cplusplus
}
#endif
#endif
