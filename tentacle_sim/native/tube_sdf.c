// tentacle_sim.tube_sdf: a MuJoCo SDF engine plugin (mjPLUGIN_SDF) for the wall of a lumen made of
// tubes. Segment i runs from a_i to b_i with radius ra_i at a_i and rb_i at b_i; for a point p,
// t_i = clamp((p - a_i).(b_i - a_i) / |b_i - a_i|^2, 0, 1) is its foot's parameter and
// d_i = |p - a_i - t_i (b_i - a_i)| its distance to the segment. The free space (the lumen) is where
//   phi(p) = max_i (ra_i + t_i (rb_i - ra_i) - d_i)
// is positive and the solid (the wall) where it is negative: phi is MuJoCo's signed distance of the
// wall, the clearance of tentacle_sim.anatomy.lumen. With `fillet` > 0, the creases where tubes
// meet (a bifurcation's carina) are rounded: the max of the best segments of two different tubes
// (chains of segments joined end to end where only two meet) is a polynomial smooth maximum. For untapered segments it is the exact distance
// to the lumen surface inside the wall, and near the surface inside the lumen (away from the creases
// where branches join; deeper inside it is a lower bound); |grad phi| = 1 (1 + O(taper) when tapered),
// as MuJoCo's SDF narrowphase wants. A query costs a few point-segment distances: a bounding-volume
// tree over the segments is searched by branch and bound.
//
// Config attributes (MJCF <instance plugin=...><config key=... value=.../>, or MjSpec plugin.config):
//   segments  "ax ay az bx by bz ra rb  ax ay ..." in the geom's frame [m], 8 numbers a segment.
//   pad       margin added around the lumen's bounding box [m] (default 0.002).
//   fillet    blending distance k of the smooth maximum at junctions [m] (default 0: sharp). A
//             knife-edge carina makes MuJoCo's SDF narrowphase lose a tip pressed into it (measured:
//             0.3 mm deep); rounding it by k/4 (radius ~k) keeps the contact.
//   voxel     largest marching-cubes voxel [m] (default: a quarter of the smallest radius). The box
//             (the lumen's, plus pad) is voxelized by the compiler for the visual mesh, whose
//             triangles also seed the narrowphase: a coarser mesh gives fewer seeds and contacts and
//             a faster step (measured), but must still resolve the narrowest tube. MuJoCo 4.2
//             samples about 300 points across the sum of the box's three half-extents (a voxel of
//             about that sum / 150), so sdf_aabb widens the box equally on all sides until the
//             voxel is `voxel` (the collision itself only ever evaluates phi, never the box).
//
// The compiler calls sdf_staticdistance / sdf_aabb with numeric attributes only (one mjtNum per
// attribute), so sdf_attribute parses the segment string into a process-wide table and stores the
// table index in attribute[0]; at run time init() parses the config into the instance's data.

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

typedef struct {
  double lo[3], hi[3];  // box of the segments' end points (not inflated by the radius)
  double rmax;          // largest radius below
  int left, right;      // children (node indices), or -1 for a leaf
  int first, count;     // leaf: segments order[first .. first+count)
} Node;

typedef struct {
  int n;          // number of segments
  double* seg;    // n x 8: ax ay az bx by bz ra rb
  double pad;     // bounding-box padding [m]
  double voxel;   // marching-cubes voxel [m]
  double fillet;  // blending distance of the smooth maximum at junctions [m]
  int* tube;      // n: which tube (chain of segments joined where only two meet) a segment is in
  int nnode;
  Node* node;     // bounding-volume tree over the segments, node[0] the root
  int* order;     // segment indices in leaf order
  char* text;     // the config string it was parsed from (static table only)
} TubeTree;

#define LEAF_SIZE 4
#define NUM_PER_SEGMENT 8

static const char* kAttributes[] = {"segments", "pad", "voxel", "fillet"};
#define NUM_ATTRIBUTES 4

static void free_tree(TubeTree* tree) {
  free(tree->seg);
  free(tree->node);
  free(tree->order);
  free(tree->text);
  free(tree->tube);
  tree->seg = NULL; tree->node = NULL; tree->order = NULL; tree->text = NULL; tree->tube = NULL;
}

static void node_bounds(TubeTree* tree, Node* nd) {
  for (int k = 0; k < 3; k++) { nd->lo[k] = INFINITY; nd->hi[k] = -INFINITY; }
  nd->rmax = 0;
  for (int j = nd->first; j < nd->first + nd->count; j++) {
    const double* s = tree->seg + NUM_PER_SEGMENT * tree->order[j];
    for (int k = 0; k < 3; k++) {
      nd->lo[k] = fmin(nd->lo[k], fmin(s[k], s[3 + k]));
      nd->hi[k] = fmax(nd->hi[k], fmax(s[k], s[3 + k]));
    }
    nd->rmax = fmax(nd->rmax, fmax(s[6], s[7]));
  }
}

// split node `id` at the median of the segment midpoints along its longest axis
static void build_node(TubeTree* tree, int id) {
  Node* nd = &tree->node[id];
  node_bounds(tree, nd);
  nd->left = nd->right = -1;
  if (nd->count <= LEAF_SIZE) return;
  int axis = 0;
  for (int k = 1; k < 3; k++)
    if (nd->hi[k] - nd->lo[k] > nd->hi[axis] - nd->lo[axis]) axis = k;
  int* ord = tree->order + nd->first;
  for (int i = 1; i < nd->count; i++) {  // insertion sort by midpoint: trees are small
    int v = ord[i];
    double key = tree->seg[NUM_PER_SEGMENT * v + axis] + tree->seg[NUM_PER_SEGMENT * v + 3 + axis];
    int j = i - 1;
    while (j >= 0 && tree->seg[NUM_PER_SEGMENT * ord[j] + axis] + tree->seg[NUM_PER_SEGMENT * ord[j] + 3 + axis] > key) {
      ord[j + 1] = ord[j];
      j--;
    }
    ord[j + 1] = v;
  }
  int half = nd->count / 2, first = nd->first, count = nd->count;
  int left = tree->nnode++, right = tree->nnode++;
  tree->node[left].first = first;
  tree->node[left].count = half;
  tree->node[right].first = first + half;
  tree->node[right].count = count - half;
  tree->node[id].left = left;  // nd may not be used after this line's siblings are built
  tree->node[id].right = right;
  build_node(tree, left);
  build_node(tree, right);
}

static int find_root(int* parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

// parse "segments" into tree; returns 0 on success
static int parse_tree(TubeTree* tree, const char* text, const char* pad, const char* voxel,
                      const char* fillet) {
  memset(tree, 0, sizeof(TubeTree));
  tree->pad = (pad && pad[0]) ? strtod(pad, NULL) : 0.002;
  tree->voxel = (voxel && voxel[0]) ? strtod(voxel, NULL) : 0;  // 0: the default, below
  tree->fillet = (fillet && fillet[0]) ? strtod(fillet, NULL) : 0;
  if (!text || !text[0] || !(tree->pad >= 0) || !(tree->voxel >= 0) || !(tree->fillet >= 0)) return -1;
  int cap = 64, count = 0;
  double* values = (double*)malloc(sizeof(double) * cap);
  const char* s = text;
  char* end = NULL;
  for (;;) {
    double v = strtod(s, &end);
    if (end == s) break;
    if (count == cap) {
      cap *= 2;
      values = (double*)realloc(values, sizeof(double) * cap);
    }
    values[count++] = v;
    s = end;
  }
  while (*s == ' ' || *s == '\t' || *s == '\n' || *s == ',') s++;
  if (*s != 0 || count == 0 || count % NUM_PER_SEGMENT != 0) {
    free(values);
    return -1;
  }
  for (int i = 0; i < count; i++) {
    if (!isfinite(values[i]) ||
        (i % NUM_PER_SEGMENT >= 6 && !(values[i] > 0))) {
      free(values);
      return -1;
    }
  }
  tree->n = count / NUM_PER_SEGMENT;
  tree->seg = values;
  // tubes: join two segments sharing an end point where only they meet (O(n^2) once: lumens have at
  // most thousands of segments)
  int* degree = (int*)calloc(2 * tree->n, sizeof(int));
  tree->tube = (int*)malloc(sizeof(int) * tree->n);
  for (int i = 0; i < tree->n; i++) tree->tube[i] = i;
  for (int pass = 0; pass < 2; pass++) {
    for (int u = 0; u < 2 * tree->n; u++) {
      const double* p = values + NUM_PER_SEGMENT * (u / 2) + 3 * (u % 2);
      for (int w = 0; w < 2 * tree->n; w++) {
        const double* q = values + NUM_PER_SEGMENT * (w / 2) + 3 * (w % 2);
        if (fabs(p[0] - q[0]) + fabs(p[1] - q[1]) + fabs(p[2] - q[2]) >= 1e-9) continue;
        if (pass == 0) {
          degree[u]++;
        } else if (degree[u] == 2 && u / 2 != w / 2) {
          int a = find_root(tree->tube, u / 2), b = find_root(tree->tube, w / 2);
          tree->tube[a < b ? b : a] = a < b ? a : b;
        }
      }
    }
  }
  for (int i = 0; i < tree->n; i++) tree->tube[i] = find_root(tree->tube, i);
  free(degree);
  if (tree->voxel == 0) {
    double rmin = INFINITY;
    for (int i = 0; i < tree->n; i++) rmin = fmin(rmin, fmin(values[NUM_PER_SEGMENT * i + 6], values[NUM_PER_SEGMENT * i + 7]));
    tree->voxel = 0.25 * rmin;
  }
  tree->order = (int*)malloc(sizeof(int) * tree->n);
  tree->node = (Node*)malloc(sizeof(Node) * 2 * tree->n);
  for (int i = 0; i < tree->n; i++) tree->order[i] = i;
  tree->nnode = 1;
  tree->node[0].first = 0;
  tree->node[0].count = tree->n;
  build_node(tree, 0);
  return 0;
}

// phi of one segment at p; fills the gradient when grad is not NULL
static double segment_phi(const double* s, const double p[3], double grad[3]) {
  double ab[3] = {s[3] - s[0], s[4] - s[1], s[5] - s[2]};
  double ap[3] = {p[0] - s[0], p[1] - s[1], p[2] - s[2]};
  double len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
  double t = len2 > 0 ? (ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / len2 : 0;
  int inside = t > 0 && t < 1;
  t = t < 0 ? 0 : (t > 1 ? 1 : t);
  double v[3] = {ap[0] - t * ab[0], ap[1] - t * ab[1], ap[2] - t * ab[2]};
  double d = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  double dr = s[7] - s[6];
  if (grad) {
    if (d > 1e-12) {
      for (int k = 0; k < 3; k++) grad[k] = -v[k] / d;
    } else {  // on the centreline: any direction normal to the axis
      double a[3] = {1, 0, 0};
      if (ab[0] * ab[0] > 0.8 * len2) { a[0] = 0; a[1] = 1; }
      double c[3] = {ab[1] * a[2] - ab[2] * a[1], ab[2] * a[0] - ab[0] * a[2], ab[0] * a[1] - ab[1] * a[0]};
      double cn = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
      for (int k = 0; k < 3; k++) grad[k] = cn > 0 ? c[k] / cn : (k == 0);
    }
    if (inside && dr != 0) {  // the radius r(t) grows along the axis
      for (int k = 0; k < 3; k++) grad[k] += dr * ab[k] / len2;
    }
  }
  return s[6] + t * dr - d;
}

// squared distance from p to a box
static double box_dist2(const Node* nd, const double p[3]) {
  double d2 = 0;
  for (int k = 0; k < 3; k++) {
    double e = p[k] < nd->lo[k] ? nd->lo[k] - p[k] : (p[k] > nd->hi[k] ? p[k] - nd->hi[k] : 0);
    d2 += e * e;
  }
  return d2;
}

// are segments i and j pieces of one tube (a chain of segments joined end to end where only two
// meet)? Such pairs are never blended: the polyline of a curved tube must not bulge.
static int same_tube(const TubeTree* tree, int i, int j) { return tree->tube[i] == tree->tube[j]; }

#define MAX_CANDIDATES 32

// phi(p): the max over segments, found by branch and bound on the tree, blended with the
// polynomial smooth maximum phi = a + fillet/4 h^2, h = max(0, 1 - (a - b)/fillet), of the best
// value a and the best value b of a segment of another tube (so that junctions are rounded and the
// polylines of single tubes are not bulged); gradient to match
static double tree_distance(const TubeTree* tree, const double p[3], double grad[3]) {
  double k = tree->fillet;
  double value[MAX_CANDIDATES];
  int seg[MAX_CANDIDATES], ncand = 0, worst = 0;
  double best = -INFINITY;
  int stack[128], top = 0;
  stack[top++] = 0;
  while (top) {
    const Node* nd = &tree->node[stack[--top]];
    double bound = nd->rmax - sqrt(box_dist2(nd, p));  // no segment below can beat this
    if (bound <= best - k || (k == 0 && bound <= best)) continue;
    if (nd->left < 0) {
      for (int j = nd->first; j < nd->first + nd->count; j++) {
        double phi = segment_phi(tree->seg + NUM_PER_SEGMENT * tree->order[j], p, NULL);
        if (phi <= best - k) continue;
        if (phi > best) best = phi;
        if (ncand < MAX_CANDIDATES) {
          value[ncand] = phi;
          seg[ncand++] = tree->order[j];
        } else if (phi > value[worst]) {
          value[worst] = phi;
          seg[worst] = tree->order[j];
        } else {
          continue;
        }
        worst = 0;
        for (int c = 1; c < ncand; c++)
          if (value[c] < value[worst]) worst = c;
      }
    } else if (top + 2 <= 128) {
      const Node* l = &tree->node[nd->left];
      const Node* r = &tree->node[nd->right];
      if (box_dist2(l, p) < box_dist2(r, p)) {  // visit the nearer child first
        stack[top++] = nd->right;
        stack[top++] = nd->left;
      } else {
        stack[top++] = nd->left;
        stack[top++] = nd->right;
      }
    }
  }
  int ia = 0, ib = -1;
  for (int c = 1; c < ncand; c++)
    if (value[c] > value[ia]) ia = c;
  if (k > 0)
    for (int c = 0; c < ncand; c++)
      if (c != ia && value[c] > best - k && (ib < 0 || value[c] > value[ib]) && !same_tube(tree, seg[ia], seg[c]))
        ib = c;
  double h = ib < 0 ? 0 : 1 - (value[ia] - value[ib]) / k;
  if (grad) {
    segment_phi(tree->seg + NUM_PER_SEGMENT * seg[ia], p, grad);
    if (h > 0) {
      double gb[3];
      segment_phi(tree->seg + NUM_PER_SEGMENT * seg[ib], p, gb);
      for (int q = 0; q < 3; q++) grad[q] = (1 - 0.5 * h) * grad[q] + 0.5 * h * gb[q];
    }
  }
  return value[ia] + (h > 0 ? 0.25 * k * h * h : 0);
}

// ---- static table, for the compiler's attribute-only callbacks ----

#define MAX_STATIC 256
static TubeTree g_static[MAX_STATIC];
static int g_nstatic = 0;

static void tube_attribute(mjtNum attribute[], const char* name[], const char* value[]) {
  const char* segments = NULL;
  const char* pad = NULL;
  const char* voxel = NULL;
  const char* fillet = NULL;
  for (int i = 0; i < NUM_ATTRIBUTES; i++) {
    if (name[i] && strcmp(name[i], "segments") == 0) segments = value[i];
    if (name[i] && strcmp(name[i], "pad") == 0) pad = value[i];
    if (name[i] && strcmp(name[i], "voxel") == 0) voxel = value[i];
    if (name[i] && strcmp(name[i], "fillet") == 0) fillet = value[i];
  }
  for (int i = 0; i < NUM_ATTRIBUTES; i++) attribute[i] = NAN;  // the compiler rejects NaN attributes
  TubeTree tree;
  if (parse_tree(&tree, segments, pad, voxel, fillet) != 0) return;
  attribute[1] = tree.pad;
  attribute[2] = tree.voxel;
  attribute[3] = tree.fillet;
  for (int i = 0; i < g_nstatic; i++) {  // the same config compiled again: reuse its entry
    if (strcmp(g_static[i].text, segments) == 0 && g_static[i].pad == tree.pad && g_static[i].voxel == tree.voxel
        && g_static[i].fillet == tree.fillet) {
      free_tree(&tree);
      attribute[0] = i;
      return;
    }
  }
  if (g_nstatic == MAX_STATIC) {
    free_tree(&tree);
    mju_warning("tentacle_sim.tube_sdf: more than %d distinct lumens in one process", MAX_STATIC);
    return;
  }
  tree.text = (char*)malloc(strlen(segments) + 1);
  strcpy(tree.text, segments);
  g_static[g_nstatic] = tree;
  attribute[0] = g_nstatic++;
}

static const TubeTree* static_tree(const mjtNum* attributes) {
  int i = (int)attributes[0];
  return (i >= 0 && i < g_nstatic) ? &g_static[i] : NULL;
}

static mjtNum tube_staticdistance(const mjtNum point[3], const mjtNum* attributes) {
  const TubeTree* tree = static_tree(attributes);
  return tree ? tree_distance(tree, point, NULL) : 1.0;
}

static void tube_aabb(mjtNum aabb[6], const mjtNum* attributes) {
  const TubeTree* tree = static_tree(attributes);
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  if (!tree) {
    for (int k = 0; k < 6; k++) aabb[k] = k < 3 ? 0 : 1e-3;
    return;
  }
  for (int i = 0; i < tree->n; i++) {
    const double* s = tree->seg + NUM_PER_SEGMENT * i;
    double r = fmax(s[6], s[7]);
    for (int k = 0; k < 3; k++) {
      double m = fmin(s[k], s[3 + k]) - r - tree->pad;
      double M = fmax(s[k], s[3 + k]) + r + tree->pad;
      lo[k] = fmin(lo[k], m);
      hi[k] = fmax(hi[k], M);
    }
  }
  double total = 0;
  for (int k = 0; k < 3; k++) {
    aabb[k] = 0.5 * (lo[k] + hi[k]);
    aabb[3 + k] = 0.5 * (hi[k] - lo[k]);
    total += aabb[3 + k];
  }
  double widen = (150 * tree->voxel - total) / 3;  // see `voxel` at the top
  if (widen > 0)
    for (int k = 0; k < 3; k++) aabb[3 + k] += widen;
}

// ---- run time ----

static int tube_nstate(const mjModel* m, int instance) { return 0; }

static int tube_init(const mjModel* m, mjData* d, int instance) {
  TubeTree* tree = (TubeTree*)malloc(sizeof(TubeTree));
  if (!tree) return -1;
  if (parse_tree(tree, mj_getPluginConfig(m, instance, "segments"), mj_getPluginConfig(m, instance, "pad"),
                 mj_getPluginConfig(m, instance, "voxel"), mj_getPluginConfig(m, instance, "fillet")) != 0) {
    free(tree);
    mju_warning("tentacle_sim.tube_sdf: 'segments' must be 8 numbers a segment (ax ay az bx by bz ra rb), "
                "radii > 0");
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)tree;
  return 0;
}

static void tube_destroy(mjData* d, int instance) {
  TubeTree* tree = (TubeTree*)d->plugin_data[instance];
  if (tree) {
    free_tree(tree);
    free(tree);
  }
  d->plugin_data[instance] = 0;
}

// mj_copyData keeps dest's own plugin_data (an immutable tree of the same model): nothing to copy
static void tube_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  if (!dest->plugin_data[instance]) tube_init(m, dest, instance);
}

static void tube_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {}

static void tube_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {}

static mjtNum tube_distance(const mjtNum point[3], const mjData* d, int instance) {
  return tree_distance((const TubeTree*)d->plugin_data[instance], point, NULL);
}

static void tube_gradient(mjtNum gradient[3], const mjtNum point[3], const mjData* d, int instance) {
  tree_distance((const TubeTree*)d->plugin_data[instance], point, gradient);
}

mjPLUGIN_LIB_INIT(tentacle_sim_tube_sdf) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "tentacle_sim.tube_sdf";
  plugin.capabilityflags |= mjPLUGIN_SDF;
  plugin.nattribute = sizeof(kAttributes) / sizeof(kAttributes[0]);
  plugin.attributes = kAttributes;
  plugin.nstate = tube_nstate;
  plugin.init = tube_init;
  plugin.destroy = tube_destroy;
  plugin.copy = tube_copy;
  plugin.reset = tube_reset;
  plugin.compute = tube_compute;
  plugin.sdf_distance = tube_distance;
  plugin.sdf_gradient = tube_gradient;
  plugin.sdf_staticdistance = tube_staticdistance;
  plugin.sdf_aabb = tube_aabb;
  plugin.sdf_attribute = tube_attribute;
  mjp_registerPlugin(&plugin);
}
