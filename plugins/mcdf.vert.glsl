#version 330 core
// mcdf reference vertex shader (spec/mcdf-v1.md#reference-shader): one triangle that covers
// the viewport, with no vertex attributes (draw 3 vertices with an empty vertex array).
//
// v_uv is the sprite's texture coordinate: (0, 0) is the top-left corner of the first stored
// texel row, (1, 1) the bottom-right corner of the last. mcdf_uv_rect = (u0, v0, du, dv) is
// the part of that square the viewport shows: (0, 0, 1, 1) draws the whole sprite; a tile
// of a larger output shows its own part. Viewport row 0 (GL's bottom row) gets v = v0, so
// pixels read back with glReadPixels come out top row first, as the spec's output does.
// In an engine, use the engine's own sprite vertex shader and pass its UV instead.

uniform vec4 mcdf_uv_rect;

out vec2 v_uv;

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));  // (0,0) (2,0) (0,2)
    v_uv = mcdf_uv_rect.xy + p * mcdf_uv_rect.zw;
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
