//! Box2D 2.3's time of impact (`b2TimeOfImpact`) of a dynamic polygon's motion in one step against a static edge, on the distance between their cores.

use super::shapes::{Body, Edge, Polygon, Transform, Vec2};
use super::solver::{LINEAR_SLOP, POLYGON_RADIUS};

/// `b2TimeOfImpact`'s target distance between the cores of two polygons with skins
/// (`max(b2_linearSlop, radii - 3 b2_linearSlop)`) and its tolerance.
const TOI_TARGET: f32 = if 2.0 * POLYGON_RADIUS - 3.0 * LINEAR_SLOP > LINEAR_SLOP {
    2.0 * POLYGON_RADIUS - 3.0 * LINEAR_SLOP
} else {
    LINEAR_SLOP
};
const TOI_TOLERANCE: f32 = 0.25 * LINEAR_SLOP;

/// `b2TimeOfImpact`'s bounds on its outer loop and on the root finder's iterations.
const MAX_ITERATIONS: usize = 20;
const MAX_ROOT_ITERATIONS: usize = 50;
/// `b2_maxPolygonVertices`: the push-back iterations of one separating axis.
const MAX_PUSH_BACKS: usize = 8;

/// The fraction of its remaining motion at which `body`'s core first comes within `TOI_TARGET`
/// of `edge`, as `b2TimeOfImpact` reports a touch: `Some(0)` if it starts that close, `None`
/// if it starts overlapping, stays farther, or the search fails (Box2D then takes no event).
///
/// Box2D's conservative advancement: from the closest features at the current time, a separating
/// axis (the edge's face, the body's face, or the line between two vertices) whose separation
/// never exceeds the distance is followed to the time it reaches the target; the time advances
/// to there and the axis is made again, until the cores are that close. Following an axis
/// rather than the distance alone catches a body that would pass through the edge in one step.
pub(super) fn time_of_impact(body: &Body, edge: &Edge) -> Option<f32> {
    let shape = &body.shape;
    let mut t1 = 0.0f32;
    for _ in 0..MAX_ITERATIONS {
        let (distance, closest) = core_distance(shape, body.swept(t1), edge);
        if distance <= 0.0 {
            return None;
        }
        if distance < TOI_TARGET + TOI_TOLERANCE {
            return Some(t1);
        }
        let axis = Axis::at(closest, shape, body.swept(t1), edge);
        let mut t2 = 1.0f32;
        let mut advanced = false;
        for _ in 0..MAX_PUSH_BACKS {
            let (s2, witness) = axis.deepest(shape, body.swept(t2), edge);
            if s2 > TOI_TARGET + TOI_TOLERANCE {
                return None;
            }
            if s2 > TOI_TARGET - TOI_TOLERANCE {
                t1 = t2;
                advanced = true;
                break;
            }
            let s1 = axis.evaluate(witness, shape, body.swept(t1), edge);
            if s1 < TOI_TARGET - TOI_TOLERANCE {
                return None;
            }
            if s1 <= TOI_TARGET + TOI_TOLERANCE {
                return Some(t1);
            }
            // The root of the witnesses' separation = target between t1 and t2, by Box2D's
            // alternation of bisection and the secant rule.
            let (mut a1, mut sa1, mut a2, mut sa2) = (t1, s1, t2, s2);
            for i in 0..MAX_ROOT_ITERATIONS {
                let t = if i % 2 == 1 {
                    a1 + (TOI_TARGET - sa1) * (a2 - a1) / (sa2 - sa1)
                } else {
                    0.5 * (a1 + a2)
                };
                let s = axis.evaluate(witness, shape, body.swept(t), edge);
                if (s - TOI_TARGET).abs() < TOI_TOLERANCE {
                    t2 = t;
                    break;
                }
                if s > TOI_TARGET {
                    (a1, sa1) = (t, s);
                } else {
                    (a2, sa2) = (t, s);
                }
            }
        }
        if !advanced {
            // Box2D's push-backs ran out without reaching the target: the next round starts
            // from the same time with the same result, so it fails.
            return None;
        }
    }
    None
}

/// The closest features of a polygon's core and a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Closest {
    /// Polygon vertex `vertex` and the inside of the segment.
    VertexEdge { vertex: usize },
    /// Segment end `end` and the inside of the polygon's face `face`.
    EndFace { end: usize, face: usize },
    /// Polygon vertex `vertex` and segment end `end`.
    Points { vertex: usize, end: usize },
}

/// A separating axis of `b2SeparationFunction`; the edge is shape A and the body's polygon B.
#[derive(Clone, Copy, Debug)]
enum Axis {
    /// A fixed world direction from the edge end's side to the polygon vertex's.
    Points(Vec2),
    /// The edge's normal toward the polygon, through the edge's first end.
    EdgeFace(Vec2),
    /// The normal and a vertex of the polygon's face, in the polygon's coordinates.
    BodyFace { normal: Vec2, point: Vec2 },
}

impl Axis {
    fn at(closest: Closest, shape: &Polygon, xf: Transform, edge: &Edge) -> Axis {
        let ends = [edge.v1, edge.v2];
        match closest {
            Closest::VertexEdge { vertex } => {
                let d = edge.v2 - edge.v1;
                let n = Vec2::new(d.y, -d.x).normalized();
                let n = if n.dot(xf.apply(shape.vertices[vertex]) - edge.v1) < 0.0 {
                    -n
                } else {
                    n
                };
                Axis::EdgeFace(n)
            }
            Closest::EndFace { face, .. } => Axis::BodyFace {
                normal: shape.normals[face],
                point: shape.vertices[face],
            },
            Closest::Points { vertex, end } => {
                Axis::Points((xf.apply(shape.vertices[vertex]) - ends[end]).normalized())
            }
        }
    }

    /// The separation along the axis of witnesses `(segment end, polygon vertex)`.
    fn evaluate(&self, (end, vertex): (usize, usize), shape: &Polygon, xf: Transform, edge: &Edge) -> f32 {
        let ends = [edge.v1, edge.v2];
        match *self {
            Axis::Points(axis) => (xf.apply(shape.vertices[vertex]) - ends[end]).dot(axis),
            Axis::EdgeFace(n) => (xf.apply(shape.vertices[vertex]) - edge.v1).dot(n),
            Axis::BodyFace { normal, point } => {
                let n = xf.q.apply(normal);
                (ends[end] - xf.apply(point)).dot(n)
            }
        }
    }

    /// The deepest witnesses along the axis and their separation (`FindMinSeparation`).
    fn deepest(&self, shape: &Polygon, xf: Transform, edge: &Edge) -> (f32, (usize, usize)) {
        let ends = [edge.v1, edge.v2];
        // The polygon's vertex farthest along `-d` and the segment's end farthest along `d`.
        let vertex_toward = |d: Vec2| {
            (0..shape.vertices.len())
                .min_by(|&i, &j| {
                    let (a, b) = (xf.apply(shape.vertices[i]).dot(d), xf.apply(shape.vertices[j]).dot(d));
                    a.total_cmp(&b)
                })
                .expect("a polygon has vertices")
        };
        let end_toward = |d: Vec2| usize::from(ends[1].dot(d) > ends[0].dot(d));
        let witness = match *self {
            Axis::Points(axis) => (end_toward(axis), vertex_toward(axis)),
            Axis::EdgeFace(n) => (0, vertex_toward(n)),
            Axis::BodyFace { normal, .. } => (end_toward(-xf.q.apply(normal)), 0),
        };
        (self.evaluate(witness, shape, xf, edge), witness)
    }
}

/// The distance between `polygon`'s core placed by `xf` and the segment `edge` (0 where they
/// overlap), and the features that are closest.
fn core_distance(polygon: &Polygon, xf: Transform, edge: &Edge) -> (f32, Closest) {
    let n = polygon.vertices.len();
    let mut vertices = [Vec2::ZERO; 8];
    for (v, &local) in vertices.iter_mut().zip(&polygon.vertices) {
        *v = xf.apply(local);
    }
    let vertices = &vertices[..n];
    let ends = [edge.v1, edge.v2];
    let overlap = (0.0, Closest::Points { vertex: 0, end: 0 });
    let inside = |q: Vec2| (0..n).all(|i| (vertices[(i + 1) % n] - vertices[i]).cross(q - vertices[i]) >= 0.0);
    if ends.iter().any(|&q| inside(q)) {
        return overlap;
    }
    let mut best = (f32::MAX, Closest::Points { vertex: 0, end: 0 });
    for i in 0..n {
        let (p, q) = (vertices[i], vertices[(i + 1) % n]);
        if segments_cross(p, q, edge.v1, edge.v2) {
            return overlap;
        }
        let (d, t) = point_segment_distance(p, edge.v1, edge.v2);
        if d < best.0 {
            let closest = match t {
                0.0 => Closest::Points { vertex: i, end: 0 },
                1.0 => Closest::Points { vertex: i, end: 1 },
                _ => Closest::VertexEdge { vertex: i },
            };
            best = (d, closest);
        }
        for (end, &e) in ends.iter().enumerate() {
            let (d, u) = point_segment_distance(e, p, q);
            if d < best.0 {
                let closest = match u {
                    0.0 => Closest::Points { vertex: i, end },
                    1.0 => Closest::Points {
                        vertex: (i + 1) % n,
                        end,
                    },
                    _ => Closest::EndFace { end, face: i },
                };
                best = (d, closest);
            }
        }
    }
    best
}

/// The distance from `p` to the segment from `a` to `b`, and where along it (0 to 1) the
/// closest point is.
fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> (f32, f32) {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.dot(ab)).clamp(0.0, 1.0);
    ((p - (a + t * ab)).length(), t)
}

/// Whether the segments `p q` and `a b` cross.
fn segments_cross(p: Vec2, q: Vec2, a: Vec2, b: Vec2) -> bool {
    let d1 = (q - p).cross(a - p);
    let d2 = (q - p).cross(b - p);
    let d3 = (b - a).cross(p - a);
    let d4 = (b - a).cross(q - a);
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}
