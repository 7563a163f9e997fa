/* The C API of the manreg controller, for C flight stacks (the Crazyflie firmware, PX4).
 *
 * A controller is made once from a trajectory in the Crazyswarm polynomial layout and a
 * configuration; creation validates everything and reports a bad value as an error code and
 * a message naming it (no C++ exception crosses this boundary). manreg_controller_step is the
 * real-time call: it does not allocate, and a non-finite time or state writes a level hover
 * command with MANREG_STATUS_INVALID_INPUT set. The interface is double whatever the
 * library's scalar (MANREG_CONTROL_SCALAR): a float library converts at this boundary, and
 * keeps t as a float inside (pass the time since take-off, not since boot). */
#ifndef MANREG_MANREG_H
#define MANREG_MANREG_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* One trajectory piece: duration (s), then 8 ascending-power coefficients each of x, y, z
 * and yaw, in the Crazyswarm / Crazyswarm2 z-up frame (x forward, y left, z up, yaw to the
 * left), exactly a row of a uav_trajectory CSV. The controller works in NED. */
#define MANREG_CRAZYSWARM_ROW 33

typedef enum manreg_error_code {
  MANREG_OK = 0,
  MANREG_ERROR_NULL_ARGUMENT = 1,  /* a required pointer is NULL */
  MANREG_ERROR_BAD_TRAJECTORY = 2, /* the piece buffer (message names the row and value) */
  MANREG_ERROR_BAD_CONFIG = 3,     /* the configuration (message names the field and value) */
  MANREG_ERROR_OUT_OF_MEMORY = 4,
  MANREG_ERROR_INTERNAL = 5
} manreg_error_code;

typedef struct manreg_error {
  manreg_error_code code;
  char message[160]; /* "<field> = <value>: <what>", NUL-terminated, truncated if longer */
} manreg_error;

typedef enum manreg_time_source {
  MANREG_TIME_CLOCK = 0,     /* trajectory tracking: tau = t - t_start */
  MANREG_TIME_PROJECTION = 1 /* maneuver regulation: tau = pi(z) */
} manreg_time_source;

/* mu_p = a_d - kp (p - p_d) - kd (v - v_d) - ki eta, mu_psi = psi_d' - kpsi (psi - psi_d);
 * per NED axis, acceleration units. ki all zero: no integral action. */
typedef struct manreg_gains {
  double kp[3];
  double kd[3];
  double ki[3];
  double kpsi;
} manreg_gains;

typedef struct manreg_config {
  int time_source;      /* a manreg_time_source; an int, so that a bad value is defined */
  manreg_gains gains;   /* manreg_config_init: the Crazyflie Mellinger gains */
  int table_size;       /* projection table samples over the duration; 0 = auto (~2000) */
  double offset_ned[3]; /* m, added to the trajectory after the z-up to NED conversion */
  double max_gap;       /* m, largest jump allowed between consecutive pieces */
  /* Bytes of heap for the controller's model (its tables); 0: table_size as given. Else the
   * largest table (up to table_size, or the automatic ~2000 when 0) whose model fits, with
   * 16 bytes per allocation for the allocator (ManeuverModel::plan_memory). */
  size_t memory_budget;
} manreg_config;

/* Status flags of a step (several at once), the values of manreg::Status. */
#define MANREG_STATUS_THRUST_SATURATED_HIGH (1u << 0)
#define MANREG_STATUS_THRUST_SATURATED_LOW (1u << 1)
#define MANREG_STATUS_TILT_SATURATED (1u << 2)
#define MANREG_STATUS_INVALID_INPUT (1u << 3)
#define MANREG_STATUS_PROJECTION_CLAMPED (1u << 4)
#define MANREG_STATUS_PROJECTION_DEGENERATE (1u << 5)
#define MANREG_STATUS_PROJECTION_FALLBACK (1u << 6)
#define MANREG_STATUS_PROJECTION_NOT_CONVERGED (1u << 7)
#define MANREG_STATUS_INTEGRATOR_SATURATED (1u << 8)
#define MANREG_STATUS_REFERENCE_AT_REST (1u << 9)
#define MANREG_STATUS_REWIND_HELD (1u << 10)
#define MANREG_STATUS_ARRIVED (1u << 11)

/* Command indices in manreg_output.command. */
#define MANREG_THRUST 0   /* N */
#define MANREG_ROLL 1     /* rad */
#define MANREG_PITCH 2    /* rad */
#define MANREG_YAW_RATE 3 /* rad/s */

typedef struct manreg_output {
  double command[4]; /* thrust, roll, pitch, yaw rate */
  double tau;        /* s, the reference time used */
  double z_ref[7];   /* z_d(tau) = [p; v; psi], NED */
  double lyapunov;   /* ||z - z_d(tau)||_P^2 (plus the integral terms with integral action) */
  uint32_t status;   /* MANREG_STATUS_* */
} manreg_output;

typedef struct manreg_controller manreg_controller; /* opaque */

/* Fills config with the defaults: maneuver regulation, Crazyflie gains, automatic table,
 * no offset, max_gap 1e-3 m (the CSV loader's), no memory budget. */
void manreg_config_init(manreg_config* config);

/* Makes a controller for rows[0 .. row_count * MANREG_CRAZYSWARM_ROW) with config (NULL: the
 * defaults). On success *out owns the controller (allocated here, the only allocations) and
 * MANREG_OK is returned; otherwise *out is NULL and error (optional) says why. */
manreg_error_code manreg_controller_create(const double* rows, size_t row_count,
                                           const manreg_config* config, manreg_controller** out,
                                           manreg_error* error);
void manreg_controller_destroy(manreg_controller* controller); /* NULL is ignored */

/* Restarts the maneuver at t_start (the clock of tracking; the next projection is global). */
void manreg_controller_reset(manreg_controller* controller, double t_start);

/* The same, and the start-up's global projection of z (as manreg_controller_step takes it)
 * done now, at arming, outside the control task: the first step then starts warm, and the
 * task's worst step is a warm one unless the projection falls back. Returns status flags
 * (MANREG_STATUS_INVALID_INPUT for a NULL controller or z, or a non-finite z: the first step
 * then searches globally itself). */
uint32_t manreg_controller_arm(manreg_controller* controller, double t_start, const double z[7]);

/* One control step at time t (s) from the measured z = [p (m); v (m/s); psi (rad)], NED.
 * Writes out and returns out->status. No allocation, no exception. */
uint32_t manreg_controller_step(manreg_controller* controller, double t, const double z[7],
                                manreg_output* out);

/* The reference z_d(tau) = [p; v; psi] (NED) at tau (s). */
void manreg_controller_reference(const manreg_controller* controller, double tau, double z_ref[7]);

/* s: the trajectory's length in time. */
double manreg_controller_duration(const manreg_controller* controller);

#ifdef __cplusplus
}
#endif

#endif /* MANREG_MANREG_H */
