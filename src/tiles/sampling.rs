//! Tile membership of the surface, measured on a grid of samples in every planar
//! region — the paper's area estimate "by counting non-empty voxels" (Sec. 4.1), on
//! surface grids of spacing about r/8 instead of voxels.
//!
//! Rigid tiles' areas are exact (`rigid_area`); the grid decides the rest.
//! A sample within r of a corner belongs to the nearest corner's rigid tile; else,
//! within r of a line stretch, to the nearest stretch's 1-slippable tile; else to its
//! region's 2-slippable part, and the parts are the grid-connected components. Each
//! sample stands for an equal share of its region's exact area, so tile areas add up
//! to the model's area exactly. Parts smaller than (r/2)² are slivers between nearby
//! lines' offsets and join the tile they touch most.

use rustc_hash::FxHashMap as HashMap;

use glam::DVec3;

use super::grid::{PointGrid, segment_distance_squared};
use super::stretches::Stretch;
use crate::features::Features;
use crate::mesh::topology::UnionFind;
use crate::mesh::{BoundingBox, Mesh};
use crate::symmetry::context::plane_basis;

/// Which tile a sample belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Owner {
    Corner(u32),
    Stretch(u32),
    /// A 2-slippable part, by index into `SurfaceTiles::parts`.
    Part(u32),
}

/// The result of sampling: areas and boxes per tile, and which tiles touch.
pub struct SurfaceTiles {
    pub corner_area: Vec<f64>,
    pub stretch_area: Vec<f64>,
    /// Region of each 2-slippable part.
    pub parts: Vec<u32>,
    pub part_area: Vec<f64>,
    pub corner_bounds: Vec<Option<BoundingBox>>,
    pub stretch_bounds: Vec<Option<BoundingBox>>,
    pub part_bounds: Vec<Option<BoundingBox>>,
    /// (corner or stretch, 2-slippable part) pairs within 2r of each other, each once.
    pub touching: Vec<(Owner, Owner)>,
    pub sample_count: usize,
    /// Which tile owns each grid cell, for looking up points later (pictures).
    pub map: TileMap,
}

/// The sample grids with their owners: which tile a surface point belongs to.
pub struct TileMap {
    spacing: f64,
    /// Per region: plane origin and basis.
    frames: Vec<(DVec3, DVec3, DVec3)>,
    /// Sample index of every grid cell.
    index: CellIndex,
    /// Owner of every sample (`None` for the few that no tile took).
    owners: Vec<Option<Owner>>,
}

impl TileMap {
    fn owner(&self, region: u32, i: i64, j: i64) -> Option<Owner> {
        self.index
            .get(region, i, j)
            .and_then(|k| self.owners[k as usize])
    }

    /// The tile owning the surface point `p` of region `region` (the nearest sample of
    /// that region within two grid steps).
    pub fn owner_at(&self, p: DVec3, region: u32) -> Option<Owner> {
        let &(origin, u, v) = self.frames.get(region as usize)?;
        let (x, y) = (
            (p - origin).dot(u) / self.spacing,
            (p - origin).dot(v) / self.spacing,
        );
        let (i, j) = (x.round() as i64, y.round() as i64);
        if let Some(o) = self.owner(region, i, j) {
            return Some(o);
        }
        let mut best: Option<(f64, Owner)> = None;
        for di in -2..=2 {
            for dj in -2..=2 {
                if let Some(o) = self.owner(region, i.wrapping_add(di), j.wrapping_add(dj)) {
                    let d = (x - (i + di) as f64).powi(2) + (y - (j + dj) as f64).powi(2);
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, o));
                    }
                }
            }
        }
        best.map(|(_, o)| o)
            .or_else(|| self.owner(region, i64::MIN, i64::MIN))
    }
}

/// The grid cells of one region that hold a sample, with the sample's index.
enum RegionCells {
    /// An array over the region's box of cells (`u32::MAX`: no sample), for regions
    /// that fill much of their box: 4 bytes a cell instead of a hashed entry.
    Dense {
        i0: i64,
        j0: i64,
        width: i64,
        height: i64,
        cells: Vec<u32>,
    },
    /// A hash map, for regions whose box is mostly empty.
    Sparse(HashMap<(i64, i64), u32>),
}

impl RegionCells {
    fn slot(&self, i: i64, j: i64) -> Option<usize> {
        match self {
            RegionCells::Dense {
                i0,
                j0,
                width,
                height,
                ..
            } => {
                let (di, dj) = (i.wrapping_sub(*i0), j.wrapping_sub(*j0));
                ((0..*width).contains(&di) && (0..*height).contains(&dj))
                    .then(|| (dj * width + di) as usize)
            }
            RegionCells::Sparse(_) => None,
        }
    }

    fn get(&self, i: i64, j: i64) -> Option<u32> {
        match self {
            RegionCells::Dense { cells, .. } => {
                self.slot(i, j).map(|s| cells[s]).filter(|&k| k != u32::MAX)
            }
            RegionCells::Sparse(map) => map.get(&(i, j)).copied(),
        }
    }

    /// The sample at (i, j), made by `make` if there is none yet.
    fn get_or_insert_with(&mut self, i: i64, j: i64, make: impl FnOnce() -> u32) {
        match self.slot(i, j) {
            Some(s) => {
                if let RegionCells::Dense { cells, .. } = self
                    && cells[s] == u32::MAX
                {
                    cells[s] = make();
                }
            }
            None => match self {
                RegionCells::Sparse(map) => {
                    map.entry((i, j)).or_insert_with(make);
                }
                RegionCells::Dense { .. } => unreachable!("cell outside its region's box"),
            },
        }
    }
}

/// Sample index by (region, i, j) cell; (region, `i64::MIN`, `i64::MIN`) is the one
/// sample of a region smaller than a grid cell.
struct CellIndex {
    regions: Vec<RegionCells>,
    single: Vec<Option<u32>>,
}

impl CellIndex {
    fn get(&self, region: u32, i: i64, j: i64) -> Option<u32> {
        if i == i64::MIN && j == i64::MIN {
            return self.single.get(region as usize).copied().flatten();
        }
        self.regions.get(region as usize)?.get(i, j)
    }
}

/// Segments in a uniform grid, for "nearest stretch within r" queries.
struct SegmentGrid {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
}

impl SegmentGrid {
    fn new(segments: &[(DVec3, DVec3)], cell: f64) -> SegmentGrid {
        let key = |p: DVec3| {
            let q = (p / cell).floor();
            [q.x as i64, q.y as i64, q.z as i64]
        };
        let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::default();
        for (s, &(start, end)) in segments.iter().enumerate() {
            // Cells along the segment, padded by one cell (the query radius is ≤ cell).
            let steps = (start.distance(end) / cell).ceil().max(1.0) as usize;
            let mut seen: Vec<[i64; 3]> = Vec::new();
            for k in 0..=steps {
                let p = start + (end - start) * (k as f64 / steps as f64);
                let c = key(p);
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            seen.push([c[0] + dx, c[1] + dy, c[2] + dz]);
                        }
                    }
                }
            }
            seen.sort_unstable();
            seen.dedup();
            for c in seen {
                cells.entry(c).or_default().push(s as u32);
            }
        }
        SegmentGrid { cell, cells }
    }

    fn candidates(&self, p: DVec3) -> &[u32] {
        let q = (p / self.cell).floor();
        self.cells
            .get(&[q.x as i64, q.y as i64, q.z as i64])
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }
}

fn grow(bounds: &mut Option<BoundingBox>, p: DVec3) {
    *bounds = Some(match bounds {
        None => BoundingBox { min: p, max: p },
        Some(b) => BoundingBox {
            min: b.min.min(p),
            max: b.max.max(p),
        },
    });
}

/// A sample-grid frame that moves with the region: its origin at the region's area
/// centroid and its first axis along the principal axis of the region's second
/// moment of area. Grids built in it are the same, relative to the surface, however
/// the model is placed or triangulated, so every decision taken on samples is too.
/// (For a region whose moments are isotropic, e.g. a square, the axis falls back to a
/// fixed world-based one.)
fn region_frame(mesh: &Mesh, triangles: &[u32], n: DVec3) -> (DVec3, DVec3, DVec3) {
    let (u0, v0) = plane_basis(n);
    let (mut area, mut moment) = (0.0, DVec3::ZERO);
    for &t in triangles {
        let [a, b, c] = mesh.corners(t as usize);
        let w = 0.5 * (b - a).cross(c - a).length();
        area += w;
        moment += (a + b + c) * (w / 3.0);
    }
    if area <= 0.0 {
        return (n * 0.0, u0, v0);
    }
    let centroid = moment / area;
    // ∫ x xᵀ dA over a triangle = A/12 · (Σ vₖvₖᵀ + (Σ vₖ)(Σ vₖ)ᵀ), in (u0, v0).
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &t in triangles {
        let [a, b, c] = mesh.corners(t as usize);
        let w = 0.5 * (b - a).cross(c - a).length();
        let q = [a, b, c].map(|p| ((p - centroid).dot(u0), (p - centroid).dot(v0)));
        let (sx, sy) = (q[0].0 + q[1].0 + q[2].0, q[0].1 + q[1].1 + q[2].1);
        sxx += w / 12.0 * (q.iter().map(|p| p.0 * p.0).sum::<f64>() + sx * sx);
        sxy += w / 12.0 * (q.iter().map(|p| p.0 * p.1).sum::<f64>() + sx * sy);
        syy += w / 12.0 * (q.iter().map(|p| p.1 * p.1).sum::<f64>() + sy * sy);
    }
    let spread = (sxx - syy).hypot(2.0 * sxy);
    if spread <= 1e-9 * (sxx + syy) {
        return (centroid, u0, v0);
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let u = u0 * angle.cos() + v0 * angle.sin();
    (centroid, u, n.cross(u))
}

fn cross2(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> f64 {
    (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0)
}

/// The samples and their tiles. `rigid` is [`super::rigid_area::rigid_areas`]' result
/// for the same corners: each corner's exact rigid-tile area and its pieces per region.
pub fn sample_tiles(
    mesh: &Mesh,
    features: &Features,
    corners: &PointGrid,
    stretches: &[Stretch],
    rigid: (Vec<f64>, Vec<Vec<(u32, f64)>>),
    radius: f64,
    spacing: f64,
) -> SurfaceTiles {
    let stretch_segments: Vec<(DVec3, DVec3)> =
        stretches.iter().map(|s| (s.start, s.end)).collect();
    let segment_grid = SegmentGrid::new(&stretch_segments, radius);
    let r2 = radius * radius;
    // (region, i, j) → sample index; samples hold (point, owner before parts).
    let mut index = CellIndex {
        regions: Vec::with_capacity(features.regions.len()),
        single: vec![None; features.regions.len()],
    };
    let mut frames = Vec::with_capacity(features.regions.len());
    let mut points: Vec<DVec3> = Vec::new();
    let mut cells: Vec<(u32, i64, i64)> = Vec::new();
    for (r, region) in features.regions.iter().enumerate() {
        let n = region.normal;
        let (origin, u, v) = if n == DVec3::ZERO {
            (DVec3::ZERO, DVec3::X, DVec3::Y)
        } else {
            region_frame(mesh, &region.triangles, n)
        };
        frames.push((origin, u, v));
        if n == DVec3::ZERO {
            index.regions.push(RegionCells::Sparse(HashMap::default()));
            continue;
        }
        let to2 = |p: DVec3| ((p - origin).dot(u), (p - origin).dot(v));
        // The box of the cells the triangles' loops below visit.
        let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
        for &t in &region.triangles {
            let [a, b, c] = mesh.corners(t as usize);
            let (pa, pb, pc) = (to2(a), to2(b), to2(c));
            let (min_x, max_x) = (pa.0.min(pb.0).min(pc.0), pa.0.max(pb.0).max(pc.0));
            let (min_y, max_y) = (pa.1.min(pb.1).min(pc.1), pa.1.max(pb.1).max(pc.1));
            lo.0 = lo.0.min((min_x / spacing).ceil() as i64);
            lo.1 = lo.1.min((min_y / spacing).ceil() as i64);
            hi.0 = hi.0.max((max_x / spacing).floor() as i64);
            hi.1 = hi.1.max((max_y / spacing).floor() as i64);
        }
        let (width, height) = (
            (hi.0 as i128 - lo.0 as i128 + 1).max(0),
            (hi.1 as i128 - lo.1 as i128 + 1).max(0),
        );
        // Dense when the box is at most a few times the samples the area needs.
        let expected = region.area / (spacing * spacing);
        let boxed = width * height;
        let cells_of_region = if (boxed as f64) <= 4.0 * expected + 4096.0 {
            RegionCells::Dense {
                i0: lo.0,
                j0: lo.1,
                width: width as i64,
                height: height as i64,
                cells: vec![u32::MAX; boxed as usize],
            }
        } else {
            RegionCells::Sparse(HashMap::default())
        };
        index.regions.push(cells_of_region);
        let region_cells = index.regions.last_mut().expect("just pushed");
        let before = points.len();
        for &t in &region.triangles {
            let [a, b, c] = mesh.corners(t as usize);
            let (pa, pb, pc) = (to2(a), to2(b), to2(c));
            let area2 = cross2(pa, pb, pc);
            if area2.abs() < 1e-300 {
                continue;
            }
            let (min_x, max_x) = (pa.0.min(pb.0).min(pc.0), pa.0.max(pb.0).max(pc.0));
            let (min_y, max_y) = (pa.1.min(pb.1).min(pc.1), pa.1.max(pb.1).max(pc.1));
            for i in (min_x / spacing).ceil() as i64..=(max_x / spacing).floor() as i64 {
                for j in (min_y / spacing).ceil() as i64..=(max_y / spacing).floor() as i64 {
                    let p = (i as f64 * spacing, j as f64 * spacing);
                    let w = [cross2(pb, pc, p), cross2(pc, pa, p), cross2(pa, pb, p)];
                    let inside = if area2 > 0.0 {
                        w.iter().all(|&x| x >= 0.0)
                    } else {
                        w.iter().all(|&x| x <= 0.0)
                    };
                    if inside {
                        region_cells.get_or_insert_with(i, j, || {
                            points.push(origin + u * p.0 + v * p.1);
                            cells.push((r as u32, i, j));
                            points.len() as u32 - 1
                        });
                    }
                }
            }
        }
        if points.len() == before
            && let Some(&t) = region.triangles.first()
        {
            // A region smaller than one grid cell still gets one sample, at the centroid
            // of its first triangle, so its area is not lost.
            let [a, b, c] = mesh.corners(t as usize);
            index.single[r] = Some(points.len() as u32);
            points.push((a + b + c) / 3.0);
            cells.push((r as u32, i64::MIN, i64::MIN));
        }
    }

    // Owners before 2-slippable parts are known: region parts start as None.
    // Neighbouring samples look at the same cells of the corner grid: the corners of
    // the last range are kept (the nearest corner does not depend on their order).
    let mut range: Option<([i64; 3], [i64; 3])> = None;
    let mut near_corners: Vec<u32> = Vec::new();
    let mut owners: Vec<Option<Owner>> = points
        .iter()
        .map(|&p| {
            // Rigid tiles are exactly the corners' r-balls split by nearest corner, so
            // tiles of one corner class are congruent.
            let here = corners.cell_range(p, radius);
            if range != Some(here) {
                near_corners.clear();
                corners.points_in_range(here.0, here.1, &mut near_corners);
                range = Some(here);
            }
            let mut best: Option<(f64, u32)> = None;
            for &c in &near_corners {
                let d = corners.point(c).distance_squared(p);
                if d <= r2 && best.is_none_or(|(bd, bc)| d < bd || (d == bd && c < bc)) {
                    best = Some((d, c));
                }
            }
            if let Some((_, c)) = best {
                return Some(Owner::Corner(c));
            }
            let mut best: Option<(f64, u32)> = None;
            for &s in segment_grid.candidates(p) {
                let st = &stretches[s as usize];
                let d = segment_distance_squared(p, st.start, st.end);
                if d <= r2 && best.is_none_or(|(bd, bs)| d < bd || (d == bd && s < bs)) {
                    best = Some((d, s));
                }
            }
            if let Some((_, s)) = best {
                return Some(Owner::Stretch(s));
            }
            None
        })
        .collect();

    // 2-slippable parts: grid-connected samples of one region that no other tile owns.
    let mut uf = UnionFind::new(points.len());
    for (k, &(r, i, j)) in cells.iter().enumerate() {
        if owners[k].is_some() {
            continue;
        }
        for (di, dj) in [(1, 0), (0, 1)] {
            if let Some(m) = index.get(r, i.wrapping_add(di), j.wrapping_add(dj))
                && owners[m as usize].is_none()
            {
                uf.union(k as u32, m);
            }
        }
    }
    // Components of the unowned samples, by union-find root.
    let mut members: HashMap<u32, Vec<usize>> = HashMap::default();
    for (k, owner) in owners.iter().enumerate() {
        if owner.is_none() {
            members.entry(uf.find(k as u32)).or_default().push(k);
        }
    }
    let mut components: Vec<Vec<usize>> = members.into_values().collect();
    components.sort_unstable_by_key(|c| c[0]);
    // A component smaller than (r/2)² is a sliver left between corner balls and line
    // tubes, too small to be a plate and unstable under re-sampling: its samples join
    // the slippable tile they touch most (a rigid one only when no other touches it,
    // so rigid tiles keep their exact shape).
    let min_samples = ((radius * 0.5 / spacing).powi(2)).ceil() as usize;
    let mut parts: Vec<u32> = Vec::new();
    let mut small = Vec::new();
    for component in components {
        if component.len() < min_samples {
            small.push(component);
            continue;
        }
        let part = parts.len() as u32;
        parts.push(cells[component[0]].0);
        for k in component {
            owners[k] = Some(Owner::Part(part));
        }
    }
    for component in small {
        let mut votes: HashMap<Owner, usize> = HashMap::default();
        for &k in &component {
            let (r, i, j) = cells[k];
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                if let Some(m) = index.get(r, i.wrapping_add(di), j.wrapping_add(dj))
                    && let Some(owner) = owners[m as usize]
                {
                    *votes.entry(owner).or_default() += 1;
                }
            }
        }
        let winner = votes
            .into_iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|(o, _)| o);
        for &k in &component {
            owners[k] = winner;
        }
    }

    // Rigid tiles get their exact areas; in every region the other samples share
    // what is left of the region's exact area, so the tiles still add up exactly.
    let (corner_exact, corner_regions) = rigid;
    let mut rigid_in_region = vec![0.0; features.regions.len()];
    for pieces in &corner_regions {
        for &(r, a) in pieces {
            rigid_in_region[r as usize] += a;
        }
    }
    let mut slippable_samples = vec![0usize; features.regions.len()];
    for (k, &(r, _, _)) in cells.iter().enumerate() {
        if !matches!(owners[k], Some(Owner::Corner(_))) {
            slippable_samples[r as usize] += 1;
        }
    }
    let share: Vec<f64> = features
        .regions
        .iter()
        .enumerate()
        .map(|(r, region)| {
            let left = (region.area - rigid_in_region[r]).max(0.0);
            if slippable_samples[r] > 0 {
                left / slippable_samples[r] as f64
            } else {
                0.0
            }
        })
        .collect();

    let mut tiles = SurfaceTiles {
        corner_area: corner_exact,
        stretch_area: vec![0.0; stretches.len()],
        part_area: vec![0.0; parts.len()],
        corner_bounds: vec![None; features.corners.len()],
        stretch_bounds: vec![None; stretches.len()],
        part_bounds: vec![None; parts.len()],
        parts,
        touching: Vec::new(),
        sample_count: points.len(),
        map: TileMap {
            spacing,
            frames,
            index,
            owners: Vec::new(),
        },
    };
    for (k, &p) in points.iter().enumerate() {
        let area = share[cells[k].0 as usize];
        match owners[k] {
            Some(Owner::Corner(c)) => {
                grow(&mut tiles.corner_bounds[c as usize], p);
            }
            Some(Owner::Stretch(s)) => {
                tiles.stretch_area[s as usize] += area;
                grow(&mut tiles.stretch_bounds[s as usize], p);
            }
            Some(Owner::Part(q)) => {
                tiles.part_area[q as usize] += area;
                grow(&mut tiles.part_bounds[q as usize], p);
            }
            None => {}
        }
    }
    // Which corners and stretches come within 2r of each 2-slippable part: their
    // r-neighbourhoods overlap the part's.
    let reach = 2.0 * radius;
    let (part_points, part_of_point): (Vec<DVec3>, Vec<u32>) = points
        .iter()
        .zip(&owners)
        .filter_map(|(&p, owner)| match owner {
            Some(Owner::Part(q)) => Some((p, *q)),
            _ => None,
        })
        .unzip();
    // Query from the few elements into the many samples, not the other way round.
    let samples = PointGrid::new(part_points, reach);
    let mut touching: Vec<(Owner, Owner)> = Vec::new();
    for (c, corner) in features.corners.iter().enumerate() {
        samples.for_each_within(corner.position, reach, |k, _| {
            touching.push((
                Owner::Corner(c as u32),
                Owner::Part(part_of_point[k as usize]),
            ));
        });
    }
    for (s, st) in stretches.iter().enumerate() {
        samples.for_each_near_segment(st.start, st.end, reach, |k, _| {
            touching.push((
                Owner::Stretch(s as u32),
                Owner::Part(part_of_point[k as usize]),
            ));
        });
    }
    touching.sort_unstable();
    touching.dedup();
    tiles.touching = touching;
    tiles.map.owners = owners;
    tiles
}
