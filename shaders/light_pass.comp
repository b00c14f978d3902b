#version 450
// Light pass of the half-angle slicer (RTVG 6.1): one invocation per light-buffer texel walks
// the light ray through the chunk's slices in light order and stores the transmittance that
// reaches each slice plane in one layer of the light-buffer array. Slice k stands for the slab
// [plane - ds/2, plane + ds/2] (midpoint rule), so the light reaching its plane has crossed the
// slabs before it and the first half of its own. The eye pass then composites
// each slice with exactly the light buffer the alternating algorithm would hold at that slice.
#extension GL_GOOGLE_include_directive : require
#include "glsl_prelude.glsl"
#include "frame_params.glsl"
#include "optics.glsl"
#include "camera.glsl"
#include "pass_common.glsl"

// Light buffers of every slice in the chunk; R32F or R16F (written once per texel and layer:
// the running product stays in float32 registers, so float16 storage does not drift).
layout(binding = 4) uniform writeonly image2DArray light_buffers;
// Transmittance after the chunk's last slice, where the next chunk starts.
layout(binding = 5, r32f) uniform image2D light_carry;

void main() {
  int side = int(params.light_extent.z);
  ivec2 texel = ivec2(gl_GlobalInvocationID.xy);
  if (texel.x >= side || texel.y >= side) return;

  int k0 = chunk.range.x;
  int k1 = chunk.range.y;
  bool first = (chunk.range.z & PEN_FLAG_FIRST_CHUNK) != 0;

  vec2 uv = (vec2(texel) + 0.5) / side;
  float u = params.light_u.w + uv.x / params.light_extent.x;
  float v = params.light_v.w + uv.y / params.light_extent.y;
  vec3 s = params.slice_axis.xyz;
  vec3 travel = -params.light_dir.xyz;  // light propagation direction
  vec3 on_plane = u * params.light_u.xyz + v * params.light_v.xyz;
  // Walk along the light ray: plane k sits at s = slice_axis.w + k * ds.
  float s_k = params.slice_axis.w + float(k0) * params.slice_step.x;
  float w = (s_k - dot(s, on_plane)) / dot(s, travel);
  vec3 x = on_plane + w * travel;
  float dl = params.slice_step.y;
  vec3 step_vec = dl * travel;
  float inv_u = params.box_half.w;

  // The light ray's chord through the clip box, [wa, wb] in the same w. The slabs of the planes
  // inside partition it exactly: the first slab starts at wa, the last ends at wb, so a face
  // between two planes costs no error of order ds (hard-edged media).
  const float back = 4.0;  // start outside the box (its half-diagonal is at most 0.87)
  vec2 chord = clip_chord(on_plane - back * travel, travel) - back;

  float transmittance = first ? 1.0 : imageLoad(light_carry, texel).r;
  // Deep in shadow the light left changes no pixel by more than a fraction of the error
  // target: it is set to 0 and the rest of the walk skips its samples.
  float shadow = params.skipping.x;
  // No empty-space skipping here: every plane's light buffer is stored anyway, and the brick
  // lookups cost more than the samples they save (bench report: the light pass 10-25% slower
  // with them on every scene, the hollow shell included).
  PenIntegral front;
  bool have_front = false;
  for (int k = k0; k < k1; ++k, w += dl, x += step_vec) {
    float to_plane = 1.0, slab = 1.0;
    if (transmittance < shadow) transmittance = 0.0;
    if (transmittance > 0.0 && w >= chord.x && w <= chord.y) {
      float lo = w - dl < chord.x ? chord.x : w - 0.5 * dl;
      float hi = w + dl > chord.y ? chord.y : w + 0.5 * dl;
      float od;
      if (SPEC_PREINTEGRATION != 0) {
        if (!have_front) front = tf_integral(volume_value(on_plane + lo * travel), false);
        PenIntegral back = tf_integral(volume_value(on_plane + hi * travel), false);
        od = tf_slab(front, back, false).a;
        front = back;
        have_front = true;
      } else {
        od = texture(tf_color_opacity, tf_coordinate(volume_value(x))).a;
      }
      to_plane = pen_od_transmittance(od, (w - lo) * inv_u);
      slab = pen_od_transmittance(od, (hi - lo) * inv_u);
    } else {
      have_front = false;
    }
    imageStore(light_buffers, ivec3(texel, k - k0), vec4(transmittance * to_plane));
    transmittance *= slab;
  }
  imageStore(light_carry, texel, vec4(transmittance));
}
