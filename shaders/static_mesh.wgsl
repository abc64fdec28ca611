// Rigid meshes (object base, movable parts) with one model matrix per draw. Mirrors
// `render::static_mesh::StaticMeshUniforms` and `render::static_mesh::StaticVertex`.
// `frame.wgsl` is prepended.

struct StaticMeshUniforms {
    world_from_mesh: mat4x4<f32>,
    // Inverse transpose of world_from_mesh (columns 0..2 used).
    normal_from_mesh: mat4x4<f32>,
    // Linear RGBA albedo.
    color: vec4<f32>,
    // The contact heatmap: x = number of heat points in use, y = the radius (m) at which a
    // point's glow fades to nothing, z = 1 to paint it (0 = plain albedo; no points = all cold).
    heat: vec4<f32>,
    // World-space heat points (a frame's hand effectors, or a clip's contact spots): xyz, and
    // w the most the point glows (its weight).
    heat_points: array<vec4<f32>, 64>,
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

// A point's weight on the point, falling linearly to 0 at the radius; the hottest point wins.
// Per fragment, so a large flat face (a door is two triangles) still shows a sharp spot under
// a fingertip.
fn heat_at(p: vec3<f32>) -> f32 {
    var h = 0.0;
    let n = u32(mesh.heat.x);
    let radius = max(mesh.heat.y, 1.0e-4);
    for (var i = 0u; i < n; i = i + 1u) {
        let q = mesh.heat_points[i];
        h = max(h, q.w * (1.0 - distance(p, q.xyz) / radius));
    }
    return clamp(h, 0.0, 1.0);
}

// Cold (dark blue) → red → yellow-white: the part is painted entirely, so "no glow" reads as
// "no hand near", not as the part's own colour.
fn heat_color(h: f32) -> vec3<f32> {
    let cold = vec3<f32>(0.035, 0.05, 0.20);
    let warm = vec3<f32>(0.85, 0.08, 0.02);
    let hot = vec3<f32>(1.0, 0.85, 0.35);
    let t = h * h;
    if (t < 0.5) {
        return mix(cold, warm, t * 2.0);
    }
    return mix(warm, hot, t * 2.0 - 1.0);
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    var albedo = mesh.color.rgb;
    if (mesh.heat.z > 0.5) {
        albedo = heat_color(heat_at(in.world_position));
    }
    let rgb = shade_surface(albedo, in.world_normal, in.world_position);
    return output_color(rgb, mesh.color.a);
}
