#version 450
// Eye pass of the half-angle slicer: one invocation per pixel marches its eye ray through the
// chunk's slice planes (the same planes the light pass used), front to back, compositing each
// slice's sample lit by that slice's light buffer. Equivalent to compositing slice polygons
// (RTVG 6.1) but the ray is clipped to the non-empty part of the box, so no fragment is spent
// outside it, and it stops once the ray is opaque.
#extension GL_GOOGLE_include_directive : require
#include "glsl_prelude.glsl"
#include "frame_params.glsl"
#include "optics.glsl"
#include "phase.glsl"
#include "phase_table.glsl"
#include "camera.glsl"
#include "pass_common.glsl"

layout(binding = 4) uniform sampler2DArray light_buffers;  // written by the light pass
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
  vec2 ndc = pen_pixel_ndc(float(pixel.x), float(pixel.y), float(size.x), float(size.y));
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

  // Slice planes are perpendicular to s; s is chosen so that |sd| is bounded away from 0
  // inside the view frustum. Guard the degenerate case rather than divide by zero.
  if (span.x < span.y && abs(sd) > 1e-6 && transmittance > 0.0) {
    float ds = params.slice_step.x;
    float s0 = params.slice_axis.w;
    float so = dot(s, origin);
    // Fractional slice indices where the ray enters and leaves the clip box.
    float ka = (so + span.x * sd - s0) / ds;
    float kb = (so + span.y * sd - s0) / ds;
    int k_lo = max(int(ceil(min(ka, kb))), chunk.range.x);
    int k_hi = min(int(floor(max(ka, kb))), chunk.range.y - 1);
    // Front to back along the ray: ascending k when the ray runs along s.
    int k_step = sd > 0.0 ? 1 : -1;
    int k = sd > 0.0 ? k_lo : k_hi;
    int count = k_hi - k_lo + 1;
    float t = (s0 + float(k) * ds - so) / sd;
    float dt = float(k_step) * ds / sd;  // > 0
    // A chord shorter than the plane spacing (grazing a face or an edge) meets no plane: it
    // still has its optical depth, sampled once at its middle with the nearest plane's light.
    bool lone = ceil(min(ka, kb)) > floor(max(ka, kb));
    if (lone) {
      k = clamp(int(round(0.5 * (ka + kb))), 0, params.slice_count.x - 1);
      count = k >= chunk.range.x && k < chunk.range.y ? 1 : 0;
      t = 0.5 * (span.x + span.y);
    }
    float inv_u = params.box_half.w;
    vec3 light_dir = params.light_dir.xyz;
    vec3 light_radiance = params.light_radiance.rgb;
    float ambient = params.light_dir.w;
    float threshold = params.slice_step.z;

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

    // Pre-integration: the cumulative integrals at the current slab's front end, carried from
    // one slab to the next (its back is the next one's front) and resampled after a skip.
    PenIntegral front;
    bool have_front = false;
    // The brick the ray is in, looked up once per brick: [brick_enter, brick_exit) in t.
    float brick_enter = 0.0, brick_exit = -1e30;
    bool brick_empty = false;
    for (int i = 0; i < count;) {
      // The slabs of the planes partition the chord exactly: the first starts where the ray
      // enters, the last ends where it leaves (no error of order ds at hard faces).
      float lo = lone || t - dt < span.x ? span.x : t - 0.5 * dt;
      float hi = lone || t + dt > span.y ? span.y : t + 0.5 * dt;
      vec3 x = origin + t * dir;
      if (SPEC_SKIPPING != 0) {
        if (t >= brick_exit) brick_empty = !brick_occupied(x, origin, dir, brick_enter, brick_exit);
        if (brick_empty) {
          // Midpoint samples: every plane inside the brick samples a transparent value.
          // Pre-integrated: only slabs lying wholly inside it (their values between the ends
          // stay within the brick's range); the straddling one is integrated normally.
          int skip = SPEC_PREINTEGRATION != 0
                         ? (lo >= brick_enter && hi <= brick_exit
                                ? 1 + int(max(floor((brick_exit - hi) / dt), 0.0))
                                : 0)
                         : max(int(ceil((brick_exit - t) / dt)), 1);
          if (skip > 0) {
            skip = min(skip, count - i);
            i += skip;
            k += skip * k_step;
            t += float(skip) * dt;
            have_front = false;
            continue;
          }
        }
      }
      vec4 tf;
      float tc;
      if (SPEC_PREINTEGRATION != 0) {
        if (!have_front) front = tf_integral(volume_value(origin + lo * dir), true);
        PenIntegral back = tf_integral(volume_value(origin + hi * dir), true);
        tf = tf_slab(front, back, true);
        tc = (0.5 * (front.x + back.x) + 0.5) / float(textureSize(tf_integral_a, 0));
        front = back;
        have_front = true;
      } else {
        tc = tf_coordinate(volume_value(x));
        tf = texture(tf_color_opacity, tc);
      }
      if (tf.a > 0.0) {  // tf.a: optical depth per opacity_unit_distance, in bits
        float alpha = pen_od_opacity(tf.a, (hi - lo) * inv_u);
        vec3 in_scatter = vec3(0.0);
        if (SPEC_LIGHT != 0) {
          vec2 luv = vec2((dot(x, params.light_u.xyz) - params.light_u.w) * params.light_extent.x,
                          (dot(x, params.light_v.xyz) - params.light_v.w) * params.light_extent.y);
          float layer = float(k - chunk.range.x);
          // Light reaching the sample's slice plane (the light pass includes the first half of
          // the sample's own slab).
          float light_t = texture(light_buffers, vec3(luv, layer)).r;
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
          in_scatter = scatter * light_t;
        }
        radiance += transmittance * alpha * tf.rgb * (in_scatter + ambient);
        transmittance *= 1.0 - alpha;
        if (transmittance < threshold) break;
      }
      ++i;
      k += k_step;
      t += dt;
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
