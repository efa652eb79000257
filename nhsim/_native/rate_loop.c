// nhsim's rate loop inside MuJoCo's step: controllers.joint_pid.JointRatePID, evaluated every
// physics step in C so that a whole planner period advances in one mj_step(m, d, nstep) or
// Batch.step(nstep=...) call.
//
// The law, per channel c (the same operations in the same order as JointRatePID.torque, so the
// torques are bit for bit the Python reference's; build without FMA contraction):
//   w     = scale_c * sum_j coef_j qvel[dof_j]            the channel's joint rate (rad/s)
//   e     = w_cmd - w
//   raw   = kp e + ki I + c_d w_cmd  [- kd (w - w_prev) / dt]
//   tau   = clip(raw, -limit, limit)
//   I    += e dt, unless raw was clipped and e pushes further into saturation
// and each ctrl is a fixed linear map of the channels' torques, ctrl_i = sum_c W_ic tau_c.
//
// Why a passive-force plugin: a controller must write ctrl after the velocity stage and before
// actuation, where mjcb_control runs; mj_passive is the plugin stage there. The plugin adds no
// passive force. Its compute is a pure function of the state (mj_forward may call it any number
// of times); the integral and the period's statistics change only in advance, once per step.
//
// All configuration and state live in plugin_state (copied and reset with mjData, one block per
// simulation of a batch); a block that Python has not armed does nothing.

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define NHSIM_MAX_CHANNELS 4
#define NHSIM_MAX_TERMS 8
#define NHSIM_MAX_OUTPUTS 16

// header
enum { H_ARMED, H_CHANNELS, H_TERMS, H_OUTPUTS, H_DERIVATIVE, H_HAS_PREVIOUS, H_SATURATED, H_STEPS,
       H_SIZE };
// per channel
enum { C_KP, C_KI, C_KD, C_DAMPING, C_LIMIT, C_COUNT_LIMIT, C_SCALE, C_TARGET, C_INTEGRAL,
       C_PREVIOUS, C_RATE, C_TAU, C_PEAK, C_PENDING, C_SIZE };
// per term (channel, dof, coef) and per output (ctrl, channel, coef, first)
enum { T_CHANNEL, T_DOF, T_COEF, T_SIZE };
enum { O_CTRL, O_CHANNEL, O_COEF, O_FIRST, O_SIZE };

#define CHANNEL_ADR H_SIZE
#define TERM_ADR (CHANNEL_ADR + NHSIM_MAX_CHANNELS * C_SIZE)
#define OUTPUT_ADR (TERM_ADR + NHSIM_MAX_TERMS * T_SIZE)
#define STATE_SIZE (OUTPUT_ADR + NHSIM_MAX_OUTPUTS * O_SIZE)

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

static void compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  mjtNum* s = block(m, d, instance);
  if (s[H_ARMED] != 1) return;
  int k = (int)s[H_CHANNELS], nterm = (int)s[H_TERMS], nout = (int)s[H_OUTPUTS];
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
    mjtNum limit = ch[C_LIMIT];
    mjtNum tau = raw < -limit ? -limit : (raw > limit ? limit : raw);
    int windup = raw != tau && sign(error) == sign(raw);
    ch[C_PENDING] = windup ? 0 : error * dt;
    ch[C_RATE] = rate;
    ch[C_TAU] = tau;
  }
  for (int j = 0; j < nout; j++) {
    const mjtNum* o = s + OUTPUT_ADR + j * O_SIZE;
    mjtNum value = o[O_COEF] * s[CHANNEL_ADR + (int)o[O_CHANNEL] * C_SIZE + C_TAU];
    int i = (int)o[O_CTRL];
    d->ctrl[i] = o[O_FIRST] != 0 ? value : d->ctrl[i] + value;
  }
}

static void advance(const mjModel* m, mjData* d, int instance) {
  mjtNum* s = block(m, d, instance);
  if (s[H_ARMED] != 1) return;
  int k = (int)s[H_CHANNELS], saturated = 0;
  for (int c = 0; c < k; c++) {
    mjtNum* ch = s + CHANNEL_ADR + c * C_SIZE;
    if (ch[C_PENDING] != 0) ch[C_INTEGRAL] += ch[C_PENDING];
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
                  NHSIM_MAX_TERMS, NHSIM_MAX_OUTPUTS};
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
