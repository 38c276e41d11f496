// mcdf reference shading for Godot 4 (canvas_item), the same shading as plugins/mcdf.frag.glsl
// (spec/mcdf-v1.md section 9.4 and the effects of section 9.6); the block between the BEGIN and
// END lines is the GLSL file's text, unchanged (tests/plugins/test_render_gl.py checks).
//
// Use: a Sprite2D or TextureRect with a ShaderMaterial of this shader; set MCDF_LAYOUT to the
// layout of your textures (a PNG set from `mcdf export` says which in mcdf.json), the textures
// below (import them Lossless, without mipmaps, without "Fix Alpha Border" or premultiplied
// alpha; they are data, not sRGB colour) and the uniforms from the file's PARM and CLUT.
// The Sprite2D's own texture only gives the size: any texture of the sprite's aspect ratio.
// Compatibility renderer: replace dFdxFine/dFdyFine below by dFdx/dFdy.
shader_type canvas_item;
render_mode blend_mix;

// The texture layout (spec/mcdf-v1.md section 9.7): 0 separate, 1 paper, 2 packed.
#define MCDF_LAYOUT 0

uniform sampler2D mcdf_fields : filter_linear, repeat_disable;    // RGBA = region fields F1..F4
uniform sampler2D mcdf_outline : filter_linear, repeat_disable;   // R = outline field O; G, B, A by layout
uniform sampler2D mcdf_indices : filter_nearest, repeat_disable;  // RGBA = region indices / 255 (separate, paper)
uniform sampler2D mcdf_lut : filter_nearest, repeat_disable;      // N x 1 CLUT, straight alpha (separate, packed)
uniform sampler2D mcdf_corners : filter_linear, repeat_disable;   // RG = corner channels K1, K2 (cRNR)

uniform bool mcdf_has_outline = true;
uniform bool mcdf_has_corners = false;                      // the file has corner channels (cRNR)
uniform bool mcdf_corners_in_outline = false;               // paper layout: K1, K2 in mcdf_outline B, A (no oIDX)
uniform bool mcdf_outline_from_lut = false;                  // true: outline colours from the CLUT (oIDX)
uniform float mcdf_cutoff : hint_range(0.0, 1.0) = 0.5;
uniform vec4 mcdf_outline_colour = vec4(0.0, 0.0, 0.0, 1.0);  // straight alpha, sRGB as is
uniform vec4 mcdf_background = vec4(0.0, 0.0, 0.0, 0.0);      // (0, 0, 0, 0) for none
uniform vec4 mcdf_shadow_colour = vec4(0.0, 0.0, 0.0, 0.0);   // alpha 0 turns the shadow off
uniform vec2 mcdf_shadow_offset = vec2(0.0, 0.0);            // texels, x right, y down
uniform float mcdf_shadow_softness = 0.0;                    // texels
uniform float mcdf_region_spread = 4.0;                      // PARM.region_spread, texels
uniform float mcdf_outline_spread = 4.0;                     // PARM.outline_spread, texels
uniform vec2 mcdf_relsdf = vec2(2.0, 10.0);                  // (b, r) for RelSDF, RelSDF 2 and 3, (0, 0) for DF, SDF
uniform float mcdf_relsdf2_range = 3.0;                      // R of RelSDF 2 (metric 4); 0 for every other metric
uniform float mcdf_relsdf3_range = 5.0;                      // R of RelSDF 3 (metric 5, the default); 0 for every other metric

// The two terms of fwidth apart, of four values: (abs(dFdx(v)), abs(dFdy(v))), with fine (per
// 2x2 quad row and column) derivatives, spec section 9.3.
vec4 mcdf_dx(vec4 v) {
    return abs(dFdxFine(v));
}

vec4 mcdf_dy(vec4 v) {
    return abs(dFdyFine(v));
}

// fwidth from the same two terms.
float mcdf_fwidth(float v) {
    return mcdf_dx(vec4(v)).x + mcdf_dy(vec4(v)).x;
}

// BEGIN mcdf-shading
// Written in the common subset of GLSL 3.30 and Godot's shading language:
// plugins/mcdf.gdshader holds exactly the same text (tests/plugins/test_render_gl.py checks).

vec4 mcdf_premultiply(vec4 c) {
    return vec4(c.rgb * c.a, c.a);
}

// One of four values by slot 0-3, without dynamic indexing.
float mcdf_pick(vec4 v, int slot) {
    return slot == 0 ? v.x : (slot == 1 ? v.y : (slot == 2 ? v.z : v.w));
}

int mcdf_pick_index(ivec4 v, int slot) {
    return slot == 0 ? v.x : (slot == 1 ? v.y : (slot == 2 ? v.z : v.w));
}

// ---- texture access: the layouts of section 9.7, chosen by MCDF_LAYOUT (0 separate,
// 1 paper, 2 packed). Index and CLUT data are read with texelFetch, so their filtering never
// matters; data channels hold bytes v / 255 (or v * 257 / 65535 in 16-bit textures).

// The texel under the texel-space point p (nearest, clamp to edge), p rounded to 1/256 texel
// first (section 9.2), as the field taps are; all textures but the CLUT have the fields' size.
ivec2 mcdf_texel_at(vec2 p) {
    ivec2 last = textureSize(mcdf_fields, 0) - ivec2(1);
    return clamp(ivec2(floor(floor(p * 256.0 + vec2(0.5)) / 256.0)), ivec2(0), last);
}

ivec4 mcdf_bytes(vec4 v) {
    return ivec4(floor(v * 255.0 + vec4(0.5)));
}

// The four CLUT indices of the texel under p.
ivec4 mcdf_indices_at(vec2 p) {
#if MCDF_LAYOUT == 2
    ivec4 v = mcdf_bytes(texelFetch(mcdf_outline, mcdf_texel_at(p), 0));
    return ivec4(v.y & 15, v.y >> 4, v.z & 15, v.z >> 4);
#else
    return mcdf_bytes(texelFetch(mcdf_indices, mcdf_texel_at(p), 0));
#endif
}

// The CLUT index of the outline colour of the texel under p (section 8.5).
int mcdf_outline_index_at(vec2 p) {
    ivec4 v = mcdf_bytes(texelFetch(mcdf_outline, mcdf_texel_at(p), 0));
#if MCDF_LAYOUT == 2
    return v.w;
#elif MCDF_LAYOUT == 1
    return v.z;
#else
    return v.y;
#endif
}

#if MCDF_LAYOUT == 1
// The paper layout keeps the CLUT in the outline texture's G channel: component k of entry i
// at texel k q + i in row-major order, q = floor(width height / 4).
float mcdf_lut_byte(int at, int width) {
    return texelFetch(mcdf_outline, ivec2(at % width, at / width), 0).g;
}
#endif

// The corner channels K1, K2 at uv (section 8.9), filtered: mcdf_corners RG, or in the paper
// layout of a file without oIDX B and A of mcdf_outline (section 9.7).
vec2 mcdf_corners_at(vec2 uv) {
#if MCDF_LAYOUT == 1
    if (mcdf_corners_in_outline) {
        return texture(mcdf_outline, uv).ba;
    }
#endif
    return texture(mcdf_corners, uv).rg;
}

// CLUT entry i, straight alpha.
vec4 mcdf_lut_entry(int i) {
#if MCDF_LAYOUT == 1
    ivec2 size = textureSize(mcdf_outline, 0);
    int q = (size.x * size.y) / 4;
    return vec4(mcdf_lut_byte(i, size.x), mcdf_lut_byte(q + i, size.x), mcdf_lut_byte(2 * q + i, size.x),
                mcdf_lut_byte(3 * q + i, size.x));
#else
    return texelFetch(mcdf_lut, ivec2(i, 0), 0);
#endif
}

// CLUT entry i, premultiplied.
vec4 mcdf_lut_colour(int i) {
    return mcdf_premultiply(mcdf_lut_entry(i));
}

// The outline's colour at the texel-space point p, premultiplied: the CLUT colour its outline
// colour index names, or mcdf_outline_colour (a file without oIDX, or an override).
vec4 mcdf_ink_at(vec2 p) {
    return mcdf_outline_from_lut ? mcdf_lut_colour(mcdf_outline_index_at(p)) : mcdf_premultiply(mcdf_outline_colour);
}

// Slots of the largest and the second largest field; ties go to the lower slot.
ivec2 mcdf_top_two(vec4 f) {
    int s1 = 0;
    if (f.y > mcdf_pick(f, s1)) { s1 = 1; }
    if (f.z > mcdf_pick(f, s1)) { s1 = 2; }
    if (f.w > mcdf_pick(f, s1)) { s1 = 3; }
    int s2 = s1 == 0 ? 1 : 0;
    for (int s = s2 + 1; s < 4; s++) {
        if (s != s1 && mcdf_pick(f, s) > mcdf_pick(f, s2)) { s2 = s; }
    }
    return ivec2(s1, s2);
}

// Section 9.2: the bilinear numerators of the four region fields at the texel-space point p,
// exact integers that no rounding order can reorder. The pixel centre less half a texel is
// rounded to 1/256 texel; the four taps' weights are products of whole 1/256ths. Samples are
// taken on the 16-bit scale (8-bit ones as q * 257, which orders and ties exactly as q), so
// the numerators stay below 2^32: the field value is N / (65536 * 65535).
uvec4 mcdf_field_texel(ivec2 t) {
    return uvec4(floor(texelFetch(mcdf_fields, t, 0) * 65535.0 + vec4(0.5)));
}

uvec4 mcdf_field_numerators(vec2 p) {
    ivec2 last = textureSize(mcdf_fields, 0) - ivec2(1);
    ivec2 u = ivec2(floor((p - vec2(0.5)) * 256.0 + vec2(0.5)));
    ivec2 a = u & ivec2(255);
    ivec2 t0 = clamp((u - a) / 256, ivec2(0), last);
    ivec2 t1 = clamp((u - a) / 256 + ivec2(1), ivec2(0), last);
    uint ax = uint(a.x);
    uint ay = uint(a.y);
    uvec4 top = mcdf_field_texel(t0) * (256u - ax) + mcdf_field_texel(ivec2(t1.x, t0.y)) * ax;
    uvec4 bottom = mcdf_field_texel(ivec2(t0.x, t1.y)) * (256u - ax) + mcdf_field_texel(t1) * ax;
    return top * (256u - ay) + bottom * ay;
}

uint mcdf_pick_uint(uvec4 v, int slot) {
    return slot == 0 ? v.x : (slot == 1 ? v.y : (slot == 2 ? v.z : v.w));
}

// Section 9.4: slots of the largest and the second largest numerator; ties go to the lower slot.
ivec2 mcdf_top_two_exact(uvec4 n) {
    int s1 = 0;
    if (n.y > mcdf_pick_uint(n, s1)) { s1 = 1; }
    if (n.z > mcdf_pick_uint(n, s1)) { s1 = 2; }
    if (n.w > mcdf_pick_uint(n, s1)) { s1 = 3; }
    int s2 = s1 == 0 ? 1 : 0;
    for (int s = s2 + 1; s < 4; s++) {
        if (s != s1 && mcdf_pick_uint(n, s) > mcdf_pick_uint(n, s2)) { s2 = s; }
    }
    return ivec2(s1, s2);
}

// Catmull-Rom weights of the taps i0 - 1 .. i0 + 2 at the fraction a (section 8.4.6).
vec4 mcdf_catmull_rom(float a) {
    float a2 = a * a;
    float a3 = a2 * a;
    return 0.5 * vec4(-a3 + 2.0 * a2 - a, 3.0 * a3 - 5.0 * a2 + 2.0, -3.0 * a3 + 4.0 * a2 + a, a3 - a2);
}

// RelSDF 3 (metric 5, section 8.4.6): at the texel-space point p, the bicubic (Catmull-Rom)
// sample N of the squared taps q = (R t)^2 and the gradient (N_u, N_v): the bilinear sample of
// the taps' central differences (q[i + 1] - q[i - 1]) / 2, whose weights over the same 4 x 4
// taps are cu along the axis and (0, 1 - a, a, 0) across it. vec3(N, N_u, N_v).
vec3 mcdf_relsdf3_at(vec2 p) {
    ivec2 last = textureSize(mcdf_outline, 0) - ivec2(1);
    vec2 u = p - vec2(0.5);
    vec2 i0 = floor(u);
    vec2 a = u - i0;
    vec4 wx = mcdf_catmull_rom(a.x);
    vec4 wy = mcdf_catmull_rom(a.y);
    vec4 cx = 0.5 * vec4(a.x - 1.0, -a.x, 1.0 - a.x, a.x);
    vec4 cy = 0.5 * vec4(a.y - 1.0, -a.y, 1.0 - a.y, a.y);
    vec4 lx = vec4(0.0, 1.0 - a.x, a.x, 0.0);
    vec4 ly = vec4(0.0, 1.0 - a.y, a.y, 0.0);
    vec3 n = vec3(0.0);
    for (int j = 0; j < 4; j++) {
        float row = 0.0;
        float row_u = 0.0;
        float row_v = 0.0;
        for (int i = 0; i < 4; i++) {
            ivec2 t = clamp(ivec2(i0) + ivec2(i - 1, j - 1), ivec2(0), last);
            float x = mcdf_relsdf3_range * texelFetch(mcdf_outline, t, 0).r;
            row += x * x * mcdf_pick(wx, i);
            row_u += x * x * mcdf_pick(cx, i);
            row_v += x * x * mcdf_pick(lx, i);
        }
        n += vec3(row * mcdf_pick(wy, j), row_u * mcdf_pick(ly, j), row_v * mcdf_pick(cy, j));
    }
    return n;
}

// The box filter's coverage of a pixel by a straight edge (section 9.4, box): d the signed
// value at the pixel centre of a quantity that is 0 on the edge (positive inside), (gx, gy) its
// change over one pixel along x and y, in the same unit, least the floor of the larger. Linear
// (d / m) while the edge crosses two opposite sides of the pixel, quadratic where it cuts off a
// corner; axis-aligned (n = 0) the linear ramp.
float mcdf_box_coverage(float d, float gx, float gy, float least) {
    float m = max(max(abs(gx), abs(gy)), least);
    float n = min(abs(gx), abs(gy));
    float p = 0.5 * (m - n);
    float s = abs(d);
    float e = clamp(s - p, 0.0, n);
    float f = min((min(s, p) + e - e * e / max(n + n, 1e-30)) / m, 0.5);
    return d < 0.0 ? 0.5 - f : 0.5 + f;
}

// RelSDF 3's outline coverage at the texel-space point p, k = the largest f / w drawn: the box
// coverage of 2 (k - x) max(x, k / 4), whose zero is the edge, with x = sqrt(max(N, 0)) = f / w
// and (N_u fwidth(p.x), N_v fwidth(p.y)) the change of N over a pixel along x and y (quad
// differences of x would miss a thin line's cusp).
// With outline corners (section 8.9, version 1.7; corner the corner samples K, used when
// stroke is true), X = median(X1, X2, x), X_i = (R + 1) K_i - 1: the sharp corners of the
// strokes; where X is not x, the coverage is box(k - X, dFdx(X), dFdy(X)) (taken everywhere).
float mcdf_relsdf3_coverage(vec2 p, float k, bool stroke, vec2 corner) {
    vec3 n = mcdf_relsdf3_at(p);
    float gx = n.y * mcdf_fwidth(p.x);
    float gy = n.z * mcdf_fwidth(p.y);
    float x = sqrt(max(n.x, 0.0));
    float sharp = x;
    if (stroke) {
        vec2 c = (mcdf_relsdf3_range + 1.0) * corner - vec2(1.0);
        sharp = max(min(c.x, c.y), min(max(c.x, c.y), x));
    }
    vec2 ramp = vec2(mcdf_dx(vec4(sharp)).x, mcdf_dy(vec4(sharp)).x);
    if (sharp != x) {
        return mcdf_box_coverage(k - sharp, ramp.x, ramp.y, 0.000001);
    }
    return mcdf_box_coverage(2.0 * (k - x) * max(x, 0.25 * k), gx, gy, 0.000001);
}

// RelSDF 2 (metric 4, section 9.2): the outline at the texel-space point p: -f / w from a
// bicubic (Catmull-Rom) sample n of the squared relative distance, -R sqrt(max(n, 0)); for
// RelSDF 3 (metric 5) -sqrt(max(n, 0)) of mcdf_relsdf3_at; for the other metrics the
// bilinear sample.
float mcdf_outline_at(vec2 p, vec2 size) {
    if (mcdf_relsdf3_range > 0.0) {
        return -sqrt(max(mcdf_relsdf3_at(p).x, 0.0));
    }
    if (mcdf_relsdf2_range <= 0.0) {
        return texture(mcdf_outline, p / size).r;
    }
    ivec2 last = textureSize(mcdf_outline, 0) - ivec2(1);
    vec2 u = p - vec2(0.5);
    vec2 i0 = floor(u);
    vec2 a = u - i0;
    vec4 wx = mcdf_catmull_rom(a.x);
    vec4 wy = mcdf_catmull_rom(a.y);
    float n = 0.0;
    for (int j = 0; j < 4; j++) {
        float row = 0.0;
        for (int i = 0; i < 4; i++) {
            ivec2 t = clamp(ivec2(i0) + ivec2(i - 1, j - 1), ivec2(0), last);
            row += texelFetch(mcdf_outline, t, 0).r * mcdf_pick(wx, i);
        }
        n += row * mcdf_pick(wy, j);
    }
    return -mcdf_relsdf2_range * sqrt(max(n, 0.0));
}

// Where mcdf_outline_at draws the outline's edge: the cutoff, or for RelSDF 2 and 3 -k, with
// k = min(b^(r (0.5 - c)), 0.96875 R) the largest f / w drawn (eq. 2 after sampling).
float mcdf_outline_level() {
    float range = mcdf_relsdf3_range > 0.0 ? mcdf_relsdf3_range : mcdf_relsdf2_range;
    if (range <= 0.0) {
        return mcdf_cutoff;
    }
    return -min(pow(mcdf_relsdf.x, mcdf_relsdf.y * (0.5 - mcdf_cutoff)), 0.96875 * range);
}

// Effect (section 9.6): signed distance in texels (positive inside) from the outline's drawn
// edge: exact for DF and SDF; for RelSDF f / w - f_c / w, from its inverse b^(r (0.5 - o)),
// that is the distance of a line of half thickness 1 texel.
float mcdf_outline_distance(float o) {
    if (mcdf_relsdf2_range > 0.0 || mcdf_relsdf3_range > 0.0) {
        return o - mcdf_outline_level();  // RelSDF 2 and 3: k - f / w, as RelSDF's
    }
    if (mcdf_relsdf.y > 0.0) {
        return pow(mcdf_relsdf.x, mcdf_relsdf.y * (0.5 - mcdf_cutoff)) - pow(mcdf_relsdf.x, mcdf_relsdf.y * (0.5 - o));
    }
    return (o - mcdf_cutoff) * 2.0 * mcdf_outline_spread;
}

// Effect (section 9.6): the sprite's alpha at the texel-space point shifted back by the
// offset, its edges ramped over the softness (texels, at least one pixel), in the shadow
// colour. g * region_spread is the distance in texels from a region boundary.
vec4 mcdf_shadow(vec2 uv, vec2 size) {
    vec2 p = uv * size - mcdf_shadow_offset;
    float texels_per_pixel = 0.5 * (mcdf_fwidth(p.x) + mcdf_fwidth(p.y));
    float k = max(max(mcdf_shadow_softness, texels_per_pixel), 0.000001);
    vec4 f = texture(mcdf_fields, p / size);
    ivec4 idx = mcdf_indices_at(p);
    ivec2 s = mcdf_top_two(f);
    float g = mcdf_pick(f, s.x) - mcdf_pick(f, s.y);
    float t = clamp(0.5 + g * mcdf_region_spread / k, 0.0, 1.0);
    float a2 = mcdf_lut_entry(mcdf_pick_index(idx, s.y)).a;
    float a1 = mcdf_lut_entry(mcdf_pick_index(idx, s.x)).a;
    float alpha = a2 + (a1 - a2) * t;
    if (mcdf_has_outline) {
        float o = mcdf_outline_at(p, size);
        float coverage = clamp(0.5 + mcdf_outline_distance(o) / k, 0.0, 1.0);
        alpha = max(alpha, coverage * mcdf_ink_at(p).a);
    }
    return mcdf_premultiply(mcdf_shadow_colour) * alpha;
}

// The colour of the sprite at uv, straight alpha (section 9.4, then the effects).
vec4 mcdf_shade(vec2 uv) {
    vec2 size = vec2(textureSize(mcdf_fields, 0));

    // the two largest region fields blend their colours by the box coverage of the pixel by
    // their boundary (g = 0), whose change over a pixel along x and y is that of the two fields:
    // the derivatives of each of the four fields (not of the selected ones, which jump where the
    // runner-up changes), summed for the two slots chosen; the numerators are whole numbers, so
    // the sums are 0 or at least 1
    uvec4 n = mcdf_field_numerators(uv * size);
    vec4 nf = vec4(n);
    vec4 dx = mcdf_dx(nf);
    vec4 dy = mcdf_dy(nf);
    ivec4 idx = mcdf_indices_at(uv * size);
    ivec2 s = mcdf_top_two_exact(n);
    float g = float(mcdf_pick_uint(n, s.x) - mcdf_pick_uint(n, s.y));
    float gx = mcdf_pick(dx, s.x) + mcdf_pick(dx, s.y);
    float gy = mcdf_pick(dy, s.x) + mcdf_pick(dy, s.y);
    float t = mcdf_box_coverage(g, gx, gy, 1.0);
    // corner channels (section 8.9): in a RelSDF 3 file, where the nearest outline sample is
    // below its maximum (outline mode, version 1.7) they are the strokes' corners, else region corners
    vec2 corner = vec2(1.0, 0.0);
    bool stroke = false;
    if (mcdf_has_corners) {
        corner = mcdf_corners_at(uv);
        stroke = mcdf_has_outline && mcdf_relsdf3_range > 0.0
                 && texelFetch(mcdf_outline, mcdf_texel_at(uv * size), 0).r * 65535.0 < 65534.5;
    }
    if (mcdf_has_corners && !stroke) {
        // region corners: M = median(P1, P2, S), S = N[lower slot] - N[higher],
        // P = 2 K - 1 in field units (N / (65536 * 65535)); t_lower = box(M, gx, gy, 1)
        vec2 k = (2.0 * corner - vec2(1.0)) * (65536.0 * 65535.0);
        float lower = s.x < s.y ? g : -g;
        float m = max(min(k.x, k.y), min(max(k.x, k.y), lower));
        float t_lower = mcdf_box_coverage(m, gx, gy, 1.0);
        t = s.x < s.y ? t_lower : 1.0 - t_lower;
    }
    vec4 c2 = mcdf_lut_colour(mcdf_pick_index(idx, s.y));
    vec4 colour = c2 + (mcdf_lut_colour(mcdf_pick_index(idx, s.x)) - c2) * t;

    // the outline over the colour
    if (mcdf_has_outline) {
        float coverage = 0.0;
        if (mcdf_relsdf3_range > 0.0) {
            coverage = mcdf_relsdf3_coverage(uv * size, -mcdf_outline_level(), stroke, corner);
        } else {
            float o = mcdf_outline_at(uv * size, size);
            coverage = clamp(0.5 + (o - mcdf_outline_level()) / max(mcdf_fwidth(o), 0.000001), 0.0, 1.0);
        }
        colour = colour + (mcdf_ink_at(uv * size) - colour) * coverage;
    }

    // the shadow under the sprite
    if (mcdf_shadow_colour.a > 0.0) {
        colour = colour + mcdf_shadow(uv, size) * (1.0 - colour.a);
    }

    // the image over the background
    colour = colour + mcdf_premultiply(mcdf_background) * (1.0 - colour.a);
    // straight alpha; a pixel whose alpha rounds to 0 in 8 bits is (0, 0, 0, 0)
    return colour.a * 255.0 >= 0.5 ? vec4(colour.rgb / colour.a, colour.a) : vec4(0.0);
}
// END mcdf-shading

void fragment() {
    COLOR = mcdf_shade(UV);
}
