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
#include "camera.glsl"
#include "slab.glsl"
#include "pass_common.glsl"

layout(binding = 4) uniform sampler2DArray light_buffers;  // the light pass's mean extinction
layout(binding = 5) uniform sampler2D phase_table;         // renormalized HG over (theta, g)
layout(binding = 6, rgba32f) uniform image2D eye_state;    // (C.rgb, T) between chunks
layout(binding = 7) uniform writeonly image2D frame_out;   // final premultiplied RGBA
layout(binding = 11) uniform sampler1D mie_table;  // linear RGB over phase_table.glsl's u,
                                                   // renormalized (max 1 per channel)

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

void main() {
  ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
  ivec2 size = ivec2(params.image_size.xy);
  if (pixel.x >= size.x || pixel.y >= size.y) return;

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
  vec3 radiance = back_to_front ? vec3(0.0) : prev.rgb;
  float transmittance = back_to_front ? 1.0 : prev.a;

  vec2 span = clip_chord(origin, dir);
  if (span.x < span.y && transmittance > 0.0) {
    // Positions are taken from the point where the ray enters the clip box, p0 (put exactly
    // on its face), and the distance tau from it: a camera far away costs no precision in the
    // slab fractions or the light's exit distances (x = origin + t dir would round to ulp(t)).
    vec3 centre = 0.5 * (params.clip_min.xyz + params.clip_max.xyz);
    vec3 half_extent = 0.5 * (params.clip_max.xyz - params.clip_min.xyz);
    vec3 p0 = origin + span.x * dir;
    if (span.x > 0.0) p0 = centre + pen_snap_to_box(p0 - centre, half_extent);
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
    vec3 exit_face = mix(-half_extent, half_extent, greaterThan(light_dir, vec3(0.0)));
    vec3 exit_scale = mix(vec3(0.0), 1.0 / light_dir, notEqual(light_dir, vec3(0.0)));
    vec3 exit_parallel = mix(vec3(0.0), vec3(3.0e38), equal(light_dir, vec3(0.0)));
    vec3 light_radiance = params.light_radiance.rgb;
    float ambient = params.light_dir.w;

    vec3 to_light_minus = dir - light_dir;
    vec3 to_light_plus = dir + light_dir;
    float one_minus_cos = 0.5 * dot(to_light_minus, to_light_minus);
    float one_plus_cos = 0.5 * dot(to_light_plus, to_light_plus);
    float table_u = SPEC_PHASE_PATH == PEN_PHASE_TABLE ? pen_phase_table_u(one_minus_cos, one_plus_cos) : 0.0;
    // Constant phase paths are evaluated once per ray (theta only changes between rays).
    vec3 lit = light_radiance;
    if (SPEC_PHASE_PATH == PEN_PHASE_ISOTROPIC) lit *= pen_isotropic(SPEC_NORMALIZATION);
    if (SPEC_PHASE_PATH == PEN_PHASE_PER_PIXEL)
      lit *= pen_hg(one_minus_cos, one_plus_cos, params.phase.x, SPEC_NORMALIZATION);
    // Tabulated (Mie) phase: one lookup per ray, per channel; HG's share of the blend per ray
    // for constant g, per sample otherwise.
    vec3 table_lit = vec3(0.0);
    float hg_share = 1.0 - params.phase_table.w;
    if (SPEC_PHASE_PATH == PEN_PHASE_MIE) {
      float u = pen_phase1d_u(one_minus_cos, one_plus_cos);
      vec3 p = texture(mie_table, pen_phase1d_texcoord(u, textureSize(mie_table, 0))).rgb;
      table_lit = light_radiance * params.phase_table.w * p * params.phase_table.rgb;
      lit = table_lit;
      if (SPEC_G_SOURCE == PEN_G_CONSTANT && hg_share > 0.0)
        lit += light_radiance * hg_share *
               pen_hg(one_minus_cos, one_plus_cos, params.phase.x, SPEC_NORMALIZATION);
    }
    // Early termination from the error budget: what the rest of the ray can still add is at
    // most T * (the largest in-scattered plus ambient radiance, colour <= 1), and what it can
    // still take from the background T * background; the ray stops once that is below
    // slice_step.z (a tenth of max_error) of the larger of its own radiance and the frame's
    // floor (slice_step.w), and T itself (alpha's error) below slice_step.z. params.phase.y
    // bounds a per-sample phase function.
    bool per_sample_phase = SPEC_PHASE_PATH == PEN_PHASE_ANALYTIC ||
                            SPEC_PHASE_PATH == PEN_PHASE_TABLE ||
                            (SPEC_PHASE_PATH == PEN_PHASE_MIE && SPEC_G_SOURCE != PEN_G_CONSTANT);
    vec3 lit_bound = per_sample_phase ? table_lit + light_radiance * params.phase.y : lit;
    float remaining_bound = SPEC_LIGHT != 0 ? max(max(lit_bound.r, lit_bound.g), lit_bound.b) : 0.0;
    remaining_bound += ambient;
    float budget = params.slice_step.z;
    float max_background = max(max(params.background.r, params.background.g), params.background.b);
    float radiance_floor = params.slice_step.w;

    PenIntegral front;
    bool have_front = false;
    vec3 exit_front = vec3(0.0);  // the light's exit distances at the current piece's start
    bool have_exit = false;
    float brick_enter = 0.0, brick_exit = -1e30;
    float tau = tau_lo;
    // Each piece ends at a plane, the chunk's end or max_piece: a bounded loop however the
    // floats round.
    int limit = 2 * (k1 - k0) + int(min(chord / max_piece, 8192.0)) + 8;
    for (int it = 0; it < limit && tau < tau_hi && k >= k0 && k < k1; ++it) {
      if (SPEC_SKIPPING != 0 && tau >= brick_exit) {
        bool empty = !brick_occupied(p0 + (tau + 1e-4 * ds) * dir, p0, dir, brick_enter, brick_exit);
        if (empty && brick_exit > tau) {
          // Every value inside an empty brick is transparent, so are the pieces inside it
          // (pre-integrated ones too: their end values are the brick's).
          tau = min(brick_exit, tau_hi);
          have_front = false;
          have_exit = false;
          k = clamp(int(floor(q0 + tau * dq + float(k_step) * 1e-4)), k0, k1 - 1);
          continue;
        }
      }
      float plane_tau = abs(dq) > 1e-30 ? (float(k + (k_step > 0 ? 1 : 0)) - q0) * inv_dq : 3e38;
      float tau_end = min(min(plane_tau, tau_hi), tau + max_piece);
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
      if (SPEC_PREINTEGRATION != 0) {
        if (!have_front) front = tf_integral(volume_value(p0 + tau * dir), true);
        PenIntegral back = tf_integral(volume_value(p0 + tau_end * dir), true);
        tf = tf_slab(front, back, true);
        tc = (0.5 * (front.x + back.x) + 0.5) / float(textureSize(tf_integral_a, 0));
        front = back;
        have_front = true;
      } else {
        tc = tf_coordinate(volume_value(x));
        tf = texture(tf_color_opacity, tc);
      }
      vec3 exit_back = vec3(0.0);
      if (SPEC_LIGHT != 0) {
        if (!have_exit)
          exit_front = max((exit_face - (p0 + tau * dir - centre)) * exit_scale, vec3(0.0)) +
                       exit_parallel;
        exit_back = max((exit_face - (p0 + tau_end * dir - centre)) * exit_scale, vec3(0.0)) +
                    exit_parallel;
        have_exit = true;
      }
      if (tf.a > 0.0) {  // tf.a: optical depth per opacity_unit_distance, in bits
        float alpha = pen_od_opacity(tf.a, len * inv_u);
        vec3 in_scatter = vec3(0.0);
        if (SPEC_LIGHT != 0) {
          // Light paths from the slab's front plane to the piece's ends.
          float f_a = clamp(q0 + tau * dq - float(k), 0.0, 1.0) * dl;
          float f_b = clamp(q0 + tau_end * dq - float(k), 0.0, 1.0) * dl;
          float e_a = min(min(exit_front.x, exit_front.y), exit_front.z);
          float e_b = min(min(exit_back.x, exit_back.y), exit_back.z);
          float sigma = pen_sigma(tf.a, inv_u);
          // Most pieces are lit one way throughout, through one face or the plane: one affine
          // part (pen_piece_scatter's general case cuts the others).
          bool face_a = e_a < f_a, face_b = e_b < f_b;
          bool one_part = face_a == face_b &&
                          dot(vec3(equal(exit_front, vec3(e_a))), vec3(equal(exit_back, vec3(e_b)))) > 0.0;
          float at = one_part ? (face_a ? -1.0 : 0.5) : pen_slab_lookup(f_a, f_b, e_a, e_b);
          float sigma_bar = 0.0;
          if (at >= 0.0) {  // the light buffer's mean extinction where the plane lights the piece
            vec3 xl = p0 + (tau + at * len) * dir;
            vec2 luv = vec2((dot(xl, params.light_u.xyz) - params.light_u.w) * params.light_extent.x,
                            (dot(xl, params.light_v.xyz) - params.light_v.w) * params.light_extent.y);
            sigma_bar = texture(light_buffers, vec3(luv, float(k - k0))).r;
          }
          float shadowed =
              one_part
                  ? pen_affine_scatter(
                        sigma * len, face_a ? sigma * e_a : sigma_bar * (e_a - f_a) + sigma * f_a,
                        sigma * len +
                            (face_b ? sigma * e_b : sigma_bar * (e_b - f_b) + sigma * f_b))
                  : pen_piece_scatter(sigma, sigma_bar, len, f_a, f_b, exit_front, exit_back);
          vec3 scatter = lit;
          if (SPEC_PHASE_PATH == PEN_PHASE_MIE && SPEC_G_SOURCE != PEN_G_CONSTANT) {
            float g_tf = SPEC_G_SOURCE == PEN_G_TRANSFER_FUNCTION ? texture(tf_anisotropy, tc).r : 0.0;
            float a = SPEC_G_SOURCE == PEN_G_ONE_MINUS_ALPHA ? 1.0 - exp2(-tf.a) : 0.0;
            float g = pen_clamp_g(pen_sample_g(SPEC_G_SOURCE, params.phase.x, g_tf, a));
            scatter = table_lit + light_radiance * hg_share *
                      pen_hg(one_minus_cos, one_plus_cos, g, SPEC_NORMALIZATION);
          }
          if (SPEC_PHASE_PATH == PEN_PHASE_ANALYTIC || SPEC_PHASE_PATH == PEN_PHASE_TABLE) {
            float g_tf = SPEC_G_SOURCE == PEN_G_TRANSFER_FUNCTION ? texture(tf_anisotropy, tc).r : 0.0;
            float a = SPEC_G_SOURCE == PEN_G_ONE_MINUS_ALPHA ? 1.0 - exp2(-tf.a) : 0.0;
            float g = pen_clamp_g(pen_sample_g(SPEC_G_SOURCE, params.phase.x, g_tf, a));
            scatter *= phase_value(one_minus_cos, one_plus_cos, table_u, g);
          }
          in_scatter = scatter * shadowed;
        }
        radiance += transmittance * tf.rgb * (in_scatter + ambient * alpha);
        transmittance *= 1.0 - alpha;
        float so_far = max(max(radiance.r, radiance.g), radiance.b);
        // Alpha, and the background behind, may change by at most T: at most the budget too.
        if (transmittance <= budget &&
            transmittance * (remaining_bound + max_background) <= budget * max(so_far, radiance_floor))
          break;
      }
      exit_front = exit_back;
      tau = tau_end;
      if (crosses) k += k_step;
    }
  }

  if (back_to_front) {  // this chunk lies in front of everything composited so far
    radiance += transmittance * prev.rgb;
    transmittance *= prev.a;
  }
  if (last) {
    vec4 result = vec4(radiance, 1.0 - transmittance) + transmittance * params.background;
    imageStore(frame_out, pixel, result);
  } else {
    imageStore(eye_state, pixel, vec4(radiance, transmittance));
  }
}
