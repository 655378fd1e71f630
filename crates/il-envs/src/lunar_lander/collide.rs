//! The contact manifold of a two-sided edge and a convex polygon, by Box2D 2.3's rules (`b2CollideEdgeAndPolygon` without ghost vertices, `b2ClipSegmentToLine`).
//!
//! Both shapes carry Box2D's skin of `b2_polygonRadius`, so they touch (the manifold has points)
//! once their cores are within twice that. The edge's frame is the world's (the ground body
//! sits at the origin). Each point carries Box2D's feature id, by which the next step's point on
//! the same features takes over its impulses.

use super::solver::{Edge, POLYGON_RADIUS, Polygon, Transform, Vec2};

/// Box2D's `k_relativeTol` and `k_absoluteTol`: the edge's axis is preferred unless a
/// polygon's axis separates clearly more.
const RELATIVE_TOL: f32 = 0.98;
const ABSOLUTE_TOL: f32 = 0.001;

/// Which shape's face is the reference face.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) enum ManifoldKind {
    /// The edge's (body A's) face; points are polygon vertices in the polygon's coordinates.
    #[default]
    FaceA,
    /// A face of the polygon (body B); points are edge vertices in world coordinates.
    FaceB,
}

/// One point of a manifold.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct ManifoldPoint {
    pub local_point: Vec2,
    /// Box2D's `b2ContactID` key: the features (vertex or face, and their indices) that made
    /// the point.
    pub id: u32,
    pub normal_impulse: f32,
    pub tangent_impulse: f32,
}

/// Box2D's `b2Manifold`: up to two points, the reference face's normal and a point on it, in
/// the reference body's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Manifold {
    pub kind: ManifoldKind,
    pub local_normal: Vec2,
    pub local_point: Vec2,
    pub points: [ManifoldPoint; 2],
    pub count: usize,
}

/// A feature of a shape: a vertex or a face, by index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Feature {
    Vertex(u8),
    Face(u8),
}

impl Feature {
    fn kind(self) -> u32 {
        match self {
            Feature::Vertex(_) => 0,
            Feature::Face(_) => 1,
        }
    }

    fn index(self) -> u32 {
        match self {
            Feature::Vertex(i) | Feature::Face(i) => u32::from(i),
        }
    }
}

/// `b2ContactID::key` of a point made by feature `a` of shape A and `b` of shape B.
fn key(a: Feature, b: Feature) -> u32 {
    a.index() | b.index() << 8 | a.kind() << 16 | b.kind() << 24
}

/// A clip vertex: a point and the features that made it.
#[derive(Clone, Copy, Debug)]
struct ClipVertex {
    v: Vec2,
    a: Feature,
    b: Feature,
}

/// `b2ClipSegmentToLine`: the part of segment `input` behind the line `normal · x = offset`
/// (a crossing point takes the reference face's vertex `vertex_a` as its feature).
fn clip(input: [ClipVertex; 2], normal: Vec2, offset: f32, vertex_a: usize) -> Option<[ClipVertex; 2]> {
    let mut out = [input[0]; 2];
    let mut n = 0;
    let d0 = normal.dot(input[0].v) - offset;
    let d1 = normal.dot(input[1].v) - offset;
    if d0 <= 0.0 {
        out[n] = input[0];
        n += 1;
    }
    if d1 <= 0.0 {
        out[n] = input[1];
        n += 1;
    }
    if d0 * d1 < 0.0 {
        let t = d0 / (d0 - d1);
        out[n] = ClipVertex {
            v: input[0].v + t * (input[1].v - input[0].v),
            a: Feature::Vertex(vertex_a as u8),
            b: Feature::Face(input[0].b.index() as u8),
        };
        n += 1;
    }
    (n == 2).then_some(out)
}

/// The manifold of `edge` (in world coordinates) and `polygon` placed by `xf`.
pub(super) fn collide_edge_and_polygon(edge: &Edge, polygon: &Polygon, xf: Transform) -> Manifold {
    let none = Manifold::default();
    let radius = 2.0 * POLYGON_RADIUS;
    let n = polygon.vertices.len();
    let mut vertices = [Vec2::ZERO; 8];
    let mut normals = [Vec2::ZERO; 8];
    for i in 0..n {
        vertices[i] = xf.apply(polygon.vertices[i]);
        normals[i] = xf.q.apply(polygon.normals[i]);
    }
    let (vertices, normals) = (&vertices[..n], &normals[..n]);
    let centroid = xf.apply(polygon.centroid);
    let (v1, v2) = (edge.v1, edge.v2);
    let edge_dir = (v2 - v1).normalized();
    let normal1 = Vec2::new(edge_dir.y, -edge_dir.x);
    // A two-sided edge: the side the polygon's centroid is on.
    let front = normal1.dot(centroid - v1) >= 0.0;
    let normal = if front { normal1 } else { -normal1 };

    // The edge's axis.
    let edge_separation = vertices.iter().map(|&v| normal.dot(v - v1)).fold(f32::MAX, f32::min);
    if edge_separation > radius {
        return none;
    }
    // The polygon's axes. (Box2D also skips axes that turn too far from an edge's neighbours;
    // with no neighbours its limits are `-normal`, which skips none.)
    let mut polygon_axis: Option<(usize, f32)> = None;
    for i in 0..n {
        let nb = -normals[i];
        let s = nb.dot(vertices[i] - v1).min(nb.dot(vertices[i] - v2));
        if s > radius {
            return none;
        }
        if polygon_axis.is_none_or(|(_, best)| s > best) {
            polygon_axis = Some((i, s));
        }
    }
    let polygon_face = match polygon_axis {
        Some((i, s)) if s > RELATIVE_TOL * edge_separation + ABSOLUTE_TOL => Some(i),
        _ => None,
    };

    // Incident segment, reference face (its two vertices, their indices, its normal).
    let (incident, ref_i1, ref_i2, ref_v1, ref_v2, ref_normal) = match polygon_face {
        None => {
            let best = (0..n)
                .reduce(|best, i| {
                    if normal.dot(normals[i]) < normal.dot(normals[best]) {
                        i
                    } else {
                        best
                    }
                })
                .expect("a polygon has vertices");
            let next = (best + 1) % n;
            let incident = [
                ClipVertex {
                    v: vertices[best],
                    a: Feature::Face(0),
                    b: Feature::Vertex(best as u8),
                },
                ClipVertex {
                    v: vertices[next],
                    a: Feature::Face(0),
                    b: Feature::Vertex(next as u8),
                },
            ];
            if front {
                (incident, 0, 1, v1, v2, normal1)
            } else {
                (incident, 1, 0, v2, v1, -normal1)
            }
        }
        Some(i) => {
            let incident = [
                ClipVertex {
                    v: v1,
                    a: Feature::Vertex(0),
                    b: Feature::Face(i as u8),
                },
                ClipVertex {
                    v: v2,
                    a: Feature::Vertex(0),
                    b: Feature::Face(i as u8),
                },
            ];
            let next = (i + 1) % n;
            (incident, i, next, vertices[i], vertices[next], normals[i])
        }
    };
    let side1 = Vec2::new(ref_normal.y, -ref_normal.x);
    let Some(clipped) = clip(incident, side1, side1.dot(ref_v1), ref_i1) else {
        return none;
    };
    let side2 = -side1;
    let Some(clipped) = clip(clipped, side2, side2.dot(ref_v2), ref_i2) else {
        return none;
    };

    let mut m = match polygon_face {
        None => Manifold {
            kind: ManifoldKind::FaceA,
            local_normal: ref_normal,
            local_point: ref_v1,
            ..Manifold::default()
        },
        Some(i) => Manifold {
            kind: ManifoldKind::FaceB,
            local_normal: polygon.normals[i],
            local_point: polygon.vertices[i],
            ..Manifold::default()
        },
    };
    for c in clipped {
        if ref_normal.dot(c.v - ref_v1) <= radius {
            m.points[m.count] = match polygon_face {
                None => ManifoldPoint {
                    local_point: xf.apply_inverse(c.v),
                    id: key(c.a, c.b),
                    ..ManifoldPoint::default()
                },
                // The reference face is B's: the features swap sides.
                Some(_) => ManifoldPoint {
                    local_point: c.v,
                    id: key(c.b, c.a),
                    ..ManifoldPoint::default()
                },
            };
            m.count += 1;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::super::solver::Rot;
    use super::*;

    fn flat() -> Edge {
        Edge {
            v1: Vec2::new(-5.0, 0.0),
            v2: Vec2::new(5.0, 0.0),
            friction: 0.1,
        }
    }

    fn at(x: f32, y: f32, angle: f32) -> Transform {
        Transform {
            p: Vec2::new(x, y),
            q: Rot::new(angle),
        }
    }

    #[test]
    fn a_box_resting_flat_touches_at_its_two_bottom_corners() {
        let b = Polygon::boxed(0.5, 0.25);
        // Cores 0.015 apart: within the two skins (0.02), the depth Box2D rests at.
        let m = collide_edge_and_polygon(&flat(), &b, at(1.0, 0.265, 0.0));
        assert_eq!(m.count, 2);
        assert_eq!(m.kind, ManifoldKind::FaceA);
        assert_eq!(m.local_normal, Vec2::new(0.0, 1.0));
        let mut xs: Vec<f32> = m.points[..2].iter().map(|p| p.local_point.x).collect();
        xs.sort_by(f32::total_cmp);
        assert!((xs[0] + 0.5).abs() < 1e-6 && (xs[1] - 0.5).abs() < 1e-6, "{xs:?}");
        assert!(m.points.iter().all(|p| (p.local_point.y + 0.25).abs() < 1e-6));
        assert_ne!(m.points[0].id, m.points[1].id);
    }

    #[test]
    fn shapes_touch_only_within_their_skins() {
        let b = Polygon::boxed(0.5, 0.25);
        assert_eq!(collide_edge_and_polygon(&flat(), &b, at(0.0, 0.2699, 0.0)).count, 2);
        assert_eq!(collide_edge_and_polygon(&flat(), &b, at(0.0, 0.2701, 0.0)).count, 0);
        // Below the edge the other side is the front: the box touches from beneath.
        assert_eq!(collide_edge_and_polygon(&flat(), &b, at(0.0, -0.265, 0.0)).count, 2);
        // Beside the edge's end: nothing.
        assert_eq!(collide_edge_and_polygon(&flat(), &b, at(6.0, 0.265, 0.0)).count, 0);
    }

    #[test]
    fn a_tilted_box_touches_at_one_corner() {
        let b = Polygon::boxed(0.5, 0.25);
        let angle = 0.3f32;
        // The lowest corner, (-0.5, -0.25) turned, 0.01 above the edge.
        let low = Rot::new(angle).apply(Vec2::new(-0.5, -0.25));
        let m = collide_edge_and_polygon(&flat(), &b, at(0.0, 0.01 - low.y, angle));
        assert_eq!(m.count, 1);
        let p = m.points[0].local_point;
        assert!((p.x + 0.5).abs() < 1e-6 && (p.y + 0.25).abs() < 1e-6, "{p:?}");
    }

    #[test]
    fn an_edge_end_under_a_flat_face_is_clipped_by_the_polygons_face() {
        // A box much wider than the edge, resting on it: the polygon's face is the reference
        // and the points are the edge's two ends.
        let short = Edge {
            v1: Vec2::new(-0.1, 0.0),
            v2: Vec2::new(0.1, 0.0),
            friction: 0.1,
        };
        let b = Polygon::boxed(1.0, 0.25);
        let m = collide_edge_and_polygon(&short, &b, at(0.0, 0.265, 0.0));
        assert_eq!(m.count, 2);
        let mut xs: Vec<f32> = m.points[..2].iter().map(|p| p.local_point.x).collect();
        xs.sort_by(f32::total_cmp);
        assert!((xs[0] + 0.1).abs() < 1e-6 && (xs[1] - 0.1).abs() < 1e-6, "{xs:?}");
    }
}
