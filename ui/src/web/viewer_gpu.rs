//! The viewer's GPU side: one WGSL shader, a line and a triangle pipeline sharing one uniform
//! (the view-projection matrix), and the paint callback that uploads a frame's vertices and draws
//! them in three ranges. WebGL2-compatible: no storage buffers, no compute, no depth buffer.

use std::sync::Arc;

use eframe::egui;
use eframe::egui_wgpu::{self, wgpu};

/// A column-major 4×4 matrix (the view-projection uniform).
pub type Mat4 = nalgebra::Matrix4<f32>;

/// One vertex: position in 𝒩 (m) and RGBA colour.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position, m.
    pub p: [f32; 3],
    /// RGBA colour.
    pub c: [f32; 4],
}

const ATTRIBUTES: [wgpu::VertexAttribute; 2] =
    wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];

/// The pipelines and buffers, created once in the renderer's callback resources.
struct Gpu {
    lines: wgpu::RenderPipeline,
    triangles: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    capacity: usize,
}

/// Creates the pipelines and stores them in `rs`'s callback resources.
pub fn install(rs: &egui_wgpu::RenderState) {
    let gpu = create_gpu(rs);
    rs.renderer.write().callback_resources.insert(gpu);
}

fn create_gpu(rs: &egui_wgpu::RenderState) -> Gpu {
    let device = &rs.device;
    let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("beeline viewer"),
        source: wgpu::ShaderSource::Wgsl(include_str!("viewer3d.wgsl").into()),
    });
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("beeline viewer uniforms"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("beeline viewer"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = |topology, label| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &ATTRIBUTES,
                })],
            },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: rs.target_format,
                    blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: wgpu::PrimitiveState {
                topology,
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            multiview_mask: None,
            cache: None,
        })
    };
    let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("beeline viewer uniforms"),
        size: 64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("beeline viewer"),
        layout: &layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: uniforms.as_entire_binding(),
        }],
    });
    let capacity = 16_384;
    Gpu {
        lines: pipeline(wgpu::PrimitiveTopology::LineList, "beeline viewer lines"),
        triangles: pipeline(
            wgpu::PrimitiveTopology::TriangleList,
            "beeline viewer triangles",
        ),
        uniforms,
        bind_group,
        vertices: vertex_buffer(device, capacity),
        capacity,
    }
}

fn vertex_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("beeline viewer vertices"),
        size: (capacity * std::mem::size_of::<Vertex>()) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// One frame's draw: back lines, triangles, front lines (arrows), in one vertex upload.
pub struct Frame {
    /// View-projection matrix.
    pub view_proj: Mat4,
    /// Every vertex of the frame.
    pub vertices: Arc<Vec<Vertex>>,
    /// Lines drawn first (grid, box, paths, trail).
    pub back: std::ops::Range<u32>,
    /// Triangles (the robot, sorted back to front).
    pub tris: std::ops::Range<u32>,
    /// Lines drawn last (arrows).
    pub front: std::ops::Range<u32>,
}

impl egui_wgpu::CallbackTrait for Frame {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(gpu) = resources.get_mut::<Gpu>() {
            if self.vertices.len() > gpu.capacity {
                gpu.capacity = self.vertices.len().next_power_of_two();
                gpu.vertices = vertex_buffer(device, gpu.capacity);
            }
            queue.write_buffer(
                &gpu.uniforms,
                0,
                bytemuck::cast_slice(self.view_proj.as_slice()),
            );
            if !self.vertices.is_empty() {
                queue.write_buffer(&gpu.vertices, 0, bytemuck::cast_slice(&self.vertices));
            }
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(gpu) = resources.get::<Gpu>() else {
            return;
        };
        if self.vertices.is_empty() {
            return;
        }
        pass.set_bind_group(0, &gpu.bind_group, &[]);
        pass.set_vertex_buffer(0, gpu.vertices.slice(..));
        for (pipeline, range) in [
            (&gpu.lines, &self.back),
            (&gpu.triangles, &self.tris),
            (&gpu.lines, &self.front),
        ] {
            if !range.is_empty() {
                pass.set_pipeline(pipeline);
                pass.draw(range.clone(), 0..1);
            }
        }
    }
}
