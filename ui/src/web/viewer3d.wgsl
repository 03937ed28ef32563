// Beeline 3D viewer: coloured lines and triangles under one view-projection matrix.
// WebGL2-compatible: one uniform buffer, no storage buffers, no compute.

struct Uniforms {
    view_proj: mat4x4<f32>,
};

@group(0) @binding(0) var<uniform> u: Uniforms;

struct VertexOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_main(@location(0) p: vec3<f32>, @location(1) c: vec4<f32>) -> VertexOut {
    var out: VertexOut;
    out.position = u.view_proj * vec4<f32>(p, 1.0);
    out.color = c;
    return out;
}

@fragment
fn fs_main(v: VertexOut) -> @location(0) vec4<f32> {
    return v.color;
}
