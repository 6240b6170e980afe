// tentacle_sim.tube_sdf: a MuJoCo SDF engine plugin (mjPLUGIN_SDF) for the wall of a lumen made of
// tubes. Segment i runs from a_i to b_i with radius ra_i at a_i and rb_i at b_i; for a point p,
// t_i = clamp((p - a_i).(b_i - a_i) / |b_i - a_i|^2, 0, 1) is its foot's parameter and
// d_i = |p - a_i - t_i (b_i - a_i)| its distance to the segment. The free space (the lumen) is where
//   phi(p) = max_i (ra_i + t_i (rb_i - ra_i) - d_i)
// is positive and the solid (the wall) where it is negative: phi is MuJoCo's signed distance of the
// wall, the clearance of tentacle_sim.anatomy.lumen. With `fillet` > 0, the creases where tubes
// meet (a bifurcation's carina, the inner corner of a daughter's turn) are rounded: the max of the
// best segments of two different tubes (chains of segments joined end to end where only two meet) is
// replaced by a conservative blend (see `blend`) that never exceeds it, so the wall the contacts see
// never lies beyond the sharp union that the clearance is measured against: a ridge is blunted by a
// smooth nose at most 0.18 fillet (fillet/8 on the ridge) into the lumen, instead of being cut. For
// untapered segments phi is the exact distance to the lumen surface inside the wall, and near the
// surface inside the lumen (away from the creases where branches join; deeper inside it is a lower
// bound); |grad phi| = 1 (1 + O(taper) when tapered), as MuJoCo's SDF narrowphase wants, except in
// the blends (between |grad a + grad b| / 2 on a ridge and 1.68). A query costs a few point-segment
// distances: a bounding-volume tree over the segments is searched by branch and bound.
//
// Queries come in bursts around one spot (MuJoCo's capsule-SDF narrowphase evaluates phi at about
// 86 points of each capsule's surface, every step), so each run-time instance keeps a cache: the
// segments that can matter anywhere in a ball B(c, R) around the last search centre c. With L the
// largest Lipschitz constant of a segment's phi (1 + taper), a segment can be the best, or within
// `fillet` of the best, at a point of the ball only if phi_i(c) >= max_j phi_j(c) - 2 L R - fillet;
// those are collected by one search at c, and a query inside the ball takes the max over them only.
// The result is the same as the full search's (the same segments win), at about two segment
// evaluations a query instead of a search (measured: 3.4x less time a query on the bronchial tree).
//
// Config attributes (MJCF <instance plugin=...><config key=... value=.../>, or MjSpec plugin.config):
//   segments  "ax ay az bx by bz ra rb  ax ay ..." in the geom's frame [m], 8 numbers a segment.
//   pad       margin added around the lumen's bounding box [m] (default 0.002).
//   fillet    blending distance k of the junctions' blend [m] (default 0: sharp). A knife-edge carina
//             makes MuJoCo's SDF narrowphase lose a tip pressed into it (measured: 0.3 mm deep, and
//             0.6-1.4 mm off the apex of tests/test_lumen_carina.py's Y); the blend's nose keeps the
//             contact. The nose rises from the faces as a smooth bump (up to 0.18 k): a thick link
//             wedged at a junction can snap over it (bench_lumen_contact.py r3 Y: 2.2 mm transient). The smooth maximum of the previous release (>= the
//             sharp max) cut the ridge by k/4 instead, and a 1 mm tip pressed tip-first onto a Y's
//             carina with 2 mN sank 1.9 mm into the sharp wall (tests/test_lumen_carina.py: now
//             0.025 mm clear of it).
//   gate      a contact bit (default "0": off), with
//   gate_contype  the contype bits of the geoms it manages (the tentacle's capsules). Every step
//             (mj_passive: the plugin is also a passive plugin, adding no force), each geom with
//             one of these contype bits (a shielded one has contype 0) loses the `gate` bit of its
//             conaffinity while its bounding sphere is farther from the wall than the pair's margin
//             and gap plus twice what it can move in a step, and has it otherwise (see
//             `gate_update`); the wall's contype is the `gate` bit, so only the geoms holding it
//             are tested against the wall. MuJoCo 4.2's capsule-SDF narrowphase costs about 86
//             distance queries a capsule, near the wall or not (measured); the gate skips those
//             that cannot touch. The bits live in mjModel: the gate serves one stepping mjData per
//             model; a new mjData gives every geom its bit back, and a second mjData running
//             mj_passive turns the gate off for that model for good (every bit back).
//   cache     "0" turns the query cache (above) off: every query searches the tree (to measure it;
//             default "1").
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
#include <stdio.h>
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

#define CACHE_MAX 48      // most segments a cached ball may hold
#define CACHE_GATHER 256  // scratch for gathering them

typedef struct {
  int valid;
  double centre[3];
  double radius2;         // squared radius of the ball [m^2]
  int n;
  int seg[CACHE_MAX];     // every segment that can matter inside the ball
} Cache;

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
  double lipschitz;  // largest |grad phi_i| of a segment: 1 + max |rb - ra| / |b - a|
  int gate;       // the run-time config's `gate` bit (0: off)
  int gate_contype;  // ... and `gate_contype`: the contype bits of the geoms it manages
  double* vprev;  // the gate: each geom's velocity (rot, lin) at the last step
  int use_cache;  // the run-time config's `cache` (the compiler's static trees never cache)
  Cache cache;    // run-time instances only (a tree per mjData); see the top of the file
} TubeTree;

#define LEAF_SIZE 4
#define NUM_PER_SEGMENT 8

static const char* kAttributes[] = {"segments", "pad", "voxel", "fillet", "cache", "gate", "gate_contype"};
#define NUM_ATTRIBUTES 7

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
  tree->lipschitz = 1;
  for (int i = 0; i < tree->n; i++) {
    const double* r = values + NUM_PER_SEGMENT * i;
    double len = sqrt((r[3] - r[0]) * (r[3] - r[0]) + (r[4] - r[1]) * (r[4] - r[1]) + (r[5] - r[2]) * (r[5] - r[2]));
    double taper = len > 0 ? fabs(r[7] - r[6]) / len : 0;
    tree->lipschitz = fmax(tree->lipschitz, 1 + taper);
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

// every segment whose phi at p exceeds max_j phi_j(p) - slack, by branch and bound on the tree, into
// seg[0..return) (at most cap; -1 when there are more); *best_out the max
static int gather(const TubeTree* tree, const double p[3], double slack, int* seg, double* value, int cap,
                  double* best_out) {
  int n = 0;
  double best = -INFINITY;
  int stack[128], top = 0;
  stack[top++] = 0;
  while (top) {
    const Node* nd = &tree->node[stack[--top]];
    double bound = nd->rmax - sqrt(box_dist2(nd, p));  // no segment below can beat this
    if (bound <= best - slack || (slack == 0 && bound <= best)) continue;
    if (nd->left < 0) {
      for (int j = nd->first; j < nd->first + nd->count; j++) {
        double phi = segment_phi(tree->seg + NUM_PER_SEGMENT * tree->order[j], p, NULL);
        if (phi <= best - slack) continue;
        if (phi > best) {
          best = phi;
          int kept = 0;  // drop what the new best leaves behind
          for (int c = 0; c < n; c++)
            if (value[c] > best - slack) { value[kept] = value[c]; seg[kept++] = seg[c]; }
          n = kept;
        }
        if (n == cap) return -1;
        value[n] = phi;
        seg[n++] = tree->order[j];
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
  *best_out = best;
  return n;
}

// the blended phi at p of candidate segments seg[0..n) with their values (that hold every segment
// within `fillet` of the best at p): with a the best value, b the best value of a segment of another
// tube (so that junctions are rounded and the polylines of single tubes are not bulged), s = a - b and
// x = s / fillet, the conservative blend
//   phi = a - u(s),   u = fillet (1 - x)^2 (1/8 + 3 x / 4) for x < 1, else 0,
// never above the sharp max a (u >= 0: the contact wall never lies beyond the union of tubes), equal
// to it where s >= fillet (u = u' = 0 there: C1), and smooth across the tie s = 0: max(a, b) has a
// kink of slope 1/2 in |a - b| there, which u'(0) = 1/2 cancels. At a tie phi = a - fillet/8 (the
// ridge of a carina is blunted by a nose fillet/8 high); u is largest, 0.1765 fillet, at x = 2/9.
// Gradient to match: (1 - u') grad a + u' grad b, u' = (1 - x)(1/2 - 9 x / 4) in [-0.34, 1/2].
#define BLEND_DEPTH 0.1765  // max of u / fillet (at x = 2/9: (7/9)^2 (1/8 + 1/6) = 0.17644)

static double blend(const TubeTree* tree, const int* seg, const double* value, int n, const double p[3],
                    double grad[3]) {
  double k = tree->fillet;
  int ia = 0, ib = -1;
  for (int c = 1; c < n; c++)
    if (value[c] > value[ia]) ia = c;
  if (k > 0)
    for (int c = 0; c < n; c++)
      if (c != ia && value[c] > value[ia] - k && (ib < 0 || value[c] > value[ib]) && !same_tube(tree, seg[ia], seg[c]))
        ib = c;
  double x = ib < 0 ? 1 : (value[ia] - value[ib]) / k;
  if (grad) {
    segment_phi(tree->seg + NUM_PER_SEGMENT * seg[ia], p, grad);
    if (x < 1) {
      double gb[3], du = (1 - x) * (0.5 - 2.25 * x);
      segment_phi(tree->seg + NUM_PER_SEGMENT * seg[ib], p, gb);
      for (int q = 0; q < 3; q++) grad[q] = (1 - du) * grad[q] + du * gb[q];
    }
  }
  return value[ia] - (x < 1 ? k * (1 - x) * (1 - x) * (0.125 + 0.75 * x) : 0);
}

// phi(p) by a full search of the tree
static double tree_distance(const TubeTree* tree, const double p[3], double grad[3]) {
  int seg[CACHE_GATHER];
  double value[CACHE_GATHER], best;
  int n = gather(tree, p, tree->fillet, seg, value, CACHE_GATHER, &best);
  if (n < 0) {  // more than CACHE_GATHER segments within `fillet` of the best: blend the best only
    n = gather(tree, p, 0, seg, value, CACHE_GATHER, &best);
    if (n < 0) n = CACHE_GATHER;
  }
  return blend(tree, seg, value, n, p, grad);
}

// (re)build the cache around p: the ball's radius is the best segment's larger radius (a capsule of
// the tentacle spans at most its lumen's diameter; measured on the bronchial tree: 13 builds for
// 2924 queries of 35 capsules, 2.1 segments a query), halved until its segments fit
static int cache_build(TubeTree* tree, const double p[3]) {
  Cache* c = &tree->cache;
  int seg[CACHE_GATHER];
  double value[CACHE_GATHER], best;
  int n = gather(tree, p, tree->fillet, seg, value, CACHE_GATHER, &best);
  if (n <= 0) return 0;
  int ia = 0;
  for (int i = 1; i < n; i++)
    if (value[i] > value[ia]) ia = i;
  const double* s = tree->seg + NUM_PER_SEGMENT * seg[ia];
  double radius = fmax(s[6], s[7]);
  for (int attempt = 0; attempt < 6; attempt++, radius *= 0.5) {
    n = gather(tree, p, 2 * tree->lipschitz * radius + tree->fillet, seg, value, CACHE_GATHER, &best);
    if (n < 0 || n > CACHE_MAX) continue;
    c->valid = 1;
    for (int q = 0; q < 3; q++) c->centre[q] = p[q];
    c->radius2 = radius * radius;
    c->n = n;
    memcpy(c->seg, seg, sizeof(int) * n);
    return 1;
  }
  return 0;
}

// phi(p) through the instance's cache (the same value as tree_distance)
static double cached_distance(TubeTree* tree, const double p[3], double grad[3]) {
  Cache* c = &tree->cache;
  if (!tree->use_cache) return tree_distance(tree, p, grad);
  double e[3] = {p[0] - c->centre[0], p[1] - c->centre[1], p[2] - c->centre[2]};
  if (!c->valid || e[0] * e[0] + e[1] * e[1] + e[2] * e[2] > c->radius2) {
    if (!cache_build(tree, p)) {
      c->valid = 0;
      return tree_distance(tree, p, grad);
    }
  }
  double value[CACHE_MAX];
  for (int i = 0; i < c->n; i++) value[i] = segment_phi(tree->seg + NUM_PER_SEGMENT * c->seg[i], p, NULL);
  return blend(tree, c->seg, value, c->n, p, grad);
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
  attribute[4] = 1;  // `cache` and `gate` are read at run time only
  attribute[5] = 1;
  attribute[6] = 1;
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

// ---- the contact gate (config `gate`) ----

// Which mjData runs the gate of a model: the bits are the model's, so only one may. An entry is
// freed when its owner is destroyed; the model itself is never touched there (it may be gone).
#define MAX_GATED 64
typedef struct {
  const mjModel* m;     // NULL: a free entry
  const mjData* owner;
  int instance;
  int shared;           // a second mjData ran mj_passive on the model: the gate is off for good
} Gate;
static Gate g_gate[MAX_GATED];

// the geoms the gate manages: the tentacle's (contype & gate_contype), not the wall
static int gated(const mjModel* m, const TubeTree* tree, int i, int wall) {
  return i != wall && (m->geom_contype[i] & tree->gate_contype);
}

// give every gated geom its bit (the state a model is compiled in)
static void gate_open_all(const mjModel* m, const TubeTree* tree, int wall) {
  int* conaffinity = (int*)m->geom_conaffinity;  // the bits are the model's, by design
  for (int i = 0; i < m->ngeom; i++)
    if (gated(m, tree, i, wall)) conaffinity[i] |= tree->gate;
}

static int wall_geom(const mjModel* m, int instance) {
  for (int i = 0; i < m->ngeom; i++)
    if (m->geom_type[i] == mjGEOM_SDF && m->geom_plugin[i] == instance) return i;
  return -1;
}

// 1 if `d` may run the gate of (m, instance)
static int gate_owner(const mjModel* m, const mjData* d, int instance, const TubeTree* tree, int wall) {
  Gate* empty = NULL;
  for (int i = 0; i < MAX_GATED; i++) {
    Gate* g = &g_gate[i];
    if (g->m == m && g->instance == instance) {
      if (g->shared) return 0;
      if (g->owner == d) return 1;
      g->shared = 1;  // a second mjData: every bit back, and no gate from now on
      gate_open_all(m, tree, wall);
      return 0;
    }
    if (!g->m && !empty) empty = g;
  }
  if (!empty) return 0;  // too many gated models at once: every contact is looked for
  empty->m = m;
  empty->owner = d;
  empty->instance = instance;
  empty->shared = 0;
  return 1;
}

// Every gated geom that the introducer does not shield (contype 0) keeps the bit unless its
// surface's least phi (bounded below through the Lipschitz constant L, see below) exceeds the
// pair's margin + gap plus
// 2 dt (|v| + |w| r + 2 |dv| + 2 |dw| r) (what it can move in the coming step, with room for its
// velocity to change by twice the last step's change) plus 0.05 mm. Runs in mj_passive, after the
// step's collision: the bits it sets are those of the next step's collision.
static void gate_update(const mjModel* m, mjData* d, int instance, TubeTree* tree) {
  int wall = wall_geom(m, instance);
  if (wall < 0 || !gate_owner(m, d, instance, tree, wall)) return;
  if (!tree->vprev) tree->vprev = (double*)calloc(6 * m->ngeom, sizeof(double));
  if (!tree->vprev) return;
  const mjtNum* wpos = d->geom_xpos + 3 * wall;
  const mjtNum* wmat = d->geom_xmat + 9 * wall;
  int* conaffinity = (int*)m->geom_conaffinity;
  double dt = m->opt.timestep;
  for (int i = 0; i < m->ngeom; i++) {
    if (!gated(m, tree, i, wall)) continue;
    double r = m->geom_rbound[i];
    mjtNum vel[6], e[3], local[3];
    mj_objectVelocity(m, d, mjOBJ_GEOM, i, vel, 0);
    double* vp = tree->vprev + 6 * i;
    double w = sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2]);
    double v = sqrt(vel[3] * vel[3] + vel[4] * vel[4] + vel[5] * vel[5]);
    double dw = sqrt((vel[0] - vp[0]) * (vel[0] - vp[0]) + (vel[1] - vp[1]) * (vel[1] - vp[1]) + (vel[2] - vp[2]) * (vel[2] - vp[2]));
    double dv = sqrt((vel[3] - vp[3]) * (vel[3] - vp[3]) + (vel[4] - vp[4]) * (vel[4] - vp[4]) + (vel[5] - vp[5]) * (vel[5] - vp[5]));
    for (int k = 0; k < 6; k++) vp[k] = vel[k];
    double reach = m->geom_margin[i] + m->geom_margin[wall] + m->geom_gap[i] + m->geom_gap[wall]
                   + 2 * dt * (v + w * r + 2 * dv + 2 * dw * r) + 5e-5;
    // the distance of its surface from the wall is at least phi at a point of its axis less L times
    // the farthest a surface point lies from that point: a capsule is sampled at its centre and both
    // ends of its axis (every axis point within half a half-length of one), another geom at its centre
    int capsule = m->geom_type[i] == mjGEOM_CAPSULE;
    double half = capsule ? m->geom_size[3 * i + 1] : 0;
    double near = INFINITY;
    for (int sample = capsule ? -1 : 0; sample <= (capsule ? 1 : 0); sample++) {
      for (int k = 0; k < 3; k++) e[k] = d->geom_xpos[3 * i + k] + sample * half * d->geom_xmat[9 * i + 3 * k + 2] - wpos[k];
      for (int k = 0; k < 3; k++) local[k] = wmat[k] * e[0] + wmat[3 + k] * e[1] + wmat[6 + k] * e[2];
      near = fmin(near, cached_distance(tree, local, NULL));
    }
    // the blend lies between the sharp max and BLEND_DEPTH fillet below it, and the sharp max is
    // L-Lipschitz: phi(surface) >= phi(sample) - L extent - BLEND_DEPTH fillet
    double extent = capsule ? m->geom_size[3 * i] + 0.5 * half : r;
    if (near - tree->lipschitz * extent - BLEND_DEPTH * tree->fillet > reach)
      conaffinity[i] &= ~tree->gate;
    else
      conaffinity[i] |= tree->gate;
  }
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
  const char* cache = mj_getPluginConfig(m, instance, "cache");
  tree->use_cache = !(cache && strcmp(cache, "0") == 0);
  const char* gate = mj_getPluginConfig(m, instance, "gate");
  const char* gate_contype = mj_getPluginConfig(m, instance, "gate_contype");
  tree->gate = (gate && gate[0]) ? atoi(gate) : 0;
  tree->gate_contype = (gate_contype && gate_contype[0]) ? atoi(gate_contype) : 0;
  if (tree->gate && tree->gate_contype) {
    int wall = wall_geom(m, instance);
    if (wall >= 0) gate_open_all(m, tree, wall);  // a new mjData starts with every contact looked for
  } else {
    tree->gate = 0;
  }
  d->plugin_data[instance] = (uintptr_t)tree;
  return 0;
}

static void tube_destroy(mjData* d, int instance) {
  TubeTree* tree = (TubeTree*)d->plugin_data[instance];
  for (int i = 0; i < MAX_GATED; i++)  // its owner is gone: free the entry (the model may be gone too)
    if (g_gate[i].m && g_gate[i].instance == instance && g_gate[i].owner == d) memset(&g_gate[i], 0, sizeof(Gate));
  if (tree) {
    free(tree->vprev);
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

static void tube_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  TubeTree* tree = (TubeTree*)d->plugin_data[instance];
  if (capability_bit == mjPLUGIN_PASSIVE && tree && tree->gate) gate_update(m, d, instance, tree);
}

static mjtNum tube_distance(const mjtNum point[3], const mjData* d, int instance) {
  return cached_distance((TubeTree*)d->plugin_data[instance], point, NULL);
}

static void tube_gradient(mjtNum gradient[3], const mjtNum point[3], const mjData* d, int instance) {
  cached_distance((TubeTree*)d->plugin_data[instance], point, gradient);
}

// for tests (through ctypes): phi and its gradient at n points (3n numbers) of the lumen `segments`
// with `fillet`, by the full search (cached = 0) or through one cache as an instance uses it;
// returns 0, or -1 for a bad config
int tentacle_tube_sdf_eval(const char* segments, double fillet, const double* points, int n, int cached,
                           double* phi, double* grad) {
  char text[64];
  snprintf(text, sizeof(text), "%.17g", fillet);
  TubeTree tree;
  if (parse_tree(&tree, segments, NULL, NULL, text) != 0) return -1;
  tree.use_cache = 1;
  for (int i = 0; i < n; i++)
    phi[i] = cached ? cached_distance(&tree, points + 3 * i, grad + 3 * i) : tree_distance(&tree, points + 3 * i, grad + 3 * i);
  free_tree(&tree);
  return 0;
}

mjPLUGIN_LIB_INIT(tentacle_sim_tube_sdf) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "tentacle_sim.tube_sdf";
  plugin.capabilityflags |= mjPLUGIN_SDF | mjPLUGIN_PASSIVE;  // passive: the gate, no force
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
