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
// External magnets (a scenario's [[field.dipole]] and [[field.coil]]): point dipole d at world
// position c_d with world moment n_d, both read from the controls of the force-free actuators
// dipole<d>_x, _y, _z [m] and dipole<d>_mx, _my, _mz [A m^2] (so a keyframed path is a control
// sequence). At every external field point p (the external_* keys) with world moment m, with
// r = p - c_d, summed over the dipoles d (tentacle_sim.magnetics.dipoles),
//   B_i       = k (3 (n.r) r_i / |r|^5 - n_i / |r|^3)
//   dB_i/dx_j = k (3 (n_j r_i + n_i r_j + (n.r) d_ij) / |r|^5 - 15 (n.r) r_i r_j / |r|^7)
//   tau = m x B,  F_j = sum_i m_i dB_i/dx_j  (grad(m . B)), applied at p.
// A dipole whose moment is zero is skipped (it has no field). Where the point-dipole model breaks
// down (a dipole within reach_radii of a reach_bodies origin, `magnetics.reach.too_close`), the
// first such instant is kept in the plugin state: [time s, dipole index, body id, radius m],
// -1 each until then, so that a caller (or a rollout, after a block) stops the run as the numpy
// path does.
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
//   external_count        number of external dipoles (0 or absent: none)
//   external_bodies       body name of each point the external field acts on
//   external_moments      3 numbers per point, carrier frame [A m^2]
//   external_offsets      3 numbers per point, carrier frame [m]
//   reach_bodies          bodies whose origins external dipoles must keep away from
//   reach_radii           1 number per reach body: the section radius there [m]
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
  Points external;    // where the external dipoles' field acts
  int ndipole;        // external dipoles
  int* dipole_act;    // 6 ndipole actuator ids: position x y z, moment x y z
  int nreach;
  int* reach_body;    // body ids checked against the dipoles' positions
  mjtNum* reach_radius;
} MagneticData;

#define REACH_STATE 4  // plugin state with external dipoles: time, dipole, body id, radius

static const char* kAttributes[] = {"bodies", "moments", "offsets", "interaction_bodies",
                                    "interaction_moments", "interaction_offsets", "interaction_pairs",
                                    "interaction_constant", "external_count", "external_bodies",
                                    "external_moments", "external_offsets", "reach_bodies", "reach_radii"};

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
  free_points(&md->external);
  free(md->pairs);
  free(md->dipole_act);
  free(md->reach_body);
  free(md->reach_radius);
  free(md);
}

static const char* config(const mjModel* m, int instance, const char* key) {
  const char* value = mj_getPluginConfig(m, instance, key);
  return value ? value : "";
}

// ids of the n whitespace-separated body names in `names`; 0 on success
static int read_bodies(const mjModel* m, const char* names, int n, int* ids) {
  const char* s = names;
  char name[512];
  for (int i = 0; i < n; i++) {
    while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') s++;
    int len = 0;
    while (s[len] && s[len] != ' ' && s[len] != '\t' && s[len] != '\n' && s[len] != '\r') len++;
    if (len >= 512) len = 511;
    memcpy(name, s, len);
    name[len] = 0;
    s += len;
    ids[i] = mj_name2id(m, mjOBJ_BODY, name);
    if (ids[i] < 0) {
      mju_warning("tentacle_sim.magnetic: unknown body name in the configuration");
      return -1;
    }
  }
  return 0;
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
  return read_bodies(m, names, n, p->body);
}

static int external_count(const mjModel* m, int instance) {
  return atoi(config(m, instance, "external_count"));
}

static int plugin_nstate(const mjModel* m, int instance) {
  return external_count(m, instance) > 0 ? REACH_STATE : 0;
}

// the external dipoles' actuators and the reach check; 0 on success
static int read_external(const mjModel* m, int instance, MagneticData* md) {
  if (read_points(m, instance, "external_bodies", "external_moments", "external_offsets", &md->external)) {
    return -1;
  }
  md->ndipole = external_count(m, instance);
  if (md->ndipole < 0) md->ndipole = 0;
  md->dipole_act = (int*)calloc(6 * (md->ndipole > 0 ? md->ndipole : 1), sizeof(int));
  const char* parts[6] = {"x", "y", "z", "mx", "my", "mz"};
  char act[64];
  for (int k = 0; k < md->ndipole; k++) {
    for (int c = 0; c < 6; c++) {
      snprintf(act, sizeof(act), "dipole%d_%s", k, parts[c]);
      md->dipole_act[6 * k + c] = mj_name2id(m, mjOBJ_ACTUATOR, act);
      if (md->dipole_act[6 * k + c] < 0) {
        mju_warning("tentacle_sim.magnetic: an external dipole's actuator dipole<k>_<x|y|z|mx|my|mz> is missing");
        return -1;
      }
    }
  }
  const char* names = config(m, instance, "reach_bodies");
  const char* radii = config(m, instance, "reach_radii");
  md->nreach = count_tokens(names);
  md->reach_body = (int*)calloc(md->nreach > 0 ? md->nreach : 1, sizeof(int));
  md->reach_radius = (mjtNum*)calloc(md->nreach > 0 ? md->nreach : 1, sizeof(mjtNum));
  if (count_tokens(radii) != md->nreach || read_numbers(radii, md->reach_radius, md->nreach)) {
    mju_warning("tentacle_sim.magnetic: reach_radii needs one number per reach body");
    return -1;
  }
  return read_bodies(m, names, md->nreach, md->reach_body);
}

static int plugin_init(const mjModel* m, mjData* d, int instance) {
  MagneticData* md = (MagneticData*)calloc(1, sizeof(MagneticData));
  if (read_points(m, instance, "bodies", "moments", "offsets", &md->field) ||
      read_points(m, instance, "interaction_bodies", "interaction_moments", "interaction_offsets",
                  &md->magnets) ||
      read_external(m, instance, md)) {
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
  copy_points(&md->external, &from->external);
  int nd = 6 * (from->ndipole > 0 ? from->ndipole : 1), nr = from->nreach > 0 ? from->nreach : 1;
  md->dipole_act = (int*)malloc(nd * sizeof(int));
  memcpy(md->dipole_act, from->dipole_act, nd * sizeof(int));
  md->reach_body = (int*)malloc(nr * sizeof(int));
  memcpy(md->reach_body, from->reach_body, nr * sizeof(int));
  md->reach_radius = (mjtNum*)malloc(nr * sizeof(mjtNum));
  memcpy(md->reach_radius, from->reach_radius, nr * sizeof(mjtNum));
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

// the field B [T] and gradient G [T/m] (row-major dB_i/dx_j) at p of the dipole n at c, added to b, g
static void add_dipole(mjtNum b[3], mjtNum g[9], const mjtNum p[3], const mjtNum c[3], const mjtNum n[3],
                       mjtNum k) {
  mjtNum r[3];
  mju_sub3(r, p, c);
  mjtNum inv = 1 / mju_sqrt(mju_dot3(r, r));
  mjtNum inv3 = inv * inv * inv, inv5 = inv3 * inv * inv, inv7 = inv5 * inv * inv;
  mjtNum nr = mju_dot3(n, r);
  for (int i = 0; i < 3; i++) {
    b[i] += k * (3 * (nr * inv3 * inv * inv) * r[i] - inv3 * n[i]);
    for (int j = 0; j < 3; j++) {
      mjtNum sym = r[i] * n[j] + r[j] * n[i] + (i == j ? nr : 0);
      g[3 * i + j] += k * (3 * inv5 * sym - 15 * (nr * inv7) * r[i] * r[j]);
    }
  }
}

// the first dipole closer than a reach radius to a reach body, kept in the state (once)
static void check_reach(const mjModel* m, mjData* d, int instance, const MagneticData* md, int k,
                        const mjtNum c[3]) {
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  if (state[0] >= 0) return;
  for (int i = 0; i < md->nreach; i++) {
    mjtNum r[3];
    mju_sub3(r, d->xpos + 3 * md->reach_body[i], c);
    if (mju_norm3(r) < md->reach_radius[i]) {
      state[0] = d->time;
      state[1] = k;
      state[2] = md->reach_body[i];
      state[3] = md->reach_radius[i];
      return;
    }
  }
}

static void apply_external(const mjModel* m, mjData* d, int instance, const MagneticData* md) {
  const int* act = md->dipole_act;
  for (int i = 0; i < md->external.n; i++) {
    mjtNum p[3], mw[3], b[3] = {0, 0, 0}, g[9] = {0}, torque[3], force[3];
    point_world(d, &md->external, i, p, mw);
    for (int k = 0; k < md->ndipole; k++) {
      const mjtNum c[3] = {d->ctrl[act[6 * k]], d->ctrl[act[6 * k + 1]], d->ctrl[act[6 * k + 2]]};
      const mjtNum n[3] = {d->ctrl[act[6 * k + 3]], d->ctrl[act[6 * k + 4]], d->ctrl[act[6 * k + 5]]};
      if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
      add_dipole(b, g, p, c, n, md->constant);
    }
    mju_cross(torque, mw, b);
    for (int j = 0; j < 3; j++) force[j] = mw[0] * g[j] + mw[1] * g[3 + j] + mw[2] * g[6 + j];
    mj_applyFT(m, d, force, torque, p, md->external.body[i], d->qfrc_passive);
  }
  for (int k = 0; k < md->ndipole; k++) {
    const mjtNum c[3] = {d->ctrl[act[6 * k]], d->ctrl[act[6 * k + 1]], d->ctrl[act[6 * k + 2]]};
    const mjtNum* n = d->ctrl;
    if (n[act[6 * k + 3]] == 0 && n[act[6 * k + 4]] == 0 && n[act[6 * k + 5]] == 0) continue;
    check_reach(m, d, instance, md, k, c);
  }
}

static void plugin_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  for (int i = 0; i < plugin_nstate(m, instance); i++) plugin_state[i] = -1;
}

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
  if (md->ndipole > 0) apply_external(m, d, instance, md);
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
