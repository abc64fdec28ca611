// Camera-facing disc sprites, one instanced quad per point (BPS basis points coloured by
// distance). Mirrors `render::points::PointInstance`. `frame.wgsl` is prepended.

struct InstanceInput {
    @location(0) position: vec3<f32>,
    // Diameter in metres.
    @location(1) size: f32,
    // Linear RGBA.
    @location(2) color: vec4<f32>,
};

struct VertexOutput {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) corner: vec2<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vertex_index: u32, instance: InstanceInput) -> VertexOutput {
    // Two triangles: (0,1,2) (2,1,3) over corners (-1,-1) (1,-1) (-1,1) (1,1).
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(-1.0, 1.0),
        vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
    );
    let c = corners[vertex_index % 6u];
    let radius = 0.5 * instance.size;
    let world = instance.position
        + frame.camera_right.xyz * (c.x * radius)
        + frame.camera_up.xyz * (c.y * radius);
    var out: VertexOutput;
    out.clip_position = frame.view_proj * vec4<f32>(world, 1.0);
    out.corner = c;
    out.color = instance.color;
    return out;
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let r2 = dot(in.corner, in.corner);
    if (r2 > 1.0) {
        discard;
    }
    // Shade the disc like a small sphere facing the camera so clusters read in depth.
    let facing = sqrt(1.0 - r2);
    let light = 0.55 + 0.45 * facing;
    let edge = smoothstep(1.0, 0.8, r2);
    return output_color(in.color.rgb * light * (0.75 + 0.25 * edge), in.color.a);
}
