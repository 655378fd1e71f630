//! Box2D's leg-contact flags: a leg's flag is set when one of its contacts with a ground edge begins to touch and cleared when one ends, event by event in Box2D's contact-list order.
//!
//! The original keeps `ground_contact` per leg in a contact listener: `BeginContact` sets it and
//! `EndContact` clears it. The ground is one static body with one edge fixture per terrain chunk
//! (and the bottom edge), so Box2D keeps one contact per leg and edge, and a foot that leaves
//! one edge while it still touches the next loses its flag, or keeps it, depending on which of
//! the two contacts Box2D visits last. This module reproduces that bookkeeping from Box2D 2.3's
//! rules (`b2ContactManager::Collide`, `b2DynamicTree::MoveProxy`, `b2BroadPhase::UpdatePairs`):
//!
//! - a contact between a leg and an edge exists while their fat AABBs overlap. An edge's fat
//!   AABB is its AABB grown by `b2_aabbExtension`; a leg's is re-made only when the leg's swept
//!   AABB leaves it, grown by the extension and by `b2_aabbMultiplier` times the step's
//!   displacement in the direction of motion;
//! - new contacts are put at the head of the contact list, so `Collide` visits the newest
//!   first; contacts made in the same step were added in order of the edges' proxy ids (the
//!   bottom edge first, then the chunks left to right), so the lowest id is visited last;
//! - each visit fires `BeginContact` when the contact starts touching and `EndContact` when it
//!   stops touching or is destroyed while touching. The last event of a step decides the flag.

/// Edges a leg can touch: the bottom edge (index 0, created first) and the ten terrain chunks
/// from left to right (indices 1 to 10), in the order the original creates their fixtures.
pub(super) const EDGES: usize = super::CHUNKS;
/// `b2_aabbExtension`: how far a proxy's fat AABB reaches beyond the shape.
const AABB_EXTENSION: f32 = 0.1;
/// `b2_aabbMultiplier`: how far ahead of its motion a re-made fat AABB reaches.
const AABB_MULTIPLIER: f32 = 2.0;

/// An axis-aligned box, `lo` to `hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Bounds {
    pub lo: [f32; 2],
    pub hi: [f32; 2],
}

impl Bounds {
    /// The box of a segment grown by `radius` (a Box2D edge's AABB with its skin).
    #[cfg(test)]
    pub fn of_segment(a: [f32; 2], b: [f32; 2], radius: f32) -> Self {
        Bounds {
            lo: [a[0].min(b[0]) - radius, a[1].min(b[1]) - radius],
            hi: [a[0].max(b[0]) + radius, a[1].max(b[1]) + radius],
        }
    }

    /// The smallest box holding both.
    pub fn union(&self, other: &Bounds) -> Bounds {
        Bounds {
            lo: [self.lo[0].min(other.lo[0]), self.lo[1].min(other.lo[1])],
            hi: [self.hi[0].max(other.hi[0]), self.hi[1].max(other.hi[1])],
        }
    }

    fn grown(&self, by: f32) -> Bounds {
        Bounds {
            lo: [self.lo[0] - by, self.lo[1] - by],
            hi: [self.hi[0] + by, self.hi[1] + by],
        }
    }

    fn contains(&self, other: &Bounds) -> bool {
        (0..2).all(|i| self.lo[i] <= other.lo[i] && other.hi[i] <= self.hi[i])
    }

    fn overlaps(&self, other: &Bounds) -> bool {
        (0..2).all(|i| self.lo[i] <= other.hi[i] && other.lo[i] <= self.hi[i])
    }
}

/// One existing contact between the leg and an edge.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Contact {
    /// The step in which the broad phase made it (the ordering key of the contact list).
    made: u64,
    touching: bool,
}

/// The contacts of one leg with the ground edges and the leg's `ground_contact` flag.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct LegContacts {
    /// The leg's fat AABB.
    fat: Bounds,
    /// The edges' fat AABBs.
    edges: [Bounds; EDGES],
    contacts: [Option<Contact>; EDGES],
    flag: bool,
}

impl LegContacts {
    /// A leg just created with AABB `tight`, among edges with AABBs `edges` (skins included);
    /// contacts with the edges whose fat AABBs overlap are made at once, as the first step's
    /// `FindNewContacts` does.
    pub fn new(tight: Bounds, edges: [Bounds; EDGES]) -> Self {
        let mut legs = LegContacts {
            fat: tight.grown(AABB_EXTENSION),
            edges: edges.map(|e| e.grown(AABB_EXTENSION)),
            contacts: [None; EDGES],
            flag: false,
        };
        legs.make_new_contacts(0);
        legs
    }

    /// One Box2D step as the leg's contacts see it. `swept` is the union of the leg's AABBs
    /// before and after its last move and `displacement` that move of its origin (the end of
    /// the previous step's solve: the proxy moves and new contacts are made); `touching` says
    /// which edges the leg touches at the start of this step (this step's `Collide`). Returns
    /// the flag after this step's events.
    pub fn step(&mut self, swept: Bounds, displacement: [f32; 2], touching: [bool; EDGES], step: u64) -> bool {
        if !self.fat.contains(&swept) {
            let mut fat = swept.grown(AABB_EXTENSION);
            for (i, moved) in displacement.into_iter().enumerate() {
                let d = AABB_MULTIPLIER * moved;
                if d < 0.0 {
                    fat.lo[i] += d;
                } else {
                    fat.hi[i] += d;
                }
            }
            self.fat = fat;
        }
        self.make_new_contacts(step);

        // Collide: the newest contact first; among contacts made together, the highest edge
        // first, so the lowest is visited last.
        let mut order: Vec<usize> = (0..EDGES).filter(|&e| self.contacts[e].is_some()).collect();
        order.sort_by_key(|&e| std::cmp::Reverse((self.contacts[e].map(|c| c.made), e)));
        for e in order {
            let Some(contact) = &mut self.contacts[e] else {
                continue;
            };
            if !self.fat.overlaps(&self.edges[e]) {
                if contact.touching {
                    self.flag = false;
                }
                self.contacts[e] = None;
                continue;
            }
            match (contact.touching, touching[e]) {
                (false, true) => self.flag = true,
                (true, false) => self.flag = false,
                _ => {}
            }
            contact.touching = touching[e];
        }
        self.flag
    }

    /// An event of one contact outside `step`'s visits (Box2D's time-of-impact pass updates
    /// the contacts it moves as it goes): the flag follows it. Returns the flag.
    pub fn event(&mut self, edge: usize, touching: bool, step: u64) -> bool {
        let contact = self.contacts[edge].get_or_insert(Contact {
            made: step,
            touching: false,
        });
        if contact.touching != touching {
            self.flag = touching;
        }
        contact.touching = touching;
        self.flag
    }

    fn make_new_contacts(&mut self, step: u64) {
        for (contact, edge) in self.contacts.iter_mut().zip(&self.edges) {
            if contact.is_none() && self.fat.overlaps(edge) {
                *contact = Some(Contact {
                    made: step,
                    touching: false,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f32, y: f32) -> Bounds {
        Bounds {
            lo: [x - 0.05, y - 0.05],
            hi: [x + 0.05, y + 0.05],
        }
    }

    /// Edges 1 and 2 end to end on the x axis, at [0, 2] and [2, 4]; the others far away.
    fn edges() -> [Bounds; EDGES] {
        let mut e = [Bounds::of_segment([100.0, 100.0], [101.0, 100.0], 0.0); EDGES];
        e[1] = Bounds::of_segment([0.0, 0.0], [2.0, 0.0], 0.0);
        e[2] = Bounds::of_segment([2.0, 0.0], [4.0, 0.0], 0.0);
        e
    }

    fn touch(edges: &[usize]) -> [bool; EDGES] {
        let mut t = [false; EDGES];
        for &e in edges {
            t[e] = true;
        }
        t
    }

    #[test]
    fn a_leg_that_touches_an_edge_has_its_flag_until_it_lifts_off() {
        let mut leg = LegContacts::new(square(1.0, 3.0), edges());
        assert!(!leg.flag);
        let near = square(1.0, 0.05);
        assert!(!leg.step(square(1.0, 3.0).union(&near), [0.0, -2.95], touch(&[]), 1));
        assert!(leg.step(near, [0.0, 0.0], touch(&[1]), 2));
        assert!(leg.step(near, [0.0, 0.0], touch(&[1]), 3));
        assert!(!leg.step(near, [0.0, 0.0], touch(&[]), 4));
    }

    #[test]
    fn sliding_onto_a_newer_edge_loses_the_flag_as_in_box2d() {
        // The leg rests on edge 1 far from edge 2, so its contact with edge 2 is made later.
        let mut leg = LegContacts::new(square(0.5, 0.05), edges());
        assert!(leg.step(square(0.5, 0.05), [0.0, 0.0], touch(&[1]), 1));
        // It slides right to the shared vertex: the contact with edge 2 is made (newer).
        let at_vertex = square(2.0, 0.05);
        assert!(leg.step(square(0.5, 0.05).union(&at_vertex), [1.5, 0.0], touch(&[1]), 2));
        // Touching both: no event, the flag stays.
        assert!(leg.step(at_vertex, [0.0, 0.0], touch(&[1, 2]), 3));
        // It leaves edge 1 and stays on edge 2: the newer contact's Begin is visited first and
        // the older one's End last, so the flag is cleared though the leg still touches.
        assert!(!leg.step(at_vertex, [0.0, 0.0], touch(&[2]), 4));
        // With no further event the flag stays cleared.
        assert!(!leg.step(at_vertex, [0.0, 0.0], touch(&[2]), 5));
    }

    #[test]
    fn sliding_back_onto_the_older_edge_keeps_the_flag() {
        let mut leg = LegContacts::new(square(0.5, 0.05), edges());
        let at_vertex = square(2.0, 0.05);
        leg.step(square(0.5, 0.05).union(&at_vertex), [1.5, 0.0], touch(&[2]), 1);
        assert!(leg.flag);
        // Edge 1's contact is the older: moving from edge 2 onto edge 1 in one step visits
        // edge 2's End first and edge 1's Begin last.
        assert!(leg.step(at_vertex, [0.0, 0.0], touch(&[1]), 2));
    }

    #[test]
    fn a_leg_that_flies_off_ends_its_contact_and_then_loses_it() {
        let mut leg = LegContacts::new(square(1.0, 0.05), edges());
        assert!(leg.step(square(1.0, 0.05), [0.0, 0.0], touch(&[1]), 1));
        // A jump up: the swept box still reaches the edge, so the contact stays, not touching.
        let up = square(1.0, 5.0);
        assert!(!leg.step(square(1.0, 0.05).union(&up), [0.0, 4.95], touch(&[]), 2));
        assert_eq!(leg.contacts[1].map(|c| c.touching), Some(false));
        // Still inside the fat box (made 2 × 4.95 ahead of the motion): nothing changes.
        let higher = square(1.0, 10.0);
        assert!(!leg.step(up.union(&higher), [0.0, 5.0], touch(&[]), 3));
        assert!(leg.contacts[1].is_some());
        // Out of it, the fat box is made again away from the edge and the contact destroyed.
        let far = square(1.0, 30.0);
        assert!(!leg.step(higher.union(&far), [0.0, 20.0], touch(&[]), 4));
        assert_eq!(leg.contacts[1], None);
    }

    #[test]
    fn contacts_made_together_are_visited_lowest_edge_last() {
        // The leg drops straight onto the shared vertex: both contacts are made in one step.
        let mut leg = LegContacts::new(square(2.0, 3.0), edges());
        let at_vertex = square(2.0, 0.05);
        leg.step(square(2.0, 3.0).union(&at_vertex), [0.0, -2.95], touch(&[]), 1);
        assert!(leg.step(at_vertex, [0.0, 0.0], touch(&[1, 2]), 2));
        // Edge 2 is visited first, edge 1 (lower id) last: leaving edge 1 clears the flag,
        assert!(!leg.step(at_vertex, [0.0, 0.0], touch(&[2]), 3));
        // and touching edge 1 again while leaving edge 2 sets it.
        assert!(leg.step(at_vertex, [0.0, 0.0], touch(&[1]), 4));
    }
}
