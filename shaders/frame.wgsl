// Per-frame uniforms shared by every pass. Prepended to each pass's shader source at load time
// (WGSL has no #include). Mirrors `render::context::FrameUniforms`.

struct FrameUniforms {
    view_proj: mat4x4<f32>,
    // xyz: world-space camera position; w: unused.
    camera_position: vec4<f32>,
    // xyz: world-space camera right axis (for billboards); w: unused.
    camera_right: vec4<f32>,
    // xyz: world-space camera up axis (for billboards); w: unused.
    camera_up: vec4<f32>,
    // xyz: unit direction from the surface *towards* the sun; w: sun intensity.
    sun_direction: vec4<f32>,
    // Hemisphere light: linear sky colour (rgb) and intensity (a).
    sky_color: vec4<f32>,
    // Hemisphere light: linear bounce colour from the ground (rgb) and intensity (a).
    bounce_color: vec4<f32>,
    // Linear background colour (rgb) the ground fades into.
    background_color: vec4<f32>,
    // x: 1.0 when the colour target is not an sRGB format (the shader then encodes),
    // y: ground height (world y), z: number of shadow occluders, w: unused.
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> frame: FrameUniforms;

fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let cutoff = c < vec3<f32>(0.0031308);
    let lower = c * 12.92;
    let higher = 1.055 * pow(max(c, vec3<f32>(0.0)), vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(higher, lower, cutoff);
}

// Final write: the render target is either an *Srgb format (hardware encodes) or a plain UNORM
// one (a browser canvas), in which case we encode here.
fn output_color(linear: vec3<f32>, alpha: f32) -> vec4<f32> {
    if (frame.params.x > 0.5) {
        return vec4<f32>(linear_to_srgb(linear), alpha);
    }
    return vec4<f32>(linear, alpha);
}

// Hemisphere ambient + one directional sun + a faint Blinn-Phong highlight.
fn shade_surface(albedo: vec3<f32>, normal_in: vec3<f32>, world_position: vec3<f32>) -> vec3<f32> {
    var n = normalize(normal_in);
    let to_eye = normalize(frame.camera_position.xyz - world_position);
    // Two-sided lighting: thin part meshes (doors) are seen from both sides.
    if (dot(n, to_eye) < 0.0) {
        n = -n;
    }
    let l = normalize(frame.sun_direction.xyz);
    let hemi_t = 0.5 + 0.5 * n.y;
    let ambient = mix(frame.bounce_color.rgb * frame.bounce_color.a, frame.sky_color.rgb * frame.sky_color.a, hemi_t);
    let diffuse = max(dot(n, l), 0.0) * frame.sun_direction.w;
    let h = normalize(l + to_eye);
    let specular = pow(max(dot(n, h), 0.0), 48.0) * 0.12 * frame.sun_direction.w;
    // Cheap rim term so silhouettes read against the background.
    let rim = pow(1.0 - max(dot(n, to_eye), 0.0), 3.0) * 0.08;
    return albedo * (ambient + vec3<f32>(diffuse)) + vec3<f32>(specular + rim);
}
