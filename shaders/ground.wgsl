// Ground plane with soft contact shadows: analytic sphere occlusion (ambient) and sphere soft
// shadows along the sun direction, from a small set of occluder spheres that approximate the body
// and the object. Mirrors `render::ground::GroundUniforms`. `frame.wgsl` is prepended.

const MAX_OCCLUDERS: u32 = 64u;

struct GroundUniforms {
    // xy: world xz centre of the ground disc, z: radius (m), w: grid spacing (m; 0 = no grid).
    extent: vec4<f32>,
    // Linear ground albedo (rgb) and opacity (a).
    color: vec4<f32>,
    // Occluder spheres: xyz centre, w radius (world space). `frame.params.z` of them are valid.
    occluders: array<vec4<f32>, 64>,
};

@group(1) @binding(0) var<uniform> ground: GroundUniforms;

struct VertexOutput {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) world_position: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vertex_index: u32) -> VertexOutput {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(-1.0, 1.0),
        vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
    );
    let c = corners[vertex_index % 6u];
    let world = vec3<f32>(
        ground.extent.x + c.x * ground.extent.z,
        frame.params.y,
        ground.extent.y + c.y * ground.extent.z,
    );
    var out: VertexOutput;
    out.clip_position = frame.view_proj * vec4<f32>(world, 1.0);
    out.world_position = world;
    return out;
}

// Inigo Quilez, "sphere ambient occlusion" (approximate form).
fn sphere_occlusion(p: vec3<f32>, n: vec3<f32>, sphere: vec4<f32>) -> f32 {
    let r = sphere.xyz - p;
    let l = max(length(r), 1e-4);
    return clamp(dot(n, r) * (sphere.w * sphere.w) / (l * l * l), 0.0, 1.0);
}

// Inigo Quilez, "sphere soft shadow" (cheap form); k controls the penumbra width.
fn sphere_soft_shadow(ro: vec3<f32>, rd: vec3<f32>, sphere: vec4<f32>, k: f32) -> f32 {
    let oc = ro - sphere.xyz;
    let b = dot(oc, rd);
    let c = dot(oc, oc) - sphere.w * sphere.w;
    let h = b * b - c;
    if (b > 0.0) {
        return 1.0;
    }
    return smoothstep(0.0, 1.0, h * k / b);
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let p = in.world_position;
    let n = vec3<f32>(0.0, 1.0, 0.0);
    let l = normalize(frame.sun_direction.xyz);
    let count = min(u32(frame.params.z), MAX_OCCLUDERS);
    var ao = 1.0;
    var shadow = 1.0;
    for (var i = 0u; i < count; i = i + 1u) {
        let s = ground.occluders[i];
        ao = ao * (1.0 - 0.85 * sphere_occlusion(p, n, s));
        shadow = shadow * mix(0.35, 1.0, sphere_soft_shadow(p, l, s, 4.0));
    }

    var albedo = ground.color.rgb;
    let spacing = ground.extent.w;
    if (spacing > 0.0) {
        // Anti-aliased grid lines.
        let g = p.xz / spacing;
        let fw = max(fwidth(g), vec2<f32>(1e-4));
        let d = abs(fract(g - 0.5) - 0.5) / fw;
        let line = 1.0 - clamp(min(d.x, d.y), 0.0, 1.0);
        albedo = mix(albedo, albedo * 0.82, line * 0.6);
    }

    let ambient = mix(frame.bounce_color.rgb * frame.bounce_color.a, frame.sky_color.rgb * frame.sky_color.a, 1.0);
    let diffuse = max(dot(n, l), 0.0) * frame.sun_direction.w * shadow;
    var rgb = albedo * (ambient * ao + vec3<f32>(diffuse) * mix(0.6, 1.0, ao));

    // Fade into the background towards the rim of the disc.
    let r = length(p.xz - ground.extent.xy) / max(ground.extent.z, 1e-3);
    let fade = smoothstep(1.0, 0.6, r);
    rgb = mix(frame.background_color.rgb, rgb, fade * ground.color.a);
    return output_color(rgb, 1.0);
}
