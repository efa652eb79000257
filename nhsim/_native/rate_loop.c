// nhsim's rate loop inside MuJoCo's step: the torque layer that runs every physics step, evaluated
// in C so that a whole planner period advances in one mj_step(m, d, nstep) or Batch.step(nstep=...)
// call. Two laws, chosen by the block's header (H_LAW):
//
// PID, controllers.joint_pid.JointRatePID (the same operations in the same order as its torque, so
// the torques are bit for bit the Python reference's; build without FMA contraction), per channel c:
//   w     = scale_c * sum_j coef_j qvel[dof_j]            the channel's joint rate (rad/s)
//   e     = w_cmd - w
//   raw   = kp e + ki I + c_d w_cmd  [- kd (w - w_prev) / dt]
//   tau   = clip(raw, -limit, limit)
//   I    += e dt, unless raw was clipped and e pushes further into saturation
//
// GtB, controllers.linearizing.GtBLinearizing with every input driven, for a robot whose inputs are
// u = (v, omega) of a point on a free body (a planar embedding, declared as data by the robot):
//   u     = the point's speed along the body's heading and the yaw rate, read as the robot's
//           accessor reads them (heading unwrapped next to the period's start)
//   G     = the embedding of u in qvel: the free joint's linear rows (cos, sin) v + (p_y, -p_x) omega
//           (p = R offset), its angular rows R^T e_z omega, and joint rows a_j v + b_j omega
//   Gdot_u= (-sin, cos) v omega + p omega^2 on the linear rows
//   nu    = u_cmd' + K (u_cmd - u)
//   tau   = clip((G^T B)^-1 (G^T M G nu + G^T (M Gdot_u + qfrc_bias - qfrc_passive)), -limit, limit)
// with M from mj_fullM, qfrc_bias from mj_rne (the velocity stage computes it after the passive
// stage), B the channels' generalized forces through the actuators' moment arms. The Python law
// stays the reference (tested to a stated tolerance: the matrix products sum in another order).
//
// Both write ctrl through a fixed linear map of the channels' torques, ctrl_i = sum_c W_ic tau_c.
//
// Why a passive-force plugin: a controller must write ctrl after the velocity stage and before
// actuation, where mjcb_control runs; mj_passive is the plugin stage there, after every built-in
// passive force. The plugin adds no passive force. Its compute is a pure function of the state
// (mj_forward may call it any number of times); the integral and the period's statistics change
// only in advance, once per step.
//
// All configuration and state live in plugin_state (copied and reset with mjData, one block per
// simulation of a batch); a block that Python has not armed does nothing.

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define NHSIM_MAX_CHANNELS 4
#define NHSIM_MAX_TERMS 8
#define NHSIM_MAX_OUTPUTS 16
#define NHSIM_MAX_ROWS 8
#define NHSIM_MAX_MOMENTS 16

// header
enum { H_ARMED, H_CHANNELS, H_TERMS, H_OUTPUTS, H_DERIVATIVE, H_HAS_PREVIOUS, H_SATURATED, H_STEPS,
       H_LAW, H_SIZE };
enum { LAW_PID, LAW_GTB };
// per channel
enum { C_KP, C_KI, C_KD, C_DAMPING, C_LIMIT, C_COUNT_LIMIT, C_SCALE, C_TARGET, C_INTEGRAL,
       C_PREVIOUS, C_RATE, C_TAU, C_PEAK, C_PENDING, C_GAIN, C_UCMD, C_URATE, C_SIZE };
// per term (channel, dof, coef) and per output (ctrl, channel, coef, first)
enum { T_CHANNEL, T_DOF, T_COEF, T_SIZE };
enum { O_CTRL, O_CHANNEL, O_COEF, O_FIRST, O_SIZE };
// the planar embedding (GtB): free joint, body, offset and forward axis in the body frame, the
// heading at the period's start; joint rows (dof, a, b); moments (actuator, channel, force per N m)
enum { E_QPOSADR, E_DOFADR, E_BODY, E_THETA, E_OFFSET, E_FORWARD = E_OFFSET + 3, E_ROWS = E_FORWARD + 3,
       E_MOMENTS, E_SIZE };
enum { R_DOF, R_V, R_OMEGA, R_SIZE };
enum { M_ACTUATOR, M_CHANNEL, M_COEF, M_SIZE };

#define CHANNEL_ADR H_SIZE
#define TERM_ADR (CHANNEL_ADR + NHSIM_MAX_CHANNELS * C_SIZE)
#define OUTPUT_ADR (TERM_ADR + NHSIM_MAX_TERMS * T_SIZE)
#define EMBED_ADR (OUTPUT_ADR + NHSIM_MAX_OUTPUTS * O_SIZE)
#define ROW_ADR (EMBED_ADR + E_SIZE)
#define MOMENT_ADR (ROW_ADR + NHSIM_MAX_ROWS * R_SIZE)
#define STATE_SIZE (MOMENT_ADR + NHSIM_MAX_MOMENTS * M_SIZE)

static int nstate(const mjModel* m, int instance) {
  (void)m; (void)instance;
  return STATE_SIZE;
}

static int init(const mjModel* m, mjData* d, int instance) {
  (void)m; (void)d; (void)instance;
  return 0;
}

static void reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)m; (void)plugin_data; (void)instance;
  memset(plugin_state, 0, sizeof(mjtNum) * STATE_SIZE);
}

static mjtNum* block(const mjModel* m, mjData* d, int instance) {
  return d->plugin_state + m->plugin_stateadr[instance];
}

static int sign(mjtNum x) {
  return (x > 0) - (x < 0);
}

static void write_ctrl(mjData* d, const mjtNum* s) {
  int nout = (int)s[H_OUTPUTS];
  for (int j = 0; j < nout; j++) {
    const mjtNum* o = s + OUTPUT_ADR + j * O_SIZE;
    mjtNum value = o[O_COEF] * s[CHANNEL_ADR + (int)o[O_CHANNEL] * C_SIZE + C_TAU];
    int i = (int)o[O_CTRL];
    d->ctrl[i] = o[O_FIRST] != 0 ? value : d->ctrl[i] + value;
  }
}

static mjtNum clip(mjtNum x, mjtNum limit) {
  return x < -limit ? -limit : (x > limit ? limit : x);
}

static void pid_compute(const mjModel* m, mjData* d, mjtNum* s) {
  int k = (int)s[H_CHANNELS], nterm = (int)s[H_TERMS];
  int derivative = s[H_DERIVATIVE] != 0 && s[H_HAS_PREVIOUS] != 0;
  mjtNum dt = m->opt.timestep;
  mjtNum sum[NHSIM_MAX_CHANNELS];
  int started[NHSIM_MAX_CHANNELS] = {0};
  for (int j = 0; j < nterm; j++) {
    const mjtNum* t = s + TERM_ADR + j * T_SIZE;
    int c = (int)t[T_CHANNEL];
    mjtNum term = t[T_COEF] * d->qvel[(int)t[T_DOF]];
    sum[c] = started[c] ? sum[c] + term : term;
    started[c] = 1;
  }
  for (int c = 0; c < k; c++) {
    mjtNum* ch = s + CHANNEL_ADR + c * C_SIZE;
    mjtNum rate = ch[C_SCALE] * sum[c];
    mjtNum target = ch[C_TARGET];
    mjtNum error = target - rate;
    mjtNum raw = ch[C_KP] * error + ch[C_KI] * ch[C_INTEGRAL] + ch[C_DAMPING] * target;
    if (derivative) raw -= ch[C_KD] * (rate - ch[C_PREVIOUS]) / dt;
    mjtNum tau = clip(raw, ch[C_LIMIT]);
    int windup = raw != tau && sign(error) == sign(raw);
    ch[C_PENDING] = windup ? 0 : error * dt;
    ch[C_RATE] = rate;
    ch[C_TAU] = tau;
  }
}

// (3,) R(quat) v, written as nhsim.robots.ddr._rotate writes it.
static void rotate(mjtNum out[3], const mjtNum* q, const mjtNum* v) {
  mjtNum w = q[0], x = q[1], y = q[2], z = q[3], a = v[0], b = v[1], c = v[2];
  out[0] = (1 - 2 * (y * y + z * z)) * a + 2 * (x * y - w * z) * b + 2 * (x * z + w * y) * c;
  out[1] = 2 * (x * y + w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - w * x) * c;
  out[2] = 2 * (x * z - w * y) * a + 2 * (y * z + w * x) * b + (1 - 2 * (x * x + y * y)) * c;
}

static void gtb_compute(const mjModel* m, mjData* d, mjtNum* s) {
  const mjtNum* e = s + EMBED_ADR;
  int nv = m->nv, qa = (int)e[E_QPOSADR], rd = (int)e[E_DOFADR], body = (int)e[E_BODY];
  const mjtNum *quat = d->qpos + qa + 3, *qvel = d->qvel + rd;

  // u = (v, omega), as the robot's accessor reads it
  mjtNum forward[3], offset[3], omega_body[3] = {qvel[3], qvel[4], qvel[5]}, omega[3];
  rotate(forward, quat, e + E_FORWARD);
  rotate(offset, quat, e + E_OFFSET);
  rotate(omega, quat, omega_body);
  mjtNum heading = atan2(forward[1], forward[0]);
  mjtNum theta = e[E_THETA] + remainder(heading - e[E_THETA], 2.0 * mjPI);
  mjtNum c = cos(theta), sn = sin(theta);
  mjtNum ax = qvel[0] + (omega[1] * offset[2] - omega[2] * offset[1]);
  mjtNum ay = qvel[1] + (omega[2] * offset[0] - omega[0] * offset[2]);
  mjtNum u[2] = {c * ax + sn * ay, omega[2]};

  // G (nv, 2) and Gdot_u (nv), column-major G[i + nv*col]
  mj_markStack(d);
  mjtNum* G = mj_stackAllocNum(d, 2 * nv);
  mjtNum* Gdot_u = mj_stackAllocNum(d, nv);
  mjtNum* M = mj_stackAllocNum(d, nv * nv);
  mjtNum* bias = mj_stackAllocNum(d, nv);
  mjtNum* B = mj_stackAllocNum(d, 2 * nv);
  mju_zero(G, 2 * nv);
  mju_zero(Gdot_u, nv);
  mju_zero(B, 2 * nv);
  const mjtNum* Rz = d->xmat + 9 * body + 6;  // R^T e_z
  G[rd] = c;
  G[rd + 1] = sn;
  G[nv + rd] = offset[1];
  G[nv + rd + 1] = -offset[0];
  for (int i = 0; i < 3; i++) G[nv + rd + 3 + i] = Rz[i];
  int nrow = (int)e[E_ROWS];
  for (int j = 0; j < nrow; j++) {
    const mjtNum* r = s + ROW_ADR + j * R_SIZE;
    int dof = (int)r[R_DOF];
    G[dof] = r[R_V];
    G[nv + dof] = r[R_OMEGA];
  }
  mjtNum vw = u[0] * u[1], w2 = u[1] * u[1];
  Gdot_u[rd] = vw * -sn + w2 * offset[0];
  Gdot_u[rd + 1] = vw * c + w2 * offset[1];

  // M, bias = qfrc_bias - qfrc_passive, B (nv, 2)
  mj_fullM(m, d, M);
  mj_rne(m, d, 0, bias);
  for (int i = 0; i < nv; i++) bias[i] -= d->qfrc_passive[i];
  int nmoment = (int)e[E_MOMENTS];
  for (int j = 0; j < nmoment; j++) {
    const mjtNum* mo = s + MOMENT_ADR + j * M_SIZE;
    int row = m->actuator_outadr[(int)mo[M_ACTUATOR]], col = (int)mo[M_CHANNEL];
    int adr = d->moment_rowadr[row];
    for (int k = 0; k < d->moment_rownnz[row]; k++) {
      B[nv * col + d->moment_colind[adr + k]] += mo[M_COEF] * d->actuator_moment[adr + k];
    }
  }

  // M G (nv, 2) and M Gdot_u + bias (nv), once; then rhs = G^T M G nu + G^T (M Gdot_u + bias) and
  // GtB = G^T B, the rows where a column of G is zero left out of its sums
  mjtNum* MG = mj_stackAllocNum(d, 2 * nv);
  mjtNum* drift_force = mj_stackAllocNum(d, nv);
  for (int i = 0; i < nv; i++) {
    const mjtNum* Mi = M + nv * i;
    mjtNum MG0 = 0, MG1 = 0, MGd = 0;
    for (int j = 0; j < nv; j++) {
      MG0 += Mi[j] * G[j];
      MG1 += Mi[j] * G[nv + j];
      MGd += Mi[j] * Gdot_u[j];
    }
    MG[i] = MG0;
    MG[nv + i] = MG1;
    drift_force[i] = MGd + bias[i];
  }
  mjtNum nu[2], rhs[2], GtB[2][2];
  for (int a = 0; a < 2; a++) {
    const mjtNum* ch = s + CHANNEL_ADR + a * C_SIZE;
    nu[a] = ch[C_URATE] + ch[C_GAIN] * (ch[C_UCMD] - u[a]);
  }
  for (int a = 0; a < 2; a++) {
    const mjtNum* Ga = G + nv * a;
    mjtNum GtMG[2] = {0, 0}, drift = 0;
    for (int i = 0; i < nv; i++) {
      if (Ga[i] == 0) continue;
      GtMG[0] += Ga[i] * MG[i];
      GtMG[1] += Ga[i] * MG[nv + i];
      drift += Ga[i] * drift_force[i];
    }
    rhs[a] = GtMG[0] * nu[0] + GtMG[1] * nu[1] + drift;
    for (int b = 0; b < 2; b++) {
      mjtNum sum = 0;
      for (int i = 0; i < nv; i++) sum += Ga[i] * B[nv * b + i];
      GtB[a][b] = sum;
    }
  }
  mj_freeStack(d);

  mjtNum det = GtB[0][0] * GtB[1][1] - GtB[0][1] * GtB[1][0];
  mjtNum tau[2] = {(GtB[1][1] * rhs[0] - GtB[0][1] * rhs[1]) / det,
                   (GtB[0][0] * rhs[1] - GtB[1][0] * rhs[0]) / det};
  for (int a = 0; a < 2; a++) {
    mjtNum* ch = s + CHANNEL_ADR + a * C_SIZE;
    ch[C_TAU] = clip(tau[a], ch[C_LIMIT]);
  }
}

static void compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  mjtNum* s = block(m, d, instance);
  if (s[H_ARMED] != 1) return;
  if (s[H_LAW] == LAW_GTB) {
    gtb_compute(m, d, s);
  } else {
    pid_compute(m, d, s);
  }
  write_ctrl(d, s);
}

static void advance(const mjModel* m, mjData* d, int instance) {
  mjtNum* s = block(m, d, instance);
  if (s[H_ARMED] != 1) return;
  int k = (int)s[H_CHANNELS], saturated = 0;
  for (int c = 0; c < k; c++) {
    mjtNum* ch = s + CHANNEL_ADR + c * C_SIZE;
    if (ch[C_PENDING] != 0) ch[C_INTEGRAL] += ch[C_PENDING];  // 0 under GtB
    mjtNum magnitude = fabs(ch[C_TAU]);
    if (magnitude > ch[C_PEAK]) ch[C_PEAK] = magnitude;
    if (magnitude >= ch[C_COUNT_LIMIT]) saturated = 1;
    if (s[H_DERIVATIVE] != 0) ch[C_PREVIOUS] = ch[C_RATE];
  }
  if (s[H_DERIVATIVE] != 0) s[H_HAS_PREVIOUS] = 1;
  s[H_SATURATED] += saturated;
  s[H_STEPS] += 1;
}

// The layout, for the Python side to check against its own.
int nhsim_rate_loop_layout(int* out) {
  int layout[] = {mjVERSION_HEADER, STATE_SIZE, H_SIZE, C_SIZE, T_SIZE, O_SIZE, NHSIM_MAX_CHANNELS,
                  NHSIM_MAX_TERMS, NHSIM_MAX_OUTPUTS, E_SIZE, R_SIZE, M_SIZE, NHSIM_MAX_ROWS,
                  NHSIM_MAX_MOMENTS};
  int n = (int)(sizeof(layout) / sizeof(layout[0]));
  if (out) memcpy(out, layout, sizeof(layout));
  return n;
}

mjPLUGIN_LIB_INIT(nhsim_rate_loop) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "nhsim.rate_loop";
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = 0;
  plugin.attributes = NULL;
  plugin.nstate = nstate;
  plugin.init = init;
  plugin.reset = reset;
  plugin.compute = compute;
  plugin.advance = advance;
  mjp_registerPlugin(&plugin);
}
