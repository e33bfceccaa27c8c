//! Headless offscreen rasterisation with wgpu (GL on Mesa's llvmpipe, or Vulkan where present).
//!
//! The GPU side is deliberately minimal: vertices arrive already in clip space with their
//! shaded colour (the CPU transforms and lights a few thousand triangles per view faster than a
//! uniform round trip costs on llvmpipe), so there are no bind groups; the fragment shader adds
//! only the lamp's highlight on glossy surfaces, which varies across a flat facet with the
//! direction it is seen from (everything it needs travels with the vertex); a 32-bit depth
//! buffer resolves visibility; the RGBA8 target is read back with rows padded to
//! `COPY_BYTES_PER_ROW_ALIGNMENT`. The target clips at full scale: a highlight brighter than
//! 255 grey levels is recorded at 255 before the lens's vignetting and the room light's
//! flicker (a real sensor clips after both).

use image::RgbImage;

use crate::error::{Error, Result};

/// One vertex for the rasteriser: clip-space position, the shaded colour without highlights,
/// and what the fragment shader needs for the lamp's highlight on a glossy surface.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ClipVertex {
    /// Homogeneous clip coordinates (wgpu: x, y in [−w, w], z in [0, w]).
    pub clip: [f32; 4],
    /// Linear RGB, 0..1 (1 = 255 grey levels): ambient and diffuse light, or emission.
    pub rgb: [f32; 4],
    /// Camera-frame position (m) and, in `w`, the surface's GGX α (0: no highlight).
    pub eye: [f32; 4],
    /// Camera-frame unit normal of the facet and, in `w`, its Fresnel reflectance at normal
    /// incidence.
    pub normal: [f32; 4],
    /// Camera-frame unit direction towards the lamp and, in `w`, the lamp's irradiance (the
    /// colour scale of `rgb`: 1 = 255 grey levels from a white Lambertian surface facing it,
    /// times π).
    pub lamp: [f32; 4],
}

/// The glossy pipeline's fragment shader (`fs`) adds, per pixel, the lamp's Cook–Torrance
/// highlight (GGX normal distribution, height-correlated Smith visibility, Schlick Fresnel) to
/// the vertex colour: `D(h) V(l, v) F(v·h) (n·l) E`. Two-sided: the normal is turned towards
/// the viewer. Triangles without a highlight go through the matte pair (`vs_matte`,
/// `fs_matte`), which interpolates the colour alone: the same pixels at a fraction of
/// llvmpipe's cost per fragment (four varyings fewer). The clear pair (`vs_clear`,
/// `fs_clear`) draws the background (a flat colour at the far depth) over the scissored
/// rectangle only.
const SHADER: &str = r#"
struct VOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) rgb: vec4<f32>,
    @location(1) eye: vec4<f32>,
    @location(2) normal: vec4<f32>,
    @location(3) lamp: vec4<f32>,
};
@vertex fn vs(@location(0) clip: vec4<f32>, @location(1) rgb: vec4<f32>,
              @location(2) eye: vec4<f32>, @location(3) normal: vec4<f32>,
              @location(4) lamp: vec4<f32>) -> VOut {
    var o: VOut;
    o.pos = clip; o.rgb = rgb; o.eye = eye; o.normal = normal; o.lamp = lamp;
    return o;
}
struct MatteOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) rgb: vec4<f32>,
};
@vertex fn vs_matte(@location(0) clip: vec4<f32>, @location(1) rgb: vec4<f32>) -> MatteOut {
    var o: MatteOut;
    o.pos = clip; o.rgb = rgb;
    return o;
}
@fragment fn fs_matte(i: MatteOut) -> @location(0) vec4<f32> {
    return vec4<f32>(i.rgb.rgb, 1.0);
}
struct ClearOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) @interpolate(flat) rgb: vec4<f32>,
};
@vertex fn vs_clear(@location(0) clip: vec4<f32>, @location(1) rgb: vec4<f32>) -> ClearOut {
    var o: ClearOut;
    o.pos = clip; o.rgb = rgb;
    return o;
}
@fragment fn fs_clear(i: ClearOut) -> @location(0) vec4<f32> {
    return vec4<f32>(i.rgb.rgb, 1.0);
}
@fragment fn fs(i: VOut) -> @location(0) vec4<f32> {
    var c = i.rgb.rgb;
    let a = i.eye.w;
    if (a > 0.0 && i.lamp.w > 0.0) {
        let v = normalize(-i.eye.xyz);
        var n = normalize(i.normal.xyz);
        if (dot(n, v) < 0.0) { n = -n; }
        let l = normalize(i.lamp.xyz);
        let nl = dot(n, l);
        let nv = dot(n, v);
        if (nl > 0.0 && nv > 0.0) {
            let h = normalize(l + v);
            let nh = max(dot(n, h), 0.0);
            let a2 = a * a;
            let q = nh * nh * (a2 - 1.0) + 1.0;
            let d = a2 / (3.14159265 * q * q);
            let vis = 0.5 / (nl * sqrt(nv * nv * (1.0 - a2) + a2)
                           + nv * sqrt(nl * nl * (1.0 - a2) + a2));
            let f0 = i.normal.w;
            let f = f0 + (1.0 - f0) * pow(1.0 - max(dot(v, h), 0.0), 5.0);
            c = c + vec3<f32>(d * vis * f * nl * i.lamp.w);
        }
    }
    return vec4<f32>(c, 1.0);
}
"#;

/// Whether the glossy shader would add a highlight to vertex `v` (its condition, as in `fs`).
fn has_highlight(v: &ClipVertex) -> bool {
    v.eye[3] > 0.0 && v.lamp[3] > 0.0
}

/// One triangle over the whole target (its corners at clip (−1, −1), (3, −1), (−1, 3)) at the
/// far depth (z = w = 1: depth 1), of the uniform `background` colour (linear RGB, 0..1).
fn background_triangle(background: [f32; 3]) -> [ClipVertex; 3] {
    let [r, g, b] = background;
    [[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]].map(|[x, y]| ClipVertex {
        clip: [x, y, 1.0, 1.0],
        rgb: [r, g, b, 1.0],
        eye: [0.0; 4],
        normal: [0.0; 4],
        lamp: [0.0; 4],
    })
}

/// The vertex ranges of consecutive triangles that all have a highlight or all lack one, in
/// order, with which.
fn highlight_runs(vertices: &[ClipVertex]) -> Vec<(std::ops::Range<u32>, bool)> {
    let mut runs: Vec<(std::ops::Range<u32>, bool)> = Vec::new();
    for (t, tri) in vertices.chunks(3).enumerate() {
        let shiny = has_highlight(&tri[0]);
        let (start, end) = (3 * t as u32, (3 * t + tri.len()) as u32);
        match runs.last_mut() {
            Some((r, s)) if *s == shiny => r.end = end,
            _ => runs.push((start..end, shiny)),
        }
    }
    runs
}

/// An offscreen render target of fixed size and the device that draws into it.
pub struct OffscreenRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// Triangles with a highlight (the full shader).
    glossy: wgpu::RenderPipeline,
    /// Triangles without one (colour only).
    matte: wgpu::RenderPipeline,
    /// The background: one triangle over the whole target at the far depth, drawn first
    /// (depth test off, depth written), which clears the scissored rectangle alone.
    clear: wgpu::RenderPipeline,
    target: wgpu::Texture,
    /// The multisampled colour target, resolved into `target` after each draw (None for one
    /// sample a pixel).
    msaa: Option<wgpu::Texture>,
    depth: wgpu::Texture,
    readback: wgpu::Buffer,
    width: u32,
    height: u32,
    /// The adapter's description, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Gl)`.
    pub adapter_name: String,
}

impl std::fmt::Debug for OffscreenRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OffscreenRenderer")
            .field("adapter", &self.adapter_name)
            .field("size", &(self.width, self.height))
            .finish()
    }
}

/// The samples a render pixel the renderer takes: 1, or 4 for 4× multisampling (the counts
/// every WebGPU adapter supports for its colour and depth formats).
pub const RENDER_SAMPLE_COUNTS: [u32; 2] = [1, 4];

impl OffscreenRenderer {
    /// Opens a graphics adapter (any, software included) and a `width × height` target.
    /// Without one, the error says so and names the way out (the analytic sensor).
    pub fn new(width: u32, height: u32) -> Result<Self> {
        Self::with_samples(width, height, 1)
    }

    /// As [`OffscreenRenderer::new`], with `samples` coverage samples a pixel (1, or 4 for
    /// 4× multisampling: each pixel's colour is the share of its area each triangle covers,
    /// to a quarter, instead of the triangle at its centre).
    pub fn with_samples(width: u32, height: u32, samples: u32) -> Result<Self> {
        Self::with_options(
            width,
            height,
            wgpu::Backends::GL | wgpu::Backends::VULKAN,
            samples,
        )
    }

    /// As [`OffscreenRenderer::new`], with a choice of wgpu backends.
    pub fn with_backends(width: u32, height: u32, backends: wgpu::Backends) -> Result<Self> {
        Self::with_options(width, height, backends, 1)
    }

    /// The renderer with a choice of wgpu backends and of samples a pixel (one of
    /// [`RENDER_SAMPLE_COUNTS`]).
    fn with_options(
        width: u32,
        height: u32,
        backends: wgpu::Backends,
        samples: u32,
    ) -> Result<Self> {
        let no_adapter = |why: String| Error::NoGraphicsAdapter(why);
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(Error::InvalidArgument {
                name: "render size".into(),
                message: format!("{width}×{height} is outside 1..8192"),
            });
        }
        if !RENDER_SAMPLE_COUNTS.contains(&samples) {
            return Err(Error::InvalidArgument {
                name: "render samples".into(),
                message: format!("{samples} samples a pixel: 1 or 4"),
            });
        }
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::default(),
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|e| no_adapter(e.to_string()))?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({:?})", info.name, info.backend);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("teachless"),
            required_features: wgpu::Features::empty(),
            required_limits:
                wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| no_adapter(format!("{adapter_name}: {e}")))?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pass-through"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[],
            immediate_size: 0,
        });
        let pipeline = |vs: &str, fs: &str, depth_compare: wgpu::CompareFunction| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(fs),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<ClipVertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &wgpu::vertex_attr_array![
                            0 => Float32x4, 1 => Float32x4, 2 => Float32x4, 3 => Float32x4,
                            4 => Float32x4
                        ],
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: wgpu::TextureFormat::Depth32Float,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(depth_compare),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    ..Default::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: wgpu::TextureFormat::Rgba8Unorm,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let less = wgpu::CompareFunction::Less;
        let (glossy, matte) = (
            pipeline("vs", "fs", less),
            pipeline("vs_matte", "fs_matte", less),
        );
        let clear = pipeline("vs_clear", "fs_clear", wgpu::CompareFunction::Always);
        let extent = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |format, usage, sample_count| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: extent,
                mip_level_count: 1,
                sample_count,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let target = texture(
            wgpu::TextureFormat::Rgba8Unorm,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            1,
        );
        let msaa = (samples > 1).then(|| {
            texture(
                wgpu::TextureFormat::Rgba8Unorm,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                samples,
            )
        });
        let depth = texture(
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            samples,
        );
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded_row = (4 * width).div_ceil(align) * align;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (padded_row * height) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Ok(OffscreenRenderer {
            device,
            queue,
            glossy,
            matte,
            clear,
            target,
            msaa,
            depth,
            readback,
            width,
            height,
            adapter_name,
        })
    }

    /// Target size (px).
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Draws triangles (three vertices each) over a uniform background (linear RGB 0..1) and
    /// reads the image back as 8-bit RGB.
    pub fn render(&self, vertices: &[ClipVertex], background: [f32; 3]) -> Result<RgbImage> {
        self.render_region(vertices, background, (0, 0, self.width, self.height))
    }

    /// As [`OffscreenRenderer::render`], but only the rectangle `(x, y, w, h)` (px) is drawn
    /// and read back (a scissored draw: far cheaper when little changes, as when the LED
    /// lights). The rectangle is clipped to the target; the image has its size.
    pub fn render_region(
        &self,
        vertices: &[ClipVertex],
        background: [f32; 3],
        rect: (u32, u32, u32, u32),
    ) -> Result<RgbImage> {
        let x = rect.0.min(self.width - 1);
        let y = rect.1.min(self.height - 1);
        let rw = rect.2.min(self.width - x).max(1);
        let rh = rect.3.min(self.height - y).max(1);
        use wgpu::util::DeviceExt;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded_row = (4 * rw).div_ceil(align) * align;
        let gpu_err =
            |what: &str, e: String| Error::NoGraphicsAdapter(format!("{} failed: {e}", what));
        let buffer = |label: &str, v: &[ClipVertex]| {
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: bytemuck::cast_slice(v),
                    usage: wgpu::BufferUsages::VERTEX,
                })
        };
        let bg_buf = buffer("background", &background_triangle(background));
        let vbuf = (!vertices.is_empty()).then(|| buffer("vertices", vertices));
        let tview = self.target.create_view(&Default::default());
        let mview = self
            .msaa
            .as_ref()
            .map(|t| t.create_view(&Default::default()));
        let dview = self.depth.create_view(&Default::default());
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: mview.as_ref().unwrap_or(&tview),
                    depth_slice: None,
                    resolve_target: mview.as_ref().map(|_| &tview),
                    // Not cleared: the background triangle clears the scissored rectangle,
                    // and a clear of the whole target (four samples a pixel, and the depth)
                    // was most of llvmpipe's time when little is drawn again.
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &dview,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_scissor_rect(x, y, rw, rh);
            pass.set_vertex_buffer(0, bg_buf.slice(..));
            pass.set_pipeline(&self.clear);
            pass.draw(0..3, 0..1);
            if let Some(vb) = &vbuf {
                pass.set_vertex_buffer(0, vb.slice(..));
                // Runs of triangles in their given order (so that ties in depth resolve as
                // in one draw), each through the pipeline its highlight needs.
                for (range, shiny) in highlight_runs(vertices) {
                    pass.set_pipeline(if shiny { &self.glossy } else { &self.matte });
                    pass.draw(range, 0..1);
                }
            }
        }
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.target,
                mip_level: 0,
                origin: wgpu::Origin3d { x, y, z: 0 },
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row),
                    rows_per_image: Some(rh),
                },
            },
            wgpu::Extent3d {
                width: rw,
                height: rh,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let slice = self.readback.slice(..(padded_row * rh) as u64);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| gpu_err("GPU wait", e.to_string()))?;
        rx.recv()
            .map_err(|e| gpu_err("readback", e.to_string()))?
            .map_err(|e| gpu_err("readback", e.to_string()))?;
        let mut rgb = Vec::with_capacity((3 * rw * rh) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| gpu_err("readback", e.to_string()))?;
            for row in data.chunks_exact(padded_row as usize).take(rh as usize) {
                for px in row[..4 * rw as usize].chunks_exact(4) {
                    rgb.extend_from_slice(&px[..3]);
                }
            }
        }
        let img = RgbImage::from_raw(rw, rh, rgb).expect("3 bytes per pixel");
        self.readback.unmap();
        Ok(img)
    }
}
