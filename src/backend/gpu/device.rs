//! Adapter choice, the device, buffers, the pipeline cache, and command recording: dispatches
//! go into one pending encoder that is submitted when results are read back.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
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
    /// The smallest and largest subgroup size, where the adapter has `SUBGROUP`.
    pub subgroup_sizes: Option<(u32, u32)>,
    /// The cooperative-matrix tiles (`m x n x k`) with f16 operands and f32 accumulation.
    pub f16_matrix_tiles: Vec<(u32, u32, u32)>,
}

fn instance() -> wgpu::Instance {
    quiet_without_display();
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Mesa's device-select Vulkan layer orders the adapters by the display's, and on a machine
/// with no display (a server, a cluster node) its probe for one prints `error: XDG_RUNTIME_DIR
/// is invalid or not set in the environment.` twice. The engine ranks adapters itself
/// (`Gpu::open`), so without a display the layer is turned off through its own switch
/// (`NODEVICE_SELECT=1`), once, before the first instance; a value the user set is kept.
fn quiet_without_display() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let unset = |k: &str| std::env::var_os(k).is_none();
        if unset("WAYLAND_DISPLAY") && unset("DISPLAY") && unset("NODEVICE_SELECT") {
            std::env::set_var("NODEVICE_SELECT", "1");
        }
    });
}

fn summary(a: &wgpu::Adapter) -> AdapterSummary {
    let (info, f, l) = (a.get_info(), a.features(), a.limits());
    AdapterSummary {
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: format!("{} {}", info.driver, info.driver_info)
            .trim()
            .to_string(),
        shader_f16: f.contains(wgpu::Features::SHADER_F16),
        timestamps: f.contains(wgpu::Features::TIMESTAMP_QUERY),
        max_storage_binding: l.max_storage_buffer_binding_size,
        max_workgroup_storage: l.max_compute_workgroup_storage_size,
        subgroup_sizes: f
            .contains(wgpu::Features::SUBGROUP)
            .then_some((info.subgroup_min_size, info.subgroup_max_size)),
        f16_matrix_tiles: if f.contains(wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX) {
            a.cooperative_matrix_properties()
                .iter()
                .filter(|c| {
                    c.ab_type == wgpu::CooperativeScalarType::F16
                        && c.cr_type == wgpu::CooperativeScalarType::F32
                })
                .map(|c| (c.m_size, c.n_size, c.k_size))
                .collect()
        } else {
            Vec::new()
        },
    }
}

/// Every adapter this machine offers.
pub fn adapters() -> Vec<AdapterSummary> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(summary)
        .collect()
}

/// A device buffer of f32 (or u32) values. Buffers made by [`Gpu::output`] and [`Gpu::input`]
/// go back to the device's pool when dropped.
pub struct GpuBuffer {
    pub(crate) buf: wgpu::Buffer,
    pub len: usize,
    pooled: bool,
    res: Arc<Resources>,
}

impl Drop for GpuBuffer {
    fn drop(&mut self) {
        self.res.release(&self.buf, self.pooled);
    }
}

/// What the device keeps between calls so that a call of shapes seen before allocates nothing:
/// free buffers by byte size, staging buffers for reading back, and counts that show it.
///
/// Reuse is safe with one queue: a later command that overwrites a buffer runs after every
/// earlier one that read it. `GLAM_GPU_NO_REUSE=1` turns it off, to rule out aliasing when
/// chasing a bug.
struct Resources {
    free: Mutex<HashMap<u64, Vec<wgpu::Buffer>>>,
    staging: Mutex<HashMap<u64, Vec<wgpu::Buffer>>>,
    /// Set when a submission has been waited for. The next take sorts the free lists first, so
    /// that a call gets the same buffers every time it is repeated, whatever order the last one
    /// dropped them in, and so finds its bind groups cached.
    settled: AtomicBool,
    /// Buffers released outside the pool whose cached bind groups are still to be dropped.
    released: Mutex<Vec<wgpu::Buffer>>,
    reuse: bool,
    buffers_created: AtomicU64,
    bytes_created: AtomicU64,
    bind_groups_created: AtomicU64,
}

impl Resources {
    fn take(&self, size: u64) -> Option<wgpu::Buffer> {
        let mut free = self.free.lock().unwrap_or_else(|p| p.into_inner());
        if self.settled.swap(false, Ordering::Relaxed) {
            // Popped from the end: the lowest id is taken first.
            free.values_mut().for_each(|l| l.sort_by(|a, b| b.cmp(a)));
        }
        free.get_mut(&size).and_then(Vec::pop)
    }

    fn release(&self, buf: &wgpu::Buffer, pooled: bool) {
        if pooled && self.reuse {
            let mut free = self.free.lock().unwrap_or_else(|p| p.into_inner());
            free.entry(buf.size()).or_default().push(buf.clone());
        } else {
            let mut released = self.released.lock().unwrap_or_else(|p| p.into_inner());
            released.push(buf.clone());
        }
    }

    fn created(&self, size: u64) {
        self.buffers_created.fetch_add(1, Ordering::Relaxed);
        self.bytes_created.fetch_add(size, Ordering::Relaxed);
    }
}

/// Counts of what the device has made since it was opened. In the steady state (a call whose
/// shapes were seen before) none of them grows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuStats {
    /// Storage and staging buffers created, and their bytes.
    pub buffers_created: u64,
    pub bytes_created: u64,
    pub bind_groups_created: u64,
    /// Bind groups held for reuse.
    pub bind_groups_cached: usize,
}

impl std::fmt::Display for GpuStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} buffers ({:.1} MiB), {} bind groups created; {} bind groups cached",
            self.buffers_created,
            self.bytes_created as f64 / (1u64 << 20) as f64,
            self.bind_groups_created,
            self.bind_groups_cached
        )
    }
}

/// What a bind group binds: the kernel, the uniform slot, and each buffer at its binding.
type BindKey = (
    &'static str,
    &'static str,
    u64,
    u64,
    Vec<(u32, wgpu::Buffer)>,
);

/// Bind groups kept at most; past it the cache starts over (shapes that keep changing).
const BIND_GROUPS_KEPT: usize = 16384;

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

/// A kernel that reduces across its workgroup, built twice: over subgroup operations
/// (shaders/reduce_subgroup.wgsl) for adapters with `SUBGROUP`, and through workgroup memory
/// (shaders/reduce_workgroup.wgsl) for the others. [`Gpu::reducing`] picks one.
#[derive(Clone, Copy)]
pub(crate) struct Reducing {
    pub subgroup: Shader,
    pub workgroup: Shader,
}

/// A [`Reducing`] kernel from its name and WGSL files (paths from the crate root).
macro_rules! reducing {
    ($name:literal, $($file:literal),+) => {
        $crate::backend::gpu::device::Reducing {
            subgroup: $crate::backend::gpu::device::Shader {
                name: concat!($name, "_sg"),
                // After the kernel's files, whose `enable` directives must come first.
                source: concat!(
                    $(include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/", $file)),)+
                    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/reduce_subgroup.wgsl"))
                ),
            },
            workgroup: $crate::backend::gpu::device::Shader {
                name: $name,
                source: concat!(
                    $(include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/", $file)),)+
                    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/reduce_workgroup.wgsl"))
                ),
            },
        }
    };
}
pub(crate) use reducing;

/// An open GPU device.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pipelines: Mutex<HashMap<(&'static str, &'static str), Pipeline>>,
    uniforms: Mutex<UniformRing>,
    pending: Mutex<Option<wgpu::CommandEncoder>>,
    error: Arc<Mutex<Option<String>>>,
    res: Arc<Resources>,
    bind_groups: Mutex<HashMap<BindKey, wgpu::BindGroup>>,
    profiler: Mutex<Option<Profiler>>,
    f16_weights: bool,
    subgroups: bool,
    matrix_tiles: bool,
    /// The device's storage-binding limit, read once: every dispatch checks against it.
    max_binding: u64,
}

impl std::fmt::Debug for Gpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Gpu({})", self.adapter.name)
    }
}

impl Gpu {
    /// Opens the best hardware adapter (discrete, then integrated, then virtual), or with
    /// `allow_software` also a CPU implementation such as llvmpipe.
    pub fn new(allow_software: bool) -> Result<Self, GpuError> {
        Self::open(allow_software, None)
    }

    /// [`Gpu::new`] with the storage-binding limit lowered to `bytes` (requested of the device,
    /// so the driver enforces it too): tensors past it take the split paths that a larger model
    /// takes on a real adapter.
    pub fn with_max_binding(allow_software: bool, bytes: u64) -> Result<Self, GpuError> {
        Self::open(allow_software, Some(bytes))
    }

    fn open(allow_software: bool, max_binding: Option<u64>) -> Result<Self, GpuError> {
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
        // Timestamps, f16 shaders, subgroups and matrix tiles are asked for where the adapter
        // has them (`--profile`, f16 weights, the reductions of `Reducing` kernels, the
        // cooperative-matrix GEMM).
        let wanted = adapter.features()
            & (wgpu::Features::TIMESTAMP_QUERY
                | wgpu::Features::SHADER_F16
                | wgpu::Features::SUBGROUP
                | wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX);
        let mut limits = adapter.limits();
        if let Some(bytes) = max_binding {
            limits.max_storage_buffer_binding_size =
                limits.max_storage_buffer_binding_size.min(bytes);
        }
        let desc = wgpu::DeviceDescriptor {
            label: Some("glam"),
            required_features: wanted,
            required_limits: limits,
            memory_hints: wgpu::MemoryHints::Performance,
            // SAFETY: the one experimental feature asked for, cooperative matrices, is used by
            // shaders/matmul_coop.wgsl alone, on tile shapes the adapter lists, and is checked
            // against the CPU by tests/gpu_ops.rs on the adapters that have it.
            experimental_features: unsafe { wgpu::ExperimentalFeatures::enabled() },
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
        let res = Arc::new(Resources {
            free: Mutex::default(),
            staging: Mutex::default(),
            settled: AtomicBool::new(false),
            released: Mutex::default(),
            reuse: !std::env::var("GLAM_GPU_NO_REUSE").is_ok_and(|v| v == "1"),
            buffers_created: AtomicU64::new(0),
            bytes_created: AtomicU64::new(0),
            bind_groups_created: AtomicU64::new(0),
        });
        let f16_weights = device.features().contains(wgpu::Features::SHADER_F16)
            && !std::env::var("GLAM_GPU_WEIGHTS").is_ok_and(|v| v == "f32");
        let mut gpu = Self {
            f16_weights,
            subgroups: false,
            matrix_tiles: false,
            max_binding: device.limits().max_storage_buffer_binding_size,
            device,
            queue,
            adapter: summary,
            pipelines: Mutex::default(),
            pending: Mutex::default(),
            error,
            res,
            bind_groups: Mutex::default(),
            profiler: Mutex::default(),
            uniforms: Mutex::new(uniforms),
        };
        let off = |var: &str| std::env::var(var).is_ok_and(|v| v == "0");
        gpu.set_subgroups(!off("GLAM_GPU_SUBGROUPS"));
        gpu.set_matrix_tiles(!off("GLAM_GPU_COOPMAT"));
        Ok(gpu)
    }

    fn check(&self) -> Result<(), GpuError> {
        match self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            Some(e) => Err(GpuError::Validation(e)),
            None => Ok(()),
        }
    }

    /// A resident buffer (weights, tables kept with a model), not returned to the pool.
    fn resident(&self, bytes: &[u8], len: usize) -> GpuBuffer {
        // Whole 16-byte words, so that kernels may read any buffer as vec4s (a binding may not
        // be empty either).
        let padded: Vec<u8>;
        let mut contents = bytes;
        if bytes.is_empty() || !bytes.len().is_multiple_of(VEC4) {
            let whole = bytes.len().max(1).next_multiple_of(VEC4);
            padded = bytes
                .iter()
                .copied()
                .chain(std::iter::repeat(0))
                .take(whole)
                .collect();
            contents = &padded;
        }
        self.res.created(contents.len() as u64);
        let buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            });
        GpuBuffer {
            buf,
            len,
            pooled: false,
            res: self.res.clone(),
        }
    }

    /// Uploads values that stay on the device as long as the returned buffer (weights).
    pub fn upload(&self, data: &[f32]) -> GpuBuffer {
        self.resident(bytemuck::cast_slice(data), data.len())
    }

    /// Uploads the values of one call (inputs, position tables) into a pooled buffer.
    pub fn input(&self, data: &[f32]) -> GpuBuffer {
        self.input_bytes(bytemuck::cast_slice(data), data.len())
    }

    /// [`Gpu::input`] for u32 values.
    pub fn input_u32(&self, data: &[u32]) -> GpuBuffer {
        self.input_bytes(bytemuck::cast_slice(data), data.len())
    }

    fn input_bytes(&self, bytes: &[u8], len: usize) -> GpuBuffer {
        let out = self.output(len);
        if !bytes.is_empty() {
            // A queue write lands before the next submission, and the pooled buffer may still
            // be used by commands recorded but not yet submitted: those go first.
            self.flush();
            self.queue.write_buffer(&out.buf, 0, bytes);
        }
        out
    }

    /// Submits what was recorded, without waiting.
    fn flush(&self) {
        // Submitted under the lock: recorded work is always either pending or submitted, which
        // is what lets `settle` reuse uniform slots.
        let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(encoder) = pending.take() {
            self.queue.submit([encoder.finish()]);
        }
    }

    /// What the device has made so far.
    pub fn stats(&self) -> GpuStats {
        GpuStats {
            buffers_created: self.res.buffers_created.load(Ordering::Relaxed),
            bytes_created: self.res.bytes_created.load(Ordering::Relaxed),
            bind_groups_created: self.res.bind_groups_created.load(Ordering::Relaxed),
            bind_groups_cached: self
                .bind_groups
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .len(),
        }
    }

    /// The largest buffer one binding may hold, in bytes.
    pub fn max_binding(&self) -> u64 {
        self.max_binding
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

    /// Whether `Reducing` kernels use subgroup operations: where the device has them, unless
    /// `GLAM_GPU_SUBGROUPS=0`.
    pub fn subgroups(&self) -> bool {
        self.subgroups
    }

    /// Turns the subgroup builds off (or back on where the device has them), so that both
    /// builds of each reducing kernel can be checked on one adapter.
    pub fn set_subgroups(&mut self, on: bool) {
        self.subgroups = on && self.device.features().contains(wgpu::Features::SUBGROUP);
    }

    /// Whether linear layers with f16 weights run on the matrix units
    /// (shaders/matmul_coop.wgsl): where the adapter has 16 x 16 x 16 f16 -> f32 tiles,
    /// subgroups of 32 and the subgroup builds are on, unless `GLAM_GPU_COOPMAT=0`.
    pub fn matrix_tiles(&self) -> bool {
        self.matrix_tiles && self.subgroups
    }

    /// Turns the matrix-unit GEMM off (or back on where the device has it), so that it can be
    /// timed and checked against the tiled kernel on one adapter.
    pub fn set_matrix_tiles(&mut self, on: bool) {
        self.matrix_tiles = on
            && self
                .device
                .features()
                .contains(wgpu::Features::EXPERIMENTAL_COOPERATIVE_MATRIX)
            && self.adapter.f16_matrix_tiles.contains(&(16, 16, 16))
            && self.adapter.subgroup_sizes == Some((32, 32));
    }

    /// The build of `kernel` this device runs.
    pub(crate) fn reducing(&self, kernel: Reducing) -> Shader {
        if self.subgroups {
            kernel.subgroup
        } else {
            kernel.workgroup
        }
    }

    /// f16 values (`len` of them), padded like every resident buffer to whole vec4s.
    pub fn upload_f16(&self, data: &[half::f16]) -> GpuBuffer {
        let halves: Vec<u16> = data.iter().map(|v| v.to_bits()).collect();
        self.resident(bytemuck::cast_slice(&halves), data.len())
    }

    pub fn upload_u32(&self, data: &[u32]) -> GpuBuffer {
        self.resident(bytemuck::cast_slice(data), data.len())
    }

    /// `data` followed by `guard` sentinel words that no op may touch: parity tests read them back
    /// with [`Gpu::download_all`] to catch out-of-bounds writes.
    pub fn upload_guarded(&self, data: &[f32], guard: usize) -> GpuBuffer {
        let mut all = data.to_vec();
        // Guard words up to a whole vec4, so that no padding follows them.
        let words = (data.len() + guard).next_multiple_of(VEC4 / 4);
        all.resize(words, GUARD_WORD);
        self.resident(bytemuck::cast_slice(&all), data.len())
    }

    /// A buffer for `len` values that a kernel will write in full; its contents are undefined.
    /// Taken from the pool when one of the size is free.
    pub fn output(&self, len: usize) -> GpuBuffer {
        let exact = ((len.max(1) * 4) as u64).next_multiple_of(VEC4 as u64);
        // Rounding up must not push a buffer that fits one binding past the limit.
        let size = match size_class(exact) {
            c if c > self.max_binding() && exact <= self.max_binding() => exact,
            c => c,
        };
        let buf = self.res.take(size).unwrap_or_else(|| {
            self.res.created(size);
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
            pooled: true,
            res: self.res.clone(),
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
        if let Some((n, b)) = buffers
            .iter()
            .find(|(_, b)| b.buf.size() > self.max_binding())
        {
            // Refused here with the sizes, rather than as a validation error from the driver.
            let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| {
                format!(
                    "op {} ({entry}): binding {n} is a tensor of {} values, over the device's storage-binding limit of {} bytes",
                    shader.name,
                    b.len,
                    self.max_binding()
                )
            });
            return;
        }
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
        // A call repeated with the same shapes gets the same buffers and uniform slots, so its
        // bind groups are made once.
        let key: BindKey = (
            shader.name,
            entry,
            offset,
            params.len() as u64,
            buffers.iter().map(|&(n, b)| (n, b.buf.clone())).collect(),
        );
        let mut groups_cache = self.bind_groups.lock().unwrap_or_else(|p| p.into_inner());
        self.forget_released(&mut groups_cache);
        if groups_cache.len() >= BIND_GROUPS_KEPT && !groups_cache.contains_key(&key) {
            groups_cache.clear();
        }
        let bind = groups_cache.entry(key).or_insert_with(|| {
            self.res.bind_groups_created.fetch_add(1, Ordering::Relaxed);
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
            self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout,
                entries: &entries,
            })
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
        pass.set_bind_group(0, &*bind, &[]);
        pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
    }

    /// Drops the cached bind groups of buffers released outside the pool, which would otherwise
    /// keep them alive.
    // A wgpu buffer hashes and compares by its id, which never changes.
    #[allow(clippy::mutable_key_type)]
    fn forget_released(&self, cache: &mut HashMap<BindKey, wgpu::BindGroup>) {
        let mut released = self.res.released.lock().unwrap_or_else(|p| p.into_inner());
        if !released.is_empty() {
            let gone: std::collections::HashSet<wgpu::Buffer> = released.drain(..).collect();
            cache.retain(|k, _| !k.4.iter().any(|(_, b)| gone.contains(b)));
        }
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
        self.flush();
        self.settle()
    }

    /// Waits for everything submitted; the uniform ring starts over if nothing is recorded.
    fn settle(&self) -> Result<(), GpuError> {
        {
            // Slots are free again once every dispatch that used one was submitted (the queue
            // orders later writes after those): not while another thread has work recorded.
            let pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
            if pending.is_none() {
                self.uniforms.lock().unwrap_or_else(|p| p.into_inner()).next = 0;
            }
        }
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        self.res.settled.store(true, Ordering::Relaxed);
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
        let pooled = self
            .res
            .staging
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get_mut(&bytes)
            .and_then(Vec::pop);
        let staging = pooled.unwrap_or_else(|| {
            self.res.created(bytes);
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        {
            let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
            let mut encoder = pending
                .take()
                .unwrap_or_else(|| self.device.create_command_encoder(&Default::default()));
            encoder.copy_buffer_to_buffer(&buf.buf, 0, &staging, 0, bytes);
            self.queue.submit([encoder.finish()]);
        }
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.settle()?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let values = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| GpuError::Readback(e.to_string()))?;
            bytemuck::cast_slice::<u8, f32>(&view).to_vec()
        };
        staging.unmap();
        if self.res.reuse {
            let mut pool = self.res.staging.lock().unwrap_or_else(|p| p.into_inner());
            pool.entry(bytes).or_default().push(staging);
        }
        Ok(values)
    }
}

/// Pooled buffers come in sizes of four steps per power of two, so that the many lengths of a
/// context that grows (a navigation episode) share a few dozen buffers at most 25% larger than
/// asked for. Kernels take their lengths from their parameters, never from the binding.
fn size_class(bytes: u64) -> u64 {
    if bytes <= 256 {
        return 256;
    }
    let step = 1u64 << (63 - bytes.leading_zeros() - 2);
    bytes.div_ceil(step) * step
}

/// Bytes of a vec4 of f32: every buffer's size is a multiple of it.
const VEC4: usize = 16;

/// The value of guard words (a NaN payload no kernel produces).
pub const GUARD_WORD: f32 = f32::from_bits(0x7fc0_1234);

/// Workgroups for `n` items of `per_group` each, folded into (x, y) under the 65535 limit.
pub(crate) fn groups_1d(n: usize, per_group: usize) -> [u32; 3] {
    let g = n.div_ceil(per_group).max(1) as u32;
    [g.min(65535), g.div_ceil(65535), 1]
}
