#version 450
// Pass 1: marks whether the frontmost surface of a pixel is a back face of the closed bounding
// volume, i.e. the ray starts inside it (INSIDE). CPU twin: `hc_gpu::twin::bound_frag`.
layout(location = 0) out float facing;

void main() {
    facing = gl_FrontFacing ? 0.0 : 1.0;
}
