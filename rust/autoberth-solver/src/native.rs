//! The docking cost of `autoberth.ocp` and its exact adjoint gradient, hand-written.
//!
//! Same formulation, same parameter layout (constants generated from `ParamLayout`), same
//! arithmetic as the CasADi functions; tests compare the two at random points. What this adds is
//! skipping: an obstacle term is a product of (capped) hinges, so it and its gradient are exactly
//! zero as soon as one half-space test fails, and a switched-off slot costs nothing. The CasADi
//! code evaluates every slot at every stage; this code touches only the terms that are live.
//!
//! Decision vector z in [0, 1]^(3N); nu_k = nu_min + (nu_max - nu_min) z_k.

#![allow(clippy::needless_range_loop)]

/// The parameter layout, slot field offsets and status strings, generated from Python.
#[allow(dead_code)]
mod layout {
    include!(env!("AUTOBERTH_LAYOUT"));
}
pub use layout::*;

pub const NZ: usize = 3 * HORIZON;

const TAU: [f64; 4] = [0.0, 0.5 * DT, 0.5 * DT, DT];
/// m: a static slot is pruned only when the rollout's box is this far outside one of its edges.
const PRUNE_MARGIN: f64 = 1e-6;
const RK_W: [f64; 4] = [1.0, 2.0, 2.0, 1.0];

/// Indices (ascending) of the slots or rows that are switched on, so that the loops over them
/// touch only those: scanning the on-flags of 16 + 8 + 4 slots at every point was most of the
/// time of a point's terms. Ascending order keeps the sums in the order of the full loops.
#[derive(Clone, Copy)]
struct Index<const M: usize> {
    idx: [usize; M],
    n: usize,
}

impl<const M: usize> Index<M> {
    fn of(on: &[bool; M]) -> Self {
        let mut out = Index { idx: [0; M], n: 0 };
        for (i, &b) in on.iter().enumerate() {
            if b {
                out.idx[out.n] = i;
                out.n += 1;
            }
        }
        out
    }

    #[inline]
    fn iter(&self) -> std::iter::Copied<std::slice::Iter<'_, usize>> {
        self.idx[..self.n].iter().copied()
    }
}

/// Per-call data decoded once from p.
struct Params<'a> {
    p: &'a [f64],
    lo: [f64; 3],
    span: [f64; 3],
    w: &'a [f64],
    off: f64,
    half: [f64; 2], // L/2, B/2: the real hull rectangle
    // moving obstacles: cos and sin of the rotation, 1/a^2 and 1/b^2, on flag
    mov_trig: [[f64; 4]; N_MOVING],
    mov_on: [bool; N_MOVING],
    static_on: [bool; N_STATIC],
    // per static slot: how far from the hull centre its terms can reach (circles: |off| plus
    // the circle padding beyond the half-spaces; hull terms: the grown rectangle's half-diagonal)
    static_reach: [f64; N_STATIC],
    boundary_on: [bool; N_BOUNDARY],
    // the same flags as index lists (`index`, after `prune`); boundary_hull: the rows on whose
    // `hull_on` is set too
    statics: Index<N_STATIC>,
    boundaries: Index<N_BOUNDARY>,
    boundary_hull: Index<N_BOUNDARY>,
    movings: Index<N_MOVING>,
    // path segments: start, direction, 1 / (|seg|^2 + eps)
    seg: [[f64; 5]; N_PATH - 1],
    // per segment: midpoint and half length (a disc around it bounds its distance from below)
    seg_disc: [[f64; 3]; N_PATH - 1],
    // sin and cos of the berth heading eta_f[2]
    psi_f: (f64, f64),
}

impl<'a> Params<'a> {
    fn new(p: &'a [f64]) -> Self {
        let mut lo = [0.0; 3];
        let mut span = [0.0; 3];
        for i in 0..3 {
            lo[i] = p[OFF_NU_MIN + i];
            span[i] = p[OFF_NU_MAX + i] - p[OFF_NU_MIN + i];
        }
        let mut mov_trig = [[0.0; 4]; N_MOVING];
        let mut mov_on = [false; N_MOVING];
        for n in 0..N_MOVING {
            let s = &p[OFF_MOVING + n * MOVING_WIDTH..OFF_MOVING + (n + 1) * MOVING_WIDTH];
            mov_on[n] = s[MOVING_ON] != 0.0;
            if mov_on[n] {
                let (a, b) = (s[MOVING_SEMI_AXES], s[MOVING_SEMI_AXES + 1]);
                let th = s[MOVING_ROTATION];
                mov_trig[n] = [th.cos(), th.sin(), 1.0 / (a * a), 1.0 / (b * b)];
            }
        }
        let mut static_on = [false; N_STATIC];
        for n in 0..N_STATIC {
            static_on[n] = p[OFF_STATIC + n * STATIC_WIDTH + STATIC_ON] != 0.0;
        }
        let mut boundary_on = [false; N_BOUNDARY];
        for m in 0..N_BOUNDARY {
            boundary_on[m] = p[OFF_BOUNDARY + m * BOUNDARY_WIDTH + BOUNDARY_ON] != 0.0;
        }
        let mut seg = [[0.0; 5]; N_PATH - 1];
        let mut seg_disc = [[0.0; 3]; N_PATH - 1];
        for j in 0..N_PATH - 1 {
            let (s0x, s0y) = (p[OFF_PATH + 2 * j], p[OFF_PATH + 2 * j + 1]);
            let (sx, sy) = (p[OFF_PATH + 2 * j + 2] - s0x, p[OFF_PATH + 2 * j + 3] - s0y);
            seg[j] = [s0x, s0y, sx, sy, 1.0 / (sx * sx + sy * sy + EPS_SEG)];
            seg_disc[j] = [s0x + 0.5 * sx, s0y + 0.5 * sy, 0.5 * (sx * sx + sy * sy).sqrt()];
        }
        let mut pr = Params {
            p,
            seg,
            seg_disc,
            psi_f: p[OFF_ETA_F + 2].sin_cos(),
            lo,
            span,
            w: &p[OFF_WEIGHTS..OFF_REF_OFFSET],
            off: p[OFF_REF_OFFSET],
            half: [p[OFF_HULL_HALF], p[OFF_HULL_HALF + 1]],
            mov_trig,
            mov_on,
            static_on,
            static_reach: [f64::INFINITY; N_STATIC],
            boundary_on,
            statics: Index::of(&[false; N_STATIC]),
            boundaries: Index::of(&[false; N_BOUNDARY]),
            boundary_hull: Index::of(&[false; N_BOUNDARY]),
            movings: Index::of(&[false; N_MOVING]),
        };
        pr.reindex();
        pr
    }

    /// The index lists of the current on-flags.
    fn reindex(&mut self) {
        self.statics = Index::of(&self.static_on);
        self.boundaries = Index::of(&self.boundary_on);
        self.movings = Index::of(&self.mov_on);
        let mut hull = [false; N_BOUNDARY];
        for m in self.boundaries.iter() {
            hull[m] = self.p[OFF_BOUNDARY + m * BOUNDARY_WIDTH + BOUNDARY_HULL_ON] != 0.0;
        }
        self.boundary_hull = Index::of(&hull);
    }

    /// Switch off, for this call, every term that no reference point of the rollout can reach,
    /// judged on the bounding box of the hull centres grown by the reference offset (with a
    /// margin that rounding cannot undo): a static slot when the box lies wholly outside one of
    /// its edges, a boundary row when the box lies wholly inside it, a moving slot when the box
    /// is farther from the ellipse's track than its larger semi-axis. Each such term is exactly
    /// zero at every stage, so the cost and the gradient are unchanged, bit for bit.
    fn prune(&mut self, etas: &[[f64; 3]]) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for e in etas {
            x0 = x0.min(e[0]);
            x1 = x1.max(e[0]);
            y0 = y0.min(e[1]);
            y1 = y1.max(e[1]);
        }
        let grown = |r: f64| [(x0 - r, y0 - r), (x1 + r, y0 - r), (x1 + r, y1 + r), (x0 - r, y1 + r)];
        let corners = grown(self.off.abs());
        if !corners.iter().all(|&(x, y)| x.is_finite() && y.is_finite()) {
            return;
        }
        let (hx, hy) = (self.half[0].abs(), self.half[1].abs());
        let half_diag = (hx * hx + hy * hy).sqrt();
        for n in 0..N_STATIC {
            if !self.static_on[n] {
                continue;
            }
            let s = &self.p[OFF_STATIC + n * STATIC_WIDTH..OFF_STATIC + (n + 1) * STATIC_WIDTH];
            // circles: within |off| of a centre, against the half-spaces moved out by circle_pad;
            // hull corners and the vertex test: within the grown rectangle's half-diagonal
            let hull_on = s[STATIC_CORNER_SCALE] != 0.0 || s[STATIC_VERTEX_SCALE] != 0.0;
            let m_v = s[STATIC_MARGIN].abs();
            let r = if hull_on { self.off.abs().max(((hx + m_v).powi(2) + (hy + m_v).powi(2)).sqrt()) } else { self.off.abs() };
            let box_n = grown(r);
            let shift = s[STATIC_CIRCLE_PAD].max(0.0);
            self.static_reach[n] = r + shift + PRUNE_MARGIN;
            for m in 0..HALFSPACES_PER_OBSTACLE {
                let o = STATIC_HALFSPACES + m * HALFSPACE_WIDTH;
                let (ax, ay, b) = (s[o + HALFSPACE_NORMAL], s[o + HALFSPACE_NORMAL + 1], s[o + HALFSPACE_OFFSET]);
                if box_n.iter().all(|&(x, y)| b + shift - ax * x - ay * y <= -PRUNE_MARGIN) {
                    self.static_on[n] = false;
                    break;
                }
            }
        }
        for m in 0..N_BOUNDARY {
            if self.boundary_on[m] {
                let row = &self.p[OFF_BOUNDARY + m * BOUNDARY_WIDTH..];
                let (ax, ay, b) = (row[BOUNDARY_NORMAL], row[BOUNDARY_NORMAL + 1], row[BOUNDARY_OFFSET]);
                let hull_on = row[BOUNDARY_HULL_ON] != 0.0;
                let r = if hull_on { self.off.abs().max(half_diag) } else { self.off.abs() };
                let shift = if hull_on { row[BOUNDARY_CORNER_PAD].min(0.0) } else { 0.0 };
                if grown(r).iter().all(|&(x, y)| ax * x + ay * y - b - shift <= -PRUNE_MARGIN) {
                    self.boundary_on[m] = false;
                }
            }
        }
        let t_end = HORIZON as f64 * DT;
        for n in 0..N_MOVING {
            if self.mov_on[n] {
                let s = &self.p[OFF_MOVING + n * MOVING_WIDTH..];
                let reach = s[MOVING_SEMI_AXES].abs().max(s[MOVING_SEMI_AXES + 1].abs()) + PRUNE_MARGIN;
                let (cx, cy) = (s[MOVING_CENTER], s[MOVING_CENTER + 1]);
                let (ex, ey) = (cx + t_end * s[MOVING_VELOCITY], cy + t_end * s[MOVING_VELOCITY + 1]);
                let (bx0, bx1) = (cx.min(ex) - reach, cx.max(ex) + reach);
                let (by0, by1) = (cy.min(ey) - reach, cy.max(ey) + reach);
                let (x0, y0) = corners[0];
                let (x1, y1) = corners[2];
                if bx1 < x0 || bx0 > x1 || by1 < y0 || by0 > y1 {
                    self.mov_on[n] = false;
                }
            }
        }
        self.reindex();
    }

    /// The static slots whose terms can be non-zero at a stage whose hull centre is `eta`: a
    /// slot is skipped when the centre lies farther than the slot's reach outside one of its
    /// half-spaces (every term is then exactly zero, so skipping it changes nothing, bit for bit).
    #[inline]
    fn live_at(&self, eta: &[f64; 3]) -> Index<N_STATIC> {
        let mut live = Index { idx: [0; N_STATIC], n: 0 };
        'slots: for n in self.statics.iter() {
            let s = &self.p[OFF_STATIC + n * STATIC_WIDTH..OFF_STATIC + (n + 1) * STATIC_WIDTH];
            for m in 0..HALFSPACES_PER_OBSTACLE {
                let o = STATIC_HALFSPACES + m * HALFSPACE_WIDTH;
                let out = s[o + HALFSPACE_NORMAL] * eta[0] + s[o + HALFSPACE_NORMAL + 1] * eta[1] - s[o + HALFSPACE_OFFSET];
                if out > self.static_reach[n] {
                    continue 'slots;
                }
            }
            live.idx[live.n] = n;
            live.n += 1;
        }
        live
    }

    #[inline]
    fn nu(&self, z: &[f64], k: usize) -> [f64; 3] {
        [
            self.lo[0] + self.span[0] * z[3 * k],
            self.lo[1] + self.span[1] * z[3 * k + 1],
            self.lo[2] + self.span[2] * z[3 * k + 2],
        ]
    }
}

/// sin and cos of psi + tau_i r for the four RK4 stages (tau = 0, dt/2, dt/2, dt), from
/// `(s0, c0)` = sin and cos of psi and one sin_cos of r dt / 2 (rotation identities instead of
/// four sin_cos calls).
#[inline]
fn stage_trig((s0, c0): (f64, f64), r: f64) -> [(f64, f64); 4] {
    let (sh, ch) = (0.5 * DT * r).sin_cos();
    let (s2, c2) = (s0 * ch + c0 * sh, c0 * ch - s0 * sh);
    let (s4, c4) = (s2 * ch + c2 * sh, c2 * ch - s2 * sh);
    [(s0, c0), (s2, c2), (s2, c2), (s4, c4)]
}

/// RK4 step of eta_dot = R(psi) nu with nu held; psi advances exactly by r * tau. `trig` is
/// `stage_trig(eta[2], nu[2])`.
#[inline]
fn step(eta: &[f64; 3], nu: &[f64; 3], trig: &[(f64, f64); 4]) -> [f64; 3] {
    let (mut dx, mut dy) = (0.0, 0.0);
    for (i, &(s, c)) in trig.iter().enumerate() {
        dx += RK_W[i] * (c * nu[0] - s * nu[1]);
        dy += RK_W[i] * (s * nu[0] + c * nu[1]);
    }
    [eta[0] + DT / 6.0 * dx, eta[1] + DT / 6.0 * dy, eta[2] + DT * nu[2]]
}

/// Adjoint of `step`: on entry `lam` = dJ/d eta_next; on exit `lam` = its pull-back dJ/d eta.
/// Returns dJ/d nu. `trig` is the step's `stage_trig`.
#[inline]
fn step_adjoint(nu: &[f64; 3], trig: &[(f64, f64); 4], lam: &mut [f64; 3]) -> [f64; 3] {
    let (mut cu, mut su) = (0.0, 0.0); // sums of w c_i and w s_i
    let (mut dxr, mut dyr) = (0.0, 0.0); // d(dx)/dr, d(dy)/dr
    let (mut dxp, mut dyp) = (0.0, 0.0); // d(dx)/dpsi, d(dy)/dpsi
    for (i, &(s, c)) in trig.iter().enumerate() {
        let w = RK_W[i];
        cu += w * c;
        su += w * s;
        let ddx = w * (-s * nu[0] - c * nu[1]);
        let ddy = w * (c * nu[0] - s * nu[1]);
        dxp += ddx;
        dyp += ddy;
        dxr += ddx * TAU[i];
        dyr += ddy * TAU[i];
    }
    let h = DT / 6.0;
    let (lx, ly, lp) = (lam[0], lam[1], lam[2]);
    let g_nu = [
        h * (lx * cu + ly * su),
        h * (-lx * su + ly * cu),
        h * (lx * dxr + ly * dyr) + lp * DT,
    ];
    lam[2] = lp + h * (lx * dxp + ly * dyp);
    g_nu
}

/// Control cost of (nu, nu_prev); adds its gradients when `grad` is given.
#[inline]
fn control_cost(pr: &Params, nu: &[f64; 3], prev: &[f64; 3], grad: Option<(&mut [f64; 3], &mut [f64; 3])>) -> f64 {
    let w = pr.w;
    let r = &pr.p[OFF_NU_REF..OFF_NU_REF + 3];
    let e = [nu[0] - r[0], nu[1] - r[1], nu[2] - r[2]];
    let d = [nu[0] - prev[0], nu[1] - prev[1], nu[2] - prev[2]];
    let wn = [w[W_NU_U], w[W_NU_V], w[W_NU_R]];
    let wa = [w[W_ACC_U], w[W_ACC_V] + w[W_SWAY_ACC] / (DT * DT), w[W_ACC_R]];
    let mut c = 0.0;
    for i in 0..3 {
        c += wn[i] * e[i] * e[i] + wa[i] * d[i] * d[i];
    }
    if let Some((g_nu, g_prev)) = grad {
        for i in 0..3 {
            g_nu[i] += 2.0 * wn[i] * e[i] + 2.0 * wa[i] * d[i];
            g_prev[i] -= 2.0 * wa[i] * d[i];
        }
    }
    c
}

/// Obstacle, boundary and moving terms at point q at time t; adds dJ/dq into g.
#[inline]
fn point_cost(pr: &Params, live: &Index<N_STATIC>, q: [f64; 2], t: f64, g: Option<&mut [f64; 2]>) -> f64 {
    let p = pr.p;
    let w = pr.w;
    let mut gx = 0.0;
    let mut gy = 0.0;
    let want = g.is_some();
    // boundary: sum_m [-h_m]_+^2, h = b - a.q
    let mut jb = 0.0;
    for m in pr.boundaries.iter() {
        let row = &p[OFF_BOUNDARY + m * BOUNDARY_WIDTH..];
        let (ax, ay) = (row[BOUNDARY_NORMAL], row[BOUNDARY_NORMAL + 1]);
        let v = ax * q[0] + ay * q[1] - row[BOUNDARY_OFFSET]; // -h
        if v > 0.0 {
            let on = row[BOUNDARY_ON];
            jb += on * v * v;
            if want {
                gx += w[W_BOUNDARY] * on * 2.0 * v * ax;
                gy += w[W_BOUNDARY] * on * 2.0 * v * ay;
            }
        }
    }
    // static polygons: scale * prod_m g(h_m)^2 (capped hinges), zero unless q is inside every
    // half-space
    let mut jo = 0.0;
    for n in live.iter() {
        let s = &p[OFF_STATIC + n * STATIC_WIDTH..OFF_STATIC + (n + 1) * STATIC_WIDTH];
        let weight = w[W_OBSTACLE] * s[STATIC_ON];
        let caps = (s[STATIC_SCALE], s[STATIC_DEPTH], s[STATIC_INV_DEPTH]);
        jo += s[STATIC_ON] * polygon_term(s, q, s[STATIC_CIRCLE_PAD], caps, weight, &mut [&mut gx, &mut gy], want);
    }
    // moving ellipses: [1 - (along/a)^2 - (across/b)^2]_+^2 around the predicted centre
    let mut jd = 0.0;
    for n in pr.movings.iter() {
        let s = &p[OFF_MOVING + n * MOVING_WIDTH..];
        let [c, sn, ia2, ib2] = pr.mov_trig[n];
        let dx = q[0] - (s[MOVING_CENTER] + t * s[MOVING_VELOCITY]);
        let dy = q[1] - (s[MOVING_CENTER + 1] + t * s[MOVING_VELOCITY + 1]);
        let along = c * dx + sn * dy;
        let across = -sn * dx + c * dy;
        let phi = 1.0 - along * along * ia2 - across * across * ib2;
        if phi > 0.0 {
            let on = s[MOVING_ON];
            jd += on * phi * phi;
            if want {
                let k = w[W_MOVING] * on * 2.0 * phi;
                let da = -2.0 * along * ia2;
                let db = -2.0 * across * ib2;
                gx += k * (da * c - db * sn);
                gy += k * (da * sn + db * c);
            }
        }
    }
    if let Some(g) = g {
        g[0] += gx;
        g[1] += gy;
    }
    w[W_OBSTACLE] * jo + w[W_BOUNDARY] * jb + w[W_MOVING] * jd
}

/// g(h) = min(h, D) - min(h, D)^2 / (2 D) for h > 0, and g'(h) (`ocp.capped_hinge`).
#[inline]
fn capped_hinge(h: f64, depth: f64, inv_depth: f64) -> (f64, f64) {
    let hc = h.min(depth);
    let g = hc - 0.5 * inv_depth * hc * hc;
    (g, if h < depth { 1.0 - inv_depth * hc } else { 0.0 })
}

/// Product-of-capped-hinges term `scale * prod_m g(h_m)^2` of the static slot `s`'s
/// half-spaces, moved out by `pad`, at point q, with `(scale, depth, inv_depth)` = `caps`; adds
/// `weight * d/dq` into g. Zero (and no gradient) unless q is inside every half-space.
#[inline]
fn polygon_term(s: &[f64], q: [f64; 2], pad: f64, caps: (f64, f64, f64), weight: f64, g: &mut [&mut f64; 2], want: bool) -> f64 {
    let (scale, depth, inv_depth) = caps;
    let hs = |m: usize| STATIC_HALFSPACES + m * HALFSPACE_WIDTH;
    let mut gm = [0.0; HALFSPACES_PER_OBSTACLE];
    let mut dgm = [0.0; HALFSPACES_PER_OBSTACLE];
    for m in 0..HALFSPACES_PER_OBSTACLE {
        let o = hs(m);
        let hm = s[o + HALFSPACE_OFFSET] + pad - s[o + HALFSPACE_NORMAL] * q[0] - s[o + HALFSPACE_NORMAL + 1] * q[1];
        if hm <= 0.0 {
            return 0.0;
        }
        (gm[m], dgm[m]) = capped_hinge(hm, depth, inv_depth);
    }
    let mut prod = scale;
    for m in 0..HALFSPACES_PER_OBSTACLE {
        prod *= gm[m] * gm[m];
    }
    if want {
        // d prod / d q = sum_m (prod over l != m) * 2 g_m g'_m * (-a_m), without dividing by g_m;
        // a row at or beyond the cap has g' = 0
        for m in 0..HALFSPACES_PER_OBSTACLE {
            if dgm[m] == 0.0 {
                continue;
            }
            let mut others = scale;
            for l in 0..HALFSPACES_PER_OBSTACLE {
                if l != m {
                    others *= gm[l] * gm[l];
                }
            }
            let d = weight * others * 2.0 * gm[m] * dgm[m];
            *g[0] -= d * s[hs(m) + HALFSPACE_NORMAL];
            *g[1] -= d * s[hs(m) + HALFSPACE_NORMAL + 1];
        }
    }
    prod
}

/// The real hull rectangle's terms at pose eta (`ocp.Formulation.hull_terms`): every corner
/// against each static polygon grown by its margin, every polygon vertex against the hull
/// rectangle grown by the margin (body frame), every corner inside the boundary rows that have
/// `hull_on`. Adds dJ/d eta into g when given. `(s, c)` is `eta[2].sin_cos()`.
#[inline]
fn hull_cost(pr: &Params, live: &Index<N_STATIC>, eta: &[f64; 3], (sn, c): (f64, f64), g: Option<&mut [f64; 3]>) -> f64 {
    let p = pr.p;
    let wh = pr.w[W_HULL];
    let want = g.is_some();
    let [hx, hy] = pr.half;
    let mut corners = [[0.0; 2]; 4];
    let mut dcorner = [[0.0; 2]; 4]; // d corner / d psi
    for (i, (fx, fy)) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)].into_iter().enumerate() {
        let (ox, oy) = (fx * hx, fy * hy);
        corners[i] = [eta[0] + c * ox - sn * oy, eta[1] + sn * ox + c * oy];
        dcorner[i] = [-sn * ox - c * oy, c * ox - sn * oy];
    }
    let mut j = 0.0;
    let mut gq = [[0.0; 2]; 4]; // dJ/d corner
    let mut ge = [0.0; 3]; // dJ/d eta from the vertex terms
    for n in live.iter() {
        let s = &p[OFF_STATIC + n * STATIC_WIDTH..OFF_STATIC + (n + 1) * STATIC_WIDTH];
        let on = s[STATIC_ON];
        let k_c = s[STATIC_CORNER_SCALE];
        if k_c != 0.0 {
            let caps = (k_c, s[STATIC_CORNER_DEPTH], s[STATIC_CORNER_INV_DEPTH]);
            for i in 0..4 {
                let [gx, gy] = &mut gq[i];
                j += on * polygon_term(s, corners[i], 0.0, caps, wh * on, &mut [gx, gy], want);
            }
        }
        let k_v = s[STATIC_VERTEX_SCALE];
        if k_v != 0.0 {
            let m = s[STATIC_MARGIN];
            let (lx, ly) = (hx + m, hy + m);
            for i in 0..VERTICES_PER_OBSTACLE {
                let vx = s[STATIC_VERTICES + 2 * i] - eta[0];
                let vy = s[STATIC_VERTICES + 2 * i + 1] - eta[1];
                let dx = c * vx + sn * vy;
                let dy = -sn * vx + c * vy;
                let (e1, e2, e3, e4) = (lx - dx, lx + dx, ly - dy, ly + dy);
                if e1 <= 0.0 || e2 <= 0.0 || e3 <= 0.0 || e4 <= 0.0 {
                    continue;
                }
                let pp = e1 * e2 * e3 * e4;
                j += on * k_v * pp * pp;
                if want {
                    let k = wh * on * k_v * 2.0 * pp;
                    let d_dx = k * (e1 - e2) * e3 * e4;
                    let d_dy = k * (e3 - e4) * e1 * e2;
                    // dx = c vx + s vy, dy = -s vx + c vy, v = vertex - centre
                    ge[0] += d_dx * (-c) + d_dy * sn;
                    ge[1] += d_dx * (-sn) + d_dy * (-c);
                    ge[2] += d_dx * dy - d_dy * dx;
                }
            }
        }
    }
    for m in pr.boundary_hull.iter() {
        let row = &p[OFF_BOUNDARY + m * BOUNDARY_WIDTH..];
        let on = row[BOUNDARY_HULL_ON];
        let (ax, ay) = (row[BOUNDARY_NORMAL], row[BOUNDARY_NORMAL + 1]);
        let b = row[BOUNDARY_OFFSET] + row[BOUNDARY_CORNER_PAD];
        for i in 0..4 {
            let v = ax * corners[i][0] + ay * corners[i][1] - b;
            if v > 0.0 {
                j += on * v * v;
                if want {
                    gq[i][0] += wh * on * 2.0 * v * ax;
                    gq[i][1] += wh * on * 2.0 * v * ay;
                }
            }
        }
    }
    if let Some(g) = g {
        for i in 0..4 {
            g[0] += gq[i][0];
            g[1] += gq[i][1];
            g[2] += gq[i][0] * dcorner[i][0] + gq[i][1] * dcorner[i][1];
        }
        for i in 0..3 {
            g[i] += ge[i];
        }
    }
    wh * j
}

/// Squared distance from q to the path window; adds its gradient (times `weight`) into g.
#[inline]
fn cross_track(pr: &Params, q: [f64; 2], weight: f64, g: Option<&mut [f64; 2]>) -> f64 {
    let mut best = f64::INFINITY;
    let mut best_grad = [0.0; 2];
    let want = g.is_some();
    let mut reach = f64::INFINITY; // sqrt(best): a segment whose disc is farther cannot win
    for (&[s0x, s0y, sx, sy, inv_den], &[mx, my, half]) in pr.seg.iter().zip(pr.seg_disc.iter()) {
        let (ex, ey) = (q[0] - mx, q[1] - my);
        let lim = half + reach;
        if ex * ex + ey * ey > lim * lim {
            continue;
        }
        let raw = ((q[0] - s0x) * sx + (q[1] - s0y) * sy) * inv_den;
        let tt = raw.clamp(0.0, 1.0);
        let dx = s0x + tt * sx - q[0];
        let dy = s0y + tt * sy - q[1];
        let dist = dx * dx + dy * dy;
        if dist < best {
            best = dist;
            reach = best.sqrt();
            if want {
                // d dist / dq = 2 d . (seg dt/dq - I); dt/dq = seg / den while unclipped
                let interior = raw > 0.0 && raw < 1.0;
                let ds = if interior { 2.0 * (dx * sx + dy * sy) * inv_den } else { 0.0 };
                best_grad = [ds * sx - 2.0 * dx, ds * sy - 2.0 * dy];
            }
        }
    }
    if let Some(g) = g {
        g[0] += weight * best_grad[0];
        g[1] += weight * best_grad[1];
    }
    weight * best
}

/// sin and cos of psi - psi_f from `(s, c)` = sin and cos of psi (difference identities).
#[inline]
fn heading_error_trig(pr: &Params, (s, c): (f64, f64)) -> (f64, f64) {
    let (sf, cf) = pr.psi_f;
    (s * cf - c * sf, c * cf + s * sf)
}

/// State cost at pose eta after step k (time k dt); adds dJ/d eta into g when given.
/// `(s, c)` is `eta[2].sin_cos()`.
#[inline]
fn state_cost(pr: &Params, eta: &[f64; 3], (s, c): (f64, f64), k: usize, g: Option<&mut [f64; 3]>) -> f64 {
    let t = k as f64 * DT;
    let live = pr.live_at(eta);
    let (hx, hy) = (pr.off * c, pr.off * s);
    let pts = [[eta[0] + hx, eta[1] + hy], [eta[0], eta[1]], [eta[0] - hx, eta[1] - hy]];
    let sigma = [1.0, 0.0, -1.0];
    // every stage's heading towards eta_f's: w 2 (1 - cos dpsi)
    let w_psi = pr.w[W_STAGE_PSI];
    let (sin_dpsi, cos_dpsi) = heading_error_trig(pr, (s, c));
    let j_psi = if w_psi != 0.0 { w_psi * 2.0 * (1.0 - cos_dpsi) } else { 0.0 };
    match g {
        // the terms are summed in the same order in both arms, so `cost` and
        // `cost_and_gradient` return the same number, bit for bit
        None => {
            let mut j = hull_cost(pr, &live, eta, (s, c), None) + j_psi;
            for (i, q) in pts.into_iter().enumerate() {
                if i == 1 {
                    j += cross_track(pr, q, pr.w[W_CTE], None);
                }
                j += point_cost(pr, &live, q, t, None);
            }
            j
        }
        Some(g) => {
            if w_psi != 0.0 {
                g[2] += 2.0 * w_psi * sin_dpsi;
            }
            let mut j = hull_cost(pr, &live, eta, (s, c), Some(&mut *g)) + j_psi;
            for (i, q) in pts.iter().enumerate() {
                let mut gq = [0.0; 2];
                if i == 1 {
                    j += cross_track(pr, *q, pr.w[W_CTE], Some(&mut gq));
                }
                j += point_cost(pr, &live, *q, t, Some(&mut gq));
                g[0] += gq[0];
                g[1] += gq[1];
                // d q / d psi = sigma * off * (-sin, cos)
                g[2] += sigma[i] * (-hy * gq[0] + hx * gq[1]);
            }
            j
        }
    }
}

/// Terminal cost at eta_N; `heading` is `eta[2].sin_cos()`.
#[inline]
fn terminal_cost(pr: &Params, eta: &[f64; 3], heading: (f64, f64), g: Option<&mut [f64; 3]>) -> f64 {
    let f = &pr.p[OFF_ETA_F..OFF_ETA_F + 3];
    let (wp, wpsi) = (pr.w[W_TERMINAL_POS], pr.w[W_TERMINAL_PSI]);
    let (dx, dy) = (eta[0] - f[0], eta[1] - f[1]);
    let (sin_dpsi, cos_dpsi) = heading_error_trig(pr, heading);
    if let Some(g) = g {
        g[0] += 2.0 * wp * dx;
        g[1] += 2.0 * wp * dy;
        g[2] += 2.0 * wpsi * sin_dpsi;
    }
    wp * (dx * dx + dy * dy) + wpsi * 2.0 * (1.0 - cos_dpsi)
}

fn eta0(p: &[f64]) -> [f64; 3] {
    [p[OFF_ETA0], p[OFF_ETA0 + 1], p[OFF_ETA0 + 2]]
}

fn nu_prev(p: &[f64]) -> [f64; 3] {
    [p[OFF_NU_PREV], p[OFF_NU_PREV + 1], p[OFF_NU_PREV + 2]]
}

/// The rollout of z: poses eta_0..eta_N, controls nu_0..nu_{N-1}, each step's `stage_trig`,
/// and sin_cos of every heading (`heading[k]` = `etas[k][2].sin_cos()`, the first entry of
/// step k's trig), each computed once and shared by the state costs and the adjoint.
struct Rollout {
    etas: [[f64; 3]; HORIZON + 1],
    nus: [[f64; 3]; HORIZON],
    trig: [[(f64, f64); 4]; HORIZON],
    heading: [(f64, f64); HORIZON + 1],
}

fn rollout(pr: &Params, z: &[f64]) -> Rollout {
    let mut r = Rollout {
        etas: [[0.0; 3]; HORIZON + 1],
        nus: [[0.0; 3]; HORIZON],
        trig: [[(0.0, 0.0); 4]; HORIZON],
        heading: [(0.0, 0.0); HORIZON + 1],
    };
    r.etas[0] = eta0(pr.p);
    r.heading[0] = r.etas[0][2].sin_cos();
    for k in 0..HORIZON {
        r.nus[k] = pr.nu(z, k);
        r.trig[k] = stage_trig(r.heading[k], r.nus[k][2]);
        // psi_{k+1} = psi_k + r dt exactly, so the step's last rotation is the next heading's
        r.heading[k + 1] = r.trig[k][3];
        r.etas[k + 1] = step(&r.etas[k], &r.nus[k], &r.trig[k]);
    }
    r
}

/// J(z, p).
pub fn cost(z: &[f64], p: &[f64]) -> f64 {
    let mut pr = Params::new(p);
    let r = rollout(&pr, z);
    pr.prune(&r.etas[1..]);
    let mut prev = nu_prev(p);
    let mut j = 0.0;
    for k in 0..HORIZON {
        j += control_cost(&pr, &r.nus[k], &prev, None);
        j += state_cost(&pr, &r.etas[k + 1], r.heading[k + 1], k + 1, None);
        prev = r.nus[k];
    }
    j + terminal_cost(&pr, &r.etas[HORIZON], r.heading[HORIZON], None)
}

/// J(z, p) and dJ/dz (into `grad`), by one forward rollout and one adjoint sweep.
pub fn cost_and_gradient(z: &[f64], p: &[f64], grad: &mut [f64]) -> f64 {
    let mut pr = Params::new(p);
    let r = rollout(&pr, z);
    let (etas, nus) = (&r.etas, &r.nus);
    pr.prune(&etas[1..]);
    let mut g_eta = [[0.0; 3]; HORIZON + 1]; // partial dJ/d eta_k of the stage terms
    let mut g_nu = [[0.0; 3]; HORIZON + 1]; // partial dJ/d nu_k (index k+1; slot 0 is nu_prev)
    let mut j = 0.0;
    let mut prev = nu_prev(p);
    for k in 0..HORIZON {
        let nu = nus[k];
        let (head, tail) = g_nu.split_at_mut(k + 1);
        j += control_cost(&pr, &nu, &prev, Some((&mut tail[0], &mut head[k])));
        j += state_cost(&pr, &etas[k + 1], r.heading[k + 1], k + 1, Some(&mut g_eta[k + 1]));
        prev = nu;
    }
    j += terminal_cost(&pr, &etas[HORIZON], r.heading[HORIZON], Some(&mut g_eta[HORIZON]));
    // adjoint sweep: lam = dJ/d eta_{k+1} (total)
    let mut lam = g_eta[HORIZON];
    for k in (0..HORIZON).rev() {
        let gn = step_adjoint(&nus[k], &r.trig[k], &mut lam);
        for i in 0..3 {
            grad[3 * k + i] = pr.span[i] * (g_nu[k + 1][i] + gn[i]);
        }
        for i in 0..3 {
            lam[i] += g_eta[k][i];
        }
    }
    j
}
