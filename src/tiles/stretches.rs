//! 1-slippable stretches: the parts of each straight feature line that lie outside
//! every corner's r-ball (DESIGN.md, "Tiles"). The union of the rigid tiles is the
//! union of the corners' r-balls, so a line point belongs to a rigid tile exactly
//! when some corner is within r of it.

use glam::DVec3;

use super::grid::PointGrid;
use crate::features::{FeatureLine, Features};
use crate::mesh::Mesh;

/// A stretch of a feature line outside the rigid tiles.
#[derive(Debug, Clone, PartialEq)]
pub struct Stretch {
    pub line: u32,
    pub start: DVec3,
    pub end: DVec3,
    /// Unit direction of the line (start → end).
    pub direction: DVec3,
    /// Corners whose r-ball ends the stretch at its start and at its end (none where
    /// the stretch reaches the line's own end without a corner, which cannot happen
    /// on a closed surface but is kept general).
    pub start_corner: Option<u32>,
    pub end_corner: Option<u32>,
    /// The two regions on either side of the line at the stretch.
    pub regions: [u32; 2],
}

impl Stretch {
    pub fn midpoint(&self) -> DVec3 {
        (self.start + self.end) * 0.5
    }
}

/// Every stretch of every line, longer than `min_length`.
pub fn find_stretches(
    mesh: &Mesh,
    features: &Features,
    corners: &PointGrid,
    radius: f64,
    min_length: f64,
) -> Vec<Stretch> {
    let mut out = Vec::new();
    for (index, line) in features.lines.iter().enumerate() {
        // Covered intervals [lo, hi] along the line, each with the corner covering it.
        let mut covered: Vec<(f64, f64, u32)> = Vec::new();
        corners.for_each_near_segment(line.start, line.end, radius, |c, p| {
            let offset = p - line.start;
            let along = offset.dot(line.direction);
            let h2 = (offset - line.direction * along).length_squared();
            let r2 = radius * radius;
            if h2 < r2 {
                let w = (r2 - h2).sqrt();
                covered.push((along - w, along + w, c));
            }
        });
        covered.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
        // Walk the line from 0 to its length, stepping over covered intervals.
        let mut position = 0.0;
        let mut previous_corner: Option<u32> = None;
        let mut k = 0;
        loop {
            // Extend the covered run that starts at or before `position`.
            while k < covered.len() && covered[k].0 <= position {
                if covered[k].1 > position {
                    position = covered[k].1;
                    previous_corner = Some(covered[k].2);
                }
                k += 1;
            }
            if position >= line.length {
                break;
            }
            let (next_start, next_corner) = if k < covered.len() {
                (covered[k].0.min(line.length), Some(covered[k].2))
            } else {
                (line.length, None)
            };
            if next_start - position > min_length {
                let regions = regions_at(line, (position + next_start) * 0.5, mesh);
                out.push(Stretch {
                    line: index as u32,
                    start: line.start + line.direction * position,
                    end: line.start + line.direction * next_start,
                    direction: line.direction,
                    start_corner: previous_corner,
                    end_corner: next_corner.filter(|_| next_start < line.length),
                    regions,
                });
            }
            if k >= covered.len() {
                break;
            }
            position = next_start;
        }
    }
    out
}

/// The regions on either side of `line` at distance `along` from its start.
fn regions_at(line: &FeatureLine, along: f64, mesh: &Mesh) -> [u32; 2] {
    for edge in &line.edges {
        let b = mesh.positions[edge.vertices[1] as usize];
        if (b - line.start).dot(line.direction) >= along {
            return edge.regions;
        }
    }
    line.edges.last().map(|e| e.regions).unwrap_or([0, 0])
}
