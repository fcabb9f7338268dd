//! One update's voxel fusion: points grouped by the voxel they fall in (voxels in order of first
//! appearance), with per voxel the point count, the sum of its points' features, and the camera
//! centres that saw it.
//!
//! A cloud's points are added one by one, in point order; the GPU kernel
//! (`shaders/voxel_fusion.wgsl`) sums each group of [`Fusion::segments`] in the same order, so
//! both give the same bits. A view is fused a row at a time: neighbouring pixels mostly share a
//! voxel and a feature cell, and such a run of pixels adds its feature once, times its length,
//! which agrees with adding its points one by one to rounding. The voxel of the run before, and
//! of each column in the row above, answer most slot lookups without the hash map.
//!
//! With the sums deferred ([`Fusion::defer_sums`]), the update keeps each run's voxel, feature
//! cell and length instead, and [`Fusion::sum_on`] makes the sums with the GPU kernel, point by
//! point: the counts, the rays and so the occupancy are the same integers either way.

use multiversion::multiversion;
use nalgebra::Isometry3;
use rustc_hash::FxHashMap;

use super::MemoryError;
use crate::perception::{Cloud, DepthView, Row, ViewError};

/// One update's points, grouped by voxel.
#[derive(Clone, Debug)]
pub struct Fusion {
    pub voxel_size: f32,
    pub d_f: usize,
    per_metre: f32,
    /// Voxel keys in order of first appearance; slot s is `keys[s]`.
    pub keys: Vec<[i32; 3]>,
    /// Points per slot.
    pub counts: Vec<u32>,
    /// `[slots, D_f]` feature sums.
    pub sums: Vec<f32>,
    /// Camera centres of this update.
    pub origins: Vec<[f32; 3]>,
    /// Pixels skipped for invalid depth.
    pub skipped: usize,
    index: FxHashMap<[i32; 3], u32>,
    /// (slot << 32 | origin) for each slot and origin that saw it, possibly repeated.
    rays: Vec<u64>,
    last_origin: Vec<u32>,
    last: Option<([i32; 3], u32)>,
    /// With the sums deferred: the feature cells seen and the runs that point at them.
    deferred: Option<Runs>,
}

/// What a device needs to make an update's sums: every view's feature cells `[cells, D_f]`, in
/// the order the views were fused, and per run of points its slot, global cell and length, in
/// point order.
#[derive(Clone, Debug, Default)]
struct Runs {
    cells: Vec<f32>,
    runs: Vec<[u32; 3]>,
    /// The kernel's segments, kept from one update to the next: where each slot's points
    /// start, a cursor per slot, and each point's cell grouped by slot.
    offsets: Vec<u32>,
    cursor: Vec<u32>,
    order: Vec<u32>,
}

/// Points grouped by voxel for the GPU kernel: the points of group s are
/// `order[offsets[s] .. offsets[s + 1]]`, in increasing index, all in voxel `keys[s]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Segments {
    pub keys: Vec<[i32; 3]>,
    pub order: Vec<u32>,
    pub offsets: Vec<u32>,
}

impl Fusion {
    pub fn new(voxel_size: f32, d_f: usize) -> Self {
        Self {
            voxel_size,
            d_f,
            per_metre: 1.0 / voxel_size,
            keys: vec![],
            counts: vec![],
            sums: vec![],
            origins: vec![],
            skipped: 0,
            index: FxHashMap::default(),
            rays: vec![],
            last_origin: vec![],
            last: None,
            deferred: None,
        }
    }

    /// From now on, updates leave their feature sums to [`Fusion::sum_on`] (or make them here
    /// again, with `false`).
    pub fn defer_sums(&mut self, on: bool) {
        self.deferred = on.then(Runs::default);
    }

    /// The sums of a deferred update, made on `gpu` by `shaders/voxel_fusion.wgsl`: each slot's
    /// points added one by one in point order. Nothing to do when the sums are not deferred.
    pub fn sum_on(&mut self, gpu: &crate::backend::gpu::Gpu) -> Result<(), MemoryError> {
        let Some(d) = &mut self.deferred else {
            return Ok(());
        };
        // A counting sort of the runs by slot, each run's cell repeated for its points.
        d.offsets.clear();
        d.offsets.push(0u32);
        for &c in &self.counts {
            d.offsets.push(d.offsets[d.offsets.len() - 1] + c);
        }
        d.cursor.clone_from(&d.offsets);
        d.order.clear();
        d.order.resize(d.offsets[d.offsets.len() - 1] as usize, 0);
        for &[slot, cell, n] in &d.runs {
            let at = &mut d.cursor[slot as usize];
            d.order[*at as usize..(*at + n) as usize].fill(cell);
            *at += n;
        }
        let sums = crate::backend::gpu::fusion::sum_segments(
            gpu, &d.cells, self.d_f, &d.order, &d.offsets,
        )?;
        self.sums.copy_from_slice(&sums);
        Ok(())
    }

    /// Empties the update for the next one, keeping its allocations.
    pub fn clear(&mut self) {
        self.keys.clear();
        self.counts.clear();
        self.sums.clear();
        self.origins.clear();
        self.skipped = 0;
        self.index.clear();
        self.rays.clear();
        self.last_origin.clear();
        self.last = None;
        if let Some(d) = &mut self.deferred {
            d.cells.clear();
            d.runs.clear();
        }
    }

    /// Back-projects every valid pixel of `view` straight into its voxel.
    pub fn add_view(
        &mut self,
        view: &DepthView,
        robot_to_world: &Isometry3<f32>,
        max_range: f32,
    ) -> Result<(), MemoryError> {
        let pose = robot_to_world * view.camera_to_robot;
        if !pose.to_homogeneous().iter().all(|v| v.is_finite()) {
            return Err(MemoryError::View(ViewError {
                view: view.name.to_string(),
                reason: "the robot or camera pose is not finite".into(),
            }));
        }
        let origin = self.origin(view.origin(robot_to_world));
        let base = match &mut self.deferred {
            Some(d) => {
                let base = d.cells.len() / self.d_f.max(1);
                d.cells.extend_from_slice(view.features.data);
                base
            }
            None => 0,
        };
        self.skipped += fuse_view(self, view, robot_to_world, max_range, origin, base)?;
        Ok(())
    }

    /// Checks that every feature sum is finite; if one is not, names the first view and feature
    /// cell of `views` (the views this update was made of) with a non-finite value. One pass
    /// over the sums, rather than over every pixel's features.
    pub fn check_finite(&self, views: &[DepthView]) -> Result<(), MemoryError> {
        if self.sums.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        let d = self.d_f.max(1);
        for v in views {
            if let Some(i) = v.features.data.iter().position(|x| !x.is_finite()) {
                let (cell, j) = (i / d, i % d);
                let fw = v.intrinsics.width.div_ceil(v.features.stride);
                return Err(MemoryError::View(ViewError {
                    view: v.name.to_string(),
                    reason: format!(
                        "feature {j} of cell ({}, {}) is {}",
                        cell % fw,
                        cell / fw,
                        v.features.data[i]
                    ),
                }));
            }
        }
        Err(MemoryError::View(ViewError {
            view: "update".into(),
            reason: "a feature sum overflowed to a non-finite value".into(),
        }))
    }

    /// Adds a cloud's points; each must be finite and the features `[points, D_f]`.
    pub fn add_cloud(&mut self, cloud: &Cloud) -> Result<(), MemoryError> {
        let err = |reason: String| {
            MemoryError::View(ViewError {
                view: "cloud".into(),
                reason,
            })
        };
        let n = cloud.points.len();
        if cloud.features.len() != n * self.d_f || cloud.origins.len() != n {
            return Err(err(format!(
                "{n} points need {} feature values and {n} origins, found {} and {}",
                n * self.d_f,
                cloud.features.len(),
                cloud.origins.len()
            )));
        }
        if let Some(i) = (0..n).find(|&i| {
            !cloud.points[i]
                .iter()
                .chain(&cloud.origins[i])
                .all(|c| c.is_finite())
        }) {
            return Err(err(format!("point {i} or its origin is not finite")));
        }
        let base = match &mut self.deferred {
            Some(d) => {
                let base = d.cells.len() / self.d_f.max(1);
                d.cells.extend_from_slice(&cloud.features);
                base
            }
            None => 0,
        };
        for (i, (p, f)) in cloud
            .points
            .iter()
            .zip(cloud.features.chunks_exact(self.d_f))
            .enumerate()
        {
            let origin = self.origin(cloud.origins[i]);
            let s = self.slot(self.key(*p));
            self.count(s, origin, 1);
            self.add_run(s, f, (base + i) as u32, 1);
        }
        self.skipped += cloud.skipped;
        Ok(())
    }

    #[inline(always)]
    fn key(&self, p: [f32; 3]) -> [i32; 3] {
        p.map(|c| floor(c * self.per_metre))
    }

    /// The `points` this update was made of, grouped by slot for the GPU kernel (a stable
    /// counting sort).
    pub fn segments(&self, points: &[[f32; 3]]) -> Segments {
        let mut offsets = Vec::with_capacity(self.counts.len() + 1);
        let mut total = 0u32;
        offsets.push(0);
        for &c in &self.counts {
            total += c;
            offsets.push(total);
        }
        let mut cursor = offsets.clone();
        let mut order = vec![0u32; points.len()];
        for (i, p) in points.iter().enumerate() {
            let s = self.index[&self.key(*p)] as usize;
            order[cursor[s] as usize] = i as u32;
            cursor[s] += 1;
        }
        Segments {
            keys: self.keys.clone(),
            order,
            offsets,
        }
    }

    /// Each (slot, origin) pair that saw a voxel, once, in increasing order.
    pub(crate) fn rays(&self) -> impl Iterator<Item = (usize, usize)> {
        let mut rays = self.rays.clone();
        rays.sort_unstable();
        rays.dedup();
        rays.into_iter()
            .map(|r| ((r >> 32) as usize, (r & 0xffff_ffff) as usize))
    }

    fn origin(&mut self, o: [f32; 3]) -> u32 {
        let bits = o.map(f32::to_bits);
        match self
            .origins
            .iter()
            .rposition(|q| q.map(f32::to_bits) == bits)
        {
            Some(i) => i as u32,
            None => {
                self.origins.push(o);
                self.origins.len() as u32 - 1
            }
        }
    }

    /// The slot of voxel `key`, made if the update has none yet.
    #[inline(always)]
    fn slot(&mut self, key: [i32; 3]) -> u32 {
        match self.last {
            Some((k, s)) if k == key => s,
            _ => {
                let next = self.keys.len() as u32;
                let s = *self.index.entry(key).or_insert(next);
                if s == next {
                    self.keys.push(key);
                    self.counts.push(0);
                    self.sums.resize(self.sums.len() + self.d_f, 0.0);
                    self.last_origin.push(u32::MAX);
                }
                self.last = Some((key, s));
                s
            }
        }
    }

    /// Counts `n` points into `slot` and notes the ray that saw them; their features are the
    /// caller's to add.
    #[inline(always)]
    fn count(&mut self, slot: u32, origin: u32, n: u32) {
        let s = slot as usize;
        self.counts[s] += n;
        if self.last_origin[s] != origin {
            self.last_origin[s] = origin;
            self.rays.push(u64::from(slot) << 32 | u64::from(origin));
        }
    }

    /// Adds `n` points of one feature (global cell `cell`) to a slot's sum, as one product
    /// (exactly the feature when n = 1), or keeps the run for a device to sum.
    #[inline(always)]
    fn add_run(&mut self, slot: u32, feature: &[f32], cell: u32, n: u32) {
        if let Some(d) = &mut self.deferred {
            d.runs.push([slot, cell, n]);
            return;
        }
        let (d, w) = (self.d_f, n as f32);
        let s = slot as usize;
        self.sums[s * d..(s + 1) * d]
            .iter_mut()
            .zip(feature)
            .for_each(|(a, b)| *a += w * b);
    }
}

/// The voxel index of a world point: `floor(p * (1 / voxel_size))`, a multiplication because a
/// division per coordinate is most of the cost of fusing a pixel.
pub(crate) fn voxel_key(p: [f32; 3], voxel_size: f32) -> [i32; 3] {
    let per_metre = 1.0 / voxel_size;
    p.map(|c| floor(c * per_metre))
}

/// `x.floor() as i32` without a libm call (SSE2 has no rounding instruction); exact for
/// |x| < 2^31, saturating beyond, NaN to the low end.
#[inline(always)]
fn floor(x: f32) -> i32 {
    // The largest f32 below 2^31. `max` and `min` return the other operand for NaN, where
    // `clamp` would return NaN.
    const LIMIT: f32 = 2_147_483_520.0;
    #[allow(clippy::manual_clamp)]
    let x = x.max(-LIMIT).min(LIMIT);
    // SAFETY: x is finite and within i32's range, which is all `to_int_unchecked` asks. A
    // saturating `as` does not vectorise: LLVM converts lane by lane.
    let t: i32 = unsafe { x.to_int_unchecked() };
    t - i32::from((t as f32) > x)
}

/// The pixels of one view into `f`, row by row. Returns the pixels skipped.
fn fuse_view(
    f: &mut Fusion,
    view: &DepthView,
    robot_to_world: &Isometry3<f32>,
    max_range: f32,
    origin: u32,
    cell_base: usize,
) -> Result<usize, MemoryError> {
    let (w, s) = (view.intrinsics.width, view.features.stride);
    let fw = w.div_ceil(s);
    let mut rows = Rows {
        // Feature cells by column: no division per pixel.
        cols: (0..w).map(|u| u / s).collect(),
        data: view.features.data,
        origin,
        keys: [vec![0; w], vec![0; w], vec![0; w]],
        new: vec![false; w],
        starts: vec![0; w.div_ceil(64)],
        above: vec![None; w],
    };
    Ok(
        view.for_each_row(robot_to_world, max_range, f.d_f, |v, row| {
            fuse_row(f, &mut rows, row, v / s * fw, cell_base);
        })?,
    )
}

/// What the rows of one view share: its feature cells and origin, and buffers for a row.
struct Rows<'a> {
    cols: Vec<usize>,
    data: &'a [f32],
    origin: u32,
    /// Each pixel's voxel, coordinate by coordinate.
    keys: [Vec<i32>; 3],
    /// Where a run of pixels starts, a flag per pixel and a bit per pixel.
    new: Vec<bool>,
    starts: Vec<u64>,
    /// The voxel and slot of each column in the row above, which answer most slot lookups.
    above: Vec<Option<([i32; 3], u32)>>,
}

/// One row of a view into `f`, its first feature cell at `base`; compiled for the best SIMD
/// the machine has. Neighbouring pixels mostly share a voxel and a feature cell: a run of such
/// pixels is counted once and adds its feature once, times its length.
#[multiversion(targets = "simd")]
fn fuse_row(f: &mut Fusion, rows: &mut Rows, row: &Row, base: usize, cell_base: usize) {
    let (d, w, per_metre) = (f.d_f, rows.cols.len(), f.per_metre);
    if w == 0 {
        return;
    }
    let [kx, ky, kz] = &mut rows.keys;
    for (k, c) in [(&mut *kx, &row.x), (&mut *ky, &row.y), (&mut *kz, &row.z)] {
        k.iter_mut()
            .zip(c)
            .for_each(|(k, &c)| *k = floor(c * per_metre));
    }
    // A run starts where the voxel, the cell or the validity changes: marked a coordinate at a
    // time, then packed into words, so that both vectorise and the runs are found without a
    // branch per pixel.
    let cols = &rows.cols;
    let new = &mut rows.new;
    new[0] = true;
    new[1..].fill(false);
    mark_changes(new, kx);
    mark_changes(new, ky);
    mark_changes(new, kz);
    mark_changes(new, cols);
    mark_changes(new, &row.valid);
    for (bits, chunk) in rows.starts.iter_mut().zip(new.chunks(64)) {
        *bits = chunk
            .iter()
            .enumerate()
            .fold(0, |m, (i, &b)| m | u64::from(b) << i);
    }
    let mut a = 0;
    while a < w {
        let b = next_start(&rows.starts, a + 1).min(w);
        if row.valid[a] {
            let key = [kx[a], ky[a], kz[a]];
            let slot = match rows.above[a] {
                Some((k, s)) if k == key => s,
                _ => f.slot(key),
            };
            rows.above[a..b].fill(Some((key, slot)));
            let (cell, n) = (base + cols[a], (b - a) as u32);
            f.count(slot, rows.origin, n);
            f.add_run(
                slot,
                &rows.data[cell * d..(cell + 1) * d],
                (cell_base + cell) as u32,
                n,
            );
        }
        a = b;
    }
}

/// Sets `new[u]` where `values[u]` differs from `values[u - 1]`.
#[inline(always)]
fn mark_changes<T: PartialEq>(new: &mut [bool], values: &[T]) {
    let n = new.len().min(values.len());
    for ((new, a), b) in new[1..n]
        .iter_mut()
        .zip(&values[1..n])
        .zip(&values[..n - 1])
    {
        *new |= a != b;
    }
}

/// The first set bit at or after `from` in `bits`, or past the end.
fn next_start(bits: &[u64], from: usize) -> usize {
    let (mut word, bit) = (from / 64, from % 64);
    let Some(&first) = bits.get(word) else {
        return from;
    };
    let mut m = if bit == 0 {
        first
    } else {
        first & !((1u64 << bit) - 1)
    };
    loop {
        if m != 0 {
            return word * 64 + m.trailing_zeros() as usize;
        }
        word += 1;
        match bits.get(word) {
            Some(&x) => m = x,
            None => return word * 64,
        }
    }
}
