// Bindings and helpers common to the light and eye passes (GLSL only).
layout(local_size_x = 8, local_size_y = 8) in;

layout(std140, binding = 0) uniform FrameParamsBlock { PenFrameParams params; };
layout(push_constant) uniform ChunkBlock { PenChunk chunk; };
layout(binding = 1) uniform sampler3D volume_texture;   // scalar values, volume units, R32F
layout(binding = 2) uniform sampler1D tf_color_opacity;  // rgb: colour, a: -log2(1 - a(s))
layout(binding = 3) uniform sampler1D tf_anisotropy;     // r: g(s)

layout(constant_id = 0) const int SPEC_LIGHT = 1;
layout(constant_id = 1) const int SPEC_PHASE_PATH = 1;
layout(constant_id = 2) const int SPEC_NORMALIZATION = 0;
layout(constant_id = 3) const int SPEC_G_SOURCE = 0;

float tf_coordinate(float value) {
  return (value - params.tf_domain.x) * params.tf_domain.y + params.tf_domain.z;
}

// Volume value at a world position (the box spans the outer voxel faces, DESIGN.md).
float volume_value(vec3 x) {
  return texture(volume_texture, x / (2.0 * params.box_half.xyz) + 0.5).r * params.tf_domain.w;
}

// (t_near, t_far) of a ray through the clip box: the part of the box that is not empty under
// the transfer function. Needs camera.glsl (pen_ray_box).
vec2 clip_chord(vec3 origin, vec3 dir) {
  vec3 centre = 0.5 * (params.clip_min.xyz + params.clip_max.xyz);
  vec3 half_extent = 0.5 * (params.clip_max.xyz - params.clip_min.xyz);
  return pen_ray_box(origin - centre, dir, half_extent);
}
