#version 450
// Pass 1 of the GPU module (paper section 6.3): the bounding mesh, depth only. Vertices are
// relative to the mesh's origin; `clip_from_mesh` (built in f64 on the CPU, see
// `twin::clip_from_mesh`) maps them to reverse-Z clip space with an infinite far plane:
// depth = near / view_z. CPU twin: `hc_gpu::twin::bound_vert`.
layout(location = 0) in vec3 pos;
layout(push_constant) uniform Push {
    mat4 clip_from_mesh;
} pc;

void main() {
    gl_Position = pc.clip_from_mesh * vec4(pos, 1.0);
}
