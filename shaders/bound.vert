#version 450
// Pass 1 of the GPU module (paper section 6.3): the bounding mesh. Vertices are relative to
// the mesh's origin; `clip_from_mesh` (built in f64 on the CPU, see `twin::clip_from_mesh`)
// maps them to clip space: reverse-Z with an infinite far plane (depth = near / view_z) or
// paper Eq. 1's finite range. The view depth (clip w) goes to the fragment shader for its
// screen-space gradient. CPU twin: `hc_gpu::twin::bound_vert`.
layout(location = 0) in vec3 pos;
layout(location = 0) out float view_z;
layout(push_constant) uniform Push {
    mat4 clip_from_mesh;
} pc;

void main() {
    gl_Position = pc.clip_from_mesh * vec4(pos, 1.0);
    view_z = gl_Position.w;
}
