#version 450
// The single-pass variant of paper section 6.3.3: the bounding mesh's fragment shader writes
// the start distance itself (the frontmost fragment wins the depth test), so there is no
// second pass — and no neighbourhood, so silhouettes get no guard against the rasterizer's
// snapping (measured against the two-pass default by the tests and benchmarks). The view
// depth is the perspective-correct varying, lowered by its own gradient times the snapping
// guard. CPU twin: `hc_gpu::twin::bound_distance_frag`.
layout(location = 0) in float view_z;
layout(push_constant) uniform Push {
    mat4 clip_from_mesh;
    // as distance.frag's
    vec4 lens;
    vec4 margin;
    vec4 pixel;
    vec4 snap;
} pc;
layout(location = 0) out float dist;

void main() {
    float gx = dFdx(view_z);
    float gy = dFdy(view_z);
    bool eq1 = pc.lens.w > 0.5;
    float d = gl_FragCoord.z;
    bool clamped = eq1 ? d <= 0.0 : d >= 1.0;
    if (!gl_FrontFacing) {
        dist = -1.0;
    } else if (clamped) {
        dist = 0.0;
    } else {
        float z = view_z - (abs(gx) + abs(gy)) * pc.snap.x;
        float x = gl_FragCoord.x * pc.pixel.x - 1.0;
        float y = gl_FragCoord.y * pc.pixel.y - 1.0;
        vec3 dir = vec3(x * pc.lens.x, y * pc.lens.y, 1.0);
        float t = z * length(dir);
        dist = max(t - (pc.margin.x * t + pc.margin.y + pc.margin.w * t * t), 0.0);
    }
}
