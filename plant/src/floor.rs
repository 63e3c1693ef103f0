//! A rigid floor under the soles: unilateral contact with Coulomb friction at the four
//! corners of each sole, solved at every substep as a velocity-level complementarity
//! problem on the Delassus matrix D = J_c A⁻¹ J_cᵀ (time stepping after Stewart & Trinkle
//! 1996 and Anitescu & Potra 1997), by projected Gauss–Seidel with warm start, the scheme
//! of ODE and Bullet.
//!
//! For a substep of length h, let v_f be the velocity the torques, gravity, joint friction
//! and stops give. The contact impulses λ (per corner: normal λ_n, tangential λ_t, world
//! axes) and the corner velocities u = J_c v⁺ = J_c v_f + D λ satisfy, for every corner
//! near the floor (gap φ, floor normal z):
//!
//! - u_n ≥ b, λ_n ≥ 0, λ_n (u_n − b) = 0, with b = −φ/h for φ ≥ 0 (the corner may close
//!   the gap within the substep and no more: no penetration, no bounce, no restitution)
//!   and b = −β φ/h for φ < 0 (a penetration left by the integration is pushed out over
//!   about 1/β substeps);
//! - |λ_t| ≤ μ λ_n; inside the cone u_t + (c/h) λ_t = 0 (sticking), on it the corner may
//!   slide, u_t = −s λ_t with s ≥ c/h. With the `creep` c = 0 a sticking corner stands
//!   still; with c > 0 it creeps at u_t = −c f_t under its friction force f_t = λ_t/h, as
//!   compliant soles and soft contacts do (the friction regularised, as ODE's constraint
//!   force mixing or MuJoCo's soft constraints: each corner's tangential block W of the
//!   Delassus matrix becomes W + (c/h) I).
//!
//! The joints' hard stops near their limits join the same problem as one-sided rows
//! (`Stop`: s v_k ≥ s (limit − q_k)/h, impulse s λ ≥ 0 at the joint), so a foot on the
//! floor and a knee on its stop are solved together; solved one after the other they
//! undo each other and the foot sinks.
//!
//! A Gauss–Seidel sweep visits the corners in a fixed order, then the stops: the normal
//! impulse from its row, clamped at zero; then the tangential pair from its 2 × 2 block
//! (W + (c/h) I), projected onto the disc of radius μ λ_n (for a slide along one
//! direction this is exactly Coulomb's law). Sweeps stop when no impulse changes by more
//! than `tolerance` × the largest normal impulse, or after `iterations`. The impulses of
//! the last substep warm-start the next.
//!
//! An exact finish (the `exact` module) ends most solves in no or few sweeps: from the
//! warm start, and after sweeps 1, 2, 4, 8, ..., the active set is guessed from the
//! impulses (loaded corners touch and stick, pushing stops hold), the held rows are solved
//! directly on the Delassus matrix (c/h added to the held tangents' diagonal) for the
//! minimum-norm impulses (diagonally pivoted Cholesky: a sole's 12 corner rows have only
//! 6 freedoms), the guess is revised over a few such solves (a pulling corner released, a
//! penetrating one held, a held row left above its bound released, friction outside its
//! cone clamped onto it), and the result is kept only if it meets every condition above
//! to 1e-10 m/s, the accuracy the sweeps reach. A sliding corner is left to the sweeps:
//! once they show one slipping faster than its creep by 0.1 mm/s (|u_t + (c/h) λ_t|), no
//! more finishes are tried. So a robot standing still is solved without sweeping, creep or
//! not, and without creep does not move. Everything is preallocated; the order of every
//! operation is fixed, so runs are bit-identical.

use controller::model::{cholesky, kinematics, Data, Model};
use nalgebra::{DMatrix, Vector3};

mod exact;
use exact::{Exact, Problem};

/// The floor: the plane z = `height` of the world, and how its contact is solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorConfig {
    /// Height of the floor plane, m (world z).
    pub height: f64,
    /// Fraction of a penetration removed per substep, in (0, 1].
    pub erp: f64,
    /// Most Gauss–Seidel sweeps per substep, ≥ 1.
    pub iterations: usize,
    /// Convergence: the largest impulse change of a sweep relative to the largest normal
    /// impulse, > 0.
    pub tolerance: f64,
    /// Compliant friction, m/s per N, ≥ 0: a sticking corner carrying friction force f_t
    /// slides at −`creep` · f_t. 0: exact sticking.
    pub creep: f64,
    /// When the robot counts as fallen.
    pub fall: FallDetection,
}

impl Default for FloorConfig {
    fn default() -> Self {
        Self {
            height: 0.0,
            erp: 0.2,
            iterations: 200,
            tolerance: 1e-10,
            creep: 0.0,
            fall: FallDetection::default(),
        }
    }
}

/// A fall: the base below a height above the floor, or a sole tipped past an angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FallDetection {
    /// Base origin height above the floor below which the robot has fallen, m. `None`:
    /// half the height the base has at reset.
    pub base_height: Option<f64>,
    /// Angle between a sole's normal and the floor's beyond which the robot has fallen, rad.
    pub sole_tilt: f64,
}

impl Default for FallDetection {
    fn default() -> Self {
        Self {
            base_height: None,
            sole_tilt: 0.5,
        }
    }
}

/// A corner of a sole: a point of a body, within reach of the floor or not.
#[derive(Clone, Copy, Debug)]
struct Corner {
    /// Index of the sole (the plant's support) it belongs to.
    sole: usize,
    body: usize,
    /// Position in the body's frame.
    local: Vector3<f64>,
}

/// What one sole's corners did in the last substep.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct SoleContact {
    /// Sum of its corners' contact forces (impulse / h), world axes, N.
    pub(crate) force: Vector3<f64>,
    /// Their moment about the sole frame's origin, world axes, N·m.
    pub(crate) moment: Vector3<f64>,
    /// Largest tangential speed of a loaded corner after the solve, m/s.
    pub(crate) slip_speed: f64,
    /// Some loaded corner slides on the boundary of its friction cone, faster than its
    /// creep.
    pub(crate) sliding: bool,
    /// Deepest penetration of a corner into the floor before the solve, m (≥ 0).
    pub(crate) penetration: f64,
}

/// A joint's hard stop as a row of the floor's problem: s v\[dof\] ≥ `bound` with the
/// impulse s λ at the joint, λ ≥ 0 (s = +1 at the lower limit, −1 at the upper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Stop {
    /// Velocity index of the joint.
    pub(crate) dof: usize,
    /// +1 at the lower limit, −1 at the upper.
    pub(crate) sign: f64,
    /// s (limit − q)/h: landing exactly on the limit at the end of the substep (≤ 0).
    pub(crate) bound: f64,
    /// On entry the warm start, on exit the solved impulse λ ≥ 0.
    pub(crate) impulse: f64,
}

/// |(x, y)|, without `hypot`'s care for overflow (impulses and velocities are far from it).
fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// One contact's friction impulse λ_t for the tangential velocity u_t = u0 + W λ_t
/// (W = [w0 w1; w1 w2], the contact's block of the Delassus matrix) and the disc radius
/// r = μ λ_n: sticking (u_t = 0) if that impulse lies in the disc, else sliding with
/// λ_t = −r u_t/|u_t| (Coulomb's law with maximal dissipation). Sliding solves
/// (W + s I) λ_t = −u0 for the s = |u_t|/r ≥ 0 with |λ_t| = r, by safeguarded Newton on
/// s (|λ_t(s)| decreases from the stick solution's norm to 0). With creep c the caller
/// passes W + (c/h) I: u_t is then the slip beyond the creep, u_t + (c/h) λ_t, and the
/// velocity of a slide still opposes λ_t.
fn coulomb(w: [f64; 3], u0: [f64; 2], r: f64) -> [f64; 2] {
    if r <= 0.0 || (u0[0] == 0.0 && u0[1] == 0.0) {
        return [0.0, 0.0];
    }
    let solve = |s: f64| {
        let (a, b, c) = (w[0] + s, w[1], w[2] + s);
        let det = a * c - b * b;
        [
            (-c * u0[0] + b * u0[1]) / det,
            (b * u0[0] - a * u0[1]) / det,
        ]
    };
    let scale = w[0].max(w[2]);
    let det = w[0] * w[2] - w[1] * w[1];
    if det > 1e-14 * scale * scale {
        let l = solve(0.0);
        if norm(l[0], l[1]) <= r {
            return l;
        }
    }
    // |λ(s)| ≤ |u0| / s, so the root lies in (0, |u0| / r].
    let (mut lo, mut hi) = (0.0, norm(u0[0], u0[1]) / r);
    let mut s = hi;
    let mut l = solve(s);
    for _ in 0..60 {
        let n = norm(l[0], l[1]);
        let f = n - r;
        if f.abs() <= 1e-13 * r {
            break;
        }
        if f > 0.0 {
            lo = s;
        } else {
            hi = s;
        }
        // d|λ|/ds = λᵀ dλ/ds / |λ| with dλ/ds = −(W + s I)⁻¹ λ.
        let (a, b, c) = (w[0] + s, w[1], w[2] + s);
        let det = a * c - b * b;
        let dl = [-(c * l[0] - b * l[1]) / det, -(-b * l[0] + a * l[1]) / det];
        let slope = (l[0] * dl[0] + l[1] * dl[1]) / n;
        let newton = s - f / slope;
        s = if slope < 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        l = solve(s);
    }
    // Exactly on the disc.
    let n = norm(l[0], l[1]);
    [l[0] * r / n, l[1] * r / n]
}

/// Corners closer than this to the floor (plus their approach over two substeps) join the
/// problem; farther ones cannot reach it within the substep.
const REACH: f64 = 0.01;
/// A corner slides when its tangential speed after the solve exceeds its creep by this
/// ([`slip_beyond_creep`]), m/s.
const SLIDE_SPEED: f64 = 1e-4;

/// A corner's slip beyond its creep, |u_t + c λ_t| for its tangential velocity `u`,
/// impulse `l` and `compliance` c (creep / h): zero while it sticks.
fn slip_beyond_creep(u: [f64; 2], l: [f64; 2], compliance: f64) -> f64 {
    norm(u[0] + compliance * l[0], u[1] + compliance * l[1])
}

/// The floor's contact problem and its preallocated workspace.
#[derive(Clone, Debug)]
pub(crate) struct Floor {
    config: FloorConfig,
    mu: f64,
    corners: Vec<Corner>,
    /// Corners in this substep's problem (indices into `corners`), in sweep order.
    active: Vec<usize>,
    /// Gap of each active corner, and its world position.
    gap: Vec<f64>,
    point: Vec<Vector3<f64>>,
    /// W = U⁻¹ J_cᵀ for the factor A = U Uᵀ (nv × 3 per active corner: normal z,
    /// tangents x and y; then one column per stop), so that D = Wᵀ W and A⁻¹ J_cᵀ λ =
    /// U⁻ᵀ W λ; and the scratch of that product.
    w: DMatrix<f64>,
    impulse_v: Vec<f64>,
    /// U⁻¹ J_bᵀ of one sole's body (nv × 6), for W.
    basis: DMatrix<f64>,
    /// Per row, the length of W's column that can be nonzero: up to the last velocity that
    /// moves it (its other velocities are that one's ancestors, with smaller indices).
    reach: Vec<usize>,
    /// The Delassus matrix J_c A⁻¹ J_cᵀ.
    delassus: DMatrix<f64>,
    /// Impulses, corner velocities and normal-velocity bounds of the active corners.
    lambda: Vec<f64>,
    u: Vec<f64>,
    bound: Vec<f64>,
    /// Each corner's impulse of the last substep (zero when it was not in the problem).
    warm: Vec<[f64; 3]>,
    /// Per sole, the last substep's result.
    soles: Vec<SoleContact>,
    /// Sweeps of the last solve.
    sweeps: usize,
    /// Workspace of the exact finish.
    exact: Exact,
}

impl Floor {
    /// A floor under the soles whose corners are given per sole as points in the sole
    /// frame (`frames[s]` the sole frame of sole s), solved with up to `max_stops` stops.
    pub(crate) fn new(
        model: &Model,
        config: FloorConfig,
        mu: f64,
        soles: &[(controller::model::FrameId, [[f64; 2]; 4])],
        max_stops: usize,
    ) -> Self {
        let mut corners = Vec::with_capacity(4 * soles.len());
        for (s, (frame, pts)) in soles.iter().enumerate() {
            let f = &model.frames[*frame];
            for p in pts {
                let local = f.placement.act_point(&Vector3::new(p[0], p[1], 0.0));
                corners.push(Corner {
                    sole: s,
                    body: f.body,
                    local,
                });
            }
        }
        let n = corners.len();
        let m = 3 * n + max_stops;
        Self {
            config,
            mu,
            active: Vec::with_capacity(n),
            gap: vec![0.0; n],
            point: vec![Vector3::zeros(); n],
            w: DMatrix::zeros(model.nv, m),
            impulse_v: vec![0.0; model.nv],
            basis: DMatrix::zeros(model.nv, 6),
            reach: vec![0; m],
            delassus: DMatrix::zeros(m, m),
            lambda: vec![0.0; m],
            u: vec![0.0; m],
            bound: vec![0.0; m],
            warm: vec![[0.0; 3]; n],
            soles: vec![SoleContact::default(); soles.len()],
            sweeps: 0,
            exact: Exact::new(n + max_stops, m),
            corners,
        }
    }

    /// The floor's configuration.
    pub(crate) fn config(&self) -> &FloorConfig {
        &self.config
    }

    /// Per sole, what its corners did in the last substep.
    pub(crate) fn soles(&self) -> &[SoleContact] {
        &self.soles
    }

    /// Gauss–Seidel sweeps of the last solve.
    pub(crate) fn sweeps(&self) -> usize {
        self.sweeps
    }

    /// Forget the warm start (reset).
    pub(crate) fn clear(&mut self) {
        self.warm.fill([0.0; 3]);
        self.soles.fill(SoleContact::default());
        self.sweeps = 0;
    }

    /// The lowest corner's height above the floor for the placements in `data`, m
    /// (`None` without corners).
    pub(crate) fn lowest_gap(&self, data: &Data) -> Option<f64> {
        self.corners
            .iter()
            .map(|c| data.omi[c.body].act_point(&c.local).z - self.config.height)
            .min_by(f64::total_cmp)
    }

    /// Apply the floor's impulses to the substep's velocity `v` (on entry v_f, on exit v⁺).
    /// Needs the placements, axes and twists of a kinematics pass at (q, v_start) and the
    /// factor of A(q) in `data` (as forward dynamics leaves them); `sole_origin[s]` is the
    /// world position of sole s's frame. The `stops` are solved with the corners (their
    /// impulses written back).
    pub(crate) fn solve(
        &mut self,
        model: &Model,
        data: &Data,
        v: &mut [f64],
        h: f64,
        stops: &mut [Stop],
        sole_origin: impl Fn(usize) -> Vector3<f64>,
    ) {
        self.soles.fill(SoleContact::default());
        self.select(data, h);
        let na = self.active.len();
        if na == 0 && stops.is_empty() {
            self.warm.fill([0.0; 3]);
            self.sweeps = 0;
            return;
        }
        let mc = 3 * na;
        let m = mc + stops.len();
        self.assemble(model, data, v, mc, stops);
        for (a, &c) in self.active.iter().enumerate() {
            let phi = self.gap[a];
            self.bound[3 * a] = if phi >= 0.0 {
                -phi / h
            } else {
                -self.config.erp * phi / h
            };
            let sole = &mut self.soles[self.corners[c].sole];
            sole.penetration = sole.penetration.max(-phi);
        }
        let compliance = self.config.creep / h;
        self.sweeps = self.gauss_seidel(mc, m, compliance);
        for (st, l) in stops.iter_mut().zip(&self.lambda[mc..m]) {
            st.impulse = *l;
        }
        // v⁺ = v_f + U⁻ᵀ W λ.
        let nv = model.nv;
        let dv = &mut self.impulse_v;
        dv.fill(0.0);
        for (r, &l) in self.lambda[..m].iter().enumerate() {
            if l != 0.0 {
                let col = &self.w.as_slice()[r * nv..(r + 1) * nv];
                for (x, y) in dv.iter_mut().zip(col) {
                    *x += y * l;
                }
            }
        }
        cholesky::solve_ut(model, &data.chol_u, dv);
        for (x, y) in v.iter_mut().zip(dv.iter()) {
            *x += y;
        }
        self.warm.fill([0.0; 3]);
        for (a, &c) in self.active.iter().enumerate() {
            let l = [
                self.lambda[3 * a],
                self.lambda[3 * a + 1],
                self.lambda[3 * a + 2],
            ];
            self.warm[c] = l;
            if l[0] <= 0.0 {
                continue;
            }
            let s = self.corners[c].sole;
            let f = Vector3::new(l[1], l[2], l[0]) / h;
            let sole = &mut self.soles[s];
            sole.force += f;
            sole.moment += (self.point[a] - sole_origin(s)).cross(&f);
            let u = [self.u[3 * a + 1], self.u[3 * a + 2]];
            sole.slip_speed = sole.slip_speed.max(norm(u[0], u[1]));
            let on_cone = norm(l[1], l[2]) >= self.mu * l[0] * (1.0 - 1e-9);
            let beyond = slip_beyond_creep(u, [l[1], l[2]], compliance);
            sole.sliding |= on_cone && beyond > SLIDE_SPEED;
        }
    }

    /// The corners that can touch the floor within the substep, their gaps and points.
    fn select(&mut self, data: &Data, h: f64) {
        self.active.clear();
        for (c, corner) in self.corners.iter().enumerate() {
            let p = data.omi[corner.body].act_point(&corner.local);
            let phi = p.z - self.config.height;
            let approach = -data.ov[corner.body].at_point(&p).z;
            if phi < REACH + 2.0 * h * approach.max(0.0) {
                let a = self.active.len();
                self.active.push(c);
                self.gap[a] = phi;
                self.point[a] = p;
            }
        }
    }

    /// W, the Delassus matrix, the free row velocities J_c v_f and the warm-started
    /// impulses of the `mc` corner rows and the stops' rows after them.
    fn assemble(&mut self, model: &Model, data: &Data, v: &[f64], mc: usize, stops: &[Stop]) {
        let nv = model.nv;
        let m = mc + stops.len();
        let w = &mut self.w.as_mut_slice()[..m * nv];
        let basis = self.basis.as_mut_slice();
        // Per sole, B = U⁻¹ J_bᵀ for the 6 velocities (linear at a reference point o, then
        // angular) of its body, and the body's twist J_b v; a corner at o + r moves with
        // v_o + ω × r, so its columns of W and its velocities are combinations of those.
        let (mut sole, mut origin, mut reach) = (usize::MAX, Vector3::zeros(), 0);
        let mut twist = [0.0; 6];
        for (a, &c) in self.active.iter().enumerate() {
            let corner = &self.corners[c];
            if corner.sole != sole {
                (sole, origin, reach) = (corner.sole, self.point[a], 0);
                basis.fill(0.0);
                let body = corner.body;
                kinematics::point_jacobian_columns(model, data, body, &origin, |k, lin, ang| {
                    reach = reach.max(k + 1);
                    for (i, x) in [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
                        .into_iter()
                        .enumerate()
                    {
                        basis[i * nv + k] = x;
                    }
                });
                for (t, col) in twist.iter_mut().zip(basis.chunks_exact_mut(nv)) {
                    *t = col.iter().zip(v).map(|(a, b)| a * b).sum();
                    cholesky::solve_u(model, &data.chol_u, col);
                }
            }
            let r = self.point[a] - origin;
            // Normal z, tangents x and y: (v_o + ω × r)_z, _x, _y.
            let rows = [
                ([2, 3, 4], [r.y, -r.x]),
                ([0, 4, 5], [r.z, -r.y]),
                ([1, 5, 3], [r.x, -r.z]),
            ];
            for (i, ([j0, j1, j2], [c1, c2])) in rows.into_iter().enumerate() {
                let row = 3 * a + i;
                self.u[row] = twist[j0] + c1 * twist[j1] + c2 * twist[j2];
                let (b0, b1, b2) = (
                    &basis[j0 * nv..j0 * nv + nv],
                    &basis[j1 * nv..j1 * nv + nv],
                    &basis[j2 * nv..j2 * nv + nv],
                );
                for (k, x) in w[row * nv..row * nv + nv].iter_mut().enumerate() {
                    *x = b0[k] + c1 * b1[k] + c2 * b2[k];
                }
                self.reach[row] = reach;
            }
        }
        let stop_cols = &mut w[mc * nv..m * nv];
        stop_cols.fill(0.0);
        for ((i, st), col) in stops.iter().enumerate().zip(stop_cols.chunks_exact_mut(nv)) {
            col[st.dof] = st.sign;
            self.u[mc + i] = st.sign * v[st.dof];
            cholesky::solve_u(model, &data.chol_u, col);
            self.reach[mc + i] = st.dof + 1;
        }
        // D = Wᵀ W, each product over the reach of both columns.
        let w = &self.w.as_slice()[..m * nv];
        for r in 0..m {
            for c in 0..=r {
                let n = self.reach[r].min(self.reach[c]);
                let (wr, wc) = (&w[r * nv..r * nv + n], &w[c * nv..c * nv + n]);
                let s: f64 = wr.iter().zip(wc).map(|(a, b)| a * b).sum();
                self.delassus[(r, c)] = s;
                self.delassus[(c, r)] = s;
            }
        }
        for (a, &c) in self.active.iter().enumerate() {
            self.lambda[3 * a..3 * a + 3].copy_from_slice(&self.warm[c]);
        }
        for (i, st) in stops.iter().enumerate() {
            self.lambda[mc + i] = st.impulse;
            self.bound[mc + i] = st.bound;
        }
        // u = J_c v_f + D λ_warm.
        for r in 0..m {
            let l = self.lambda[r];
            if l != 0.0 {
                for (i, ui) in self.u[..m].iter_mut().enumerate() {
                    *ui += self.delassus[(i, r)] * l;
                }
            }
        }
    }

    /// Projected Gauss–Seidel on the `mc` corner rows and the stop rows up to `m`, the
    /// corners sticking with `compliance` (creep / h); returns the sweeps used.
    fn gauss_seidel(&mut self, mc: usize, m: usize, compliance: f64) -> usize {
        // The warm start may already hold the active set: finish exactly before sweeping.
        if self.lambda[..m].iter().any(|&l| l != 0.0) && self.finish(mc, m, compliance) {
            return 0;
        }
        // The finish does not solve sliding corners: once the sweeps show one, only the
        // sweeps go on.
        let mut finishing = true;
        for sweep in 1..=self.config.iterations {
            let converged = self.sweep(mc, m, compliance);
            if converged {
                return sweep;
            }
            if finishing && sweep.is_power_of_two() {
                if self.finish(mc, m, compliance) {
                    return sweep;
                }
                finishing = !self.sliding(mc, compliance);
            }
        }
        self.config.iterations
    }

    /// Some loaded corner of the `mc` corner rows slips faster than its creep (at
    /// `compliance`) by `SLIDE_SPEED`.
    fn sliding(&self, mc: usize, compliance: f64) -> bool {
        let (l, u) = (&self.lambda, &self.u);
        (0..mc / 3).any(|a| {
            let (r1, r2) = (3 * a + 1, 3 * a + 2);
            l[3 * a] > 0.0
                && slip_beyond_creep([u[r1], u[r2]], [l[r1], l[r2]], compliance) > SLIDE_SPEED
        })
    }

    /// One projected Gauss–Seidel sweep, the corners sticking with `compliance`; true when
    /// no impulse changed by more than `tolerance` × the largest normal impulse.
    fn sweep(&mut self, mc: usize, m: usize, compliance: f64) -> bool {
        let Self {
            delassus: d,
            lambda,
            u,
            bound,
            config,
            mu,
            ..
        } = self;
        let n = d.nrows();
        let add = |u: &mut [f64], d: &DMatrix<f64>, r: usize, dl: f64| {
            for (ui, di) in u[..m].iter_mut().zip(&d.as_slice()[r * n..r * n + m]) {
                *ui += di * dl;
            }
        };
        {
            let mut change = 0.0f64;
            let mut scale = 0.0f64;
            for a in 0..mc / 3 {
                let (rn, r1, r2) = (3 * a, 3 * a + 1, 3 * a + 2);
                // Normal: the row's own solve, clamped at zero.
                let ln = (lambda[rn] - (u[rn] - bound[rn]) / d[(rn, rn)]).max(0.0);
                let dn = ln - lambda[rn];
                if dn != 0.0 {
                    add(u, d, rn, dn);
                    lambda[rn] = ln;
                }
                // Tangential: the contact's exact Coulomb solve on its 2 × 2 block, its
                // creep on the diagonal (sticking is u_t + compliance λ_t = 0).
                let w = [d[(r1, r1)], d[(r1, r2)], d[(r2, r2)]];
                let u0 = [
                    u[r1] - w[0] * lambda[r1] - w[1] * lambda[r2],
                    u[r2] - w[1] * lambda[r1] - w[2] * lambda[r2],
                ];
                let soft = [w[0] + compliance, w[1], w[2] + compliance];
                let [t1, t2] = coulomb(soft, u0, *mu * ln);
                let (d1, d2) = (t1 - lambda[r1], t2 - lambda[r2]);
                if d1 != 0.0 {
                    add(u, d, r1, d1);
                    lambda[r1] = t1;
                }
                if d2 != 0.0 {
                    add(u, d, r2, d2);
                    lambda[r2] = t2;
                }
                change = change.max(dn.abs()).max(d1.abs()).max(d2.abs());
                scale = scale.max(ln);
            }
            for r in mc..m {
                let l = (lambda[r] - (u[r] - bound[r]) / d[(r, r)]).max(0.0);
                let dl = l - lambda[r];
                if dl != 0.0 {
                    add(u, d, r, dl);
                    lambda[r] = l;
                }
                change = change.max(dl.abs());
                scale = scale.max(l);
            }
            change <= config.tolerance * scale
        }
    }

    /// The exact finish ([`Exact::finish`]) on the current impulses.
    fn finish(&mut self, mc: usize, m: usize, compliance: f64) -> bool {
        self.exact.finish(&mut Problem {
            d: &self.delassus,
            lambda: &mut self.lambda,
            u: &mut self.u,
            bound: &self.bound,
            mu: self.mu,
            compliance,
            mc,
            m,
        })
    }
}
