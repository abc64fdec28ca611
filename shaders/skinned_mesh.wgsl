// Linear blend skinning on the GPU. Mirrors `render::skinned_mesh::SkinnedMeshUniforms` and
// `render::skinned_mesh::SkinnedVertex`. `frame.wgsl` is prepended.

const MAX_JOINTS: u32 = 64u;

struct SkinnedMeshUniforms {
    // Linear RGBA albedo.
    color: vec4<f32>,
    // x: number of valid joint matrices.
    counts: vec4<u32>,
    // world_from_joint × joint_from_bind, one per joint.
    world_from_bind: array<mat4x4<f32>, 64>,
};

@group(1) @binding(0) var<uniform> skin: SkinnedMeshUniforms;

struct VertexInput {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) joints: vec4<u32>,
    @location(3) weights: vec4<f32>,
};

struct VertexOutput {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) world_position: vec3<f32>,
    @location(1) world_normal: vec3<f32>,
};

fn joint_matrix(j: u32) -> mat4x4<f32> {
    let count = min(skin.counts.x, MAX_JOINTS);
    if (j >= count) {
        return mat4x4<f32>(
            vec4<f32>(1.0, 0.0, 0.0, 0.0),
            vec4<f32>(0.0, 1.0, 0.0, 0.0),
            vec4<f32>(0.0, 0.0, 1.0, 0.0),
            vec4<f32>(0.0, 0.0, 0.0, 1.0),
        );
    }
    return skin.world_from_bind[j];
}

@vertex
fn vs_main(in: VertexInput) -> VertexOutput {
    var w = max(in.weights, vec4<f32>(0.0));
    let total = w.x + w.y + w.z + w.w;
    if (total > 1e-6) {
        w = w / total;
    } else {
        w = vec4<f32>(1.0, 0.0, 0.0, 0.0);
    }
    let m = joint_matrix(in.joints.x) * w.x
          + joint_matrix(in.joints.y) * w.y
          + joint_matrix(in.joints.z) * w.z
          + joint_matrix(in.joints.w) * w.w;
    let world = m * vec4<f32>(in.position, 1.0);
    // Skinning matrices are rigid (+ uniform scale), so the blended upper 3×3 transforms normals.
    let normal = (m * vec4<f32>(in.normal, 0.0)).xyz;
    var out: VertexOutput;
    out.clip_position = frame.view_proj * world;
    out.world_position = world.xyz;
    out.world_normal = normal;
    return out;
}

@fragment
fn fs_main(in: VertexOutput) -> @location(0) vec4<f32> {
    let rgb = shade_surface(skin.color.rgb, in.world_normal, in.world_position);
    return output_color(rgb, skin.color.a);
}
