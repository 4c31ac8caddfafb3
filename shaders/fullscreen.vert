#version 450
// Pass 2's one triangle covering the viewport. CPU twin: `hc_gpu::twin::fullscreen_vert`.
void main() {
    vec2 p = vec2(float((gl_VertexIndex << 1) & 2), float(gl_VertexIndex & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
