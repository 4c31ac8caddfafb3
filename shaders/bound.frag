#version 450
// Pass 1: per pixel, whether the frontmost surface is a back face of the closed bounding
// volume (the ray starts inside it), and the screen-space gradient of the view depth of that
// surface's plane (exact: derivatives over the 2x2 quad of one triangle), which pass 2 needs
// to bound the rasterizer's sub-pixel snapping; alpha 1 marks the pixel covered (the target
// is cleared to 0), which pass 2 reads instead of comparing depth with its clear value, so a
// surface clamped to Eq. 1's far plane (depth 1, the clear value) is not taken for sky.
// CPU twin: `hc_gpu::twin::bound_frag`.
layout(location = 0) in float view_z;
layout(location = 0) out vec4 surface;

void main() {
    surface = vec4(gl_FrontFacing ? 0.0 : 1.0, dFdx(view_z), dFdy(view_z), 1.0);
}
