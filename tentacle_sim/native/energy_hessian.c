/* The exact Hessian of the chain's potential energy in its hinge angles, and the sign test of its
 * smallest eigenvalue: `tentacle_sim.chain.energy.hessian` and `FrameMetrics._stable`'s two
 * Cholesky factorizations, in C (called through ctypes by `tentacle_sim.chain.native_hessian`).
 *
 * Not a MuJoCo plugin: it reads the kinematics MuJoCo left in mjData (xpos, xmat, xipos, xaxis,
 * xanchor, by MuJoCo id) through raw pointers, after mj_kinematics. The formulas are those of the
 * module docstring of chain/energy.py; the notation follows it. SI units throughout.
 *
 *   th_energy_hessian: d2U/dq2 (nv, nv), row-major, symmetric [N m/rad]
 *   th_definite_sign:  +1 when h[free, free] - delta I has a Cholesky factorization, -1 when
 *                      h[free, free] + delta I has none, 0 in between, delta = 1e-9 max|h[free, free]|
 *   th_cholesky_solve: x of (L L^T) x = b from a Cholesky factor L (the static solver's Newton steps)
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    int nv;                       /* hinges */
    int nbody;                    /* layout bodies (clamp outwards) */
    const int *dof_body;          /* (nv) layout body of each hinge */
    const int *dof_joint;         /* (nv) MuJoCo joint id of each hinge: rows of xaxis, xanchor */
    const int *body_id;           /* (nbody) MuJoCo body id of each layout body */
    const double *stiffness;      /* (nv) hinge stiffness [N m/rad] */
    const double *moments_local;  /* (nbody, 3) dipole moment in the body frame [A m^2] */
    const double *body_mass;      /* MjModel.body_mass, by MuJoCo body id [kg] */
    const double *xpos, *xmat, *xipos, *xaxis, *xanchor;  /* MjData arrays */
} th_chain;

typedef struct {
    int n;                        /* point dipoles fixed in bodies */
    const int *body;              /* (n) layout body, or -1: carried by the clamp (never moves) */
    const int *body_id;           /* (n) MuJoCo body id of the carrier */
    const double *offset;         /* (n, 3) position in the carrier's frame [m] */
    const double *moment_local;   /* (n, 3) moment in the carrier's frame [A m^2] */
    int npair;                    /* interacting pairs (a, b), or 0 */
    const int *pairs;             /* (npair, 2) */
} th_points;

typedef struct {
    int n;                        /* external point dipoles */
    const double *position;       /* (n, 3) world [m] */
    const double *moment;         /* (n, 3) world [A m^2] */
} th_dipoles;

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double *a, const double *b, double *out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static void rotate(const double *rot, const double *v, double *out) {  /* out = R v, R row-major */
    for (int i = 0; i < 3; i++) out[i] = rot[3 * i] * v[0] + rot[3 * i + 1] * v[1] + rot[3 * i + 2] * v[2];
}

/* Copy the lower triangle (diagonal included) of the nv x nv `h` onto its upper one. */
static void mirror_lower(double *h, int nv) {
    for (int j = 0; j < nv; j++)
        for (int k = 0; k < j; k++) h[k * nv + j] = h[j * nv + k];
}

/* World positions and moments of `pts` at the current kinematics. */
static void world_points(const th_chain *c, const th_points *pts, double *pos, double *mom) {
    for (int a = 0; a < pts->n; a++) {
        const double *rot = c->xmat + 9 * pts->body_id[a];
        rotate(rot, pts->offset + 3 * a, pos + 3 * a);
        for (int i = 0; i < 3; i++) pos[3 * a + i] += c->xpos[3 * pts->body_id[a] + i];
        rotate(rot, pts->moment_local + 3 * a, mom + 3 * a);
    }
}

/* Elastic + homogeneous-field magnetic + gravity terms, lower triangle of h. */
static void chain_terms(const th_chain *c, const double *b, const double *g, double *h, double *work) {
    int nb = c->nbody, nv = c->nv;
    double *msum = work, *fsum = msum + 3 * nb, *tsum = fsum + 3 * nb, *cfsum = tsum + 3 * nb, *ssum = cfsum + 9 * nb;
    double *w = ssum + nb, *sigma = w + 3 * nv;
    double m_acc[3] = {0, 0, 0}, f_acc[3] = {0, 0, 0}, t_acc[3] = {0, 0, 0}, cf_acc[9] = {0}, s_acc = 0.0;
    for (int i = nb - 1; i >= 0; i--) {  /* loads beyond each body: reverse cumulative sums */
        int id = c->body_id[i];
        double m[3], f[3], t1[3], t2[3];
        const double *p = c->xipos + 3 * id;
        rotate(c->xmat + 9 * id, c->moments_local + 3 * i, m);
        for (int k = 0; k < 3; k++) f[k] = c->body_mass[id] * g[k];
        cross3(m, b, t1);
        cross3(p, f, t2);
        for (int k = 0; k < 3; k++) {
            m_acc[k] += m[k];
            f_acc[k] += f[k];
            t_acc[k] += t1[k] + t2[k];
            for (int l = 0; l < 3; l++) cf_acc[3 * k + l] += p[k] * f[l];
        }
        s_acc += dot3(p, f);
        memcpy(msum + 3 * i, m_acc, sizeof m_acc);
        memcpy(fsum + 3 * i, f_acc, sizeof f_acc);
        memcpy(tsum + 3 * i, t_acc, sizeof t_acc);
        memcpy(cfsum + 9 * i, cf_acc, sizeof cf_acc);
        ssum[i] = s_acc;
    }
    for (int j = 0; j < nv; j++) {
        int bj = c->dof_body[j], jnt = c->dof_joint[j];
        const double *a = c->xaxis + 3 * jnt, *p = c->xanchor + 3 * jnt;
        const double *fj = fsum + 3 * bj, *mj = msum + 3 * bj;
        double pf[3], torque[3], axt[3], cf[9];
        cross3(p, fj, pf);
        for (int k = 0; k < 3; k++) torque[k] = tsum[3 * bj + k] - pf[k];  /* about the anchor */
        for (int k = 0; k < 9; k++) cf[k] = cfsum[9 * bj + k] - p[k / 3] * fj[k % 3];  /* C_j = sum r_b f_b^T */
        double s = ssum[bj] - dot3(p, fj), am = dot3(a, mj);
        cross3(a, torque, axt);
        for (int k = 0; k < 3; k++)
            w[3 * j + k] = -axt[k] - am * b[k] - (cf[k] * a[0] + cf[3 + k] * a[1] + cf[6 + k] * a[2]);
        sigma[j] = dot3(mj, b) + s;
    }
    for (int j = 0; j < nv; j++) {
        const double *aj = c->xaxis + 3 * c->dof_joint[j];
        for (int k = 0; k <= j; k++) {
            const double *ak = c->xaxis + 3 * c->dof_joint[k];
            h[j * nv + k] = dot3(ak, w + 3 * j) + sigma[j] * dot3(aj, ak);
        }
        h[j * nv + j] += c->stiffness[j];
    }
}

/* a_k^T D_j a_j - (a_k . a_j) tr D_j, D_j = sum over points beyond j of (p_a - p_j) g_p^T + m_a g_m^T:
 * the second-derivative-of-x part of the position-dependent terms, added to the lower triangle. */
static void curvature_terms(const th_chain *c, const th_points *pts, const double *pos, const double *mom,
                            const double *grad, double *h, double *work) {
    int nb = c->nbody, nv = c->nv;
    double *outer = work, *force = outer + 9 * nb, *u = force + 3 * nb, *tr = u + 3 * nv;
    memset(outer, 0, sizeof(double) * 12 * nb);
    for (int a = 0; a < pts->n; a++) {
        int bd = pts->body[a];
        if (bd < 0) continue;
        const double *gp = grad + 6 * a, *gm = gp + 3;
        for (int i = 0; i < 3; i++) {
            for (int l = 0; l < 3; l++) outer[9 * bd + 3 * i + l] += pos[3 * a + i] * gp[l] + mom[3 * a + i] * gm[l];
            force[3 * bd + i] += gp[i];
        }
    }
    for (int i = nb - 2; i >= 0; i--) {
        for (int k = 0; k < 9; k++) outer[9 * i + k] += outer[9 * (i + 1) + k];
        for (int k = 0; k < 3; k++) force[3 * i + k] += force[3 * (i + 1) + k];
    }
    for (int j = 0; j < nv; j++) {
        int bj = c->dof_body[j];
        const double *a = c->xaxis + 3 * c->dof_joint[j], *p = c->xanchor + 3 * c->dof_joint[j];
        double d[9];
        for (int k = 0; k < 9; k++) d[k] = outer[9 * bj + k] - p[k / 3] * force[3 * bj + k % 3];
        rotate(d, a, u + 3 * j);  /* D_j a_j */
        tr[j] = d[0] + d[4] + d[8];
    }
    for (int j = 0; j < nv; j++) {
        const double *aj = c->xaxis + 3 * c->dof_joint[j];
        for (int k = 0; k <= j; k++) {
            const double *ak = c->xaxis + 3 * c->dof_joint[k];
            h[j * nv + k] += dot3(ak, u + 3 * j) - tr[j] * dot3(ak, aj);
        }
    }
}

/* dx/dq_j of point a, x = (p_a, m_a): (a_j x (p_a - p_j), a_j x m_a), or zero when j does not move a. */
static void point_jacobian(const th_chain *c, int j, int body, const double *pos, const double *mom, double *out) {
    if (body < 0 || c->dof_body[j] > body) {
        memset(out, 0, 6 * sizeof(double));
        return;
    }
    const double *a = c->xaxis + 3 * c->dof_joint[j], *p = c->xanchor + 3 * c->dof_joint[j];
    double r[3] = {pos[0] - p[0], pos[1] - p[1], pos[2] - p[2]};
    cross3(a, r, out);
    cross3(a, mom, out + 3);
}

/* J^T (d2U/dx2) J for a dense d2U/dx2 (6n x 6n): lower triangle of h. */
static void dense_chain_rule(const th_chain *c, const th_points *pts, const double *pos, const double *mom,
                             const double *hxx, double *h, double *work) {
    int n6 = 6 * pts->n, nv = c->nv;
    double *jac = work, *t = jac + n6 * nv;  /* both (6n, nv), row-major */
    for (int a = 0; a < pts->n; a++)
        for (int j = 0; j < nv; j++) {
            double col[6];
            point_jacobian(c, j, pts->body[a], pos + 3 * a, mom + 3 * a, col);
            for (int r = 0; r < 6; r++) jac[(6 * a + r) * nv + j] = col[r];
        }
    memset(t, 0, sizeof(double) * n6 * nv);
    for (int r = 0; r < n6; r++)
        for (int s = 0; s < n6; s++) {
            double hrs = hxx[r * n6 + s];
            if (hrs == 0.0) continue;
            const double *js = jac + s * nv;
            double *tr = t + r * nv;
            for (int k = 0; k < nv; k++) tr[k] += hrs * js[k];
        }
    for (int r = 0; r < n6; r++) {
        const double *jr = jac + r * nv, *tr = t + r * nv;
        for (int j = 0; j < nv; j++) {
            if (jr[j] == 0.0) continue;
            for (int k = 0; k <= j; k++) h[j * nv + k] += jr[j] * tr[k];
        }
    }
}

/* J^T (d2U/dx2) J for a block-diagonal d2U/dx2 (one symmetric 6x6 block per point), lower triangle of h.
 * dx_a/dq_j = M_a z_j with z_j = (a_j, (p_j - o) x a_j) and M_a = [[-[p_a - o]x, I], [-[m_a]x, 0]], so
 * the sum over the points beyond j and k is z_j^T S z_k with S the reverse cumulative sum over bodies
 * of M_a^T H_a M_a: O(nv^2) instead of O(n nv^2). o, any fixed point, keeps the lever arms short. */
static void block_chain_rule(const th_chain *c, const th_points *pts, const double *pos, const double *mom,
                             const double *blocks, double *h, double *work) {
    int nb = c->nbody, nv = c->nv;
    double *sum = work, *z = sum + 36 * nb, *y = z + 6 * nv;
    const double *o = c->xanchor + 3 * c->dof_joint[0];
    memset(sum, 0, sizeof(double) * 36 * nb);
    for (int a = 0; a < pts->n; a++) {
        int bd = pts->body[a];
        if (bd < 0) continue;
        const double *p = pos + 3 * a, *m = mom + 3 * a, *hb = blocks + 36 * a;
        double q[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]}, mm[36] = {0}, hm[36], *acc = sum + 36 * bd;
        double px[9] = {0, -q[2], q[1], q[2], 0, -q[0], -q[1], q[0], 0};  /* [q]x */
        double mx[9] = {0, -m[2], m[1], m[2], 0, -m[0], -m[1], m[0], 0};
        for (int i = 0; i < 3; i++)
            for (int l = 0; l < 3; l++) {
                mm[6 * i + l] = -px[3 * i + l];
                mm[6 * (3 + i) + l] = -mx[3 * i + l];
            }
        for (int i = 0; i < 3; i++) mm[6 * i + 3 + i] = 1.0;
        for (int i = 0; i < 6; i++)  /* H_a M_a */
            for (int l = 0; l < 6; l++) {
                double s = 0.0;
                for (int r = 0; r < 6; r++) s += hb[6 * i + r] * mm[6 * r + l];
                hm[6 * i + l] = s;
            }
        for (int i = 0; i < 6; i++)  /* M_a^T H_a M_a */
            for (int l = 0; l < 6; l++) {
                double s = 0.0;
                for (int r = 0; r < 6; r++) s += mm[6 * r + i] * hm[6 * r + l];
                acc[6 * i + l] += s;
            }
    }
    for (int i = nb - 2; i >= 0; i--)
        for (int k = 0; k < 36; k++) sum[36 * i + k] += sum[36 * (i + 1) + k];
    for (int j = 0; j < nv; j++) {
        const double *a = c->xaxis + 3 * c->dof_joint[j], *p = c->xanchor + 3 * c->dof_joint[j];
        double q[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]}, *zj = z + 6 * j;
        memcpy(zj, a, 3 * sizeof(double));
        cross3(q, a, zj + 3);
        const double *s = sum + 36 * c->dof_body[j];
        for (int i = 0; i < 6; i++) {
            double v = 0.0;
            for (int l = 0; l < 6; l++) v += s[6 * i + l] * zj[l];
            y[6 * j + i] = v;
        }
    }
    for (int j = 0; j < nv; j++)
        for (int k = 0; k <= j; k++) {  /* S of the more distal of the two: the points both move */
            const double *yy = c->dof_body[k] <= c->dof_body[j] ? y + 6 * j : y + 6 * k;
            const double *zz = c->dof_body[k] <= c->dof_body[j] ? z + 6 * k : z + 6 * j;
            double v = 0.0;
            for (int l = 0; l < 6; l++) v += yy[l] * zz[l];
            h[j * nv + k] += v;
        }
}

/* dB_i/dx_j of a dipole m at offset r (row-major 3x3) from k5 = K / r^5, inv2 = 1 / r^2, mr = m.r. */
static void dipole_gradient(const double *r, const double *m, double k5, double inv2, double mr, double *out) {
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            out[3 * i + j] = k5 * (3.0 * (r[i] * m[j] + m[i] * r[j] + (i == j ? mr : 0.0)) - 15.0 * mr * inv2 * r[i] * r[j]);
}

/* Gradient (12) and Hessian (12 x 12) of one pair's energy U = -m_a . B_b(r), r = p_a - p_b,
 * in x = (p_a, m_a, p_b, m_b): `dipoles._one_pair_derivatives`. */
static void pair_derivatives(const double *r, const double *ma, const double *mb, double kd, double *grad, double *hess) {
    double inv2 = 1.0 / dot3(r, r), inv = sqrt(inv2), k3 = kd * inv * inv2, k5 = k3 * inv2;
    double ar = dot3(ma, r), br = dot3(mb, r), ab = dot3(ma, mb), ga[9], gb[9], k[9], d[9];
    dipole_gradient(r, mb, k5, inv2, br, gb);
    dipole_gradient(r, ma, k5, inv2, ar, ga);
    for (int j = 0; j < 3; j++) {
        double dp = -(ma[0] * gb[j] + ma[1] * gb[3 + j] + ma[2] * gb[6 + j]);  /* dU/dp_a */
        grad[j] = dp;
        grad[3 + j] = -(k5 * 3.0 * br * r[j] - k3 * mb[j]);
        grad[6 + j] = -dp;
        grad[9 + j] = -(k5 * 3.0 * ar * r[j] - k3 * ma[j]);
    }
    double c5 = 3.0 * inv * inv2 * inv2, c7 = 15.0 * inv * inv2 * inv2 * inv2, c9 = 105.0 * inv * inv2 * inv2 * inv2 * inv2;
    for (int j = 0; j < 3; j++)
        for (int l = 0; l < 3; l++) {
            double e = j == l ? 1.0 : 0.0, rr = r[j] * r[l];
            k[3 * j + l] = -kd * (c5 * (ab * e + mb[j] * ma[l] + ma[j] * mb[l])
                                  - c7 * (ab * rr + ar * (mb[j] * r[l] + r[j] * mb[l])
                                          + br * (ma[j] * r[l] + r[j] * ma[l] + ar * e))
                                  + c9 * ar * br * rr);
            d[3 * j + l] = -(3.0 * k5 * rr - k3 * e);
        }
    memset(hess, 0, 144 * sizeof(double));
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double kij = k[3 * i + j], gbij = gb[3 * i + j], gbji = gb[3 * j + i], gaij = ga[3 * i + j], gaji = ga[3 * j + i];
#define H(row, col) hess[12 * (row) + (col)]
            H(i, j) = kij;            H(6 + i, 6 + j) = kij;
            H(i, 6 + j) = -kij;       H(6 + i, j) = -kij;
            H(i, 3 + j) = -gbji;      H(3 + i, j) = -gbij;
            H(6 + i, 3 + j) = gbji;   H(3 + i, 6 + j) = gbij;
            H(i, 9 + j) = -gaji;      H(9 + i, j) = -gaij;
            H(6 + i, 9 + j) = gaji;   H(9 + i, 6 + j) = gaij;
            H(3 + i, 9 + j) = d[3 * i + j];
            H(9 + i, 3 + j) = d[3 * j + i];
#undef H
        }
}

/* The magnet-magnet interaction over `pts->pairs`. */
static int interaction_terms(const th_chain *c, const th_points *pts, double kd, double *h) {
    int n = pts->n, n6 = 6 * n, nv = c->nv, nb = c->nbody;
    size_t need = 6 * (size_t)n + 6 * (size_t)n + (size_t)n6 * n6 + 2 * (size_t)n6 * nv + 12 * (size_t)nb + 4 * (size_t)nv;
    double *pos = calloc(need, sizeof(double));
    if (!pos) return -1;
    double *mom = pos + 3 * n, *grad = mom + 3 * n, *hxx = grad + 6 * n, *work = hxx + (size_t)n6 * n6;
    world_points(c, pts, pos, mom);
    for (int k = 0; k < pts->npair; k++) {
        int a = pts->pairs[2 * k], b = pts->pairs[2 * k + 1];
        double r[3] = {pos[3 * a] - pos[3 * b], pos[3 * a + 1] - pos[3 * b + 1], pos[3 * a + 2] - pos[3 * b + 2]};
        double g12[12], h12[144];
        pair_derivatives(r, mom + 3 * a, mom + 3 * b, kd, g12, h12);
        int at[2] = {6 * a, 6 * b};
        for (int u = 0; u < 2; u++) {
            for (int i = 0; i < 6; i++) grad[at[u] + i] += g12[6 * u + i];
            for (int v = 0; v < 2; v++)
                for (int i = 0; i < 6; i++)
                    for (int j = 0; j < 6; j++) hxx[(at[u] + i) * n6 + at[v] + j] += h12[12 * (6 * u + i) + 6 * v + j];
        }
    }
    dense_chain_rule(c, pts, pos, mom, hxx, h, work);
    curvature_terms(c, pts, pos, mom, grad, h, work);
    free(pos);
    return 0;
}

/* External point dipoles acting on the moments `pts` (U = -sum m_a . B(p_a)). */
static int external_terms(const th_chain *c, const th_points *pts, const th_dipoles *ext, double kd, double *h) {
    int n = pts->n, nv = c->nv, nb = c->nbody;
    size_t need = 12 * (size_t)n + 36 * (size_t)n + 36 * (size_t)nb + 12 * (size_t)nv + 12 * (size_t)nb + 4 * (size_t)nv;
    double *pos = calloc(need, sizeof(double));
    if (!pos) return -1;
    double *mom = pos + 3 * n, *grad = mom + 3 * n, *blocks = grad + 6 * n, *work = blocks + 36 * (size_t)n;
    world_points(c, pts, pos, mom);
    for (int a = 0; a < n; a++) {
        const double *p = pos + 3 * a, *mo = mom + 3 * a;
        double field[3] = {0, 0, 0}, grd[9] = {0}, kp[9] = {0};
        for (int e = 0; e < ext->n; e++) {
            const double *m = ext->moment + 3 * e;
            double r[3] = {p[0] - ext->position[3 * e], p[1] - ext->position[3 * e + 1], p[2] - ext->position[3 * e + 2]};
            double inv2 = 1.0 / dot3(r, r), inv = sqrt(inv2), k3 = kd * inv * inv2, k5 = k3 * inv2, k7 = k5 * inv2, k9 = k7 * inv2;
            double mr = dot3(m, r), om = dot3(mo, m), orr = dot3(mo, r), g1[9];
            for (int i = 0; i < 3; i++) field[i] += 3.0 * k5 * mr * r[i] - k3 * m[i];
            dipole_gradient(r, m, k5, inv2, mr, g1);
            for (int i = 0; i < 9; i++) grd[i] += g1[i];
            for (int j = 0; j < 3; j++)  /* sum_i mo_i d2B_i/dx_j dx_k */
                for (int k = 0; k < 3; k++) {
                    double e = j == k ? 1.0 : 0.0;
                    kp[3 * j + k] += 3.0 * k5 * (om * e + m[j] * mo[k] + m[k] * mo[j])
                                     - 15.0 * k7 * (om * r[j] * r[k] + orr * (m[j] * r[k] + m[k] * r[j])
                                                    + mr * (mo[j] * r[k] + mo[k] * r[j] + orr * e))
                                     + 105.0 * k9 * mr * orr * r[j] * r[k];
                }
        }
        double *ga = grad + 6 * a, *hb = blocks + 36 * a;
        for (int j = 0; j < 3; j++) {
            ga[j] = -(mo[0] * grd[j] + mo[1] * grd[3 + j] + mo[2] * grd[6 + j]);
            ga[3 + j] = -field[j];
            for (int k = 0; k < 3; k++) {
                hb[6 * j + k] = -kp[3 * j + k];
                hb[6 * j + 3 + k] = -grd[3 * k + j];  /* d2U/dp_j dm_k = -dB_k/dx_j */
                hb[6 * (3 + j) + k] = -grd[3 * j + k];
            }
        }
    }
    block_chain_rule(c, pts, pos, mom, blocks, h, work);
    curvature_terms(c, pts, pos, mom, grad, h, work);
    free(pos);
    return 0;
}

/* d2U/dq2 [N m/rad] into h (nv x nv, row-major). `interacting` (with pairs) and `field_points` may be
 * NULL; field_points is read only when ext has dipoles. Returns 0, or -1 when out of memory. */
int th_energy_hessian(const th_chain *c, const th_points *interacting, const th_points *field_points,
                      const th_dipoles *ext, const double *b, const double *g, double k_dipole, double *h) {
    int nv = c->nv, nb = c->nbody;
    if (nv == 0) return 0;
    double *work = malloc(sizeof(double) * (22 * (size_t)nb + 4 * (size_t)nv));
    if (!work) return -1;
    chain_terms(c, b, g, h, work);
    free(work);
    if (interacting && interacting->npair > 0 && interaction_terms(c, interacting, k_dipole, h)) return -1;
    if (ext && ext->n > 0 && field_points && field_points->n > 0 && external_terms(c, field_points, ext, k_dipole, h))
        return -1;
    mirror_lower(h, nv);
    return 0;
}

/* x . y over n entries, in four partial sums: one chain of dependent additions would wait on each. */
static double dot(const double *x, const double *y, int n) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int k = 0;
    for (; k + 4 <= n; k += 4) {
        s0 += x[k] * y[k];
        s1 += x[k + 1] * y[k + 1];
        s2 += x[k + 2] * y[k + 2];
        s3 += x[k + 3] * y[k + 3];
    }
    for (; k < n; k++) s0 += x[k] * y[k];
    return (s0 + s1) + (s2 + s3);
}

/* Whether the m x m row-major `a` has a Cholesky factorization (its lower triangle is overwritten by the
 * factor). Left-looking: row i of the factor from dot products with the rows above it. */
static int cholesky(double *a, int m) {
    for (int j = 0; j < m; j++) {
        double *rj = a + (size_t)j * m, d = rj[j] - dot(rj, rj, j);
        if (!(d > 0.0)) return 0;  /* also NaN */
        d = sqrt(d);
        rj[j] = d;
        for (int i = j + 1; i < m; i++) {
            double *ri = a + (size_t)i * m;
            ri[j] = (ri[j] - dot(ri, rj, j)) / d;
        }
    }
    return 1;
}

/* The sign of the smallest eigenvalue of h[idx, idx] (n x n h, m indices) where Cholesky factorizations
 * settle it: +1 (h - delta I positive definite), -1 (h + delta I not), 0 (the band between, or no memory). */
int th_definite_sign(const double *h, int n, const int *idx, int m) {
    if (m == 0) return 1;
    double *sub = malloc(sizeof(double) * (size_t)m * m);
    if (!sub) return 0;
    double top = 0.0;
    for (int i = 0; i < m; i++)
        for (int j = 0; j < m; j++) {
            double v = h[(size_t)idx[i] * n + idx[j]];
            sub[(size_t)i * m + j] = v;
            if (fabs(v) > top || v != v) top = v != v ? v : fabs(v);
        }
    double delta = 1e-9 * top;
    int sign = 0;
    for (int i = 0; i < m; i++) sub[(size_t)i * m + i] -= delta;
    if (cholesky(sub, m)) {
        sign = 1;
    } else {
        for (int i = 0; i < m; i++)
            for (int j = 0; j <= i; j++) sub[(size_t)i * m + j] = h[(size_t)idx[i] * n + idx[j]];
        for (int i = 0; i < m; i++) sub[(size_t)i * m + i] += delta;
        sign = cholesky(sub, m) ? 0 : -1;
    }
    free(sub);
    return sign;
}

/* Solves (L L^T) x = b for the n x n row-major lower-triangular factor L (numpy.linalg.cholesky's):
 * the two triangular substitutions, O(n^2), that numpy has no routine for (its general solve is an
 * O(n^3) LU factorization of a matrix already factored). */
void th_cholesky_solve(const double *l, int n, const double *b, double *x) {
    for (int i = 0; i < n; i++) {  /* L y = b, y in x */
        const double *ri = l + (size_t)i * n;
        x[i] = (b[i] - dot(ri, x, i)) / ri[i];
    }
    for (int i = n - 1; i >= 0; i--) {  /* L^T x = y: column i of L is row i of L^T */
        double s = x[i];
        for (int k = i + 1; k < n; k++) s -= l[(size_t)k * n + i] * x[k];
        x[i] = s / l[(size_t)i * n + i];
    }
}
