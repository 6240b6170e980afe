// tentacle_sim.magnetic: a MuJoCo engine plugin (passive-force capability) applying the m x B load.
//
// For every listed body b with local dipole moment m_b at body-frame point o_b it adds, through
// mj_applyFT into qfrc_passive,
//   torque  tau = (R_b m_b) x B
//   force   F_j = sum_i (R_b m_b)_i dB_i/dx_j      (F = grad(m . B) for a uniform gradient)
// at the world point x_b + R_b o_b. B [T] and the gradient [T/m] are read from the controls of the
// actuators named field_x, field_y, field_z and gradient_<i><j> (i, j in x, y, z; each optional),
// which carry no force of their own (zero gain and bias), so a field sequence is a control sequence.
//
// Instance configuration (MJCF <config key=... value=.../>, all whitespace-separated):
//   bodies   body names
//   moments  3 numbers per body: m_b in the body frame [A m^2]
//   offsets  3 numbers per body: o_b in the body frame [m]
//
// The same load as tentacle_sim.magnetics.MagneticWrench (the reference); see docs/native.md.

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

typedef struct {
  int n;             // number of magnetic bodies
  int* body;         // body ids
  mjtNum* moment;    // 3n, body frame [A m^2]
  mjtNum* offset;    // 3n, body frame [m]
  int field_act[3];  // actuator ids of field_x, field_y, field_z (-1: absent)
  int grad_act[9];   // actuator ids of gradient_<i><j>, row-major (-1: absent)
} MagneticData;

static const char* kAttributes[] = {"bodies", "moments", "offsets"};

static int count_tokens(const char* s) {
  int n = 0, in = 0;
  for (; s && *s; s++) {
    int space = (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r');
    if (!space && !in) n++;
    in = !space;
  }
  return n;
}

static int read_numbers(const char* s, mjtNum* out, int n) {
  char* end;
  for (int i = 0; i < n; i++) {
    out[i] = strtod(s, &end);
    if (end == s) return -1;
    s = end;
  }
  return 0;
}

static void free_data(MagneticData* md) {
  if (!md) return;
  free(md->body);
  free(md->moment);
  free(md->offset);
  free(md);
}

static int plugin_nstate(const mjModel* m, int instance) { return 0; }

static int plugin_init(const mjModel* m, mjData* d, int instance) {
  const char* bodies = mj_getPluginConfig(m, instance, "bodies");
  const char* moments = mj_getPluginConfig(m, instance, "moments");
  const char* offsets = mj_getPluginConfig(m, instance, "offsets");
  int n = count_tokens(bodies);
  if (count_tokens(moments) != 3 * n || count_tokens(offsets) != 3 * n) {
    mju_warning("tentacle_sim.magnetic: 'moments' and 'offsets' need 3 numbers per body");
    return -1;
  }
  MagneticData* md = (MagneticData*)calloc(1, sizeof(MagneticData));
  md->n = n;
  md->body = (int*)calloc(n > 0 ? n : 1, sizeof(int));
  md->moment = (mjtNum*)calloc(3 * (n > 0 ? n : 1), sizeof(mjtNum));
  md->offset = (mjtNum*)calloc(3 * (n > 0 ? n : 1), sizeof(mjtNum));
  if (read_numbers(moments, md->moment, 3 * n) || read_numbers(offsets, md->offset, 3 * n)) {
    mju_warning("tentacle_sim.magnetic: 'moments' or 'offsets' is not a list of numbers");
    free_data(md);
    return -1;
  }
  // body names, one token at a time
  const char* s = bodies;
  char name[512];
  for (int i = 0; i < n; i++) {
    while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') s++;
    int len = 0;
    while (s[len] && s[len] != ' ' && s[len] != '\t' && s[len] != '\n' && s[len] != '\r') len++;
    if (len >= (int)sizeof(name)) len = sizeof(name) - 1;
    memcpy(name, s, len);
    name[len] = 0;
    s += len;
    md->body[i] = mj_name2id(m, mjOBJ_BODY, name);
    if (md->body[i] < 0) {
      mju_warning("tentacle_sim.magnetic: unknown body in 'bodies'");
      free_data(md);
      return -1;
    }
  }
  const char* axes = "xyz";
  char act[32];
  for (int i = 0; i < 3; i++) {
    snprintf(act, sizeof(act), "field_%c", axes[i]);
    md->field_act[i] = mj_name2id(m, mjOBJ_ACTUATOR, act);
    for (int j = 0; j < 3; j++) {
      snprintf(act, sizeof(act), "gradient_%c%c", axes[i], axes[j]);
      md->grad_act[3 * i + j] = mj_name2id(m, mjOBJ_ACTUATOR, act);
    }
  }
  d->plugin_data[instance] = (uintptr_t)md;
  return 0;
}

static void plugin_destroy(mjData* d, int instance) {
  free_data((MagneticData*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void plugin_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  const MagneticData* from = (const MagneticData*)src->plugin_data[instance];
  MagneticData* md = (MagneticData*)calloc(1, sizeof(MagneticData));
  int n = from->n > 0 ? from->n : 1;
  *md = *from;
  md->body = (int*)malloc(n * sizeof(int));
  md->moment = (mjtNum*)malloc(3 * n * sizeof(mjtNum));
  md->offset = (mjtNum*)malloc(3 * n * sizeof(mjtNum));
  memcpy(md->body, from->body, n * sizeof(int));
  memcpy(md->moment, from->moment, 3 * n * sizeof(mjtNum));
  memcpy(md->offset, from->offset, 3 * n * sizeof(mjtNum));
  free_data((MagneticData*)dest->plugin_data[instance]);
  dest->plugin_data[instance] = (uintptr_t)md;
}

static void plugin_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {}

static void plugin_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  const MagneticData* md = (const MagneticData*)d->plugin_data[instance];
  if (!md) return;
  mjtNum b[3] = {0, 0, 0}, grad[9] = {0};
  int has_gradient = 0;
  for (int i = 0; i < 3; i++) {
    if (md->field_act[i] >= 0) b[i] = d->ctrl[md->field_act[i]];
  }
  for (int k = 0; k < 9; k++) {
    if (md->grad_act[k] >= 0) {
      grad[k] = d->ctrl[md->grad_act[k]];
      has_gradient |= grad[k] != 0;
    }
  }
  for (int i = 0; i < md->n; i++) {
    int body = md->body[i];
    const mjtNum* rot = d->xmat + 9 * body;
    mjtNum mw[3], torque[3], force[3] = {0, 0, 0}, point[3];
    mju_mulMatVec3(mw, rot, md->moment + 3 * i);
    mju_cross(torque, mw, b);
    if (has_gradient) {
      for (int j = 0; j < 3; j++) {
        force[j] = mw[0] * grad[j] + mw[1] * grad[3 + j] + mw[2] * grad[6 + j];
      }
    }
    mju_mulMatVec3(point, rot, md->offset + 3 * i);
    mju_addTo3(point, d->xpos + 3 * body);
    mj_applyFT(m, d, force, torque, point, body, d->qfrc_passive);
  }
}

mjPLUGIN_LIB_INIT(tentacle_sim_magnetic) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "tentacle_sim.magnetic";
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = sizeof(kAttributes) / sizeof(kAttributes[0]);
  plugin.attributes = kAttributes;
  plugin.nstate = plugin_nstate;
  plugin.init = plugin_init;
  plugin.destroy = plugin_destroy;
  plugin.copy = plugin_copy;
  plugin.reset = plugin_reset;
  plugin.compute = plugin_compute;
  mjp_registerPlugin(&plugin);
}
