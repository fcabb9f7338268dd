//! Adapter choice, the device, buffers, the pipeline cache, and command recording: dispatches
//! go into one pending encoder that is submitted when results are read back.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use wgpu::util::DeviceExt;

use super::profile::{OpTime, Profiler};

/// Errors of the GPU path. A failed pipeline or a lost device is reported, never a hang.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter{}", if *.software_allowed { "" } else { " other than a software one" })]
    NoAdapter { software_allowed: bool },
    #[error("GPU adapter '{adapter}': cannot open a device: {reason}")]
    Device { adapter: String, reason: String },
    #[error("GPU: {0}")]
    Validation(String),
    #[error("GPU: reading back a buffer failed: {0}")]
    Readback(String),
    #[error("GPU op {op}: {reason}")]
    Unsupported { op: &'static str, reason: String },
}

/// One adapter as `glam devices` lists it.
#[derive(Clone, Debug)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub shader_f16: bool,
    pub timestamps: bool,
    pub max_storage_binding: u64,
    pub max_workgroup_storage: u32,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn summary(a: &wgpu::Adapter) -> AdapterSummary {
    let (info, f, l) = (a.get_info(), a.features(), a.limits());
    AdapterSummary {
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: format!("{} {}", info.driver, info.driver_info)
            .trim()
            .to_string(),
        shader_f16: f.contains(wgpu::Features::SHADER_F16),
        timestamps: f.contains(wgpu::Features::TIMESTAMP_QUERY),
        max_storage_binding: l.max_storage_buffer_binding_size,
        max_workgroup_storage: l.max_compute_workgroup_storage_size,
    }
}

/// Every adapter this machine offers.
pub fn adapters() -> Vec<AdapterSummary> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(summary)
        .collect()
}

/// A device buffer of f32 (or u32) values. Buffers made by [`Gpu::output`] go back to the
/// device's pool when dropped.
pub struct GpuBuffer {
    pub(crate) buf: wgpu::Buffer,
    pub len: usize,
    pool: Option<Arc<Pool>>,
}

impl Drop for GpuBuffer {
    fn drop(&mut self) {
        if let Some(pool) = &self.pool {
            pool.put(self.buf.clone());
        }
    }
}

/// Free output buffers by byte size, reused by later outputs of the same size. Reuse is safe
/// with one queue: a later command that overwrites a buffer runs after every earlier one that
/// read it. `GLAM_GPU_NO_REUSE=1` turns it off, to rule out aliasing when chasing a bug.
#[derive(Default)]
struct Pool {
    free: Mutex<HashMap<u64, Vec<wgpu::Buffer>>>,
    disabled: bool,
}

impl Pool {
    fn take(&self, size: u64) -> Option<wgpu::Buffer> {
        self.free
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get_mut(&size)
            .and_then(Vec::pop)
    }

    fn put(&self, buf: wgpu::Buffer) {
        if !self.disabled {
            self.free
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .entry(buf.size())
                .or_default()
                .push(buf);
        }
    }
}

/// A compiled kernel and the layout of its bindings.
type Pipeline = (wgpu::ComputePipeline, wgpu::BindGroupLayout);

/// Slots of one uniform buffer, one per dispatch between two submissions.
struct UniformRing {
    buf: wgpu::Buffer,
    next: u64,
    /// Slot size: the adapter's uniform offset alignment.
    slot: u64,
    slots: u64,
}

/// Dispatches recorded between two submissions before the uniform ring starts over.
const UNIFORM_SLOTS: u64 = 4096;

/// A WGSL source and its name, for the pipeline cache and error messages.
#[derive(Clone, Copy)]
pub(crate) struct Shader {
    pub name: &'static str,
    pub source: &'static str,
}

/// An open GPU device.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pipelines: Mutex<HashMap<(&'static str, &'static str), Pipeline>>,
    uniforms: Mutex<UniformRing>,
    pending: Mutex<Option<wgpu::CommandEncoder>>,
    error: Arc<Mutex<Option<String>>>,
    pool: Arc<Pool>,
    profiler: Mutex<Option<Profiler>>,
    f16_weights: bool,
}

impl Gpu {
    /// Opens the best hardware adapter (discrete, then integrated, then virtual), or with
    /// `allow_software` also a CPU implementation such as llvmpipe.
    pub fn new(allow_software: bool) -> Result<Self, GpuError> {
        let rank = |t: wgpu::DeviceType| match t {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let mut all = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
        all.retain(|a| allow_software || a.get_info().device_type != wgpu::DeviceType::Cpu);
        all.sort_by_key(|a| rank(a.get_info().device_type));
        let adapter = all.into_iter().next().ok_or(GpuError::NoAdapter {
            software_allowed: allow_software,
        })?;
        let summary = summary(&adapter);
        // Timestamps and f16 shaders are asked for where the adapter has them (`--profile`, f16
        // weights).
        let timestamps =
            adapter.features() & (wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::SHADER_F16);
        let desc = wgpu::DeviceDescriptor {
            label: Some("glam"),
            required_features: timestamps,
            required_limits: adapter.limits(),
            memory_hints: wgpu::MemoryHints::Performance,
            ..Default::default()
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&desc)).map_err(|e| GpuError::Device {
                adapter: summary.name.clone(),
                reason: e.to_string(),
            })?;
        let error: Arc<Mutex<Option<String>>> = Arc::default();
        let sink = error.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut slot = sink.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| e.to_string());
        }));
        let lost = error.clone();
        device.set_device_lost_callback(move |reason, msg| {
            let mut slot = lost.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| format!("device lost ({reason:?}): {msg}"));
        });
        let slot = u64::from(device.limits().min_uniform_buffer_offset_alignment).max(256);
        let uniforms = UniformRing {
            buf: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("uniforms"),
                size: slot * UNIFORM_SLOTS,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            next: 0,
            slot,
            slots: UNIFORM_SLOTS,
        };
        let pool = Arc::new(Pool {
            free: Mutex::default(),
            disabled: std::env::var("GLAM_GPU_NO_REUSE").is_ok_and(|v| v == "1"),
        });
        let f16_weights = device.features().contains(wgpu::Features::SHADER_F16)
            && !std::env::var("GLAM_GPU_WEIGHTS").is_ok_and(|v| v == "f32");
        Ok(Self {
            f16_weights,
            device,
            queue,
            adapter: summary,
            pipelines: Mutex::default(),
            pending: Mutex::default(),
            error,
            pool,
            profiler: Mutex::default(),
            uniforms: Mutex::new(uniforms),
        })
    }

    fn check(&self) -> Result<(), GpuError> {
        match self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            Some(e) => Err(GpuError::Validation(e)),
            None => Ok(()),
        }
    }

    fn storage(&self, bytes: &[u8]) -> wgpu::Buffer {
        // Bindings may not be empty: a zero-length tensor still gets one word.
        let contents: &[u8] = if bytes.is_empty() { &[0; 4] } else { bytes };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            })
    }

    pub fn upload(&self, data: &[f32]) -> GpuBuffer {
        GpuBuffer {
            buf: self.storage(bytemuck::cast_slice(data)),
            len: data.len(),
            pool: None,
        }
    }

    /// Whether kernels may read f16 storage (the adapter has SHADER_F16).
    pub fn has_f16(&self) -> bool {
        self.device.features().contains(wgpu::Features::SHADER_F16)
    }

    /// Whether weights are uploaded as f16: by default where the adapter has `SHADER_F16`,
    /// unless `GLAM_GPU_WEIGHTS=f32`.
    pub fn f16_weights(&self) -> bool {
        self.f16_weights
    }

    /// Chooses f16 or f32 weight storage for models uploaded from now on (f16 only where the
    /// adapter has it).
    pub fn set_f16_weights(&mut self, on: bool) {
        self.f16_weights = on && self.has_f16();
    }

    /// f16 values (`len` of them) padded to whole words.
    pub fn upload_f16(&self, data: &[half::f16]) -> GpuBuffer {
        let mut words: Vec<u16> = data.iter().map(|v| v.to_bits()).collect();
        if words.len() % 2 == 1 {
            words.push(0);
        }
        GpuBuffer {
            buf: self.storage(bytemuck::cast_slice(&words)),
            len: data.len(),
            pool: None,
        }
    }

    pub fn upload_u32(&self, data: &[u32]) -> GpuBuffer {
        GpuBuffer {
            buf: self.storage(bytemuck::cast_slice(data)),
            len: data.len(),
            pool: None,
        }
    }

    /// `data` followed by `guard` sentinel words that no op may touch: parity tests read them back
    /// with [`Gpu::download_all`] to catch out-of-bounds writes.
    pub fn upload_guarded(&self, data: &[f32], guard: usize) -> GpuBuffer {
        let mut all = data.to_vec();
        all.extend(std::iter::repeat_n(GUARD_WORD, guard));
        GpuBuffer {
            buf: self.storage(bytemuck::cast_slice(&all)),
            len: data.len(),
            pool: None,
        }
    }

    /// A buffer for `len` values that a kernel will write in full; its contents are undefined.
    /// Taken from the pool when one of the size is free.
    pub fn output(&self, len: usize) -> GpuBuffer {
        let size = (len.max(1) * 4) as u64;
        let buf = self.pool.take(size).unwrap_or_else(|| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        GpuBuffer {
            buf,
            len,
            pool: Some(self.pool.clone()),
        }
    }

    /// A buffer of `len` zeros (an output cleared by a recorded command).
    pub fn zeros(&self, len: usize) -> GpuBuffer {
        let out = self.output(len);
        let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
        let encoder =
            pending.get_or_insert_with(|| self.device.create_command_encoder(&Default::default()));
        encoder.clear_buffer(&out.buf, 0, None);
        drop(pending);
        out
    }

    /// Records a copy of `len` values of `src` from `src_at` into `dst` at `dst_at`.
    pub fn copy_into(
        &self,
        src: &GpuBuffer,
        src_at: usize,
        dst: &GpuBuffer,
        dst_at: usize,
        len: usize,
    ) {
        if len == 0 {
            return;
        }
        let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
        let encoder =
            pending.get_or_insert_with(|| self.device.create_command_encoder(&Default::default()));
        encoder.copy_buffer_to_buffer(
            &src.buf,
            (src_at * 4) as u64,
            &dst.buf,
            (dst_at * 4) as u64,
            (len * 4) as u64,
        );
    }

    /// Records a copy of `src` into a new buffer.
    pub fn copy(&self, src: &GpuBuffer) -> GpuBuffer {
        let dst = self.output(src.len);
        let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
        let encoder =
            pending.get_or_insert_with(|| self.device.create_command_encoder(&Default::default()));
        encoder.copy_buffer_to_buffer(&src.buf, 0, &dst.buf, 0, (src.len.max(1) * 4) as u64);
        dst
    }

    /// Records one dispatch: binding 0 is the op's uniform `params`, then `buffers` in order.
    pub(crate) fn dispatch(
        &self,
        shader: Shader,
        entry: &'static str,
        params: &[u8],
        buffers: &[&GpuBuffer],
        groups: [u32; 3],
    ) {
        let bindings: Vec<(u32, &GpuBuffer)> = (1..).zip(buffers.iter().copied()).collect();
        self.dispatch_at(shader, entry, params, &bindings, groups);
    }

    /// [`Gpu::dispatch`] with each buffer's binding number given, for the entry points of one
    /// shader that use different subsets of its bindings (a derived layout holds only those an
    /// entry point uses).
    pub(crate) fn dispatch_at(
        &self,
        shader: Shader,
        entry: &'static str,
        params: &[u8],
        buffers: &[(u32, &GpuBuffer)],
        groups: [u32; 3],
    ) {
        let mut cache = self.pipelines.lock().unwrap_or_else(|p| p.into_inner());
        let pipeline = cache.entry((shader.name, entry)).or_insert_with(|| {
            let module = self
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(shader.name),
                    source: wgpu::ShaderSource::Wgsl(shader.source.into()),
                });
            let pipeline = self
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(shader.name),
                    layout: None,
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                });
            let layout = pipeline.get_bind_group_layout(0);
            (pipeline, layout)
        });
        let (pipeline, layout) = (&pipeline.0, &pipeline.1);
        let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
        // Uniforms go into slots of one ring buffer, written when the recorded work is
        // submitted; a full ring submits what was recorded so far and starts over.
        let mut ring = self.uniforms.lock().unwrap_or_else(|p| p.into_inner());
        if ring.next == ring.slots {
            if let Some(encoder) = pending.take() {
                self.queue.submit([encoder.finish()]);
            }
            ring.next = 0;
        }
        let offset = ring.next * ring.slot;
        ring.next += 1;
        self.queue.write_buffer(&ring.buf, offset, params);
        let mut entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &ring.buf,
                offset,
                size: wgpu::BufferSize::new(params.len() as u64),
            }),
        }];
        entries.extend(buffers.iter().map(|&(binding, b)| wgpu::BindGroupEntry {
            binding,
            resource: b.buf.as_entire_binding(),
        }));
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &entries,
        });
        drop(ring);
        let encoder =
            pending.get_or_insert_with(|| self.device.create_command_encoder(&Default::default()));
        let mut profiler = self.profiler.lock().unwrap_or_else(|p| p.into_inner());
        let op = if entry == "main" { shader.name } else { entry };
        let timestamp_writes = profiler.as_mut().and_then(|p| p.pass(op));
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(shader.name),
            timestamp_writes,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
    }

    /// Measures every dispatch from now on with timestamp queries (see [`Gpu::profile`]).
    pub fn enable_profiling(&self) -> Result<(), GpuError> {
        if !self
            .device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
        {
            return Err(GpuError::Unsupported {
                op: "profile",
                reason: format!("adapter '{}' has no timestamp queries", self.adapter.name),
            });
        }
        *self.profiler.lock().unwrap_or_else(|p| p.into_inner()) =
            Some(Profiler::new(&self.device, &self.queue));
        Ok(())
    }

    /// GPU time per op since profiling was enabled, most expensive first, and the number of
    /// dispatches that went unmeasured. Empty when profiling is off.
    pub fn profile(&self) -> (Vec<OpTime>, usize) {
        self.profiler
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
            .map(Profiler::report)
            .unwrap_or_default()
    }

    /// Resolves and sums this round's timestamps, after its commands were submitted.
    fn collect_profile(&self) {
        let mut guard = self.profiler.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(p) = guard.as_mut() {
            let mut encoder = self.device.create_command_encoder(&Default::default());
            if p.resolve(&mut encoder) {
                self.queue.submit([encoder.finish()]);
                p.collect(&self.device);
            }
        }
    }

    /// Submits what was recorded and waits for the device to finish it.
    pub fn sync(&self) -> Result<(), GpuError> {
        if let Some(encoder) = self
            .pending
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            self.queue.submit([encoder.finish()]);
        }
        self.uniforms.lock().unwrap_or_else(|p| p.into_inner()).next = 0;
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        self.collect_profile();
        self.check()
    }

    /// Submits what was recorded and reads `buf` back.
    pub fn download(&self, buf: &GpuBuffer) -> Result<Vec<f32>, GpuError> {
        let mut all = self.download_all(buf)?;
        all.truncate(buf.len);
        Ok(all)
    }

    /// Submits what was recorded and reads the whole of `buf`'s storage, guard words included.
    pub fn download_all(&self, buf: &GpuBuffer) -> Result<Vec<f32>, GpuError> {
        let bytes = buf.buf.size();
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self
            .pending
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
            .unwrap_or_else(|| self.device.create_command_encoder(&Default::default()));
        encoder.copy_buffer_to_buffer(&buf.buf, 0, &staging, 0, bytes);
        self.queue.submit([encoder.finish()]);
        self.uniforms.lock().unwrap_or_else(|p| p.into_inner()).next = 0;
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        self.collect_profile();
        self.check()?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let view = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        Ok(bytemuck::cast_slice::<u8, f32>(&view).to_vec())
    }
}

/// The value of guard words (a NaN payload no kernel produces).
pub const GUARD_WORD: f32 = f32::from_bits(0x7fc0_1234);

/// Workgroups for `n` items of `per_group` each, folded into (x, y) under the 65535 limit.
pub(crate) fn groups_1d(n: usize, per_group: usize) -> [u32; 3] {
    let g = n.div_ceil(per_group).max(1) as u32;
    [g.min(65535), g.div_ceil(65535), 1]
}
