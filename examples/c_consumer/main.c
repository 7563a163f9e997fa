/* A flight stack's 100 Hz position-control task in C99 through manreg.h. The trajectory is a
 * Crazyswarm CSV read into the row buffer the firmware would receive (upload or const table);
 * the vehicle is the reduced model (attitude follows the command, thrust along the body z
 * axis) integrated at 1 kHz.
 *   controller_task FIGURE8.csv   -> exit 0 when the maneuver was flown to its end */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <manreg/manreg.h>

#define MAX_PIECES 64
#define CONTROL_HZ 100
#define PHYSICS_PER_CONTROL 10

static double rows[MAX_PIECES * MANREG_CRAZYSWARM_ROW];

/* Reads the numeric rows of a uav_trajectory CSV (33 numbers each; the header is skipped). */
static size_t read_csv(const char* path) {
  FILE* f = fopen(path, "r");
  char line[4096];
  size_t count = 0;
  if (!f) return 0;
  while (count < MAX_PIECES && fgets(line, sizeof line, f)) {
    double* row = rows + count * MANREG_CRAZYSWARM_ROW;
    char* p = line;
    int n = 0;
    while (n < MANREG_CRAZYSWARM_ROW) {
      char* end;
      row[n] = strtod(p, &end);
      if (end == p) break;
      ++n;
      p = end;
      while (*p == ',' || *p == ' ') ++p;
    }
    if (n == MANREG_CRAZYSWARM_ROW) ++count;
  }
  fclose(f);
  return count;
}

typedef struct vehicle {
  double p[3], v[3], yaw; /* NED */
} vehicle;

/* The reduced model: p'' = g e3 - (f / m) z_b(roll, pitch, yaw), yaw' = yaw rate. */
static void integrate(vehicle* x, const double command[4], double dt) {
  const double mass = 0.029, g = 9.81;
  const double f = command[MANREG_THRUST], r = command[MANREG_ROLL], q = command[MANREG_PITCH];
  const double cy = cos(x->yaw), sy = sin(x->yaw);
  const double zb[3] = {cy * sin(q) * cos(r) + sy * sin(r), sy * sin(q) * cos(r) - cy * sin(r),
                        cos(q) * cos(r)};
  for (int i = 0; i < 3; ++i) {
    const double a = (i == 2 ? g : 0.0) - f / mass * zb[i];
    x->p[i] += dt * x->v[i] + 0.5 * dt * dt * a;
    x->v[i] += dt * a;
  }
  x->yaw += dt * command[MANREG_YAW_RATE];
}

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s TRAJECTORY.csv\n", argv[0]);
    return 2;
  }
  const size_t pieces = read_csv(argv[1]);
  manreg_config config;
  manreg_config_init(&config); /* maneuver regulation, Crazyflie gains */
  config.offset_ned[2] = -1.0; /* fly the file's z = 0 at 1 m */
  manreg_controller* controller = NULL;
  manreg_error error;
  if (manreg_controller_create(rows, pieces, &config, &controller, &error) != MANREG_OK) {
    fprintf(stderr, "manreg_controller_create: %s\n", error.message);
    return 1;
  }
  const double duration = manreg_controller_duration(controller);
  vehicle x;
  double start[7];
  manreg_controller_reference(controller, 0.0, start);
  memset(&x, 0, sizeof x);
  for (int i = 0; i < 3; ++i) x.p[i] = start[i] + (i == 0 ? 0.05 : 0.0); /* 5 cm off */

  { /* arming, before the task starts: the start-up's global projection, so the first
     * control step is a warm one */
    const double z0[7] = {x.p[0], x.p[1], x.p[2], x.v[0], x.v[1], x.v[2], x.yaw};
    manreg_controller_arm(controller, 0.0, z0);
  }
  const double dt = 1.0 / CONTROL_HZ;
  manreg_output out;
  double worst_error = 0.0, tau_end = 0.0;
  unsigned invalid = 0, arrived_at = 0;
  const int steps = (int)((duration + 2.0) * CONTROL_HZ);
  for (int k = 0; k < steps; ++k) { /* the task body, once per 10 ms tick */
    const double t = k * dt;
    const double z[7] = {x.p[0], x.p[1], x.p[2], x.v[0], x.v[1], x.v[2], x.yaw};
    const uint32_t status = manreg_controller_step(controller, t, z, &out);
    if (status & MANREG_STATUS_INVALID_INPUT) ++invalid;
    if ((status & MANREG_STATUS_ARRIVED) && !arrived_at) arrived_at = (unsigned)k;
    double e2 = 0.0;
    for (int i = 0; i < 3; ++i) e2 += (z[i] - out.z_ref[i]) * (z[i] - out.z_ref[i]);
    if (k > CONTROL_HZ && sqrt(e2) > worst_error) worst_error = sqrt(e2);
    tau_end = out.tau;
    for (int j = 0; j < PHYSICS_PER_CONTROL; ++j)
      integrate(&x, out.command, dt / PHYSICS_PER_CONTROL);
  }
  manreg_controller_destroy(controller);
  printf(
      "pieces %u  duration %.3f s  steps %d at %d Hz  tau at the end %.3f s  arrived at %.2f s\n",
      (unsigned)pieces, duration, steps, CONTROL_HZ, tau_end, arrived_at * dt);
  printf("largest distance to the reference after 1 s: %.4f m  invalid steps %u\n", worst_error,
         invalid);
  return (invalid == 0 && arrived_at > 0 && tau_end >= duration - 1e-9) ? 0 : 1;
}
