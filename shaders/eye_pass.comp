#version 450
// Eye pass of the half-angle slicer: one invocation per pixel marches its eye ray through the
// chunk's slabs (between the same planes the light pass used), front to back, compositing each
// piece of the ray lit by its slab's light buffer. Equivalent to compositing slice polygons
// (RTVG 6.1) but the ray is clipped to the non-empty part of the box, so no fragment is spent
// outside it, and it stops once what lies behind cannot change it by a tenth of the target.
// Each piece's in-scattering is the closed-form slab integral of shaders/common/slab.glsl:
// the eye's and the light's attenuation inside the slab are exact for its extinction, so opaque
// media reach the Lommel-Seeliger limit and dense ones converge at a thin medium's slice count.
#extension GL_GOOGLE_include_directive : require
#include "glsl_prelude.glsl"
#include "frame_params.glsl"
#include "optics.glsl"
#include "phase.glsl"
#include "phase_table.glsl"
#include "multiple.glsl"
#include "point_light.glsl"
#include "camera.glsl"
#include "slab.glsl"
#include "surface.glsl"
#include "pass_common.glsl"

layout(binding = 4) uniform sampler2DArray light_buffers;  // the light pass's mean extinction
layout(binding = 5) uniform sampler2D phase_table;         // renormalized HG over (theta, g)
layout(binding = 6, rgba32f) uniform image2D eye_state;    // (C.rgb, T) between chunks
layout(binding = 7) uniform writeonly image2D frame_out;   // final premultiplied RGBA
layout(binding = 11) uniform sampler1D mie_table;  // linear RGB over phase_table.glsl's u,
                                                   // renormalized (max 1 per channel)
layout(binding = 12) uniform sampler3D light_grid;  // SPEC_POINT: mean extinction to the light

// A point or spot light's optical depth at x (nepers, densest channel): the grid's mean
// extinction along the light's path there (light_grid.comp) times that path's exact length,
// inside the light's box and clip planes, up to the light.
// Multiple scattering's diffuse light (SPEC_MULTIPLE): server/diffusion/diffusion.h's Field,
// cell-centred over the volume box: [0] the fluence (rgb), [1] the similarity beam's excess
// (rgb), [2..4] each channel's flux (xyz).
layout(binding = 13) uniform sampler3D multiple_field[5];

// The diffuse light's source at x for an eye ray along dir, per unit of the scattering colour
// (multiple.glsl), as diffusion::source computes it.
vec3 multiple_source(vec3 x, vec3 dir, float one_minus_cos, float one_plus_cos) {
  vec3 u = x / (2.0 * params.box_half.xyz) + 0.5;
  vec3 to_eye = -dir;
  vec3 flux = vec3(dot(texture(multiple_field[2], u).xyz, to_eye),
                   dot(texture(multiple_field[3], u).xyz, to_eye),
                   dot(texture(multiple_field[4], u).xyz, to_eye));
  return pen_multiple_source(texture(multiple_field[0], u).rgb, flux,
                             texture(multiple_field[1], u).rgb, params.multiple.x, one_minus_cos,
                             one_plus_cos);
}

float grid_depth(vec3 x) {
  vec3 to = params.light_position.xyz - x;
  float reach = length(to);
  if (!(reach > 0.0)) return 0.0;
  vec2 span = light_chord(x, to / reach);
  float path = max(min(span.y, reach) - max(span.x, 0.0), 0.0);
  vec3 n = vec3(params.grid_nodes.xyz);
  return path * texture(light_grid, ((x - params.grid_min.xyz) * params.grid_scale.xyz + 0.5) / n).r;
}

// The light as a ray (or, for a point light, a piece of it) sees it: the cosines of the phase
// angle in cancellation-free form, the 2D table's u, and the radiance times what of the phase
// function does not vary along it (all of it for a constant g; the Mie table's part otherwise).
struct RayLight {
  float one_minus_cos, one_plus_cos, table_u;
  vec3 lit, table_lit;
};
RayLight ray_light(vec3 dir, vec3 light_dir, vec3 light_radiance) {
  RayLight r;
  vec3 to_light_minus = dir - light_dir;
  vec3 to_light_plus = dir + light_dir;
  r.one_minus_cos = 0.5 * dot(to_light_minus, to_light_minus);
  r.one_plus_cos = 0.5 * dot(to_light_plus, to_light_plus);
  r.table_u = SPEC_PHASE_PATH == PEN_PHASE_TABLE ? pen_phase_table_u(r.one_minus_cos, r.one_plus_cos) : 0.0;
  r.lit = light_radiance;
  if (SPEC_PHASE_PATH == PEN_PHASE_ISOTROPIC) r.lit *= pen_isotropic(SPEC_NORMALIZATION);
  if (SPEC_PHASE_PATH == PEN_PHASE_PER_PIXEL)
    r.lit *= pen_hg(r.one_minus_cos, r.one_plus_cos, params.phase.x, SPEC_NORMALIZATION);
  // Tabulated (Mie) phase: one lookup per ray, per channel; HG's share of the blend per ray
  // for constant g, per sample otherwise.
  r.table_lit = vec3(0.0);
  float hg_share = 1.0 - params.phase_table.w;
  if (SPEC_PHASE_PATH == PEN_PHASE_MIE) {
    float u = pen_phase1d_u(r.one_minus_cos, r.one_plus_cos);
    vec3 p = texture(mie_table, pen_phase1d_texcoord(u, textureSize(mie_table, 0))).rgb;
    r.table_lit = light_radiance * params.phase_table.w * p * params.phase_table.rgb;
    r.lit = r.table_lit;
    if (SPEC_G_SOURCE == PEN_G_CONSTANT && hg_share > 0.0)
      r.lit += light_radiance * hg_share *
               pen_hg(r.one_minus_cos, r.one_plus_cos, params.phase.x, SPEC_NORMALIZATION);
  }
  return r;
}

float phase_value(float one_minus_cos, float one_plus_cos, float table_u, float g) {
  if (SPEC_PHASE_PATH == PEN_PHASE_TABLE) {
    vec2 size = vec2(textureSize(phase_table, 0));
    vec2 tc = (vec2(table_u, pen_phase_table_v(g)) * (size - 1.0) + 0.5) / size;
    float renormalized = texture(phase_table, tc).r;
    return SPEC_NORMALIZATION == PEN_NORM_NORMALIZED ? renormalized * pen_hg_peak(g)
                                                     : renormalized;
  }
  return pen_hg(one_minus_cos, one_plus_cos, g, SPEC_NORMALIZATION);
}

// The distances along the eye ray from tau to where three affine differences v + w t (per
// component, t from tau) change sign, given inv_w = 1 / w (0 where w is 0: that difference
// never changes); 3e38 for those that do not ahead. However close: in an opaque medium the two
// sides of a crossing differ by sigma times its distance. Only crossings that round to tau
// itself are left (they could not end a piece), and those closer than `least`: the echo, in
// rounding, of the crossing that ended the previous piece.
vec3 pen_crossings(vec3 v, vec3 inv_w, float tau, float least) {
  vec3 d = -v * inv_w;
  bvec3 ahead = bvec3(uvec3(greaterThan(vec3(tau) + d, vec3(tau))) & uvec3(greaterThan(d, vec3(least))));
  return mix(vec3(3.0e38), d, ahead);
}

// 1 / w per component, 0 where w is 0.
vec3 pen_inverse_or_zero(vec3 w) {
  bvec3 moving = notEqual(w, vec3(0.0));
  return mix(vec3(0.0), 1.0 / mix(vec3(1.0), w, moving), moving);
}

// Chromatic attenuation (SPEC_CHROMATIC): channel c's optical depths are params.extinction[c]
// times the densest channel's, which the tables and the light buffer hold, and every term of
// the slab integral (slab.glsl) is linear in them: a piece's opacity and its shadowed
// in-scattering per channel are those of its depths scaled. One channel's, splatted, otherwise.
vec3 piece_opacity(float od_bits, float d_over_u) {
  if (SPEC_CHROMATIC == 0) return vec3(pen_od_opacity(od_bits, d_over_u));
  vec3 k = params.extinction.rgb;
  return vec3(pen_od_opacity(od_bits * k.r, d_over_u), pen_od_opacity(od_bits * k.g, d_over_u),
              pen_od_opacity(od_bits * k.b, d_over_u));
}
vec3 piece_scatter(float sigma_len, float p_a, float p_b) {
  if (SPEC_CHROMATIC == 0) return vec3(pen_affine_scatter(sigma_len, p_a, p_b));
  vec3 k = params.extinction.rgb;
  return vec3(pen_affine_scatter(k.r * sigma_len, k.r * p_a, k.r * p_b),
              pen_affine_scatter(k.g * sigma_len, k.g * p_a, k.g * p_b),
              pen_affine_scatter(k.b * sigma_len, k.b * p_a, k.b * p_b));
}
// Thin light's transmittance per channel: the densest channel's to the power of each k.
vec3 thin_light(float t) {
  if (SPEC_CHROMATIC == 0) return vec3(t);
  return t > 0.0 ? exp2(log2(t) * params.extinction.rgb) : vec3(0.0);
}

// The volume's gradient at x from its values on the tetrahedron of half-size h around it
// (surface.glsl): the skin's normal and the surface term's.
vec3 volume_gradient(vec3 x, vec3 h) {
  return pen_tetra_gradient(volume_value(x + h), volume_value(x + h * vec3(1.0, -1.0, -1.0)),
                            volume_value(x + h * vec3(-1.0, 1.0, -1.0)),
                            volume_value(x + h * vec3(-1.0, -1.0, 1.0)), h);
}

void main() {
  // Dispatched over params.eye_window only: every other pixel's ray misses the clip box, and
  // the frame there was cleared to the background (render_frame.cpp).
  ivec2 pixel = ivec2(gl_GlobalInvocationID.xy) + params.eye_window.xy;
  ivec2 size = ivec2(params.image_size.xy);
  if (pixel.x >= params.eye_window.z || pixel.y >= params.eye_window.w) return;

  int flags = chunk.range.z;
  bool first = (flags & PEN_FLAG_FIRST_CHUNK) != 0;
  bool last = (flags & PEN_FLAG_LAST_CHUNK) != 0;

  vec3 origin, dir;
  // The frame pixel this invocation renders (a preview renders a window of the frame at its
  // own resolution: params.viewport).
  vec2 frame_pixel = params.viewport.xy + (vec2(pixel) + 0.5) * params.viewport.zw - 0.5;
  vec2 ndc = pen_pixel_ndc(frame_pixel.x, frame_pixel.y, params.image_size.z, params.image_size.w);
  pen_camera_ray(int(params.camera_right.w), params.camera_position.xyz,
                 params.camera_forward.xyz, params.camera_right.xyz, params.camera_up.xyz,
                 params.camera_position.w, params.camera_forward.w, ndc, origin, dir);

  vec3 s = params.slice_axis.xyz;
  float sd = dot(s, dir);
  // Chunks arrive in light order (ascending k). Where the ray runs along s that is front to
  // back for this pixel and the march continues from the state; otherwise each chunk lies in
  // front of what came before and is composited over it. Decided per pixel, so wide
  // perspective frusta whose edge rays cross the slice planes the other way stay right.
  bool back_to_front = sd < 0.0;
  vec4 prev = first ? vec4(0.0, 0.0, 0.0, 1.0) : imageLoad(eye_state, pixel);
  // The eye's transmittance per channel; a chromatic frame keeps it between chunks in the
  // eye state's second half (its rows below the frame's).
  vec3 prev_t = vec3(prev.a);
  if (SPEC_CHROMATIC != 0 && !first) prev_t = imageLoad(eye_state, pixel + ivec2(0, size.y)).rgb;
  vec3 radiance = back_to_front ? vec3(0.0) : prev.rgb;
  vec3 transmittance = back_to_front ? vec3(1.0) : prev_t;

  vec2 box_span = clip_box_chord(origin, dir);
  vec2 span = planes_chord(origin, dir, box_span, false);
  if (span.x < span.y && max(max(transmittance.r, transmittance.g), transmittance.b) > 0.0) {
    // Positions are taken from the point where the ray enters the clip box, p0 (put exactly
    // on its face), and the distance tau from it: a camera far away costs no precision in the
    // slab fractions or the light's exit distances (x = origin + t dir would round to ulp(t)).
    vec3 centre = 0.5 * (params.clip_min.xyz + params.clip_max.xyz);
    vec3 half_extent = 0.5 * (params.clip_max.xyz - params.clip_min.xyz);
    vec3 p0 = origin + span.x * dir;
    // (A ray that a clip plane cuts first starts on the plane, where no face snaps it.)
    if (span.x > 0.0 && span.x == box_span.x)
      p0 = centre + pen_snap_to_box(p0 - centre, half_extent);
    float chord = span.y - span.x;
    float ds = params.slice_step.x;
    float dl = params.slice_step.y;  // light-ray length between two planes
    // Slab k lies between the planes q = k and q = k + 1 (q: position along s in slab units;
    // plane k of the plan sits at its middle, q = k + 1/2).
    float q0 = (dot(s, p0) - (params.slice_axis.w - 0.5 * ds)) / ds;
    float dq = sd / ds;
    int k0 = chunk.range.x, k1 = chunk.range.y;
    // The part of the chord inside this chunk's slabs, q in [k0, k1]; the first and the last
    // chunk are open-ended, so an end of the chord rounded just outside the planes' extent
    // still belongs to them.
    float q_a = k0 == 0 ? -1e30 : float(k0);
    float q_b = k1 == params.slice_count.x ? 1e30 : float(k1);
    float tau_lo = 0.0, tau_hi = chord;
    if (abs(dq) > 1e-30) {
      float ta = (q_a - q0) / dq, tb = (q_b - q0) / dq;
      tau_lo = max(tau_lo, min(ta, tb));
      tau_hi = min(tau_hi, max(ta, tb));
    } else if (q0 < q_a || q0 >= q_b) {
      tau_hi = tau_lo;  // parallel to the planes, inside another chunk's slab
    }
    int k_step = sd > 0.0 ? 1 : -1;
    float inv_dq = abs(dq) > 1e-30 ? 1.0 / dq : 0.0;
    // The slab the march starts in: q a ten-thousandth of a slab ahead of tau_lo.
    int k = clamp(int(floor(q0 + tau_lo * dq + float(k_step) * 1e-4)), k0, k1 - 1);
    // Pieces are at most two plane spacings long: a ray nearly parallel to the planes (wide
    // fields of view, a camera inside the volume) is still sampled at the plane spacing, each
    // piece lit from its own point of the slab's light buffer.
    float max_piece = 2.0 * ds;

    float inv_u = params.box_half.w;
    vec3 light_dir = params.light_dir.xyz;
    // pen_light_exits (slab.glsl) as one multiply per piece end: (face - x) / l per axis, the
    // faces the light points at, 3e38 on axes the light is parallel to.
    // The faces of the box the light is attenuated in (the clip box, or with clip.shadows
    // "keep" the box before the scene's crop), from its centre; the light's clip planes add
    // their own exit (light_plane_exit) where the scene has them.
    vec3 light_centre = 0.5 * (params.light_clip_min.xyz + params.light_clip_max.xyz);
    vec3 light_half = 0.5 * (params.light_clip_max.xyz - params.light_clip_min.xyz);
    bool light_planes = SPEC_CLIP_PLANES != 0;
    vec3 exit_face = mix(-light_half, light_half, greaterThan(light_dir, vec3(0.0)));
    vec3 exit_scale = mix(vec3(0.0), 1.0 / light_dir, notEqual(light_dir, vec3(0.0)));
    vec3 exit_parallel = mix(vec3(0.0), vec3(3.0e38), equal(light_dir, vec3(0.0)));
    // How the four light paths of a piece end change per unit of eye path: the exit distances
    // to the three faces, and f, the path to the slab's front plane.
    vec3 exit_slope = -dir * exit_scale;
    float f_slope = dq * dl;
    vec3 inv_slope_ef = pen_inverse_or_zero(exit_slope - f_slope);
    vec3 inv_slope_ee = pen_inverse_or_zero(exit_slope - exit_slope.yzx);
    vec3 light_radiance = params.light_radiance.rgb;
    float ambient = params.light_dir.w;

    // Constant phase paths are evaluated once per ray (theta only changes between rays); for a
    // point or spot light once per piece, at its middle (SPEC_POINT, below).
    RayLight rl = ray_light(dir, light_dir, light_radiance);
    float one_minus_cos = rl.one_minus_cos, one_plus_cos = rl.one_plus_cos, table_u = rl.table_u;
    vec3 lit = rl.lit, table_lit = rl.table_lit;
    float hg_share = 1.0 - params.phase_table.w;
    // Early termination from the error budget: what the rest of the ray can still add is at
    // most T * (the largest in-scattered plus ambient radiance, colour <= 1), and what it can
    // still take from the background T * background; the ray stops once that is below
    // slice_step.z (a tenth of max_error, or the multiple of it whose error the estimate
    // measured) of the larger of its own radiance and the frame's floor (slice_step.w), and T
    // itself (alpha's error) below params.phase.z (a tenth of max_error). params.phase.y bounds
    // a per-sample phase function.
    bool per_sample_phase = SPEC_PHASE_PATH == PEN_PHASE_ANALYTIC ||
                            SPEC_PHASE_PATH == PEN_PHASE_TABLE ||
                            (SPEC_PHASE_PATH == PEN_PHASE_MIE && SPEC_G_SOURCE != PEN_G_CONSTANT);
    vec3 lit_bound = per_sample_phase ? table_lit + light_radiance * params.phase.y : lit;
    // A point light's: any phase angle, its falloff and cone at their largest over the box.
    if (SPEC_POINT != 0) {
      vec3 k = params.phase_table.rgb;
      float table_most = SPEC_PHASE_PATH == PEN_PHASE_MIE ? params.phase_table.w * max(max(k.r, k.g), k.b) : 0.0;
      float hg_most = SPEC_PHASE_PATH == PEN_PHASE_MIE ? hg_share * params.phase.y : params.phase.y;
      lit_bound = vec3(light_radiance * params.light_cone.z * (hg_most + table_most));
    }
    // The surface term's phase function is at most 2 (renormalized; surface.glsl).
    if (SPEC_SURFACE_TERM != 0)
      lit_bound = max(lit_bound, light_radiance * (SPEC_POINT != 0 ? params.light_cone.z : 1.0) *
                                     (SPEC_NORMALIZATION == PEN_NORM_NORMALIZED
                                                       ? 2.0 / PEN_PI : 2.0));
    float remaining_bound = SPEC_LIGHT != 0 ? max(max(lit_bound.r, lit_bound.g), lit_bound.b) : 0.0;
    // Multiple scattering's diffuse light replaces the ambient term (ambient is 0 then).
    remaining_bound += ambient + (SPEC_MULTIPLE != 0 ? params.multiple.y : 0.0);
    float budget = params.slice_step.z;
    float max_background = max(max(params.background.r, params.background.g), params.background.b);
    float radiance_floor = params.slice_step.w;

    PenIntegral front;
    bool have_front = false;
    vec3 exit_front = vec3(0.0);  // the light's exit distances at the current piece's start
    bool have_exit = false;
    bool after_event = false;  // the previous piece ended at a light event
    float f_front = 0.0;       // the light path to the slab's front plane there
    // SPEC_SURFACES: the transfer-function coordinate at the piece's start, and the light's
    // optical depth there by the skin model (3e38: not below a skin) with its growth per unit
    // of the eye's (mu / mu0).
    float tc_a = 0.0;
    bool have_tc = false;
    float skin_depth = 3.0e38, skin_ratio = 1.0e6;
    vec3 voxel = 2.0 * params.box_half.xyz / vec3(params.volume_dims.xyz);
    float dense_sigma = PEN_SKIN_NEPERS_PER_VOXEL / min(min(voxel.x, voxel.y), voxel.z);
    float brick_enter = 0.0, brick_exit = -1e30;
    float tau = tau_lo;
    // Each piece ends at a plane, the chunk's end or max_piece: a bounded loop however the
    // floats round.
    // Light events (below) cut a ray at most six times per chunk, and each may leave a sliver.
    // (A point light's short pieces near it: at most about 120 on a ray through the light.)
    int limit = 2 * (k1 - k0) + int(min(chord / max_piece, 8192.0)) + 24 + (SPEC_POINT != 0 ? 192 : 0);
    for (int it = 0; it < limit && tau < tau_hi && k >= k0 && k < k1; ++it) {
      if (SPEC_SKIPPING != 0 && tau >= brick_exit) {
        bool empty = !brick_occupied(p0 + (tau + 1e-4 * ds) * dir, p0, dir, brick_enter, brick_exit);
        if (empty && brick_exit > tau) {
          // Every value inside an empty brick is transparent, so are the pieces inside it
          // (pre-integrated ones too: their end values are the brick's).
          tau = min(brick_exit, tau_hi);
          have_front = false;
          have_exit = false;
          after_event = false;
          have_tc = false;
          skin_depth = 3.0e38;
          k = clamp(int(floor(q0 + tau * dq + float(k_step) * 1e-4)), k0, k1 - 1);
          continue;
        }
      }
      float plane_tau = abs(dq) > 1e-30 ? (float(k + (k_step > 0 ? 1 : 0)) - q0) * inv_dq : 3e38;
      float tau_end = min(min(plane_tau, tau_hi), tau + max_piece);
      // A point light's direction turns along a ray that passes it, and the phase function is
      // taken once per piece: pieces at most an eighth of their distance from the light (the
      // direction turns by at most ~7 degrees across one), never below an eighth of r_min.
      if (SPEC_POINT != 0 && SPEC_LIGHT != 0)
        tau_end = min(tau_end, tau + 0.125 * max(distance(params.light_position.xyz, p0 + tau * dir),
                                                sqrt(params.light_position.w)));
      if (SPEC_LIGHT == PEN_LIGHT_SHADOWED && SPEC_THIN_LIGHT == 0 && SPEC_POINT == 0 && !have_exit) {
        exit_front =
            max((exit_face - (p0 + tau * dir - light_centre)) * exit_scale, vec3(0.0)) +
            exit_parallel;
        have_exit = true;
      }
      if (SPEC_LIGHT == PEN_LIGHT_SHADOWED && SPEC_THIN_LIGHT == 0) f_front = clamp(q0 + tau * dq - float(k), 0.0, 1.0) * dl;
      if (SPEC_LIGHT == PEN_LIGHT_SHADOWED && SPEC_LIGHT_EVENTS != 0) {
        // Light events: the piece also ends where the light's way in changes, where an exit
        // distance e_i crosses f (the light now reaches x through that face, or through the
        // plane) or another exit distance (the face it leaves through changes). Between events
        // the light's optical depth is affine along the ray, so each piece is one affine part of
        // the slab integral (slab.glsl), exact, with no general case to run (branches cost
        // their whole body on SIMD CPUs like lavapipe: every lane executes both sides). Compiled
        // out (SPEC_LIGHT_EVENTS 0) where the medium near those faces is too thin to matter.
        float least = after_event ? 1e-4 * ds : 0.0;
        vec3 to_plane = pen_crossings(exit_front - f_front, inv_slope_ef, tau, least);
        vec3 to_edge = pen_crossings(exit_front - exit_front.yzx, inv_slope_ee, tau, least);
        // A change of exit face matters only where the light comes in through the faces (e <
        // f there): elsewhere e enters as the path beyond the plane, at the buffer's mean
        // extinction, and cuts at the box's diagonal planes would only add samples.
        vec3 edge_clamped = min(to_edge, vec3(1.0e30));
        bvec3 through_face =
            lessThan(exit_front + exit_slope * edge_clamped, vec3(f_front) + f_slope * edge_clamped);
        to_edge = mix(vec3(3.0e38), to_edge, through_face);
        float event = min(min(min(to_plane.x, to_plane.y), to_plane.z),
                          min(min(to_edge.x, to_edge.y), to_edge.z));
        after_event = tau + event < tau_end;
        tau_end = min(tau_end, tau + event);
      }
      bool crosses = plane_tau <= tau_end;
      if (tau_end <= tau) {  // rounding put the plane at or behind tau: next slab
        if (crosses) k += k_step;
        else break;
        continue;
      }
      float len = tau_end - tau;
      vec3 x = p0 + (0.5 * (tau + tau_end)) * dir;
      vec4 tf;
      float tc;
      float tc_b = 0.0;  // SPEC_SURFACES: the transfer-function coordinate at the piece's end
      if (SPEC_PREINTEGRATION != 0) {
        if (!have_front) front = tf_integral(volume_value(p0 + tau * dir), true);
        PenIntegral back = tf_integral(volume_value(p0 + tau_end * dir), true);
        tf = tf_slab(front, back, true);
        float entries = float(textureSize(tf_integral_a, 0));
        tc = (0.5 * (front.x + back.x) + 0.5) / entries;
        if (SPEC_SURFACES != 0) {
          tc_a = (front.x + 0.5) / entries;
          tc_b = (back.x + 0.5) / entries;
        }
        front = back;
        have_front = true;
      } else {
        tc = tf_coordinate_at(x);
        tf = tf_lookup(tc);
        if (SPEC_SURFACES != 0) {
          if (!have_tc) tc_a = tf_coordinate(volume_value(p0 + tau * dir));
          tc_b = tf_coordinate(volume_value(p0 + tau_end * dir));
        }
      }
      // SPEC_SURFACES: a piece that enters a hard surface (the medium turns denser than
      // PEN_SKIN_NEPERS_PER_VOXEL inside it) is cut there: [0, s) in front of it, in the medium
      // there, and [s, 1] behind it, whose light comes in through the surface's skin. The
      // surface is found by bisection of the transfer function along the piece's values
      // (sampled at five points, piecewise linear between them), its normal from the volume's
      // gradient.
      bool entering = false, dense_b = false;
      float s = 0.0;
      vec4 tf_front = vec4(0.0);  // the medium in front of the surface
      float skin_ratio_here = 1.0e6;
      float sigma_start = 0.0;  // the extinction at the piece's start
      if (SPEC_SURFACES != 0) {
        // The piece's densest point from five samples (pass_common.glsl): a sliver of the
        // body between its ends is a surface too.
        float tc_1 = tf_coordinate(volume_value(p0 + (tau + 0.25 * len) * dir));
        float tc_2 = SPEC_PREINTEGRATION != 0 ? tf_coordinate(volume_value(x)) : tc;
        float tc_3 = tf_coordinate(volume_value(p0 + (tau + 0.75 * len) * dir));
        vec2 peak_at = pen_piece_peak(tc_a, tc_1, tc_2, tc_3, tc_b);
        bool ext_inside = peak_at.x > 0.0;
        float t_ext = ext_inside ? peak_at.x : 1.0;
        float tc_ext = ext_inside ? peak_at.y : tc_b;
        sigma_start = pen_sigma(texture(tf_color_opacity, tc_a).a, inv_u);
        float sigma_end = pen_sigma(texture(tf_color_opacity, tc_b).a, inv_u);
        float sigma_ext = ext_inside ? pen_sigma(texture(tf_color_opacity, tc_ext).a, inv_u) : 0.0;
        bool peak = sigma_ext > sigma_end;  // denser inside than at the end
        float sigma_far = max(sigma_end, sigma_ext);
        bool dense_a = sigma_start >= dense_sigma;
        dense_b = sigma_end >= dense_sigma;
        // The piece enters a surface where the medium turns dense inside it, or where it starts
        // in the skin's outer, already dense part (a ramp of the transfer function, or the box
        // face cutting the skin) and turns PEN_SKIN_JUMP times denser: the light at its start
        // has crossed that outer part, not the body behind it. The surface is where the medium
        // gets dense (twice as dense as at the start, for the latter), found by bisection of
        // the sampled values up to the densest point.
        bool in_skin_now = skin_depth < 1.0e38;
        entering = (!dense_a && sigma_far >= dense_sigma) ||
                   (dense_a && !in_skin_now && sigma_far >= PEN_SKIN_JUMP * sigma_start);
        float skin_sigma = dense_a ? 2.0 * sigma_start : dense_sigma;
        float t_hi = peak ? t_ext : 1.0;
        float lo = 0.0, hi = t_hi;
        for (int i = 0; i < 7; ++i) {
          float m = 0.5 * (lo + hi);
          float tc_m = pen_piece_at(m, tc_a, tc_1, tc_2, tc_3, tc_b, peak_at);
          bool dense_m = pen_sigma(texture(tf_color_opacity, tc_m).a, inv_u) >= skin_sigma;
          lo = dense_m ? lo : m;
          hi = dense_m ? m : hi;
        }
        s = entering ? 0.5 * (lo + hi) : 0.0;
        // Each side's medium is the mean over the values it spans (the pre-integration tables:
        // the part in front holds the edge's ramp only next to the surface, not throughout),
        // through the densest point where it lies inside that side.
        float entries = float(textureSize(tf_integral_a, 0));
        float tc_s = pen_piece_at(s, tc_a, tc_1, tc_2, tc_3, tc_b, peak_at);
        PenIntegral at_a = tf_integral_at(tc_a * entries - 0.5, true);
        PenIntegral at_s = tf_integral_at(tc_s * entries - 0.5, true);
        PenIntegral at_b = tf_integral_at(tc_b * entries - 0.5, true);
        PenIntegral at_ext = tf_integral_at(tc_ext * entries - 0.5, true);
        tf_front = tf_slab(at_a, at_s, true);
        float t_from = entering ? s : 0.0;
        PenIntegral from = entering ? at_s : at_a;
        bool split = ext_inside && t_ext > t_from;
        vec4 whole = tf_slab(from, at_b, true);
        vec4 before = tf_slab(from, at_ext, true), after = tf_slab(at_ext, at_b, true);
        // Joined by length, the colour weighted by extinction as tf_slab weighs it.
        float w0 = (t_ext - t_from) / max(1.0 - t_from, 1e-6), w1 = 1.0 - w0;
        float od = w0 * before.a + w1 * after.a;
        vec3 colour = od > 0.0 ? (w0 * before.a * before.rgb + w1 * after.a * after.rgb) / od
                               : before.rgb;
        vec4 joined = split ? vec4(colour, od) : whole;
        tc = entering ? 0.5 * (tc_s + tc_b) : tc;
        tf = entering || (split && SPEC_PREINTEGRATION != 0) ? joined : tf;
        // The skin's normal (facing the eye) from four samples of the volume on a tetrahedron
        // a fifth of a voxel across around the surface point: the trilinear field's own normal
        // where the ray meets it. (One voxel across averaged the normals of a noisy surface,
        // MRI bone, into ones that face away from a light the skin faces: 6.2% off at the
        // automatic plan against 4.7%.)
        vec3 xs = p0 + (tau + s * len) * dir;
        vec3 grad = volume_gradient(xs, 0.1 * voxel);
        float grad_len = length(grad);
        vec3 n = grad_len > 0.0 ? pen_facing_normal(grad, dir) : -dir;
        float mu = max(-dot(n, dir), 0.0), mu0 = dot(n, light_dir);
        // Eye and light paths below a locally plane skin: the light's one is mu / mu0 times the
        // eye's (no light through a skin that faces away from it).
        skin_ratio_here = grad_len > 0.0 && mu0 > 1.0e-4 ? min(mu / mu0, 1.0e6) : 1.0e6;
        have_tc = true;
        tc_a = tc_b;
      }
      float len_front = s * len, len_own = len - len_front;
      vec3 exit_back = vec3(0.0);
      if (SPEC_LIGHT == PEN_LIGHT_SHADOWED && SPEC_THIN_LIGHT == 0 && SPEC_POINT == 0)
        exit_back =
            max((exit_face - (p0 + tau_end * dir - light_centre)) * exit_scale, vec3(0.0)) +
            exit_parallel;
      if (tf.a > 0.0) {  // tf.a: optical depth per opacity_unit_distance, in bits
        vec3 alpha = piece_opacity(tf.a, len_own * inv_u);
        vec3 in_scatter = vec3(0.0);
        vec3 alpha_front = vec3(0.0), shadowed_front = vec3(0.0);
        vec3 scatter = lit;
        vec3 radiance_here = light_radiance;  // a point light's falloff and cone applied
        if (SPEC_LIGHT != 0 && SPEC_POINT != 0) {
          // A point or spot light: its falloff's mean over the piece, its direction and cone at the
          // falloff's centroid (point_light.glsl), and
          // the phase function's constant part for that direction.
          vec2 piece = pen_point_falloff_piece(params.light_position.xyz - p0, dir, tau, tau_end,
                                               params.light_position.w, int(params.light_cone.y));
          vec3 to = params.light_position.xyz - (p0 + piece.y * dir);
          float r2 = dot(to, to);
          light_dir = r2 > 0.0 ? to * inversesqrt(r2) : params.light_dir.xyz;
          float reach = piece.x *
                        pen_spot_factor(-dot(light_dir, params.light_spot.xyz),
                                        params.light_spot.w, params.light_cone.x);
          radiance_here = light_radiance * reach;
          rl = ray_light(dir, light_dir, radiance_here);
          one_minus_cos = rl.one_minus_cos, one_plus_cos = rl.one_plus_cos, table_u = rl.table_u;
          scatter = rl.lit;
          table_lit = rl.table_lit;
        }
        if (SPEC_LIGHT != 0) {
          // An unshadowed light (SPEC_LIGHT 2, light.shadows false): T_light = 1, so the piece
          // in-scatters its own opacity, as the ambient term does; no light buffer is read.
          vec3 xl = x;
          vec3 shadowed = alpha;
          if (SPEC_LIGHT == PEN_LIGHT_SHADOWED && SPEC_POINT != 0) {
            // The light's optical depth at the piece's ends from the grid, affine between them.
            float sigma = pen_sigma(tf.a, inv_u);
            shadowed = piece_scatter(sigma * len_own, grid_depth(p0 + tau * dir),
                                     sigma * len_own + grid_depth(p0 + tau_end * dir));
          }
          if (SPEC_LIGHT == PEN_LIGHT_SHADOWED && SPEC_POINT == 0) {
            // Light paths from the slab's front plane to the piece's ends.
            float f_a = f_front;
            float f_b = clamp(q0 + tau_end * dq - float(k), 0.0, 1.0) * dl;
            float e_a = min(min(exit_front.x, exit_front.y), exit_front.z);
            float e_b = min(min(exit_back.x, exit_back.y), exit_back.z);
            if (light_planes) {  // a clip plane the light leaves through first (issue 16)
              e_a = min(e_a, light_plane_exit(p0 + tau * dir, light_dir));
              e_b = min(e_b, light_plane_exit(p0 + tau_end * dir, light_dir));
            }
            float sigma = pen_sigma(tf.a, inv_u);
            // One way in throughout (the light events above): through a face where e < f at the
            // piece's middle, else through the plane, the light buffer read there (at an entered
            // surface: where the light meets the skin).
            bool face = e_a + e_b < f_a + f_b;
            // Without the events (SPEC_LIGHT_EVENTS 0) a piece may straddle e = f: each end then
            // takes its own way in, so that its light depth is right and never negative (the
            // plane's formula where e < f is sigma_bar (e - f) + sigma f, below 0 in an opaque
            // medium, whose transmittance would overflow), and the piece is affine between them.
            bool face_a = SPEC_LIGHT_EVENTS != 0 ? face : e_a < f_a;
            bool face_b = SPEC_LIGHT_EVENTS != 0 ? face : e_b < f_b;
            xl = SPEC_SURFACES != 0 && entering ? p0 + (tau + len_front) * dir : x;
            vec2 luv = vec2((dot(xl, params.light_u.xyz) - params.light_u.w) * params.light_extent.x,
                            (dot(xl, params.light_v.xyz) - params.light_v.w) * params.light_extent.y);
            // The buffer's texel: the mean extinction up to the slab's front plane, or with thin
            // light (SPEC_THIN_LIGHT) the light's transmittance at the slab's middle plane.
            float light_texel = texture(light_buffers, vec3(luv, float(k - k0))).r;
            float sigma_bar = light_texel;
            if (SPEC_SURFACES != 0 && entering) {
              // At a surface the buffer's texels on the far side of it (their light crossed the
              // skin) would darken the skin wherever the bilinear footprint reaches them: the
              // least of the four. The point lies outside a convex caster, so one of them does.
              // (Reading the buffer off the skin along its normal instead, as normal-offset shadow
              // maps do, darkened the opaque sphere's skin: 14-18% from the reference at 128
              // slices against 11.5%.)
              vec4 texels = textureGather(light_buffers, vec3(luv, float(k - k0)), 0);
              sigma_bar = min(min(texels.x, texels.y), min(texels.z, texels.w));
            }
            float depth_a = pen_light_depth(face_a, sigma, sigma_bar, e_a, f_a);
            float depth_b = pen_light_depth(face_b, sigma, sigma_bar, e_b, f_b);
            if (SPEC_SURFACES != 0) {
              // In front of the surface: the medium there lit through the plane (or a face) up to
              // the surface point. Behind it, the skin's light depth (the buffer was read for the
              // surface point, not for the piece's end); in the dense pieces that follow, the
              // lesser of the plane's (sigma f takes the slab as dense up to the plane) and the
              // skin's, carried on.
              float sigma_f = pen_sigma(tf_front.a, inv_u);
              float e_s = mix(e_a, e_b, s), f_s = mix(f_a, f_b, s);
              float front_a = pen_light_depth(face_a, sigma_start, sigma_bar, e_a, f_a);
              // The light reaching the surface point crosses the layer the part in front spans
              // (a light path of len_front mu / mu0 below a plane skin, in its mean medium), then
              // the medium at the piece's start up to the plane (or the face), then the buffer's.
              bool face_s = SPEC_LIGHT_EVENTS != 0 ? face : e_s < f_s;
              float path = face_s ? e_s : f_s;
              float layer = min(path, len_front * skin_ratio_here);
              float front_s = (face_s ? 0.0 : sigma_bar * (e_s - f_s)) + sigma_f * layer +
                              sigma_start * (path - layer);
              shadowed_front = piece_scatter(sigma_f * len_front, front_a, sigma_f * len_front + front_s);
              alpha_front = piece_opacity(tf_front.a, len_front * inv_u);
              float ratio = entering ? skin_ratio_here : skin_ratio;
              float skin_start = entering ? front_s : skin_depth;
              float skin_end = skin_start + sigma * len_own * ratio;
              bool in_skin = entering || skin_start < 1.0e38;
              depth_a = in_skin ? skin_start : depth_a;
              depth_b = in_skin ? skin_end : depth_b;
              skin_depth = dense_b ? skin_end : 3.0e38;
              skin_ratio = ratio;
            }
            // Thin light: the transmittance at the slab's middle plane, for the whole piece.
            shadowed = SPEC_THIN_LIGHT != 0
                                ? alpha * thin_light(light_texel)
                                : piece_scatter(sigma * len_own, depth_a, sigma * len_own + depth_b);
          }
          if (SPEC_PHASE_PATH == PEN_PHASE_MIE && SPEC_G_SOURCE != PEN_G_CONSTANT) {
            float g_tf = SPEC_G_SOURCE == PEN_G_TRANSFER_FUNCTION ? g_lookup(tc) : 0.0;
            float a = SPEC_G_SOURCE == PEN_G_ONE_MINUS_ALPHA ? 1.0 - exp2(-tf.a) : 0.0;
            float g = pen_clamp_g(pen_sample_g(SPEC_G_SOURCE, params.phase.x, g_tf, a));
            scatter = table_lit + radiance_here * hg_share *
                      pen_hg(one_minus_cos, one_plus_cos, g, SPEC_NORMALIZATION);
          }
          if (SPEC_PHASE_PATH == PEN_PHASE_ANALYTIC || SPEC_PHASE_PATH == PEN_PHASE_TABLE) {
            float g_tf = SPEC_G_SOURCE == PEN_G_TRANSFER_FUNCTION ? g_lookup(tc) : 0.0;
            float a = SPEC_G_SOURCE == PEN_G_ONE_MINUS_ALPHA ? 1.0 - exp2(-tf.a) : 0.0;
            float g = pen_clamp_g(pen_sample_g(SPEC_G_SOURCE, params.phase.x, g_tf, a));
            scatter *= phase_value(one_minus_cos, one_plus_cos, table_u, g);
          }
          if (SPEC_SURFACE_TERM != 0) {
            // The gradient surface term: where the volume's gradient is steep, a share of the
            // scattering follows the surface's reflectance (surface.glsl), its normal and share
            // from the gradient half a voxel around the point the piece is lit at.
            // (Half a voxel: the reference's FrameSetup::surface.step, set in frame_setup.cpp.)
            vec3 gradient = volume_gradient(xl, 0.5 * voxel);
            float share = pen_surface_share(params.surface.x, length(gradient) * params.surface.y);
            float surface = pen_surface_phase(pen_facing_normal(gradient, dir), light_dir, -dir,
                                              params.surface.z, params.surface.w, SPEC_NORMALIZATION);
            scatter = (1.0 - share) * scatter + share * (radiance_here * surface);
          }
          in_scatter = scatter * shadowed;
        }
        // Around: what the medium scatters besides the light's own beam, the ambient term or
        // (SPEC_MULTIPLE) the diffuse light at the piece's middle.
        vec3 around = vec3(ambient);
        if (SPEC_MULTIPLE != 0) around = multiple_source(x, dir, one_minus_cos, one_plus_cos);
        if (SPEC_SURFACES != 0) {  // the part in front of an entered surface, then the rest
          radiance += transmittance * tf_front.rgb * (scatter * shadowed_front + around * alpha_front);
          transmittance *= 1.0 - alpha_front;
        }
        radiance += transmittance * tf.rgb * (in_scatter + around * alpha);
        transmittance *= 1.0 - alpha;
        float so_far = max(max(radiance.r, radiance.g), radiance.b);
        float t_most = max(max(transmittance.r, transmittance.g), transmittance.b);
        // Alpha, and the background behind, may change by at most T: at most the budget too.
        if (t_most <= params.phase.z &&
            t_most * (remaining_bound + max_background) <= budget * max(so_far, radiance_floor))
          break;
      } else if (SPEC_SURFACES != 0) {
        skin_depth = 3.0e38;
      }
      exit_front = exit_back;
      tau = tau_end;
      if (crosses) k += k_step;
    }
  }

  if (back_to_front) {  // this chunk lies in front of everything composited so far
    radiance += transmittance * prev.rgb;
    transmittance *= prev_t;
  }
  // Alpha is 1 - T_eye(end), of the channels' mean in a chromatic medium.
  float t_alpha = SPEC_CHROMATIC != 0 ? (transmittance.r + transmittance.g + transmittance.b) / 3.0
                                      : transmittance.r;
  if (last) {
    vec4 result = vec4(radiance + transmittance * params.background.rgb,
                       1.0 - t_alpha + t_alpha * params.background.a);
    imageStore(frame_out, pixel, result);
  } else {
    imageStore(eye_state, pixel, vec4(radiance, t_alpha));
    if (SPEC_CHROMATIC != 0) imageStore(eye_state, pixel + ivec2(0, size.y), vec4(transmittance, 0.0));
  }
}
