//! Types of 1-slippable tiles: a stretch's cross-section up to proper rigid motion
//! (DESIGN.md, "Tiles"). The surface within r of a stretch is an extrusion along the
//! line (no corner is that close), so the ball of radius r around the stretch's
//! midpoint shows the whole cross-section; stretches are matched like corners, with
//! the line's two directions and two region normals as the local frame.

use super::stretches::Stretch;
use crate::features::Features;
use crate::progress::Progress;
use crate::symmetry::signature::Buckets;
use crate::symmetry::verify::{self, MatchTolerances};
use crate::symmetry::{ContextGeometry, CornerContext, RigidMotion, Sample};

/// Profile classes of the stretches.
pub struct Profiles {
    /// Profile type of every stretch.
    pub type_of_stretch: Vec<u32>,
    /// Motion taking the type's representative midpoint context onto the stretch's.
    pub pose_of_stretch: Vec<RigidMotion>,
    /// Representative stretch of each type.
    pub representatives: Vec<u32>,
    /// Self-symmetries of each type's representative (identity first).
    pub self_symmetries: Vec<Vec<RigidMotion>>,
}

pub fn stretch_context(stretch: &Stretch, features: &Features) -> CornerContext {
    let mut region_normals: Vec<_> = stretch
        .regions
        .iter()
        .map(|&r| features.regions[r as usize].normal)
        .collect();
    region_normals.dedup();
    CornerContext {
        position: stretch.midpoint(),
        line_directions: vec![stretch.direction, -stretch.direction],
        region_normals,
        region_offsets: Vec::new(),
    }
}

pub fn classify(
    geometry: &ContextGeometry,
    stretches: &[Stretch],
    radius: f64,
    spacing: f64,
    tol: &MatchTolerances,
    progress: Progress,
) -> Profiles {
    const WHAT: &str = "tiles: stretch profiles";
    let mut profiles = Profiles {
        type_of_stretch: Vec::with_capacity(stretches.len()),
        pose_of_stretch: Vec::with_capacity(stretches.len()),
        representatives: Vec::new(),
        self_symmetries: Vec::new(),
    };
    let mut rep_data: Vec<(CornerContext, Vec<Sample>)> = Vec::new();
    // Bucket by the dihedral angle between the two regions (1° bins, both bins near
    // a boundary), so only plausible pairs are verified.
    let mut buckets: Buckets<i64> = Buckets::default();
    for (s, stretch) in stretches.iter().enumerate() {
        progress(WHAT, s, stretches.len());
        let context = stretch_context(stretch, geometry.features);
        let angle = match context.region_normals.as_slice() {
            [a, b] => a.dot(*b).clamp(-1.0, 1.0).acos().to_degrees(),
            _ => 0.0,
        };
        let bin = angle.floor() as i64;
        let fraction = angle - angle.floor();
        let mut keys = vec![bin];
        if fraction < 0.25 {
            keys.push(bin - 1);
        } else if fraction > 0.75 {
            keys.push(bin + 1);
        }
        let samples = geometry.samples(context.position, radius, spacing);
        let candidates = buckets.candidates(&keys);
        let found = candidates.iter().find_map(|&k| {
            let (rep_context, rep_samples) = &rep_data[k as usize];
            verify::find_match(
                geometry,
                (rep_context, rep_samples),
                (&context, &samples),
                tol,
            )
            .map(|pose| (k, pose))
        });
        let (k, pose) = match found {
            Some(hit) => hit,
            None => {
                let k = profiles.representatives.len() as u32;
                profiles.representatives.push(s as u32);
                profiles.self_symmetries.push(verify::self_symmetries(
                    geometry,
                    (&context, &samples),
                    tol,
                ));
                rep_data.push((context, samples));
                (k, RigidMotion::IDENTITY)
            }
        };
        profiles.type_of_stretch.push(k);
        profiles.pose_of_stretch.push(pose);
        buckets.file(keys, k);
    }
    progress(WHAT, stretches.len(), stretches.len());
    profiles
}
