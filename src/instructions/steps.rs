//! The booklet's numbered steps (issue 17): the kit's checked assembly order
//! (`check::assembly`, bottom-up where it had a choice) cut into steps of at most
//! [`MAX_PARTS_PER_STEP`] new parts, so that every new part rests on the ground or
//! on parts placed in earlier steps. The order itself is never changed: it is the
//! one the check proved free of collisions.

use glam::DVec3;

use crate::check::AssemblyOrder;
use crate::check::kit::AssemblyPart;
use crate::mesh::Mesh;
use crate::mesh::bvh::Bvh;

/// LEGO books add a handful of parts per step; more and the picture stops saying
/// where each goes.
pub const MAX_PARTS_PER_STEP: usize = 8;

/// One numbered step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The new parts (indices into the report's `assembly_parts`), in the order
    /// the check placed them.
    pub parts: Vec<usize>,
    /// Each new part's insertion direction (−z: lowered from above).
    pub directions: Vec<DVec3>,
    /// Whether each new part rests on the ground or touches a part of an earlier
    /// step ([`Support`]).
    pub supported: Vec<bool>,
}

/// When a part counts as resting on something: its lowest point within `gap` of
/// the ground, or one of its vertices within `gap` of a placed part. Neighbouring
/// parts are each cut back by the clearance, so `gap` is twice the clearance and a
/// little more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    pub ground: f64,
    pub gap: f64,
}

impl Support {
    /// For a kit cut with this clearance per side, standing on the lowest point of
    /// `parts`.
    pub fn for_parts(parts: &[Mesh], clearance: f64) -> Support {
        let ground = parts
            .iter()
            .flat_map(|m| m.positions.iter().map(|p| p.z))
            .fold(f64::INFINITY, f64::min);
        Support {
            ground: if ground.is_finite() { ground } else { 0.0 },
            gap: 2.0 * clearance + 0.05,
        }
    }
}

/// Cut `order` (over `parts`, the printed parts in their final places) into steps.
/// A step closes when it holds [`MAX_PARTS_PER_STEP`] parts, or when the next part
/// rests only on parts of the step itself, so that it waits for the next step.
pub fn group_steps(order: &AssemblyOrder, parts: &[Mesh], support: Support) -> Vec<Step> {
    let trees: Vec<Bvh> = parts.iter().map(Bvh::new).collect();
    let lowest: Vec<f64> = parts
        .iter()
        .map(|m| {
            m.positions
                .iter()
                .map(|p| p.z)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let rests_on = |part: usize, other: usize| -> bool {
        let (a, b) = (&parts[part], &parts[other]);
        let near = match (a.bounding_box(), b.bounding_box()) {
            (Some(ba), Some(bb)) => {
                let gap = DVec3::splat(support.gap);
                ba.min.cmple(bb.max + gap).all() && bb.min.cmple(ba.max + gap).all()
            }
            _ => false,
        };
        near && a
            .positions
            .iter()
            .any(|&p| trees[other].any_within(b, p, support.gap, |_| true))
    };
    let on_ground = |part: usize| lowest[part] <= support.ground + support.gap;

    let mut steps: Vec<Step> = Vec::new();
    let mut earlier: Vec<usize> = Vec::new();
    let mut current = Step {
        parts: Vec::new(),
        directions: Vec::new(),
        supported: Vec::new(),
    };
    for s in &order.steps {
        let part = s.piece;
        let held_before = on_ground(part) || earlier.iter().any(|&o| rests_on(part, o));
        let held_now = held_before || current.parts.iter().any(|&o| rests_on(part, o));
        let full = current.parts.len() >= MAX_PARTS_PER_STEP;
        let closes = !current.parts.is_empty() && (full || (!held_before && held_now));
        if closes {
            earlier.extend(&current.parts);
            steps.push(std::mem::replace(
                &mut current,
                Step {
                    parts: Vec::new(),
                    directions: Vec::new(),
                    supported: Vec::new(),
                },
            ));
        }
        // After a close, the parts that held it now are of earlier steps.
        let supported = if closes { held_now } else { held_before };
        current.parts.push(part);
        current.directions.push(s.direction);
        current.supported.push(supported);
    }
    if !current.parts.is_empty() {
        steps.push(current);
    }
    steps
}

/// Per step, how many new parts of each kit type (indexed by type) it needs.
pub fn type_counts(
    steps: &[Step],
    assembly_parts: &[AssemblyPart],
    type_of_instance: &[usize],
    types: usize,
) -> Vec<Vec<usize>> {
    steps
        .iter()
        .map(|s| {
            let mut counts = vec![0; types];
            for &p in &s.parts {
                counts[type_of_instance[assembly_parts[p].instance]] += 1;
            }
            counts
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::AssemblyStep;
    use crate::csg::Solid;

    fn cube(x: f64, z: f64) -> Mesh {
        Solid::box_between(DVec3::new(x, 0.0, z), DVec3::new(x + 10.0, 10.0, z + 10.0)).to_mesh()
    }

    fn order(n: usize) -> AssemblyOrder {
        AssemblyOrder {
            steps: (0..n)
                .map(|piece| AssemblyStep {
                    piece,
                    direction: DVec3::NEG_Z,
                })
                .collect(),
            stuck: Vec::new(),
        }
    }

    /// Ten cubes on the ground, then a cube on the first: eight, then two and the
    /// stacked one (it rests on a cube of an earlier step).
    #[test]
    fn steps_hold_at_most_eight_parts_and_wait_for_what_holds_them() {
        let mut parts: Vec<Mesh> = (0..10).map(|k| cube(k as f64 * 12.0, 0.0)).collect();
        parts.push(cube(0.0, 10.2));
        let support = Support::for_parts(&parts, 0.1);
        let steps = group_steps(&order(11), &parts, support);
        let sizes: Vec<usize> = steps.iter().map(|s| s.parts.len()).collect();
        assert_eq!(sizes, [8, 3]);
        assert!(steps.iter().all(|s| s.supported.iter().all(|&b| b)));
    }

    /// Two cubes, the second on the first: the second waits for a step of its own,
    /// though the first step has room.
    #[test]
    fn a_part_on_a_part_of_the_same_step_starts_the_next_step() {
        let parts = vec![cube(0.0, 0.0), cube(0.0, 10.25)];
        let support = Support::for_parts(&parts, 0.1);
        let steps = group_steps(&order(2), &parts, support);
        assert_eq!(steps.len(), 2);
        assert!(steps[1].supported[0]);
        // Far above it (a gap of 5 mm), nothing holds it.
        let parts = vec![cube(0.0, 0.0), cube(0.0, 15.0)];
        let steps = group_steps(&order(2), &parts, Support::for_parts(&parts, 0.1));
        assert_eq!(steps.len(), 1);
        assert_eq!(steps[0].supported, [true, false]);
    }
}
