// mcdf.js: draw multi-colour distance fields in any WebGL2 context (an ES module, no dependencies).
//
// It loads a `png-set` export (`mcdf export FILE.mcdf --format png-set [--layout L] -o DIR`:
// PNG textures + mcdf.json, spec/exports.md) and draws it with the reference shading
// (spec/mcdf-v1.md section 9; the shaders below are generated from plugins/mcdf.frag.glsl):
//
//   import { loadUrl } from "./mcdf.js";
//   const gl = canvas.getContext("webgl2", { premultipliedAlpha: false });
//   const sprite = await loadUrl(gl, "sprite-textures/");        // the folder with mcdf.json
//   sprite.draw({ x: 0, y: 0, width: 256, height: 256 });          // viewport rectangle, pixels
//   sprite.draw({ x: 0, y: 0, width: 128, height: 128, frame: "walk-3", cutoff: 0.55,
//                 outlineColour: [1, 0, 0, 1], shadow: [2, 2, 1.5, [0, 0, 0, 0.5]] });
//   sprite.setPalette({ 2: [40, 80, 220, 255] });                 // palette swap (LUT entry 2)
//
// A file with corner channels (cRNR, spec section 8.9) exports them as mcdf_corners.png (in the
// paper layout of a file without oIDX: B and A of mcdf_outline.png, uniform
// mcdf_corners_in_outline); the loader binds it to unit 4 and sets mcdf_has_corners, so corners
// draw sharp in every layout (2 bytes a texel, none in paper: spec/exports.md section 2.5).
// `load(..., { corners: false })` leaves mcdf_corners out, `draw({ corners: false })` draws without them.
//
// PNGs are decoded here (DecompressionStream, no <img>): browsers premultiply or colour-manage
// images, which would change the data the textures hold. Draws use their own program and
// leave blending off; an engine (PixiJS, three.js) that owns the context should call draw()
// between its own passes, or use `shaders()` and `textures` with its own material
// (see README, "The web").

// BEGIN generated shaders from plugins/mcdf.frag.glsl by `python -m mcdf.webgl`: do not edit by hand
const FRAGMENT_SHADER = "#version 300 es\n// mcdf reference fragment shader: the shading of spec/mcdf-v1.md section 9.4 and the effects\n// of section 9.6, as plugins/render_gl.py draws it. Texture bindings and uniforms are listed\n// in the spec (#reference-shader). Colours are sRGB values used as they are: bind no sRGB\n// texture formats and no sRGB framebuffer. The output is straight (not premultiplied) alpha:\n// blend it with (SRC_ALPHA, ONE_MINUS_SRC_ALPHA), or draw it opaque over a background.\n\n// The texture layout (spec section 9.7): 0 separate, 1 paper, 2 packed. Select another by\n// putting \"#define MCDF_LAYOUT 1\" (or 2) right after the #version line.\n#ifndef MCDF_LAYOUT\n#define MCDF_LAYOUT 0\n#endif\n\n// Textures, as section 9.7 lays them out: fields and the outline linear + clamp-to-edge, no\n// mipmaps; index and CLUT data are read with texelFetch. A layout leaves some unused.\nprecision highp float;\nprecision highp int;\nprecision highp sampler2D;\n\nuniform sampler2D mcdf_fields;    // RGBA = region fields F1..F4 (unorm)\nuniform sampler2D mcdf_outline;   // R = outline field O (unorm); G, B, A by layout\nuniform sampler2D mcdf_indices;   // RGBA = region indices X1..X4 (separate, paper)\nuniform sampler2D mcdf_lut;       // N x 1 RGBA8: the CLUT, straight alpha (separate, packed)\nuniform sampler2D mcdf_corners;   // RG = corner channels K1, K2 (unorm, linear; section 8.9)\n\nuniform bool mcdf_has_outline;     // false for outline metric none\nuniform bool mcdf_has_corners;     // the file has corner channels (cRNR) and they are bound\nuniform bool mcdf_corners_in_outline; // paper layout: K1, K2 are mcdf_outline B, A (no oIDX), not mcdf_corners\nuniform float mcdf_cutoff;         // outline cutoff c\nuniform bool mcdf_outline_from_lut; // true: outline colours from the CLUT (file with oIDX, no override)\nuniform vec4 mcdf_outline_colour;  // straight alpha, 0-1: PARM.outline_colour or its override\nuniform vec4 mcdf_background;      // straight alpha, 0-1; (0, 0, 0, 0) for none\nuniform vec4 mcdf_shadow_colour;   // straight alpha, 0-1; alpha 0 turns the shadow off\nuniform vec2 mcdf_shadow_offset;   // texels, x right, y down\nuniform float mcdf_shadow_softness; // texels\nuniform float mcdf_region_spread;  // PARM.region_spread, texels (used by the shadow)\nuniform float mcdf_outline_spread; // PARM.outline_spread, texels (used by the shadow)\nuniform vec2 mcdf_relsdf;          // (b, r) for RelSDF, RelSDF 2 and 3, (0, 0) for DF and SDF\nuniform float mcdf_relsdf2_range;  // R of RelSDF 2 (metric 4); 0 for every other metric\nuniform float mcdf_relsdf3_range;  // R of RelSDF 3 (metric 5); 0 for every other metric (it wins over the line above)\n\nin vec2 v_uv;\nout vec4 mcdf_frag_colour;\n\n// The two terms of fwidth apart, of four values: (abs(dFdx(v)), abs(dFdy(v))), with fine (per\n// 2x2 quad row and column) derivatives where the driver has them, spec section 9.3.\nvec4 mcdf_dx(vec4 v) {\n#ifdef GL_ARB_derivative_control\n    return abs(dFdxFine(v));\n#else\n    return abs(dFdx(v));\n#endif\n}\n\nvec4 mcdf_dy(vec4 v) {\n#ifdef GL_ARB_derivative_control\n    return abs(dFdyFine(v));\n#else\n    return abs(dFdy(v));\n#endif\n}\n\n// fwidth from the same two terms.\nfloat mcdf_fwidth(float v) {\n    return mcdf_dx(vec4(v)).x + mcdf_dy(vec4(v)).x;\n}\n\n// BEGIN mcdf-shading\n// Written in the common subset of GLSL 3.30 and Godot's shading language:\n// plugins/mcdf.gdshader holds exactly the same text (tests/plugins/test_render_gl.py checks).\n\nvec4 mcdf_premultiply(vec4 c) {\n    return vec4(c.rgb * c.a, c.a);\n}\n\n// One of four values by slot 0-3, without dynamic indexing.\nfloat mcdf_pick(vec4 v, int slot) {\n    return slot == 0 ? v.x : (slot == 1 ? v.y : (slot == 2 ? v.z : v.w));\n}\n\nint mcdf_pick_index(ivec4 v, int slot) {\n    return slot == 0 ? v.x : (slot == 1 ? v.y : (slot == 2 ? v.z : v.w));\n}\n\n// ---- texture access: the layouts of section 9.7, chosen by MCDF_LAYOUT (0 separate,\n// 1 paper, 2 packed). Index and CLUT data are read with texelFetch, so their filtering never\n// matters; data channels hold bytes v / 255 (or v * 257 / 65535 in 16-bit textures).\n\n// The texel under the texel-space point p (nearest, clamp to edge), p rounded to 1/256 texel\n// first (section 9.2), as the field taps are; all textures but the CLUT have the fields' size.\nivec2 mcdf_texel_at(vec2 p) {\n    ivec2 last = textureSize(mcdf_fields, 0) - ivec2(1);\n    return clamp(ivec2(floor(floor(p * 256.0 + vec2(0.5)) / 256.0)), ivec2(0), last);\n}\n\nivec4 mcdf_bytes(vec4 v) {\n    return ivec4(floor(v * 255.0 + vec4(0.5)));\n}\n\n// The four CLUT indices of the texel under p.\nivec4 mcdf_indices_at(vec2 p) {\n#if MCDF_LAYOUT == 2\n    ivec4 v = mcdf_bytes(texelFetch(mcdf_outline, mcdf_texel_at(p), 0));\n    return ivec4(v.y & 15, v.y >> 4, v.z & 15, v.z >> 4);\n#else\n    return mcdf_bytes(texelFetch(mcdf_indices, mcdf_texel_at(p), 0));\n#endif\n}\n\n// The CLUT index of the outline colour of the texel under p (section 8.5).\nint mcdf_outline_index_at(vec2 p) {\n    ivec4 v = mcdf_bytes(texelFetch(mcdf_outline, mcdf_texel_at(p), 0));\n#if MCDF_LAYOUT == 2\n    return v.w;\n#elif MCDF_LAYOUT == 1\n    return v.z;\n#else\n    return v.y;\n#endif\n}\n\n#if MCDF_LAYOUT == 1\n// The paper layout keeps the CLUT in the outline texture's G channel: component k of entry i\n// at texel k q + i in row-major order, q = floor(width height / 4).\nfloat mcdf_lut_byte(int at, int width) {\n    return texelFetch(mcdf_outline, ivec2(at % width, at / width), 0).g;\n}\n#endif\n\n// The corner channels K1, K2 at uv (section 8.9), filtered: mcdf_corners RG, or in the paper\n// layout of a file without oIDX B and A of mcdf_outline (section 9.7).\nvec2 mcdf_corners_at(vec2 uv) {\n#if MCDF_LAYOUT == 1\n    if (mcdf_corners_in_outline) {\n        return texture(mcdf_outline, uv).ba;\n    }\n#endif\n    return texture(mcdf_corners, uv).rg;\n}\n\n// CLUT entry i, straight alpha.\nvec4 mcdf_lut_entry(int i) {\n#if MCDF_LAYOUT == 1\n    ivec2 size = textureSize(mcdf_outline, 0);\n    int q = (size.x * size.y) / 4;\n    return vec4(mcdf_lut_byte(i, size.x), mcdf_lut_byte(q + i, size.x), mcdf_lut_byte(2 * q + i, size.x),\n                mcdf_lut_byte(3 * q + i, size.x));\n#else\n    return texelFetch(mcdf_lut, ivec2(i, 0), 0);\n#endif\n}\n\n// CLUT entry i, premultiplied.\nvec4 mcdf_lut_colour(int i) {\n    return mcdf_premultiply(mcdf_lut_entry(i));\n}\n\n// The outline's colour at the texel-space point p, premultiplied: the CLUT colour its outline\n// colour index names, or mcdf_outline_colour (a file without oIDX, or an override).\nvec4 mcdf_ink_at(vec2 p) {\n    return mcdf_outline_from_lut ? mcdf_lut_colour(mcdf_outline_index_at(p)) : mcdf_premultiply(mcdf_outline_colour);\n}\n\n// Slots of the largest and the second largest field; ties go to the lower slot.\nivec2 mcdf_top_two(vec4 f) {\n    int s1 = 0;\n    if (f.y > mcdf_pick(f, s1)) { s1 = 1; }\n    if (f.z > mcdf_pick(f, s1)) { s1 = 2; }\n    if (f.w > mcdf_pick(f, s1)) { s1 = 3; }\n    int s2 = s1 == 0 ? 1 : 0;\n    for (int s = s2 + 1; s < 4; s++) {\n        if (s != s1 && mcdf_pick(f, s) > mcdf_pick(f, s2)) { s2 = s; }\n    }\n    return ivec2(s1, s2);\n}\n\n// Section 9.2: the bilinear numerators of the four region fields at the texel-space point p,\n// exact integers that no rounding order can reorder. The pixel centre less half a texel is\n// rounded to 1/256 texel; the four taps' weights are products of whole 1/256ths. Samples are\n// taken on the 16-bit scale (8-bit ones as q * 257, which orders and ties exactly as q), so\n// the numerators stay below 2^32: the field value is N / (65536 * 65535).\nuvec4 mcdf_field_texel(ivec2 t) {\n    return uvec4(floor(texelFetch(mcdf_fields, t, 0) * 65535.0 + vec4(0.5)));\n}\n\nuvec4 mcdf_field_numerators(vec2 p) {\n    ivec2 last = textureSize(mcdf_fields, 0) - ivec2(1);\n    ivec2 u = ivec2(floor((p - vec2(0.5)) * 256.0 + vec2(0.5)));\n    ivec2 a = u & ivec2(255);\n    ivec2 t0 = clamp((u - a) / 256, ivec2(0), last);\n    ivec2 t1 = clamp((u - a) / 256 + ivec2(1), ivec2(0), last);\n    uint ax = uint(a.x);\n    uint ay = uint(a.y);\n    uvec4 top = mcdf_field_texel(t0) * (256u - ax) + mcdf_field_texel(ivec2(t1.x, t0.y)) * ax;\n    uvec4 bottom = mcdf_field_texel(ivec2(t0.x, t1.y)) * (256u - ax) + mcdf_field_texel(t1) * ax;\n    return top * (256u - ay) + bottom * ay;\n}\n\nuint mcdf_pick_uint(uvec4 v, int slot) {\n    return slot == 0 ? v.x : (slot == 1 ? v.y : (slot == 2 ? v.z : v.w));\n}\n\n// Section 9.4: slots of the largest and the second largest numerator; ties go to the lower slot.\nivec2 mcdf_top_two_exact(uvec4 n) {\n    int s1 = 0;\n    if (n.y > mcdf_pick_uint(n, s1)) { s1 = 1; }\n    if (n.z > mcdf_pick_uint(n, s1)) { s1 = 2; }\n    if (n.w > mcdf_pick_uint(n, s1)) { s1 = 3; }\n    int s2 = s1 == 0 ? 1 : 0;\n    for (int s = s2 + 1; s < 4; s++) {\n        if (s != s1 && mcdf_pick_uint(n, s) > mcdf_pick_uint(n, s2)) { s2 = s; }\n    }\n    return ivec2(s1, s2);\n}\n\n// Catmull-Rom weights of the taps i0 - 1 .. i0 + 2 at the fraction a (section 8.4.6).\nvec4 mcdf_catmull_rom(float a) {\n    float a2 = a * a;\n    float a3 = a2 * a;\n    return 0.5 * vec4(-a3 + 2.0 * a2 - a, 3.0 * a3 - 5.0 * a2 + 2.0, -3.0 * a3 + 4.0 * a2 + a, a3 - a2);\n}\n\n// RelSDF 3 (metric 5, section 8.4.6): at the texel-space point p, the bicubic (Catmull-Rom)\n// sample N of the squared taps q = (R t)^2 and the gradient (N_u, N_v): the bilinear sample of\n// the taps' central differences (q[i + 1] - q[i - 1]) / 2, whose weights over the same 4 x 4\n// taps are cu along the axis and (0, 1 - a, a, 0) across it. vec3(N, N_u, N_v).\nvec3 mcdf_relsdf3_at(vec2 p) {\n    ivec2 last = textureSize(mcdf_outline, 0) - ivec2(1);\n    vec2 u = p - vec2(0.5);\n    vec2 i0 = floor(u);\n    vec2 a = u - i0;\n    vec4 wx = mcdf_catmull_rom(a.x);\n    vec4 wy = mcdf_catmull_rom(a.y);\n    vec4 cx = 0.5 * vec4(a.x - 1.0, -a.x, 1.0 - a.x, a.x);\n    vec4 cy = 0.5 * vec4(a.y - 1.0, -a.y, 1.0 - a.y, a.y);\n    vec4 lx = vec4(0.0, 1.0 - a.x, a.x, 0.0);\n    vec4 ly = vec4(0.0, 1.0 - a.y, a.y, 0.0);\n    vec3 n = vec3(0.0);\n    for (int j = 0; j < 4; j++) {\n        float row = 0.0;\n        float row_u = 0.0;\n        float row_v = 0.0;\n        for (int i = 0; i < 4; i++) {\n            ivec2 t = clamp(ivec2(i0) + ivec2(i - 1, j - 1), ivec2(0), last);\n            float x = mcdf_relsdf3_range * texelFetch(mcdf_outline, t, 0).r;\n            row += x * x * mcdf_pick(wx, i);\n            row_u += x * x * mcdf_pick(cx, i);\n            row_v += x * x * mcdf_pick(lx, i);\n        }\n        n += vec3(row * mcdf_pick(wy, j), row_u * mcdf_pick(ly, j), row_v * mcdf_pick(cy, j));\n    }\n    return n;\n}\n\n// The box filter's coverage of a pixel by a straight edge (section 9.4, box): d the signed\n// value at the pixel centre of a quantity that is 0 on the edge (positive inside), (gx, gy) its\n// change over one pixel along x and y, in the same unit, least the floor of the larger. Linear\n// (d / m) while the edge crosses two opposite sides of the pixel, quadratic where it cuts off a\n// corner; axis-aligned (n = 0) the linear ramp.\nfloat mcdf_box_coverage(float d, float gx, float gy, float least) {\n    float m = max(max(abs(gx), abs(gy)), least);\n    float n = min(abs(gx), abs(gy));\n    float p = 0.5 * (m - n);\n    float s = abs(d);\n    float e = clamp(s - p, 0.0, n);\n    float f = min((min(s, p) + e - e * e / max(n + n, 1e-30)) / m, 0.5);\n    return d < 0.0 ? 0.5 - f : 0.5 + f;\n}\n\n// RelSDF 3's outline coverage at the texel-space point p, k = the largest f / w drawn: the box\n// coverage of 2 (k - x) max(x, k / 4), whose zero is the edge, with x = sqrt(max(N, 0)) = f / w\n// and (N_u fwidth(p.x), N_v fwidth(p.y)) the change of N over a pixel along x and y (quad\n// differences of x would miss a thin line's cusp).\n// With outline corners (section 8.9, version 1.7; corner the corner samples K, used when\n// stroke is true), X = median(X1, X2, x), X_i = (R + 1) K_i - 1: the sharp corners of the\n// strokes; where X is not x, the coverage is box(k - X, dFdx(X), dFdy(X)) (taken everywhere).\nfloat mcdf_relsdf3_coverage(vec2 p, float k, bool stroke, vec2 corner) {\n    vec3 n = mcdf_relsdf3_at(p);\n    float gx = n.y * mcdf_fwidth(p.x);\n    float gy = n.z * mcdf_fwidth(p.y);\n    float x = sqrt(max(n.x, 0.0));\n    float sharp = x;\n    if (stroke) {\n        vec2 c = (mcdf_relsdf3_range + 1.0) * corner - vec2(1.0);\n        sharp = max(min(c.x, c.y), min(max(c.x, c.y), x));\n    }\n    vec2 ramp = vec2(mcdf_dx(vec4(sharp)).x, mcdf_dy(vec4(sharp)).x);\n    if (sharp != x) {\n        return mcdf_box_coverage(k - sharp, ramp.x, ramp.y, 0.000001);\n    }\n    return mcdf_box_coverage(2.0 * (k - x) * max(x, 0.25 * k), gx, gy, 0.000001);\n}\n\n// RelSDF 2 (metric 4, section 9.2): the outline at the texel-space point p: -f / w from a\n// bicubic (Catmull-Rom) sample n of the squared relative distance, -R sqrt(max(n, 0)); for\n// RelSDF 3 (metric 5) -sqrt(max(n, 0)) of mcdf_relsdf3_at; for the other metrics the\n// bilinear sample.\nfloat mcdf_outline_at(vec2 p, vec2 size) {\n    if (mcdf_relsdf3_range > 0.0) {\n        return -sqrt(max(mcdf_relsdf3_at(p).x, 0.0));\n    }\n    if (mcdf_relsdf2_range <= 0.0) {\n        return texture(mcdf_outline, p / size).r;\n    }\n    ivec2 last = textureSize(mcdf_outline, 0) - ivec2(1);\n    vec2 u = p - vec2(0.5);\n    vec2 i0 = floor(u);\n    vec2 a = u - i0;\n    vec4 wx = mcdf_catmull_rom(a.x);\n    vec4 wy = mcdf_catmull_rom(a.y);\n    float n = 0.0;\n    for (int j = 0; j < 4; j++) {\n        float row = 0.0;\n        for (int i = 0; i < 4; i++) {\n            ivec2 t = clamp(ivec2(i0) + ivec2(i - 1, j - 1), ivec2(0), last);\n            row += texelFetch(mcdf_outline, t, 0).r * mcdf_pick(wx, i);\n        }\n        n += row * mcdf_pick(wy, j);\n    }\n    return -mcdf_relsdf2_range * sqrt(max(n, 0.0));\n}\n\n// Where mcdf_outline_at draws the outline's edge: the cutoff, or for RelSDF 2 and 3 -k, with\n// k = min(b^(r (0.5 - c)), 0.96875 R) the largest f / w drawn (eq. 2 after sampling).\nfloat mcdf_outline_level() {\n    float range = mcdf_relsdf3_range > 0.0 ? mcdf_relsdf3_range : mcdf_relsdf2_range;\n    if (range <= 0.0) {\n        return mcdf_cutoff;\n    }\n    return -min(pow(mcdf_relsdf.x, mcdf_relsdf.y * (0.5 - mcdf_cutoff)), 0.96875 * range);\n}\n\n// Effect (section 9.6): signed distance in texels (positive inside) from the outline's drawn\n// edge: exact for DF and SDF; for RelSDF f / w - f_c / w, from its inverse b^(r (0.5 - o)),\n// that is the distance of a line of half thickness 1 texel.\nfloat mcdf_outline_distance(float o) {\n    if (mcdf_relsdf2_range > 0.0 || mcdf_relsdf3_range > 0.0) {\n        return o - mcdf_outline_level();  // RelSDF 2 and 3: k - f / w, as RelSDF's\n    }\n    if (mcdf_relsdf.y > 0.0) {\n        return pow(mcdf_relsdf.x, mcdf_relsdf.y * (0.5 - mcdf_cutoff)) - pow(mcdf_relsdf.x, mcdf_relsdf.y * (0.5 - o));\n    }\n    return (o - mcdf_cutoff) * 2.0 * mcdf_outline_spread;\n}\n\n// Effect (section 9.6): the sprite's alpha at the texel-space point shifted back by the\n// offset, its edges ramped over the softness (texels, at least one pixel), in the shadow\n// colour. g * region_spread is the distance in texels from a region boundary.\nvec4 mcdf_shadow(vec2 uv, vec2 size) {\n    vec2 p = uv * size - mcdf_shadow_offset;\n    float texels_per_pixel = 0.5 * (mcdf_fwidth(p.x) + mcdf_fwidth(p.y));\n    float k = max(max(mcdf_shadow_softness, texels_per_pixel), 0.000001);\n    vec4 f = texture(mcdf_fields, p / size);\n    ivec4 idx = mcdf_indices_at(p);\n    ivec2 s = mcdf_top_two(f);\n    float g = mcdf_pick(f, s.x) - mcdf_pick(f, s.y);\n    float t = clamp(0.5 + g * mcdf_region_spread / k, 0.0, 1.0);\n    float a2 = mcdf_lut_entry(mcdf_pick_index(idx, s.y)).a;\n    float a1 = mcdf_lut_entry(mcdf_pick_index(idx, s.x)).a;\n    float alpha = a2 + (a1 - a2) * t;\n    if (mcdf_has_outline) {\n        float o = mcdf_outline_at(p, size);\n        float coverage = clamp(0.5 + mcdf_outline_distance(o) / k, 0.0, 1.0);\n        alpha = max(alpha, coverage * mcdf_ink_at(p).a);\n    }\n    return mcdf_premultiply(mcdf_shadow_colour) * alpha;\n}\n\n// The colour of the sprite at uv, straight alpha (section 9.4, then the effects).\nvec4 mcdf_shade(vec2 uv) {\n    vec2 size = vec2(textureSize(mcdf_fields, 0));\n\n    // the two largest region fields blend their colours by the box coverage of the pixel by\n    // their boundary (g = 0), whose change over a pixel along x and y is that of the two fields:\n    // the derivatives of each of the four fields (not of the selected ones, which jump where the\n    // runner-up changes), summed for the two slots chosen; the numerators are whole numbers, so\n    // the sums are 0 or at least 1\n    uvec4 n = mcdf_field_numerators(uv * size);\n    vec4 nf = vec4(n);\n    vec4 dx = mcdf_dx(nf);\n    vec4 dy = mcdf_dy(nf);\n    ivec4 idx = mcdf_indices_at(uv * size);\n    ivec2 s = mcdf_top_two_exact(n);\n    float g = float(mcdf_pick_uint(n, s.x) - mcdf_pick_uint(n, s.y));\n    float gx = mcdf_pick(dx, s.x) + mcdf_pick(dx, s.y);\n    float gy = mcdf_pick(dy, s.x) + mcdf_pick(dy, s.y);\n    float t = mcdf_box_coverage(g, gx, gy, 1.0);\n    // corner channels (section 8.9): in a RelSDF 3 file, where the nearest outline sample is\n    // below its maximum (outline mode, version 1.7) they are the strokes' corners, else region corners\n    vec2 corner = vec2(1.0, 0.0);\n    bool stroke = false;\n    if (mcdf_has_corners) {\n        corner = mcdf_corners_at(uv);\n        stroke = mcdf_has_outline && mcdf_relsdf3_range > 0.0\n                 && texelFetch(mcdf_outline, mcdf_texel_at(uv * size), 0).r * 65535.0 < 65534.5;\n    }\n    if (mcdf_has_corners && !stroke) {\n        // region corners: M = median(P1, P2, S), S = N[lower slot] - N[higher],\n        // P = 2 K - 1 in field units (N / (65536 * 65535)); t_lower = box(M, gx, gy, 1)\n        vec2 k = (2.0 * corner - vec2(1.0)) * (65536.0 * 65535.0);\n        float lower = s.x < s.y ? g : -g;\n        float m = max(min(k.x, k.y), min(max(k.x, k.y), lower));\n        float t_lower = mcdf_box_coverage(m, gx, gy, 1.0);\n        t = s.x < s.y ? t_lower : 1.0 - t_lower;\n    }\n    vec4 c2 = mcdf_lut_colour(mcdf_pick_index(idx, s.y));\n    vec4 colour = c2 + (mcdf_lut_colour(mcdf_pick_index(idx, s.x)) - c2) * t;\n\n    // the outline over the colour\n    if (mcdf_has_outline) {\n        float coverage = 0.0;\n        if (mcdf_relsdf3_range > 0.0) {\n            coverage = mcdf_relsdf3_coverage(uv * size, -mcdf_outline_level(), stroke, corner);\n        } else {\n            float o = mcdf_outline_at(uv * size, size);\n            coverage = clamp(0.5 + (o - mcdf_outline_level()) / max(mcdf_fwidth(o), 0.000001), 0.0, 1.0);\n        }\n        colour = colour + (mcdf_ink_at(uv * size) - colour) * coverage;\n    }\n\n    // the shadow under the sprite\n    if (mcdf_shadow_colour.a > 0.0) {\n        colour = colour + mcdf_shadow(uv, size) * (1.0 - colour.a);\n    }\n\n    // the image over the background\n    colour = colour + mcdf_premultiply(mcdf_background) * (1.0 - colour.a);\n    // straight alpha; a pixel whose alpha rounds to 0 in 8 bits is (0, 0, 0, 0)\n    return colour.a * 255.0 >= 0.5 ? vec4(colour.rgb / colour.a, colour.a) : vec4(0.0);\n}\n// END mcdf-shading\n\n// The part of the texture that holds the sprite (the whole file, or one frame of a sheet):\n// (u0, v0, u1, v1). Outside it the background is drawn; the shading is computed everywhere\n// first, so that its derivatives stay in uniform control flow.\nuniform vec4 mcdf_view_rect;\n\nvoid main() {\n    vec4 colour = mcdf_shade(v_uv);\n    bool inside = all(greaterThanEqual(v_uv, mcdf_view_rect.xy)) && all(lessThan(v_uv, mcdf_view_rect.zw));\n    mcdf_frag_colour = inside ? colour : mcdf_background;\n}\n";
const VERTEX_SHADER = "#version 300 es\n// mcdf WebGL2 vertex shader: one triangle covering the viewport, no attributes (draw 3 vertices).\n// v_uv = mcdf_uv_rect.xy + (x, y) * mcdf_uv_rect.zw with (x, y) from the viewport's top-left\n// corner, (1, 1) its bottom-right: the canvas shows the top of the sprite at the top.\nuniform vec4 mcdf_uv_rect;\nout vec2 v_uv;\nvoid main() {\n    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));\n    v_uv = mcdf_uv_rect.xy + vec2(p.x, 1.0 - p.y) * mcdf_uv_rect.zw;\n    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);\n}\n";
// END generated shaders

/** The GLSL ES 3.00 shaders; `layout` 0 separate, 1 paper, 2 packed (spec section 9.7). */
export function shaders(layout = 0) {
  const fragment = FRAGMENT_SHADER.replace("#version 300 es\n", `#version 300 es\n#define MCDF_LAYOUT ${layout}\n`);
  return { vertex: VERTEX_SHADER, fragment };
}

const UNITS = { mcdf_fields: 0, mcdf_outline: 1, mcdf_indices: 2, mcdf_lut: 3, mcdf_corners: 4 };

/** Decode a PNG (colour types 0, 2, 4, 6; 8 or 16 bits; not interlaced) to {width, height, channels, bits, data}. */
export async function decodePng(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const sig = [137, 80, 78, 71, 13, 10, 26, 10];
  sig.forEach((b, i) => { if (bytes[i] !== b) throw new Error("not a PNG"); });
  let pos = 8, width = 0, height = 0, bits = 0, type = 0;
  const idat = [];
  while (pos < bytes.length) {
    const length = view.getUint32(pos), kind = String.fromCharCode(...bytes.subarray(pos + 4, pos + 8));
    const body = bytes.subarray(pos + 8, pos + 8 + length);
    if (kind === "IHDR") {
      width = view.getUint32(pos + 8); height = view.getUint32(pos + 12);
      bits = body[8]; type = body[9];
      if (body[12] !== 0) throw new Error("interlaced PNGs are not supported");
    } else if (kind === "IDAT") idat.push(body);
    else if (kind === "IEND") break;
    pos += 12 + length;
  }
  const channels = { 0: 1, 2: 3, 4: 2, 6: 4 }[type];
  if (!channels || (bits !== 8 && bits !== 16)) throw new Error(`PNG colour type ${type}, ${bits} bits not supported`);
  const stream = new Blob(idat).stream().pipeThrough(new DecompressionStream("deflate"));
  const raw = new Uint8Array(await new Response(stream).arrayBuffer());
  const bpp = channels * bits / 8, stride = width * bpp;
  const out = new Uint8Array(height * stride);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)], line = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const row = out.subarray(y * stride, (y + 1) * stride), up = y ? out.subarray((y - 1) * stride, y * stride) : null;
    for (let i = 0; i < stride; i++) {
      const a = i >= bpp ? row[i - bpp] : 0, b = up ? up[i] : 0, c = up && i >= bpp ? up[i - bpp] : 0;
      let v = line[i];
      if (filter === 1) v += a;
      else if (filter === 2) v += b;
      else if (filter === 3) v += (a + b) >> 1;
      else if (filter === 4) {
        const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
        v += pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
      }
      row[i] = v & 255;
    }
  }
  if (bits === 8) return { width, height, channels, bits, data: out };
  const wide = new Uint16Array(width * height * channels);
  for (let i = 0; i < wide.length; i++) wide[i] = (out[2 * i] << 8) | out[2 * i + 1];
  return { width, height, channels, bits, data: wide };
}

function upload(gl, png, linear, norm16) {
  const texture = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, texture);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
  gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
  gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
  const formats = [null, gl.RED, gl.RG, gl.RGB, gl.RGBA];
  let data = png.data, internal, type = gl.UNSIGNED_BYTE;
  if (png.bits === 16 && norm16) {
    internal = [null, norm16.R16_EXT, norm16.RG16_EXT, norm16.RGB16_EXT, norm16.RGBA16_EXT][png.channels];
    type = gl.UNSIGNED_SHORT;
  } else {
    if (png.bits === 16) data = Uint8Array.from(data, (v) => Math.round(v / 257));  // no EXT_texture_norm16
    internal = [null, gl.R8, gl.RG8, gl.RGB8, gl.RGBA8][png.channels];
  }
  gl.texImage2D(gl.TEXTURE_2D, 0, internal, png.width, png.height, 0, formats[png.channels], type, data);
  const filter = linear ? gl.LINEAR : gl.NEAREST;
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, filter);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  return texture;
}

function compile(gl, layout) {
  const { vertex, fragment } = shaders(layout);
  const program = gl.createProgram();
  for (const [kind, source] of [[gl.VERTEX_SHADER, vertex], [gl.FRAGMENT_SHADER, fragment]]) {
    const shader = gl.createShader(kind);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error("mcdf shader: " + gl.getShaderInfoLog(shader));
    gl.attachShader(program, shader);
  }
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error("mcdf program: " + gl.getProgramInfoLog(program));
  return program;
}

/**
 * Load a png-set export into `gl`: `sidecar` is its parsed mcdf.json, `readFile(name)` returns
 * (a promise of) a file's bytes as a Uint8Array. Returns a Sprite. Options: `corners` (default
 * true): load the corner channels' texture mcdf_corners when the export has one.
 */
export async function load(gl, sidecar, readFile, { corners = true } = {}) {
  if (sidecar.format !== "png-set") throw new Error(`mcdf.js reads png-set exports, not ${sidecar.format}`);
  if (sidecar.format_version > 3) throw new Error(`mcdf.json format_version ${sidecar.format_version} is newer than mcdf.js (3)`);
  const norm16 = gl.getExtension("EXT_texture_norm16");
  const textures = {}, images = {};
  for (const entry of sidecar.textures) {
    if (entry.sampler === "mcdf_corners" && !corners) continue;
    const png = await decodePng(await readFile(entry.file));
    if (png.width !== entry.width || png.height !== entry.height) throw new Error(`${entry.file}: wrong size`);
    images[entry.sampler] = png;
    textures[entry.sampler] = upload(gl, png, entry.filter === "linear", norm16);
  }
  return new Sprite(gl, sidecar, textures, images, corners);
}

/** Load the png-set export in the folder at `url` (ending in "/"), with fetch; `options` as for load(). */
export async function loadUrl(gl, url, options = {}) {
  const base = url.endsWith("/") ? url : url + "/";
  const sidecar = await (await fetch(base + "mcdf.json")).json();
  return load(gl, sidecar, async (name) => new Uint8Array(await (await fetch(base + name)).arrayBuffer()), options);
}

export class Sprite {
  constructor(gl, sidecar, textures, images, corners = true) {
    this.gl = gl;
    this.sidecar = sidecar;
    this.cornersLoaded = corners;  // load(..., { corners }): false leaves them out (also paper's B, A)
    this.textures = textures;
    this.images = images;
    this.frames = sidecar.frames || [];
    this.program = compile(gl, sidecar.layout_code);
    this.vao = gl.createVertexArray();
    this.lut = this.#readLut();
    this.palette = {};
  }

  /** Whether the corner channels are loaded (mcdf_corners, or the paper layout's mcdf_outline
   * B and A): corners are drawn sharp. */
  get hasCorners() {
    return Boolean(this.textures.mcdf_corners || (this.cornersLoaded && this.sidecar.uniforms.mcdf_corners_in_outline));
  }

  /** The CLUT as [r, g, b, a] byte arrays. */
  #readLut() {
    const n = this.sidecar.lut_size, out = [];
    if (this.sidecar.layout === "paper") {
      const png = this.images.mcdf_outline, q = Math.floor(png.width * png.height / 4);
      for (let i = 0; i < n; i++) out.push([0, 1, 2, 3].map((k) => png.data[(k * q + i) * 4 + 1]));
    } else {
      const png = this.images.mcdf_lut;
      for (let i = 0; i < n; i++) out.push(Array.from(png.data.subarray(4 * i, 4 * i + 4)));
    }
    return out;
  }

  /** Palette swaps (spec section 9.6): {lutIndex: [r, g, b, a] bytes}; {} undoes them. */
  setPalette(swaps) {
    const gl = this.gl;
    this.palette = { ...swaps };
    const colours = this.lut.map((c, i) => (i in swaps ? swaps[i] : c));
    if (this.sidecar.layout === "paper") {
      const png = this.images.mcdf_outline, q = Math.floor(png.width * png.height / 4), data = png.data.slice();
      colours.forEach((c, i) => [0, 1, 2, 3].forEach((k) => { data[(k * q + i) * 4 + 1] = c[k]; }));
      gl.bindTexture(gl.TEXTURE_2D, this.textures.mcdf_outline);
      gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, png.width, png.height, gl.RGBA, gl.UNSIGNED_BYTE, data);
    } else {
      gl.bindTexture(gl.TEXTURE_2D, this.textures.mcdf_lut);
      gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
      gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, colours.length, 1, gl.RGBA, gl.UNSIGNED_BYTE, Uint8Array.from(colours.flat()));
    }
  }

  /** A frame's record by name (sheets made by `mcdf atlas`); undefined for none. */
  frame(name) {
    return this.frames.find((f) => f.name === name);
  }

  /**
   * Draw into the viewport rectangle (x, y from the canvas's bottom-left, as gl.viewport).
   * Options: frame (name), cutoff, outlineColour ([r, g, b, a] 0-1, or null for the file's),
   * background ([r, g, b, a] 0-1; default none), shadow ([dx, dy, softness, [r, g, b, a]]),
   * uvRect ([u0, v0, du, dv] of the sprite or frame the viewport shows; default all of it),
   * corners (default true: the corner channels, when loaded; false draws the corners rounded).
   */
  draw({ x = 0, y = 0, width, height, frame = null, cutoff = null, outlineColour = null, background = null,
         shadow = null, uvRect = [0, 0, 1, 1], corners = true } = {}) {
    const gl = this.gl, s = this.sidecar, u = s.uniforms;
    const f = frame ? this.frame(frame) : null;
    if (frame && !f) throw new Error(`no frame named ${frame}`);
    const rect = f ? [f.x / s.width, f.y / s.height, f.width / s.width, f.height / s.height] : [0, 0, 1, 1];
    gl.useProgram(this.program);
    gl.bindVertexArray(this.vao);
    for (const [sampler, unit] of Object.entries(UNITS)) {
      const location = gl.getUniformLocation(this.program, sampler);
      if (location === null) continue;
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(gl.TEXTURE_2D, this.textures[sampler] || null);
      gl.uniform1i(location, unit);
    }
    const set = (name, kind, ...values) => {
      const location = gl.getUniformLocation(this.program, name);
      if (location !== null) gl[kind](location, ...values);
    };
    set("mcdf_has_outline", "uniform1i", u.mcdf_has_outline ? 1 : 0);
    set("mcdf_has_corners", "uniform1i", corners && this.hasCorners ? 1 : 0);
    set("mcdf_corners_in_outline", "uniform1i", u.mcdf_corners_in_outline && this.cornersLoaded ? 1 : 0);
    set("mcdf_cutoff", "uniform1f", cutoff ?? (f ? f.cutoff : u.mcdf_cutoff));
    set("mcdf_outline_from_lut", "uniform1i", u.mcdf_outline_from_lut && !outlineColour ? 1 : 0);
    set("mcdf_outline_colour", "uniform4fv", outlineColour || u.mcdf_outline_colour);
    set("mcdf_background", "uniform4fv", background || [0, 0, 0, 0]);
    const [dx, dy, softness, colour] = shadow || [0, 0, 0, [0, 0, 0, 0]];
    set("mcdf_shadow_colour", "uniform4fv", colour);
    set("mcdf_shadow_offset", "uniform2f", dx, dy);
    set("mcdf_shadow_softness", "uniform1f", softness);
    set("mcdf_region_spread", "uniform1f", u.mcdf_region_spread);
    set("mcdf_outline_spread", "uniform1f", u.mcdf_outline_spread);
    set("mcdf_relsdf", "uniform2fv", u.mcdf_relsdf);
    set("mcdf_relsdf2_range", "uniform1f", u.mcdf_relsdf2_range || 0);
    set("mcdf_relsdf3_range", "uniform1f", u.mcdf_relsdf3_range || 0);
    set("mcdf_uv_rect", "uniform4f", rect[0] + uvRect[0] * rect[2], rect[1] + uvRect[1] * rect[3],
        uvRect[2] * rect[2], uvRect[3] * rect[3]);
    set("mcdf_view_rect", "uniform4f", rect[0], rect[1], rect[0] + rect[2], rect[1] + rect[3]);
    gl.viewport(x, y, width, height);
    gl.disable(gl.BLEND);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }
}
