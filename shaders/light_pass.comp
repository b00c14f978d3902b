#version 450
// Light pass of the half-angle slicer (RTVG 6.1): one invocation per light-buffer texel walks
// the light ray through the chunk's slabs in light order and stores, in one layer of the
// light-buffer array per slab, the mean extinction along the light's in-box path to the slab's
// front plane. From it and the exact length of that path the eye pass knows the light at any
// point of the slab, and attenuates it in closed form (shaders/common/slab.glsl), so a slab of
// any optical depth, up to opaque, is integrated exactly rather than sampled at its plane.
// Thin light (SPEC_THIN_LIGHT, thin media only): the layer holds the light's transmittance at
// the slab's middle plane instead, which the eye pass takes for each piece of the slab.
#extension GL_GOOGLE_include_directive : require
#include "glsl_prelude.glsl"
#include "frame_params.glsl"
#include "optics.glsl"
#include "camera.glsl"
#include "slab.glsl"
#include "pass_common.glsl"

// Light buffers of every slice in the chunk, the mean extinction up to each slab; R32F or R16F
// (written once per texel and layer: the running optical depth stays in float32 registers, so
// float16 storage does not drift).
layout(binding = 4) uniform writeonly image2DArray light_buffers;
// Optical depth (nepers) after the chunk's last slab, where the next chunk starts.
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
  float ds = params.slice_step.x;
  float dl = params.slice_step.y;  // light-ray length between two planes: ds / dot(s, travel)
  // Slab k lies between the planes at s = b0 + k ds and b0 + (k + 1) ds (plane k of the plan
  // at its middle); w is the distance along the light ray from on_plane.
  float b0 = params.slice_axis.w - 0.5 * ds;
  float w_first = (b0 + float(k0) * ds - dot(s, on_plane)) / dot(s, travel);
  float inv_u = params.box_half.w;

  // The light ray's chord through the clip box and the light's clip planes, [wa, wb] in the
  // same w. Each slab attenuates the light by its own piece of the chord, whatever its length
  // (a thin volume or the rim of the box may give a slab a piece that contains no plane).
  const float back = 4.0;  // start outside the box (its half-diagonal is at most 0.87)
  vec2 chord = light_chord(on_plane - back * travel, travel) - back;

  // The light's optical depth (nepers) so far along this texel's ray, carried between chunks.
  float depth = first ? 0.0 : imageLoad(light_carry, texel).r;
  float in_box = max(chord.y - chord.x, 0.0);
  // Before the light enters the box, the layers hold the extinction where it will enter (its
  // first piece's), so that the mean extinction is continuous across a lit face's edge.
  // A texel whose ray misses the box holds the extinction at the box point nearest its ray's
  // middle, so that bilinear lookups near the box's outline in the light's view blend like
  // extinctions, not with a 0 that no ray inside the box has.
  vec3 entry = in_box > 0.0 ? on_plane + (chord.x + 0.25 * min(dl, in_box)) * travel
                            : clamp(on_plane, params.light_clip_min.xyz,
                                    params.light_clip_max.xyz);
  float entry_sigma =
      pen_sigma(tf_lookup(tf_coordinate_at(entry)).a, inv_u);
  // No shadow floor: light deep in shadow is carried to any optical depth, so no radiance
  // behind a thick medium is lost to a cut-off (samples stop once no light is left: e^-100).
  // No empty-space skipping here: every plane's light buffer is stored anyway, and the brick
  // lookups cost more than the samples they save (bench report: the light pass 10-25% slower
  // with them on every scene, the hollow shell included).
  PenIntegral front;
  bool have_front = false;
  for (int k = k0; k < k1; ++k) {
    float w_k = w_first + float(k - k0) * dl;
    // Layer k holds the mean extinction along the light ray's in-box path up to slab k's front
    // plane (slab.glsl): its optical depth over the path's length.
    float path = clamp(w_k - chord.x, 0.0, in_box);
    float sigma_bar = path > 1e-3 * dl ? depth / path : entry_sigma;
    float lo = max(w_k, chord.x), hi = min(w_k + dl, chord.y);
    if (SPEC_THIN_LIGHT == 0)
      imageStore(light_buffers, ivec3(texel, k - k0), vec4(min(sigma_bar, PEN_SIGMA_BAR_MAX)));
    // (e^-100 leaves no light in the least dense channel either: params.extinction.w.)
    if (depth < params.extinction.w && lo < hi) {
      float od;
      if (SPEC_PREINTEGRATION != 0) {
        if (!have_front) front = tf_integral(volume_value(on_plane + lo * travel), false);
        PenIntegral back_end = tf_integral(volume_value(on_plane + hi * travel), false);
        od = tf_slab(front, back_end, false).a;
        front = back_end;
        have_front = hi == w_k + dl;  // the next slab starts where this one ended
      } else {
        od = tf_lookup(tf_coordinate_at(on_plane + (0.5 * (lo + hi)) * travel)).a;
      }
      float sigma = pen_sigma(od, inv_u);
      if (SPEC_THIN_LIGHT != 0) {  // thin light: the transmittance at the slab's middle plane
        float middle = clamp(w_k + 0.5 * dl - lo, 0.0, hi - lo);
        imageStore(light_buffers, ivec3(texel, k - k0), vec4(exp(-(depth + sigma * middle))));
      }
      depth += sigma * (hi - lo);
    } else {
      have_front = false;
      if (SPEC_THIN_LIGHT != 0) imageStore(light_buffers, ivec3(texel, k - k0), vec4(exp(-depth)));
    }
  }
  imageStore(light_carry, texel, vec4(depth));
}
