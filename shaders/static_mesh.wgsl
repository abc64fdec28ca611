// Rigid meshes (object base, movable parts) with one model matrix per draw. Mirrors
// `render::static_mesh::StaticMeshUniforms` and `render::static_mesh::StaticVertex`.
// `frame.wgsl` is prepended.

struct StaticMeshUniforms {
    world_from_mesh: mat4x4<f32>,
    // Inverse transpose of world_from_mesh (columns 0..2 used).
    normal_from_mesh: mat4x4<f32>,
    // Linear RGBA albedo.
    color: vec4<f32>,
};

@group(1) @binding(0) var<uniform> mesh: StaticMeshUniforms;

struct VertexInput {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

struct VertexOutput {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) world_position: vec3<f32>,
    @location(1) world_normal: vec3<f32>,
};

@vertex
fn vs_main(in: VertexInput) -> VertexOutput {
    let world = mesh.world_from_mesh * vec4<f32>(in.position, 1.0);
    var out: VertexOutput;
    out.clip_position = frame.view_proj * world;
    out.world_position = world.xyz;
    out.world_normal = (mesh.normal_from_mesh * vec4<f32>(in.normal, 0.0)).xyz;
    return out;
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let rgb = shade_surface(mesh.color.rgb, in.world_normal, in.world_position);
    return output_color(rgb, mesh.color.a);
}
