#version 450
// Pass 2 of the GPU module (paper section 6.3, reverse-Z in place of Eq. 1 by default): per
// pixel, depth to the distance along the pixel's ray, less the safety margin.
//
// The rasterizer snaps vertices to a sub-pixel grid, so the depth a pixel gets is its
// surface's depth up to a fraction of a pixel from its centre, and near a silhouette the near
// surface may miss a centre that its exact projection covers. So the start is the least of:
// this pixel's view depth, and each 3x3 neighbour's surface plane extrapolated to this
// pixel's centre (with its gradient from pass 1), each lowered by 1/256 pixel of its
// gradient (twice the snapping of an 8-bit sub-pixel grid). No surface in the neighbourhood
// -> BYPASS (+inf); a back face first at this pixel -> INSIDE (-1); geometry nearer than the
// near plane (depth clamped) in the neighbourhood -> 0. A centre no surface covers next to
// one that is covered -> 0 as well: it lies just outside a silhouette against nothing, and the
// face its exact ray may enter there can be thinner than a pixel (a skirt seen nearly
// edge-on), seen by no neighbour, so no neighbour's plane bounds it (found by the lavapipe
// test: a neighbour's plane 47 m past the hit at 2632 m); the ray starts at the field's box.
// CPU twin: `hc_gpu::twin::distance_frag` (same f32 arithmetic, same order).
// Binding 0 (the depth buffer itself) was read here once; pass 1's alpha carries its value.
layout(set = 0, binding = 1) uniform texture2D surface_tex;
layout(set = 0, binding = 2) uniform sampler nearest;
layout(push_constant) uniform Push {
    // x: tan(fov_y / 2) * aspect, y: tan(fov_y / 2), z: near, w: 1 = Eq. 1 (finite far), else reverse-Z
    vec4 lens;
    // x: relative margin, y: absolute margin (world units), z: far (Eq. 1), w: quadratic margin (Eq. 1)
    vec4 margin;
    // x, y: 2 / width, 2 / height; z, w: width - 1, height - 1
    vec4 pixel;
    // x: the snapping guard in pixels, 2^-subPixelPrecisionBits (twice the largest snap)
    vec4 snap;
} pc;
layout(location = 0) out float dist;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float near = pc.lens.z;
    float far = pc.margin.z;
    bool eq1 = pc.lens.w > 0.5;
    vec4 s0 = texelFetch(sampler2D(surface_tex, nearest), p, 0);
    // Coverage and facing from pass 1's red, not from the depth's clear value (bound.frag).
    if (s0.r > 1.5) {
        dist = -1.0;
        return;
    }
    float z_lo = uintBitsToFloat(0x7f800000u);
    bool any = false;
    bool clamped = false;
    for (int dy = -1; dy <= 1; dy++) {
        for (int dx = -1; dx <= 1; dx++) {
            ivec2 q = clamp(p + ivec2(dx, dy), ivec2(0, 0), ivec2(int(pc.pixel.z), int(pc.pixel.w)));
            vec4 s = texelFetch(sampler2D(surface_tex, nearest), q, 0);
            if (s.r > 0.5) {
                float d = s.a;
                any = true;
                clamped = clamped || (eq1 ? d <= 0.0 : d >= 1.0);
                // paper Eq. 1: z = near * far / (far - depth * (far - near)); reverse-Z: near / depth.
                float z = eq1 ? near * far / (far - d * (far - near)) : near / d;
                vec2 off = vec2(p - q);
                float z_here = z + s.g * off.x + s.b * off.y;
                float snap = (abs(s.g) + abs(s.b)) * pc.snap.x;
                z_lo = min(z_lo, z_here - snap);
            }
        }
    }
    if (!any) {
        dist = uintBitsToFloat(0x7f800000u);
    } else if (clamped || s0.r < 0.5) {
        dist = 0.0;
    } else {
        float x = (float(p.x) + 0.5) * pc.pixel.x - 1.0;
        float y = (float(p.y) + 0.5) * pc.pixel.y - 1.0;
        vec3 dir = vec3(x * pc.lens.x, y * pc.lens.y, 1.0);
        float t = z_lo * length(dir);
        dist = max(t - (pc.margin.x * t + pc.margin.y + pc.margin.w * t * t), 0.0);
    }
}
