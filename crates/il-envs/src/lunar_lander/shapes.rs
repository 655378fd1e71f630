//! The geometry and bodies of the LunarLander solver, after Box2D 2.3's types: vectors, rotations and frames, convex polygons with their mass, static edges, and dynamic bodies with their sweep.

use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

use super::solver::POLYGON_RADIUS;

/// A 2D vector (Box2D's `b2Vec2`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Vec2 {
    pub x: f32,
    pub y: f32,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    pub const fn new(x: f32, y: f32) -> Self {
        Vec2 { x, y }
    }

    pub fn dot(self, o: Vec2) -> f32 {
        self.x * o.x + self.y * o.y
    }

    /// The scalar cross product `self × o`.
    pub fn cross(self, o: Vec2) -> f32 {
        self.x * o.y - self.y * o.x
    }

    /// `self × s` for a scalar `s` (out of the plane).
    pub fn cross_scalar(self, s: f32) -> Vec2 {
        Vec2::new(s * self.y, -s * self.x)
    }

    pub fn length(self) -> f32 {
        self.dot(self).sqrt()
    }

    /// The unit vector along `self` (zero for a vector shorter than `f32::EPSILON`, as Box2D's
    /// `Normalize`).
    pub fn normalized(self) -> Vec2 {
        let l = self.length();
        if l < f32::EPSILON { Vec2::ZERO } else { self * (1.0 / l) }
    }
}

/// `s × v` for a scalar `s` (out of the plane).
pub(super) fn cross_sv(s: f32, v: Vec2) -> Vec2 {
    Vec2::new(-s * v.y, s * v.x)
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f32> for Vec2 {
    type Output = Vec2;
    fn mul(self, s: f32) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
}

impl Mul<Vec2> for f32 {
    type Output = Vec2;
    fn mul(self, v: Vec2) -> Vec2 {
        v * self
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

impl AddAssign for Vec2 {
    fn add_assign(&mut self, o: Vec2) {
        *self = *self + o;
    }
}

impl SubAssign for Vec2 {
    fn sub_assign(&mut self, o: Vec2) {
        *self = *self - o;
    }
}

/// A rotation by its sine and cosine (Box2D's `b2Rot`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Rot {
    s: f32,
    c: f32,
}

impl Rot {
    pub fn new(angle: f32) -> Self {
        let (s, c) = angle.sin_cos();
        Rot { s, c }
    }

    pub fn apply(self, v: Vec2) -> Vec2 {
        Vec2::new(self.c * v.x - self.s * v.y, self.s * v.x + self.c * v.y)
    }

    pub fn apply_inverse(self, v: Vec2) -> Vec2 {
        Vec2::new(self.c * v.x + self.s * v.y, -self.s * v.x + self.c * v.y)
    }
}

/// A body's frame: its origin `p` and rotation `q` (Box2D's `b2Transform`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Transform {
    pub p: Vec2,
    pub q: Rot,
}

impl Transform {
    pub fn apply(self, v: Vec2) -> Vec2 {
        self.q.apply(v) + self.p
    }

    pub fn apply_inverse(self, v: Vec2) -> Vec2 {
        self.q.apply_inverse(v - self.p)
    }
}

/// A convex polygon in its body's coordinates, counter-clockwise from Box2D's first vertex.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Polygon {
    pub vertices: Vec<Vec2>,
    /// `normals[i]`: the outward unit normal of the side from vertex `i` to vertex `i + 1`.
    pub normals: Vec<Vec2>,
    pub centroid: Vec2,
}

impl Polygon {
    /// The polygon of convex, counter-clockwise `points`, in the order `b2PolygonShape::Set`'s
    /// hull gives them: from the rightmost vertex (the lowest of equals) on.
    pub fn new(points: &[Vec2]) -> Self {
        assert!(points.len() >= 3, "a polygon has at least 3 vertices");
        let first = (0..points.len())
            .reduce(|best, i| {
                let (p, b) = (points[i], points[best]);
                if p.x > b.x || (p.x == b.x && p.y < b.y) {
                    i
                } else {
                    best
                }
            })
            .expect("at least 3 vertices");
        let vertices: Vec<Vec2> = (0..points.len()).map(|k| points[(first + k) % points.len()]).collect();
        let n = vertices.len();
        let normals = (0..n)
            .map(|i| {
                let edge = vertices[(i + 1) % n] - vertices[i];
                debug_assert!(edge.length() > f32::EPSILON, "repeated vertex");
                edge.cross_scalar(1.0).normalized()
            })
            .collect();
        // b2ComputeCentroid: triangles from the origin.
        let (mut area, mut c) = (0.0f32, Vec2::ZERO);
        for i in 0..n {
            let (p2, p3) = (vertices[i], vertices[(i + 1) % n]);
            let a = 0.5 * p2.cross(p3);
            area += a;
            c += a * (1.0 / 3.0) * (p2 + p3);
        }
        Polygon {
            vertices,
            normals,
            centroid: c * (1.0 / area),
        }
    }

    /// Box2D's `SetAsBox(hx, hy)`.
    pub fn boxed(hx: f32, hy: f32) -> Self {
        Polygon::new(&[
            Vec2::new(-hx, -hy),
            Vec2::new(hx, -hy),
            Vec2::new(hx, hy),
            Vec2::new(-hx, hy),
        ])
    }

    /// Mass, centre of mass (body coordinates) and rotational inertia about the centre of mass
    /// at `density`, as `b2PolygonShape::ComputeMass` and `b2Body::ResetMassData` compute them.
    pub fn mass(&self, density: f32) -> (f32, Vec2, f32) {
        let n = self.vertices.len();
        let mut s = Vec2::ZERO;
        for &v in &self.vertices {
            s += v;
        }
        s = s * (1.0 / n as f32);
        let (mut area, mut center, mut inertia) = (0.0f32, Vec2::ZERO, 0.0f32);
        for i in 0..n {
            let e1 = self.vertices[i] - s;
            let e2 = self.vertices[(i + 1) % n] - s;
            let d = e1.cross(e2);
            let triangle = 0.5 * d;
            area += triangle;
            center += triangle * (1.0 / 3.0) * (e1 + e2);
            let intx2 = e1.x * e1.x + e2.x * e1.x + e2.x * e2.x;
            let inty2 = e1.y * e1.y + e2.y * e1.y + e2.y * e2.y;
            inertia += (0.25 / 3.0 * d) * (intx2 + inty2);
        }
        let mass = density * area;
        let center = center * (1.0 / area);
        // About `s`, then moved to the centre of mass (parallel axes).
        let about_center = density * inertia - mass * center.dot(center);
        (mass, center + s, about_center)
    }

    /// The polygon's AABB in frame `xf`, with its skin (`b2PolygonShape::ComputeAABB`).
    pub fn bounds(&self, xf: Transform) -> ([f32; 2], [f32; 2]) {
        let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
        for &v in &self.vertices {
            let p = xf.apply(v);
            lo = [lo[0].min(p.x), lo[1].min(p.y)];
            hi = [hi[0].max(p.x), hi[1].max(p.y)];
        }
        (
            [lo[0] - POLYGON_RADIUS, lo[1] - POLYGON_RADIUS],
            [hi[0] + POLYGON_RADIUS, hi[1] + POLYGON_RADIUS],
        )
    }
}

/// A dynamic body with one polygon fixture.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Body {
    /// Centre of mass, world coordinates.
    pub c: Vec2,
    /// Angle, radians (never wrapped, as Box2D's sweep angle).
    pub a: f32,
    /// Velocity of the centre of mass.
    pub v: Vec2,
    /// Angular velocity.
    pub w: f32,
    /// Centre of mass in body coordinates.
    pub local_center: Vec2,
    pub mass: f32,
    pub inv_mass: f32,
    pub inv_i: f32,
    pub shape: Polygon,
    pub friction: f32,
    /// Box2D's sleep timer: seconds the body has been slower than the sleep tolerances.
    pub sleep_time: f32,
    /// The start of the body's motion in this step (Box2D's sweep: `c0`, `a0`, and `alpha0`, the
    /// fraction of the step it starts at once a time of impact has moved it).
    pub c0: Vec2,
    pub a0: f32,
    pub alpha0: f32,
}

impl Body {
    /// A body at rest whose origin is at `origin`, turned by `angle`.
    pub fn new(shape: Polygon, density: f32, friction: f32, origin: Vec2, angle: f32) -> Self {
        let (mass, local_center, inertia) = shape.mass(density);
        Body {
            c: origin + Rot::new(angle).apply(local_center),
            a: angle,
            v: Vec2::ZERO,
            w: 0.0,
            local_center,
            mass,
            inv_mass: 1.0 / mass,
            inv_i: 1.0 / inertia,
            shape,
            friction,
            sleep_time: 0.0,
            c0: Vec2::ZERO,
            a0: 0.0,
            alpha0: 0.0,
        }
    }

    /// The body's frame at fraction `beta` of its remaining motion (`b2Sweep::GetTransform`).
    pub fn swept(&self, beta: f32) -> Transform {
        let c = (1.0 - beta) * self.c0 + beta * self.c;
        let q = Rot::new((1.0 - beta) * self.a0 + beta * self.a);
        Transform {
            p: c - q.apply(self.local_center),
            q,
        }
    }

    /// `b2Body::Advance`: the body put back at fraction `alpha` of the step along its motion.
    pub fn advance(&mut self, alpha: f32) {
        let beta = (alpha - self.alpha0) / (1.0 - self.alpha0);
        self.c0 += beta * (self.c - self.c0);
        self.a0 += beta * (self.a - self.a0);
        self.alpha0 = alpha;
        self.c = self.c0;
        self.a = self.a0;
    }

    /// The body's frame (Box2D's `SynchronizeTransform`).
    pub fn transform(&self) -> Transform {
        let q = Rot::new(self.a);
        Transform {
            p: self.c - q.apply(self.local_center),
            q,
        }
    }

    /// The body's origin, world coordinates.
    pub fn origin(&self) -> Vec2 {
        self.transform().p
    }

    /// `b2Body::ApplyLinearImpulse`: `impulse` at the world `point`, at once on the velocities.
    pub fn apply_impulse(&mut self, impulse: Vec2, point: Vec2) {
        self.apply_impulse_at(impulse, point - self.c);
    }

    /// `impulse` at `r` from the centre of mass, at once on the velocities (the solver's form).
    pub fn apply_impulse_at(&mut self, impulse: Vec2, r: Vec2) {
        self.v += self.inv_mass * impulse;
        self.w += self.inv_i * r.cross(impulse);
    }

    /// The velocity of the body's material point at `r` from its centre of mass.
    pub fn velocity_at(&self, r: Vec2) -> Vec2 {
        self.v + cross_sv(self.w, r)
    }
}

/// A static edge of the ground, from `v1` to `v2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Edge {
    pub v1: Vec2,
    pub v2: Vec2,
    pub friction: f32,
}

impl Edge {
    /// The edge's AABB with its skin.
    pub fn bounds(&self) -> ([f32; 2], [f32; 2]) {
        (
            [
                self.v1.x.min(self.v2.x) - POLYGON_RADIUS,
                self.v1.y.min(self.v2.y) - POLYGON_RADIUS,
            ],
            [
                self.v1.x.max(self.v2.x) + POLYGON_RADIUS,
                self.v1.y.max(self.v2.y) + POLYGON_RADIUS,
            ],
        )
    }
}
