//! A rigid-body world in Box2D 2.3's manner, as small as LunarLander needs: one island of polygons and revolute joints over static edges, solved by sequential impulses with Box2D's position correction, sleep rule and time-of-impact pass.
//!
//! Gymnasium's LunarLander runs on Box2D 2.3. This module and its neighbours follow that
//! version's published algorithms and constants, computing in f32 as Box2D does: Catto's
//! sequential impulses with warm starting and the two-point block solver (`b2Island::Solve`,
//! `b2ContactSolver`), the revolute joint (`joint`), the edge-polygon manifold (`collide`) and
//! the continuous pass for dynamic bodies against static ones (`b2World::SolveTOI`, `toi`). The
//! ground is static and sits at the world origin, so every contact is between a static edge
//! (Box2D's body A) and one dynamic polygon (body B). Left out, because LunarLander does not use
//! them: damping, restitution above zero, several islands, bullets. One addition: the velocity
//! iterations may end once the impulses have converged ([`Iterations::velocity_tolerance`]).

use std::f32::consts::PI;

use super::collide::{Manifold, ManifoldKind, collide_edge_and_polygon};
pub(super) use super::joint::RevoluteJoint;
pub(super) use super::shapes::{Body, Edge, Polygon, Rot, Transform, Vec2, cross_sv};
use super::toi::time_of_impact;

/// `b2_linearSlop`: the contact skin overlap Box2D keeps, metres.
pub(super) const LINEAR_SLOP: f32 = 0.005;
/// `b2_angularSlop`, radians.
pub(super) const ANGULAR_SLOP: f32 = 2.0 / 180.0 * PI;
/// `b2_polygonRadius`: the skin around every polygon and edge.
pub(super) const POLYGON_RADIUS: f32 = 2.0 * LINEAR_SLOP;
const MAX_LINEAR_CORRECTION: f32 = 0.2;
const MAX_TRANSLATION: f32 = 2.0;
const MAX_ROTATION: f32 = 0.5 * PI;
const BAUMGARTE: f32 = 0.2;
/// `b2_toiBaugarte` and the position iterations of a time-of-impact step.
const TOI_BAUMGARTE: f32 = 0.75;
const TOI_POSITION_ITERATIONS: usize = 20;
/// `b2_maxSubSteps`: time-of-impact events per contact and step.
const MAX_SUB_STEPS: usize = 8;
/// `k_maxConditionNumber` of the two-point block solver.
const MAX_CONDITION_NUMBER: f32 = 1000.0;
/// `b2_timeToSleep`, seconds.
pub(super) const TIME_TO_SLEEP: f32 = 0.5;
const LINEAR_SLEEP_TOLERANCE: f32 = 0.01;
const ANGULAR_SLEEP_TOLERANCE: f32 = 2.0 / 180.0 * PI;

/// One point of a contact's velocity constraint.
#[derive(Clone, Copy, Debug, Default)]
struct ContactPoint {
    /// From the body's centre of mass to the contact point.
    r: Vec2,
    normal_impulse: f32,
    tangent_impulse: f32,
    normal_mass: f32,
    tangent_mass: f32,
    velocity_bias: f32,
}

/// A touching contact between edge `edge` and body `body`, as the solver uses it.
#[derive(Clone, Copy, Debug, Default)]
struct Contact {
    body: usize,
    edge: usize,
    friction: f32,
    /// World normal from the edge to the body.
    normal: Vec2,
    points: [ContactPoint; 2],
    /// Points the velocity solver uses (the block solver falls back to the first when the two
    /// are ill-conditioned); the position solver uses all of the manifold's.
    velocity_points: usize,
    /// The block solver's matrix and its inverse, `[[k11, k12], [k12, k22]]`.
    k: [[f32; 2]; 2],
    normal_mass: [[f32; 2]; 2],
}

/// Iteration counts and the early end of the velocity iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Iterations {
    pub velocity: usize,
    pub position: usize,
    /// The velocity iterations stop once an iteration changes no accumulated impulse by more
    /// than this (N·s); 0 runs all of them.
    pub velocity_tolerance: f32,
}

/// The ground's edges, the dynamic bodies, their joints and the contacts between them.
#[derive(Clone, Debug)]
pub(super) struct World {
    pub gravity: Vec2,
    pub bodies: Vec<Body>,
    pub edges: Vec<Edge>,
    pub joints: Vec<RevoluteJoint>,
    /// The manifold of every body with every edge from the last `collide` (`[body][edge]`).
    manifolds: Vec<Vec<Manifold>>,
    contacts: Vec<Contact>,
    /// Whether the last step's position iterations met Box2D's tolerances.
    pub position_solved: bool,
    /// The contact listener's events of the last `solve`'s time-of-impact pass, in order:
    /// (body, edge, touching now).
    pub toi_events: Vec<(usize, usize, bool)>,
}

impl World {
    pub fn new(gravity: Vec2, bodies: Vec<Body>, edges: Vec<Edge>, joints: Vec<RevoluteJoint>) -> Self {
        let manifolds = vec![vec![Manifold::default(); edges.len()]; bodies.len()];
        let capacity = bodies.len() * edges.len();
        World {
            gravity,
            bodies,
            edges,
            joints,
            manifolds,
            contacts: Vec::with_capacity(capacity),
            position_solved: false,
            toi_events: Vec::new(),
        }
    }

    /// Whether body `body` touches edge `edge` (its manifold has points), as of the last
    /// `collide`.
    pub fn touching(&self, body: usize, edge: usize) -> bool {
        self.manifolds[body][edge].count > 0
    }

    /// Box2D's `b2ContactManager::Collide`: every body's manifold with every edge.
    pub fn collide(&mut self) {
        for b in 0..self.bodies.len() {
            let xf = self.bodies[b].transform();
            let bounds = self.bodies[b].shape.bounds(xf);
            for e in 0..self.edges.len() {
                self.update_contact_at(b, e, xf, bounds);
            }
        }
    }

    /// `b2Contact::Update` of body `b` with edge `e` where it is: the manifold if their AABBs
    /// overlap (both with skins; farther pairs cannot touch), each point taking the impulses of
    /// the old manifold's point with the same feature id (Box2D's warm starting). Returns
    /// whether they touched before and whether they touch now.
    fn update_contact(&mut self, b: usize, e: usize) -> (bool, bool) {
        let xf = self.bodies[b].transform();
        let bounds = self.bodies[b].shape.bounds(xf);
        self.update_contact_at(b, e, xf, bounds)
    }

    /// `update_contact` with the body's frame `xf` and its skinned AABB `(lo, hi)` given.
    fn update_contact_at(&mut self, b: usize, e: usize, xf: Transform, (lo, hi): ([f32; 2], [f32; 2])) -> (bool, bool) {
        let body = &self.bodies[b];
        let edge = &self.edges[e];
        let (elo, ehi) = edge.bounds();
        let overlaps = lo[0] <= ehi[0] && elo[0] <= hi[0] && lo[1] <= ehi[1] && elo[1] <= hi[1];
        let old = self.manifolds[b][e];
        let mut new = if overlaps {
            collide_edge_and_polygon(edge, &body.shape, xf)
        } else {
            Manifold::default()
        };
        for p in &mut new.points[..new.count] {
            if let Some(o) = old.points[..old.count].iter().find(|o| o.id == p.id) {
                p.normal_impulse = o.normal_impulse;
                p.tangent_impulse = o.tangent_impulse;
            }
        }
        self.manifolds[b][e] = new;
        (old.count > 0, new.count > 0)
    }

    /// One `b2Island::Solve` over all bodies for `dt` seconds, on the manifolds of the last
    /// `collide`. Returns whether the island falls asleep (Box2D's rule: every body slower
    /// than the tolerances for `TIME_TO_SLEEP` and the positions solved).
    pub fn solve(&mut self, dt: f32, iterations: Iterations) -> bool {
        for body in &mut self.bodies {
            (body.c0, body.a0, body.alpha0) = (body.c, body.a, 0.0);
            body.v += dt * self.gravity;
        }
        self.init_contacts(None, true);
        self.warm_start_contacts();
        for joint in &mut self.joints {
            joint.init(&mut self.bodies);
        }
        for _ in 0..iterations.velocity {
            let mut change = 0.0f32;
            for joint in &mut self.joints {
                change = change.max(joint.solve_velocity(&mut self.bodies, dt));
            }
            change = change.max(self.solve_contact_velocities());
            if change <= iterations.velocity_tolerance {
                break;
            }
        }
        self.store_impulses();
        for body in &mut self.bodies {
            integrate(body, dt);
        }
        self.position_solved = false;
        for _ in 0..iterations.position {
            let contacts_ok = self.solve_contact_positions(BAUMGARTE, 3.0);
            let mut joints_ok = true;
            for joint in &self.joints {
                joints_ok &= joint.solve_position(&mut self.bodies);
            }
            if contacts_ok && joints_ok {
                self.position_solved = true;
                break;
            }
        }
        let mut min_sleep = f32::MAX;
        for body in &mut self.bodies {
            if body.w * body.w > ANGULAR_SLEEP_TOLERANCE * ANGULAR_SLEEP_TOLERANCE
                || body.v.dot(body.v) > LINEAR_SLEEP_TOLERANCE * LINEAR_SLEEP_TOLERANCE
            {
                body.sleep_time = 0.0;
            } else {
                body.sleep_time += dt;
            }
            min_sleep = min_sleep.min(body.sleep_time);
        }
        let asleep = min_sleep >= TIME_TO_SLEEP && self.position_solved;
        self.toi_events.clear();
        if !asleep {
            self.solve_toi(dt, iterations);
        }
        asleep
    }

    /// Box2D's `b2World::SolveTOI` for bodies over static edges: while some body's motion in
    /// this step brings its core within `TOI_TARGET` of an edge, the earliest such body is put
    /// back at that time and, with its contacts against the ground alone (the joints wait for
    /// the next step), corrected and moved through the rest of the step (`b2Island::SolveTOI`).
    /// The contacts updated on the way fire the listener's events, recorded in `toi_events`.
    fn solve_toi(&mut self, dt: f32, iterations: Iterations) {
        let (nb, ne) = (self.bodies.len(), self.edges.len());
        // Each pair's time of impact, while valid, and its count of events this step.
        let mut toi: Vec<Option<f32>> = vec![None; nb * ne];
        let mut count = vec![0usize; nb * ne];
        let mut disabled = vec![false; nb * ne];
        loop {
            let mut min: Option<(usize, usize, f32)> = None;
            for b in 0..nb {
                // The box of the body's whole remaining motion: edges outside it are not met.
                let (lo0, hi0) = self.bodies[b].shape.bounds(self.bodies[b].swept(0.0));
                let (lo1, hi1) = self.bodies[b].shape.bounds(self.bodies[b].transform());
                let (lo, hi) = (
                    [lo0[0].min(lo1[0]), lo0[1].min(lo1[1])],
                    [hi0[0].max(hi1[0]), hi0[1].max(hi1[1])],
                );
                for e in 0..ne {
                    let k = b * ne + e;
                    if disabled[k] || count[k] > MAX_SUB_STEPS {
                        continue;
                    }
                    let alpha = match toi[k] {
                        Some(alpha) => alpha,
                        None => {
                            let body = &self.bodies[b];
                            let (elo, ehi) = self.edges[e].bounds();
                            let apart = (0..2).any(|i| lo[i] > ehi[i] || elo[i] > hi[i]);
                            let impact = if apart {
                                None
                            } else {
                                time_of_impact(body, &self.edges[e])
                            };
                            let alpha = match impact {
                                Some(beta) => (body.alpha0 + (1.0 - body.alpha0) * beta).min(1.0),
                                None => 1.0,
                            };
                            toi[k] = Some(alpha);
                            alpha
                        }
                    };
                    if alpha < min.map_or(1.0, |m| m.2) {
                        min = Some((b, e, alpha));
                    }
                }
            }
            let Some((b, e, alpha)) = min else {
                break;
            };
            if alpha > 1.0 - 10.0 * f32::EPSILON {
                break;
            }
            let backup = self.bodies[b].clone();
            self.bodies[b].advance(alpha);
            let k = b * ne + e;
            let (was, now) = self.update_contact(b, e);
            toi[k] = None;
            count[k] += 1;
            if was != now {
                self.toi_events.push((b, e, now));
            }
            if !now {
                disabled[k] = true;
                self.bodies[b] = backup;
                continue;
            }
            for other in (0..ne).filter(|&o| o != e) {
                let (was, now) = self.update_contact(b, other);
                if was != now {
                    self.toi_events.push((b, other, now));
                }
            }
            self.solve_toi_island(b, (1.0 - alpha) * dt, iterations);
            for other in 0..ne {
                toi[b * ne + other] = None;
            }
        }
    }

    /// `b2Island::SolveTOI` for body `b` and its touching contacts: the positions corrected with
    /// `b2_toiBaugarte`, then the velocities solved from zero impulses, then the body moved for
    /// the `dt` left of the step.
    fn solve_toi_island(&mut self, b: usize, dt: f32, iterations: Iterations) {
        self.init_contacts(Some(b), false);
        for _ in 0..TOI_POSITION_ITERATIONS {
            if self.solve_contact_positions(TOI_BAUMGARTE, 1.5) {
                break;
            }
        }
        let body = &mut self.bodies[b];
        (body.c0, body.a0) = (body.c, body.a);
        self.init_contacts(Some(b), false);
        for _ in 0..iterations.velocity {
            if self.solve_contact_velocities() <= iterations.velocity_tolerance {
                break;
            }
        }
        let body = &mut self.bodies[b];
        integrate(body, dt);
    }

    /// The world points and normal of a manifold (`b2WorldManifold::Initialize`), the edge's
    /// frame being the world's.
    fn world_manifold(m: &Manifold, xf: Transform) -> (Vec2, [Vec2; 2]) {
        let (ra, rb) = (POLYGON_RADIUS, POLYGON_RADIUS);
        let mut points = [Vec2::ZERO; 2];
        match m.kind {
            ManifoldKind::FaceA => {
                let normal = m.local_normal;
                for (out, p) in points.iter_mut().zip(&m.points[..m.count]) {
                    let clip = xf.apply(p.local_point);
                    let ca = clip + (ra - (clip - m.local_point).dot(normal)) * normal;
                    let cb = clip - rb * normal;
                    *out = 0.5 * (ca + cb);
                }
                (normal, points)
            }
            ManifoldKind::FaceB => {
                let normal = xf.q.apply(m.local_normal);
                let plane = xf.apply(m.local_point);
                for (out, p) in points.iter_mut().zip(&m.points[..m.count]) {
                    let clip = p.local_point;
                    let cb = clip + (rb - (clip - plane).dot(normal)) * normal;
                    let ca = clip - ra * normal;
                    *out = 0.5 * (ca + cb);
                }
                (-normal, points)
            }
        }
    }

    /// `b2ContactSolver::InitializeVelocityConstraints` for every touching manifold (of body
    /// `only`, if given), in the order of the bodies and edges, with the manifolds' impulses
    /// when `warm`.
    fn init_contacts(&mut self, only: Option<usize>, warm: bool) {
        self.contacts.clear();
        for (b, body) in self.bodies.iter().enumerate() {
            if only.is_some_and(|o| o != b) {
                continue;
            }
            let xf = body.transform();
            for (e, m) in self.manifolds[b].iter().enumerate() {
                if m.count == 0 {
                    continue;
                }
                let (normal, world_points) = Self::world_manifold(m, xf);
                let tangent = normal.cross_scalar(1.0);
                let mut c = Contact {
                    body: b,
                    edge: e,
                    friction: (self.edges[e].friction * body.friction).sqrt(),
                    normal,
                    velocity_points: m.count,
                    ..Contact::default()
                };
                for k in 0..m.count {
                    let r = world_points[k] - body.c;
                    let rn = r.cross(normal);
                    let rt = r.cross(tangent);
                    let k_normal = body.inv_mass + body.inv_i * rn * rn;
                    let k_tangent = body.inv_mass + body.inv_i * rt * rt;
                    c.points[k] = ContactPoint {
                        r,
                        normal_impulse: if warm { m.points[k].normal_impulse } else { 0.0 },
                        tangent_impulse: if warm { m.points[k].tangent_impulse } else { 0.0 },
                        normal_mass: if k_normal > 0.0 { 1.0 / k_normal } else { 0.0 },
                        tangent_mass: if k_tangent > 0.0 { 1.0 / k_tangent } else { 0.0 },
                        // Box2D's bias is the restitution times an approach faster than
                        // `b2_velocityThreshold`; every restitution here is 0.
                        velocity_bias: 0.0,
                    };
                }
                if m.count == 2 {
                    let rn1 = c.points[0].r.cross(normal);
                    let rn2 = c.points[1].r.cross(normal);
                    let k11 = body.inv_mass + body.inv_i * rn1 * rn1;
                    let k22 = body.inv_mass + body.inv_i * rn2 * rn2;
                    let k12 = body.inv_mass + body.inv_i * rn1 * rn2;
                    if k11 * k11 < MAX_CONDITION_NUMBER * (k11 * k22 - k12 * k12) {
                        c.k = [[k11, k12], [k12, k22]];
                        let mut det = k11 * k22 - k12 * k12;
                        if det != 0.0 {
                            det = 1.0 / det;
                        }
                        c.normal_mass = [[det * k22, -det * k12], [-det * k12, det * k11]];
                    } else {
                        c.velocity_points = 1;
                    }
                }
                self.contacts.push(c);
            }
        }
    }

    fn warm_start_contacts(&mut self) {
        for c in &self.contacts {
            let body = &mut self.bodies[c.body];
            let tangent = c.normal.cross_scalar(1.0);
            for p in &c.points[..c.velocity_points] {
                let impulse = p.normal_impulse * c.normal + p.tangent_impulse * tangent;
                body.apply_impulse_at(impulse, p.r);
            }
        }
    }

    /// One pass of `b2ContactSolver::SolveVelocityConstraints`: friction, then the normal
    /// impulses (the block solver for two points). Returns the largest change of an impulse.
    fn solve_contact_velocities(&mut self) -> f32 {
        let mut change = 0.0f32;
        for c in &mut self.contacts {
            let body = &mut self.bodies[c.body];
            let (normal, tangent) = (c.normal, c.normal.cross_scalar(1.0));
            for p in &mut c.points[..c.velocity_points] {
                let vt = body.velocity_at(p.r).dot(tangent);
                let max_friction = c.friction * p.normal_impulse;
                let new = (p.tangent_impulse - p.tangent_mass * vt).clamp(-max_friction, max_friction);
                let lambda = new - p.tangent_impulse;
                p.tangent_impulse = new;
                change = change.max(lambda.abs());
                let impulse = lambda * tangent;
                body.apply_impulse_at(impulse, p.r);
            }
            if c.velocity_points == 1 {
                let p = &mut c.points[0];
                let vn = body.velocity_at(p.r).dot(normal);
                let new = (p.normal_impulse - p.normal_mass * (vn - p.velocity_bias)).max(0.0);
                let lambda = new - p.normal_impulse;
                p.normal_impulse = new;
                change = change.max(lambda.abs());
                let impulse = lambda * normal;
                body.apply_impulse_at(impulse, p.r);
                continue;
            }
            // The two-point block solver (Box2D's cases 1 to 4 of the LCP).
            let a = [c.points[0].normal_impulse, c.points[1].normal_impulse];
            let vn1 = body.velocity_at(c.points[0].r).dot(normal);
            let vn2 = body.velocity_at(c.points[1].r).dot(normal);
            let k = c.k;
            let b = [
                vn1 - c.points[0].velocity_bias - (k[0][0] * a[0] + k[1][0] * a[1]),
                vn2 - c.points[1].velocity_bias - (k[0][1] * a[0] + k[1][1] * a[1]),
            ];
            let nm = c.normal_mass;
            let candidates = [
                {
                    let x = [
                        -(nm[0][0] * b[0] + nm[1][0] * b[1]),
                        -(nm[0][1] * b[0] + nm[1][1] * b[1]),
                    ];
                    (x, x[0] >= 0.0 && x[1] >= 0.0)
                },
                {
                    let x1 = -c.points[0].normal_mass * b[0];
                    let vn2 = k[0][1] * x1 + b[1];
                    ([x1, 0.0], x1 >= 0.0 && vn2 >= 0.0)
                },
                {
                    let x2 = -c.points[1].normal_mass * b[1];
                    let vn1 = k[1][0] * x2 + b[0];
                    ([0.0, x2], x2 >= 0.0 && vn1 >= 0.0)
                },
                ([0.0, 0.0], b[0] >= 0.0 && b[1] >= 0.0),
            ];
            if let Some(&(x, _)) = candidates.iter().find(|(_, ok)| *ok) {
                let d = [x[0] - a[0], x[1] - a[1]];
                let (p1, p2) = (d[0] * normal, d[1] * normal);
                body.v += body.inv_mass * (p1 + p2);
                body.w += body.inv_i * (c.points[0].r.cross(p1) + c.points[1].r.cross(p2));
                c.points[0].normal_impulse = x[0];
                c.points[1].normal_impulse = x[1];
                change = change.max(d[0].abs()).max(d[1].abs());
            }
        }
        change
    }

    /// `b2ContactSolver::StoreImpulses`: the impulses go back to the manifolds for next
    /// step's warm start.
    fn store_impulses(&mut self) {
        for c in &self.contacts {
            let m = &mut self.manifolds[c.body][c.edge];
            for (mp, p) in m.points.iter_mut().zip(&c.points[..c.velocity_points]) {
                mp.normal_impulse = p.normal_impulse;
                mp.tangent_impulse = p.tangent_impulse;
            }
        }
    }

    /// One pass of `b2ContactSolver::SolvePositionConstraints` with correction factor
    /// `baumgarte`; true when no point is deeper than `slops` times the slop. (Box2D's
    /// `SolveTOIPositionConstraints` is the same pass with its TOI values, the ground being
    /// static.)
    fn solve_contact_positions(&mut self, baumgarte: f32, slops: f32) -> bool {
        let mut min_separation = 0.0f32;
        for c in &self.contacts {
            let m = &self.manifolds[c.body][c.edge];
            let body = &mut self.bodies[c.body];
            for k in 0..m.count {
                let xf = body.transform();
                let (normal, point, separation) = match m.kind {
                    ManifoldKind::FaceA => {
                        let normal = m.local_normal;
                        let clip = xf.apply(m.points[k].local_point);
                        let s = (clip - m.local_point).dot(normal) - 2.0 * POLYGON_RADIUS;
                        (normal, clip, s)
                    }
                    ManifoldKind::FaceB => {
                        let normal = xf.q.apply(m.local_normal);
                        let plane = xf.apply(m.local_point);
                        let clip = m.points[k].local_point;
                        let s = (clip - plane).dot(normal) - 2.0 * POLYGON_RADIUS;
                        (-normal, clip, s)
                    }
                };
                let r = point - body.c;
                min_separation = min_separation.min(separation);
                let correction = (baumgarte * (separation + LINEAR_SLOP)).clamp(-MAX_LINEAR_CORRECTION, 0.0);
                let rn = r.cross(normal);
                let k_normal = body.inv_mass + body.inv_i * rn * rn;
                let impulse = if k_normal > 0.0 { -correction / k_normal } else { 0.0 };
                let p = impulse * normal;
                body.c += body.inv_mass * p;
                body.a += body.inv_i * r.cross(p);
            }
        }
        min_separation >= -slops * LINEAR_SLOP
    }
}

/// Integrates a body's position over `dt` with Box2D's caps on one step's translation and
/// rotation.
fn integrate(body: &mut Body, dt: f32) {
    let translation = dt * body.v;
    if translation.dot(translation) > MAX_TRANSLATION * MAX_TRANSLATION {
        body.v = body.v * (MAX_TRANSLATION / translation.length());
    }
    let rotation = dt * body.w;
    if rotation * rotation > MAX_ROTATION * MAX_ROTATION {
        body.w *= MAX_ROTATION / rotation.abs();
    }
    body.c += dt * body.v;
    body.a += dt * body.w;
}
