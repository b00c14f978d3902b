// Bindings and helpers common to the light and eye passes (GLSL only).
#include "labels.glsl"
layout(local_size_x = 8, local_size_y = 8) in;

layout(std140, binding = 0) uniform FrameParamsBlock { PenFrameParams params; };
layout(push_constant) uniform ChunkBlock { PenChunk chunk; };
// Scalar values (R16 unorm or R32F): one image, or with SPEC_TILED the volume's tiles.
layout(binding = 1) uniform sampler3D volume_texture[PEN_MAX_VOLUME_TILES];
layout(binding = 2) uniform sampler1D tf_color_opacity;  // rgb: colour, a: -log2(1 - a(s))
layout(binding = 3) uniform sampler1D tf_anisotropy;     // r: g(s)

layout(constant_id = 0) const int SPEC_LIGHT = 1;
layout(constant_id = 1) const int SPEC_PHASE_PATH = 1;
layout(constant_id = 2) const int SPEC_NORMALIZATION = 0;
layout(constant_id = 3) const int SPEC_G_SOURCE = 0;
// 1 where the scene has clip planes (params.clip_counts): 0 compiles their loops out, so that
// a frame without them runs the passes it ran before clipping existed.
layout(constant_id = 9) const int SPEC_CLIP_PLANES = 0;
// Eye pass: 1 where the medium's extinction differs per channel (params.extinction): the eye's
// transmittance and each piece's integral per channel. 0: one channel's, as before it existed.
layout(constant_id = 10) const int SPEC_CHROMATIC = 0;
// Eye pass: 1 where the scene has a gradient surface term (params.surface, surface.glsl).
layout(constant_id = 11) const int SPEC_SURFACE_TERM = 0;
// 1 where the volume is held as tiles (params.volume_tiles; volume_value below).
layout(constant_id = 14) const int SPEC_TILED = 0;

float tf_coordinate(float value) {
  return (value - params.tf_domain.x) * params.tf_domain.y + params.tf_domain.z;
}

// Volume value at a world position (the box spans the outer voxel faces, DESIGN.md).
//
// Tiled (SPEC_TILED): the volume's voxels are cut into at most 2 x 2 x 2 tiles, the first along
// each axis params.volume_tiles.xyz voxels long, and tile t's image (at volume_texture[t.x +
// 2 t.y + 4 t.z]) holds its own voxels and, where a second tile follows, that tile's first
// voxel. Trilinear filtering at voxel coordinate v (voxel centres at integers) reads voxels
// floor(v) and floor(v) + 1: the tile of floor(v) holds both, so the value is the one image's,
// without seams. At the volume's faces a tile's image ends where the volume does, and its clamp
// to the edge is the volume's. No integer division (lavapipe runs it lane by lane): with two
// tiles at most per axis, the tile is whether v has passed the first tile's length.
float volume_value(vec3 x) {
  vec3 uvw = x / (2.0 * params.box_half.xyz) + 0.5;
  if (SPEC_TILED == 0) return texture(volume_texture[0], uvw).r * params.tf_domain.w;
  vec3 dims = vec3(params.volume_dims.xyz), core = vec3(params.volume_tiles.xyz);
  vec3 v = uvw * dims - 0.5;
  vec3 t = step(core, v);  // 1 past the first tile (never where an axis has one tile: v < dims)
  vec3 lo = t * core, hi = min(dims, lo + core + 1.0);
  vec3 local = (v - lo + 0.5) / (hi - lo);
  // Each image is named by a constant index (an index that differs between invocations needs
  // shaderSampledImageArrayNonUniformIndexing, which lavapipe lacks); neighbouring invocations
  // mostly take the same branch.
  float texel;
  if (t.z == 0.0) {
    if (t.y == 0.0) {
      texel = t.x == 0.0 ? texture(volume_texture[0], local).r : texture(volume_texture[1], local).r;
    } else {
      texel = t.x == 0.0 ? texture(volume_texture[2], local).r : texture(volume_texture[3], local).r;
    }
  } else {
    if (t.y == 0.0) {
      texel = t.x == 0.0 ? texture(volume_texture[4], local).r : texture(volume_texture[5], local).r;
    } else {
      texel = t.x == 0.0 ? texture(volume_texture[6], local).r : texture(volume_texture[7], local).r;
    }
  }
  return texel * params.tf_domain.w;
}

// --- Label maps (SPEC_LABELS; volume.labels, scene::LabelSetup) ---------------------------
// A sample's classification is its slot's (the label map's label there, through the scene's
// table), read from that slot's row of the label tables: the same table over the same values
// as tf_color_opacity, one row per slot. The table coordinate of such a sample carries its slot:
// 2 slot + c, c the value's coordinate within the row (kept off the row's ends so that it never
// reaches the next), which tf_lookup and g_lookup read back. Frames with a label map take the
// midpoint rule (no pre-integration, no hard surfaces inside pieces: render_frame.cpp), whose
// one sample per piece is the one place the coordinate is formed and read.
layout(constant_id = 15) const int SPEC_LABELS = 0;
layout(binding = 14) uniform usampler3D label_map;             // labels, texelFetch
layout(binding = 15) uniform usampler2D label_slots;           // label v's slot at (v % 256, v / 256)
layout(binding = 16) uniform sampler2D label_color_opacity;    // a row per slot: tf_color_opacity's
layout(binding = 17) uniform sampler2D label_anisotropy;       // a row per slot: tf_anisotropy's

int label_slot_at(ivec3 voxel) {
  uint label = texelFetch(label_map, clamp(voxel, ivec3(0), params.volume_dims.xyz - 1), 0).r;
  return int(texelFetch(label_slots, ivec2(int(label & 255u), int(label >> 8u)), 0).r);
}

// The slot at a world position: labels.glsl's pick among the eight voxels around it.
int label_slot(vec3 x) {
  vec3 v = (x / (2.0 * params.box_half.xyz) + 0.5) * vec3(params.volume_dims.xyz) - 0.5;
  vec3 base = floor(v);
  ivec3 b = ivec3(base);
  return pen_label_pick(label_slot_at(b), label_slot_at(b + ivec3(1, 0, 0)),
                        label_slot_at(b + ivec3(0, 1, 0)), label_slot_at(b + ivec3(1, 1, 0)),
                        label_slot_at(b + ivec3(0, 0, 1)), label_slot_at(b + ivec3(1, 0, 1)),
                        label_slot_at(b + ivec3(0, 1, 1)), label_slot_at(b + ivec3(1, 1, 1)),
                        v - base);
}

// The table coordinate of the sample at world position x (with a label map, carrying its slot).
float tf_coordinate_at(vec3 x) {
  float c = tf_coordinate(volume_value(x));
  if (SPEC_LABELS == 0) return c;
  return 2.0 * float(label_slot(x)) + clamp(c, params.tf_domain.z, 1.0 - params.tf_domain.z);
}

vec2 label_row_coordinate(float tc) {
  float slot = floor(0.5 * tc);
  return vec2(tc - 2.0 * slot, (slot + 0.5) / float(textureSize(label_color_opacity, 0).y));
}

// The sampled table (rgb colour, a: -log2(1 - a)) and g at a coordinate of tf_coordinate_at.
vec4 tf_lookup(float tc) {
  if (SPEC_LABELS == 0) return texture(tf_color_opacity, tc);
  return texture(label_color_opacity, label_row_coordinate(tc));
}
float g_lookup(float tc) {
  if (SPEC_LABELS == 0) return texture(tf_anisotropy, tc).r;
  return texture(label_anisotropy, label_row_coordinate(tc)).r;
}

// (t_near, t_far) of a ray through a box. Needs camera.glsl (pen_ray_box).
vec2 box_chord(vec3 origin, vec3 dir, vec3 lo, vec3 hi) {
  return pen_ray_box(origin - 0.5 * (lo + hi), dir, 0.5 * (hi - lo));
}

// The part of span (t along origin + t dir) that the clip planes keep: the cut of a convex
// region by half-spaces is an interval again (empty: x > y). Every entry of the array is
// taken, the unused ones neutral (n = 0, w = 1: everything kept), so that no loop or branch
// depends on a uniform count: lavapipe compiles shader variants for uniform-bounded loops,
// whose JIT memory LeakSanitizer then reports. `light`: the light's planes, none where the
// scene keeps the shadows of what it clips (params.clip_counts.y == 0).
vec2 planes_chord(vec3 origin, vec3 dir, vec2 span, bool light) {
  if (SPEC_CLIP_PLANES == 0) return span;
  float used = light && params.clip_counts.y == 0 ? 0.0 : 1.0;
  for (int i = 0; i < PEN_MAX_CLIP_PLANES; ++i) {
    vec4 p = params.clip_planes[i] * used + vec4(0.0, 0.0, 0.0, 1.0 - used);
    float rate = dot(p.xyz, dir), height = dot(p.xyz, origin) + p.w;  // height >= 0: kept
    float t = -height / (rate != 0.0 ? rate : 1.0);
    span.x = rate > 0.0 ? max(span.x, t) : span.x;
    span.y = rate < 0.0 ? min(span.y, t) : span.y;
    span = rate == 0.0 && height < 0.0 ? vec2(1.0, 0.0) : span;  // parallel, removed side
  }
  return span;
}

// The eye's clip box: the part of the box that is not empty under the transfer function,
// within the scene's crop box. clip_chord: a ray through it, cut by the eye's clip planes.
vec2 clip_box_chord(vec3 origin, vec3 dir) {
  return box_chord(origin, dir, params.clip_min.xyz, params.clip_max.xyz);
}
vec2 clip_chord(vec3 origin, vec3 dir) {
  return planes_chord(origin, dir, clip_box_chord(origin, dir), false);
}

// The same for the light: the region it is attenuated in (light_clip_min/max and the light's
// planes: the eye's, unless the scene keeps the shadows of what it clips).
vec2 light_chord(vec3 origin, vec3 dir) {
  vec2 span = box_chord(origin, dir, params.light_clip_min.xyz, params.light_clip_max.xyz);
  return planes_chord(origin, dir, span, true);
}

// Distance from x (kept by every plane) along the unit light direction l to where the light
// ray leaves the part the light's clip planes keep; 3e38 where no plane cuts it (every entry
// taken, as in planes_chord).
float light_plane_exit(vec3 x, vec3 l) {
  float e = 3.0e38;
  if (SPEC_CLIP_PLANES == 0) return e;
  float used = params.clip_counts.y == 0 ? 0.0 : 1.0;
  for (int i = 0; i < PEN_MAX_CLIP_PLANES; ++i) {
    vec4 p = params.clip_planes[i] * used;
    float rate = dot(p.xyz, l);
    float exit = max((dot(p.xyz, x) + p.w) / -(rate < 0.0 ? rate : -1.0), 0.0);
    e = rate < 0.0 ? min(e, exit) : e;
  }
  return e;
}

// --- Pre-integration (SPEC_PREINTEGRATION) -------------------------------------------------
// A slab's optical depth and colour from the values at its two ends: the mean of od (and of
// od * c) over the values between them, from cumulative integrals of the sampled table (see
// server/render/src/tf_tables.h), so transfer-function features narrower than the value change
// across a slab are integrated instead of missed by the midpoint sample. The colour is the
// extinction-weighted mean over the slab (self-attenuation inside one slab is neglected).
layout(binding = 8) uniform sampler1D tf_integral_a;  // (F_hi, F_lo, Gr_hi, Gr_lo), texelFetch
layout(binding = 9) uniform sampler1D tf_integral_b;  // (Gg_hi, Gg_lo, Gb_hi, Gb_lo)
layout(binding = 10) uniform usampler3D occupancy;    // 1: the brick may be visible

layout(constant_id = 4) const int SPEC_PREINTEGRATION = 0;
layout(constant_id = 5) const int SPEC_SKIPPING = 0;
layout(constant_id = 6) const int SPEC_SURFACES = 0;  // eye pass: hard surfaces inside pieces
// Eye pass: pieces end at light events (eye_pass.comp); 0 where the medium at the faces the
// light enters is too thin for them to matter (server/render/src/render_frame.cpp).
layout(constant_id = 7) const int SPEC_LIGHT_EVENTS = 1;
// Thin light (both passes; render::ThinLight): the light buffer holds the light's
// transmittance at each slab's middle plane and the eye pass lights a piece by it at the
// piece's middle (the midpoint rule); 0: the mean extinction up to the slab's front plane and
// the closed-form slab integral (slab.glsl).
layout(constant_id = 8) const int SPEC_THIN_LIGHT = 0;
// Eye pass: 1 for a point or spot light (point_light.glsl): the light's optical depth from the
// light grid (light_grid.comp), its direction, falloff and cone per piece. No light events,
// thin light or hard surfaces with it (render_frame.cpp).
layout(constant_id = 12) const int SPEC_POINT = 0;
// Eye pass: 1 where the frame models multiple scattering (quality.multiple_scattering): the
// diffuse light of server/diffusion/diffusion.h on its grid, in place of the ambient term.
layout(constant_id = 13) const int SPEC_MULTIPLE = 0;

const float PEN_OD_CAP = 1.0e6;  // kPreintegrationOdCap

// The cumulative integrals at one value, split so that differences keep their precision:
// f = (F_hi, F_lo, partial), g_hi / g_lo / g_part the same for the three colour channels.
// x is the entry coordinate (0 .. entries - 1, beyond: the end entries extend linearly).
struct PenIntegral {
  float x;
  vec3 f;
  vec3 g_hi, g_lo, g_part;
};

PenIntegral tf_integral_at(float entry_coordinate, bool with_colour) {
  PenIntegral r;
  int n = textureSize(tf_integral_a, 0);
  r.x = entry_coordinate;
  float xc = clamp(r.x, 0.0, float(n - 1));
  int i = min(int(xc), n - 2);
  float f = xc - float(i);
  float beyond = r.x - xc;  // values outside the table: the end entry's od, constant
  vec4 e0 = texelFetch(tf_color_opacity, i, 0);
  vec4 e1 = texelFetch(tf_color_opacity, i + 1, 0);
  float od0 = min(e0.a, PEN_OD_CAP), od1 = min(e1.a, PEN_OD_CAP);
  float od_end = beyond < 0.0 ? od0 : od1;
  vec4 a = texelFetch(tf_integral_a, i, 0);
  r.f = vec3(a.x, a.y, od0 * f + 0.5 * (od1 - od0) * f * f + beyond * od_end);
  if (with_colour) {
    vec4 b = texelFetch(tf_integral_b, i, 0);
    vec3 q0 = od0 * e0.rgb, q1 = od1 * e1.rgb;
    r.g_hi = vec3(a.z, b.x, b.z);
    r.g_lo = vec3(a.w, b.y, b.w);
    r.g_part = q0 * f + 0.5 * (q1 - q0) * f * f + beyond * (beyond < 0.0 ? q0 : q1);
  }
  return r;
}

PenIntegral tf_integral(float value, bool with_colour) {
  return tf_integral_at(tf_coordinate(value) * float(textureSize(tf_integral_a, 0)) - 0.5,
                        with_colour);
}

// Mean optical depth (bits per opacity_unit_distance) over the values between two slab ends,
// and (with_colour) the extinction-weighted mean colour. Ends closer than a thousandth of an
// entry: the sampled table at the middle.
vec4 tf_slab(PenIntegral a, PenIntegral b, bool with_colour) {
  float dx = b.x - a.x;
  if (abs(dx) < 1e-3) {
    float n = float(textureSize(tf_integral_a, 0));
    vec4 mid = texture(tf_color_opacity, (0.5 * (a.x + b.x) + 0.5) / n);
    return vec4(mid.rgb, min(mid.a, PEN_OD_CAP));
  }
  float df = (b.f.x - a.f.x) + (b.f.y - a.f.y) + (b.f.z - a.f.z);
  float od = max(df / dx, 0.0);
  vec3 colour = vec3(0.0);
  if (with_colour && abs(df) > 0.0) {
    vec3 dg = (b.g_hi - a.g_hi) + (b.g_lo - a.g_lo) + (b.g_part - a.g_part);
    colour = clamp(dg / df, 0.0, 1.0);
  }
  return vec4(colour, od);
}

// --- Thin features of hard surfaces (SPEC_SURFACES) ----------------------------------------
// Where a transfer function turns opaque (bone under a CT preset), a sliver of the trilinear
// field above the edge, far thinner than a piece, is an opaque body: missed between a piece's
// two ends it leaves a hole in the surface. So the eye pass of such frames samples each piece
// at five points, t = 0, 1/4, 1/2, 3/4, 1 (table coordinates c0..c4), and takes its densest
// point: the densest of the five, moved to the extremum of the parabola through it and its
// neighbours. Returns (t, c) there, and t = -1 where the densest is an end (the ends alone
// describe the piece). (The light pass samples its chords at their ends only: five samples
// made it, nine tenths of such a frame's time, 2.3 times as long for 2.76% from the
// reference against 2.87%: mri_bone at 256 slices and light 1024. Spent on slices or texels,
// that time buys more.)
vec2 pen_piece_peak(float c0, float c1, float c2, float c3, float c4) {
  float od1 = texture(tf_color_opacity, c1).a, od2 = texture(tf_color_opacity, c2).a;
  float od3 = texture(tf_color_opacity, c3).a;
  float od_ends = max(texture(tf_color_opacity, c0).a, texture(tf_color_opacity, c4).a);
  int i = od1 >= od2 && od1 >= od3 ? 1 : (od2 >= od3 ? 2 : 3);
  float od_i = i == 1 ? od1 : (i == 2 ? od2 : od3);
  float below = i == 1 ? c0 : (i == 2 ? c1 : c2);
  float at = i == 1 ? c1 : (i == 2 ? c2 : c3);
  float above = i == 1 ? c2 : (i == 2 ? c3 : c4);
  // The parabola through (-1, below), (0, at), (1, above): its extremum at u in [-1, 1].
  float curve = below + above - 2.0 * at;
  float u = curve != 0.0 ? clamp(0.5 * (below - above) / curve, -1.0, 1.0) : 0.0;
  float c = at + 0.5 * u * (above - below) + 0.5 * u * u * curve;
  float t = 0.25 * (float(i) + u);
  bool inside = od_i > od_ends && t > 0.0 && t < 1.0;
  return inside ? vec2(t, c) : vec2(-1.0, 0.0);
}

// The table coordinate at t along a piece sampled at five points, piecewise linear through
// them and through its densest point `peak` (pen_piece_peak) where that lies inside.
float pen_piece_at(float t, float c0, float c1, float c2, float c3, float c4, vec2 peak) {
  float q = clamp(t, 0.0, 1.0) * 4.0;
  int i = min(int(q), 3);
  float t0 = 0.25 * float(i), t1 = t0 + 0.25;
  float lo = i == 0 ? c0 : (i == 1 ? c1 : (i == 2 ? c2 : c3));
  float hi = i == 0 ? c1 : (i == 1 ? c2 : (i == 2 ? c3 : c4));
  if (peak.x > t0 && peak.x < t1) {  // the peak is a knot inside this segment
    if (t < peak.x) {
      hi = peak.y;
      t1 = peak.x;
    } else {
      lo = peak.y;
      t0 = peak.x;
    }
  }
  return mix(lo, hi, clamp((t - t0) / max(t1 - t0, 1e-6), 0.0, 1.0));
}

// --- Empty-space skipping (SPEC_SKIPPING) ---------------------------------------------------
// The brick of the occupancy grid containing world point x: whether it may be visible, and
// where the ray origin + t * dir enters and leaves it (so a march looks each brick up once).
bool brick_occupied(vec3 x, vec3 origin, vec3 dir, out float t_enter, out float t_exit) {
  vec3 dims = vec3(params.volume_dims.xyz);
  float side = float(params.volume_dims.w);
  vec3 voxel = (x / (2.0 * params.box_half.xyz) + 0.5) * dims;
  ivec3 count = textureSize(occupancy, 0);
  ivec3 b = clamp(ivec3(floor(voxel / side)), ivec3(0), count - 1);
  vec3 lo = (vec3(b) * side / dims - 0.5) * 2.0 * params.box_half.xyz;
  vec3 hi = (min(vec3(b + 1) * side, dims) / dims - 0.5) * 2.0 * params.box_half.xyz;
  vec3 inv = 1.0 / mix(vec3(1e-30), dir, greaterThan(abs(dir), vec3(1e-30)));
  vec3 t0 = (lo - origin) * inv, t1 = (hi - origin) * inv;
  vec3 tmin = min(t0, t1), tmax = max(t0, t1);
  t_enter = max(max(tmin.x, tmin.y), tmin.z);
  t_exit = min(min(tmax.x, tmax.y), tmax.z);
  return texelFetch(occupancy, b, 0).r != 0u;
}
