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
// With the magnet-magnet interaction, every pair (a, b) of the point dipoles listed in the
// interaction_* keys (the rigid magnets at their centres) exerts on a, with r = p_a - p_b,
//   B_b(p_a) = k / |r|^3 (3 r^ (r^ . m_b) - m_b)                       k = mu0 / (4 pi)
//   F_a = 3 k / |r|^4 [(m_a . r^) m_b + (m_b . r^) m_a + (m_a . m_b) r^ - 5 (m_a . r^)(m_b . r^) r^]
//   tau_a = m_a x B_b(p_a)
// and the same with a and b exchanged (F_b = -F_a).
//
// Instance configuration (MJCF <config key=... value=.../>, all whitespace-separated):
//   bodies                body names
//   moments               3 numbers per body: m_b in the body frame [A m^2]
//   offsets               3 numbers per body: o_b in the body frame [m]
//   interaction_bodies    body name of each interacting point (may be empty)
//   interaction_moments   3 numbers per point, carrier frame [A m^2]
//   interaction_offsets   3 numbers per point, carrier frame [m]
//   interaction_pairs     2 point indices per pair
//   interaction_constant  k = mu0 / (4 pi) [T m/A]
//
// The same load as tentacle_sim.chain.wrench.MagneticWrench (the reference); see docs/native.md.

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

typedef struct {
  int n;             // number of points
  int* body;         // carrier body ids
  mjtNum* moment;    // 3n, carrier frame [A m^2]
  mjtNum* offset;    // 3n, carrier frame [m]
} Points;

typedef struct {
  Points field;       // where the applied field acts
  Points magnets;     // the interacting dipoles
  int npair;
  int* pairs;         // 2 npair point indices into magnets
  mjtNum constant;    // mu0 / (4 pi)
  int field_act[3];   // actuator ids of field_x, field_y, field_z (-1: absent)
  int grad_act[9];    // actuator ids of gradient_<i><j>, row-major (-1: absent)
} MagneticData;

static const char* kAttributes[] = {"bodies", "moments", "offsets", "interaction_bodies",
                                    "interaction_moments", "interaction_offsets", "interaction_pairs",
                                    "interaction_constant"};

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

static void free_points(Points* p) {
  free(p->body);
  free(p->moment);
  free(p->offset);
}

static void free_data(MagneticData* md) {
  if (!md) return;
  free_points(&md->field);
  free_points(&md->magnets);
  free(md->pairs);
  free(md);
}

static const char* config(const mjModel* m, int instance, const char* key) {
  const char* value = mj_getPluginConfig(m, instance, key);
  return value ? value : "";
}

// body names, moments and offsets of one point set; 0 on success
static int read_points(const mjModel* m, int instance, const char* names_key, const char* moments_key,
                       const char* offsets_key, Points* p) {
  const char* names = config(m, instance, names_key);
  const char* moments = config(m, instance, moments_key);
  const char* offsets = config(m, instance, offsets_key);
  int n = count_tokens(names);
  p->n = n;
  p->body = (int*)calloc(n > 0 ? n : 1, sizeof(int));
  p->moment = (mjtNum*)calloc(3 * (n > 0 ? n : 1), sizeof(mjtNum));
  p->offset = (mjtNum*)calloc(3 * (n > 0 ? n : 1), sizeof(mjtNum));
  if (count_tokens(moments) != 3 * n || count_tokens(offsets) != 3 * n ||
      read_numbers(moments, p->moment, 3 * n) || read_numbers(offsets, p->offset, 3 * n)) {
    mju_warning("tentacle_sim.magnetic: moments and offsets need 3 numbers per body");
    return -1;
  }
  const char* s = names;
  char name[512];
  for (int i = 0; i < n; i++) {
    while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') s++;
    int len = 0;
    while (s[len] && s[len] != ' ' && s[len] != '\t' && s[len] != '\n' && s[len] != '\r') len++;
    if (len >= (int)sizeof(name)) len = sizeof(name) - 1;
    memcpy(name, s, len);
    name[len] = 0;
    s += len;
    p->body[i] = mj_name2id(m, mjOBJ_BODY, name);
    if (p->body[i] < 0) {
      mju_warning("tentacle_sim.magnetic: unknown body name in the configuration");
      return -1;
    }
  }
  return 0;
}

static int plugin_nstate(const mjModel* m, int instance) { return 0; }

static int plugin_init(const mjModel* m, mjData* d, int instance) {
  MagneticData* md = (MagneticData*)calloc(1, sizeof(MagneticData));
  if (read_points(m, instance, "bodies", "moments", "offsets", &md->field) ||
      read_points(m, instance, "interaction_bodies", "interaction_moments", "interaction_offsets",
                  &md->magnets)) {
    free_data(md);
    return -1;
  }
  const char* pairs = config(m, instance, "interaction_pairs");
  int ntoken = count_tokens(pairs);
  md->npair = ntoken / 2;
  md->pairs = (int*)calloc(ntoken > 0 ? ntoken : 1, sizeof(int));
  mjtNum* values = (mjtNum*)calloc(ntoken > 0 ? ntoken : 1, sizeof(mjtNum));
  int bad = (ntoken % 2) || read_numbers(pairs, values, ntoken);
  for (int i = 0; i < ntoken && !bad; i++) {
    md->pairs[i] = (int)values[i];
    bad = md->pairs[i] < 0 || md->pairs[i] >= md->magnets.n;
  }
  free(values);
  if (bad) {
    mju_warning("tentacle_sim.magnetic: interaction_pairs needs pairs of point indices");
    free_data(md);
    return -1;
  }
  md->constant = strtod(config(m, instance, "interaction_constant"), NULL);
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

static void copy_points(Points* to, const Points* from) {
  int n = from->n > 0 ? from->n : 1;
  to->n = from->n;
  to->body = (int*)malloc(n * sizeof(int));
  to->moment = (mjtNum*)malloc(3 * n * sizeof(mjtNum));
  to->offset = (mjtNum*)malloc(3 * n * sizeof(mjtNum));
  memcpy(to->body, from->body, n * sizeof(int));
  memcpy(to->moment, from->moment, 3 * n * sizeof(mjtNum));
  memcpy(to->offset, from->offset, 3 * n * sizeof(mjtNum));
}

static void plugin_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  const MagneticData* from = (const MagneticData*)src->plugin_data[instance];
  MagneticData* md = (MagneticData*)calloc(1, sizeof(MagneticData));
  *md = *from;
  copy_points(&md->field, &from->field);
  copy_points(&md->magnets, &from->magnets);
  int np = 2 * from->npair > 0 ? 2 * from->npair : 1;
  md->pairs = (int*)malloc(np * sizeof(int));
  memcpy(md->pairs, from->pairs, np * sizeof(int));
  free_data((MagneticData*)dest->plugin_data[instance]);
  dest->plugin_data[instance] = (uintptr_t)md;
}

// world position and moment of point i
static void point_world(const mjData* d, const Points* p, int i, mjtNum pos[3], mjtNum mom[3]) {
  const mjtNum* rot = d->xmat + 9 * p->body[i];
  mju_mulMatVec3(mom, rot, p->moment + 3 * i);
  mju_mulMatVec3(pos, rot, p->offset + 3 * i);
  mju_addTo3(pos, d->xpos + 3 * p->body[i]);
}

// field of dipole m at offset r from it: k / |r|^3 (3 r^ (r^ . m) - m)
static void dipole_field(mjtNum out[3], const mjtNum r[3], const mjtNum m[3], mjtNum k) {
  mjtNum dist = mju_norm3(r), rh[3];
  mju_scl3(rh, r, 1 / dist);
  mjtNum c = k / (dist * dist * dist);
  mjtNum rm = mju_dot3(rh, m);
  for (int i = 0; i < 3; i++) out[i] = c * (3 * rh[i] * rm - m[i]);
}

static void apply_interaction(const mjModel* m, mjData* d, const MagneticData* md) {
  for (int k = 0; k < md->npair; k++) {
    int a = md->pairs[2 * k], b = md->pairs[2 * k + 1];
    mjtNum pa[3], ma[3], pb[3], mb[3], r[3], rh[3], ba[3], bb[3], fa[3], fb[3], ta[3], tb[3];
    point_world(d, &md->magnets, a, pa, ma);
    point_world(d, &md->magnets, b, pb, mb);
    mju_sub3(r, pa, pb);
    mjtNum dist = mju_norm3(r);
    mju_scl3(rh, r, 1 / dist);
    mjtNum mar = mju_dot3(ma, rh), mbr = mju_dot3(mb, rh), mab = mju_dot3(ma, mb);
    mjtNum c = 3 * md->constant / (dist * dist * dist * dist);
    for (int i = 0; i < 3; i++) {
      fa[i] = c * (mar * mb[i] + mbr * ma[i] + (mab - 5 * mar * mbr) * rh[i]);
      fb[i] = -fa[i];
    }
    dipole_field(bb, r, mb, md->constant);  // b's field at a
    dipole_field(ba, r, ma, md->constant);  // a's field at b (r -> -r leaves it unchanged)
    mju_cross(ta, ma, bb);
    mju_cross(tb, mb, ba);
    mj_applyFT(m, d, fa, ta, pa, md->magnets.body[a], d->qfrc_passive);
    mj_applyFT(m, d, fb, tb, pb, md->magnets.body[b], d->qfrc_passive);
  }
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
  for (int i = 0; i < md->field.n; i++) {
    mjtNum mw[3], torque[3], force[3] = {0, 0, 0}, point[3];
    point_world(d, &md->field, i, point, mw);
    mju_cross(torque, mw, b);
    if (has_gradient) {
      for (int j = 0; j < 3; j++) {
        force[j] = mw[0] * grad[j] + mw[1] * grad[3 + j] + mw[2] * grad[6 + j];
      }
    }
    mj_applyFT(m, d, force, torque, point, md->field.body[i], d->qfrc_passive);
  }
  apply_interaction(m, d, md);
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
