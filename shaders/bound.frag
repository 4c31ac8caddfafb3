#version 450
// Pass 1: per pixel, what the frontmost surface is — red 1 a front face, 2 a back face of the
// closed bounding volume (the ray starts inside it), 0 nothing (the target is cleared to 0;
// pass 2 reads coverage from here instead of comparing depth with its clear value, so a
// surface clamped to Eq. 1's far plane, depth 1 = the clear value, is not taken for sky) —,
// the screen-space gradient of the view depth of that surface's plane (exact: derivatives
// over the 2x2 quad of one triangle), which pass 2 needs to bound the rasterizer's sub-pixel
// snapping, and in alpha the fragment's depth as the D32F depth buffer stores it (clamped to
// [0, 1] as depth clamping does), so pass 2 fetches one texel a neighbour, not two.
// CPU twin: `hc_gpu::twin::bound_frag`.
layout(location = 0) in float view_z;
layout(location = 0) out vec4 surface;

void main() {
    surface = vec4(gl_FrontFacing ? 1.0 : 2.0, dFdx(view_z), dFdy(view_z), clamp(gl_FragCoord.z, 0.0, 1.0));
}
