//! Per-op GPU time from timestamp queries: each dispatch's compute pass writes a timestamp at
//! its start and end; at each read-back the pairs are resolved and summed by op.

use std::collections::HashMap;

/// Query pairs recorded between two read-backs; dispatches beyond it go unmeasured (counted).
const CAPACITY: u32 = 2048;

pub(crate) struct Profiler {
    queries: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    period_ns: f64,
    /// The op of each recorded pair since the last read-back.
    ops: Vec<&'static str>,
    totals: HashMap<&'static str, (f64, usize)>,
    unmeasured: usize,
}

/// One row of the profile: an op, its total GPU time and its dispatch count.
#[derive(Clone, Debug)]
pub struct OpTime {
    pub op: &'static str,
    pub total_ms: f64,
    pub dispatches: usize,
}

impl Profiler {
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Self {
        let size = u64::from(CAPACITY) * 2 * 8;
        let buffer = |usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        Self {
            queries: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: CAPACITY * 2,
            }),
            resolve: buffer(wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC),
            readback: buffer(wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST),
            period_ns: f64::from(queue.get_timestamp_period()),
            ops: Vec::new(),
            totals: HashMap::new(),
            unmeasured: 0,
        }
    }

    /// The timestamp writes for the next dispatch of `op`, if room is left.
    pub fn pass(&mut self, op: &'static str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let i = self.ops.len() as u32;
        if i >= CAPACITY {
            self.unmeasured += 1;
            return None;
        }
        self.ops.push(op);
        Some(wgpu::ComputePassTimestampWrites {
            query_set: &self.queries,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// Records the resolve of this round's queries; returns whether there was any.
    pub fn resolve(&self, encoder: &mut wgpu::CommandEncoder) -> bool {
        let n = self.ops.len() as u32 * 2;
        if n > 0 {
            encoder.resolve_query_set(&self.queries, 0..n, &self.resolve, 0);
            encoder.copy_buffer_to_buffer(&self.resolve, 0, &self.readback, 0, u64::from(n) * 8);
        }
        n > 0
    }

    /// After the resolve has run: maps the timestamps and adds them to the totals.
    pub fn collect(&mut self, device: &wgpu::Device) {
        let n = self.ops.len() * 2;
        let slice = self.readback.slice(..(n as u64 * 8));
        slice.map_async(wgpu::MapMode::Read, |_| {});
        if device.poll(wgpu::PollType::wait_indefinitely()).is_ok() {
            if let Ok(view) = slice.get_mapped_range() {
                let ticks: &[u64] = bytemuck::cast_slice(&view);
                for (op, pair) in self.ops.iter().zip(ticks.chunks_exact(2)) {
                    let e = self.totals.entry(op).or_default();
                    e.0 += pair[1].saturating_sub(pair[0]) as f64 * self.period_ns;
                    e.1 += 1;
                }
            }
        }
        self.readback.unmap();
        self.ops.clear();
    }

    /// Op times so far, most expensive first, and the count of dispatches left unmeasured.
    pub fn report(&self) -> (Vec<OpTime>, usize) {
        let mut rows: Vec<OpTime> = self
            .totals
            .iter()
            .map(|(&op, &(ns, n))| OpTime {
                op,
                total_ms: ns / 1e6,
                dispatches: n,
            })
            .collect();
        rows.sort_by(|a, b| b.total_ms.total_cmp(&a.total_ms));
        (rows, self.unmeasured)
    }
}
