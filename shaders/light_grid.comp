#version 450
// Light grid of a point or spot light (issue 16): one invocation per node of a grid over the
// light's box stores the mean extinction (nepers per world unit, densest channel) along the
// light's path from the node toward the light, up to the light itself or to where that path
// leaves the light's box and clip planes. The eye pass reads it trilinearly at each piece's
// two ends and multiplies it by that path's exact length there (eye_pass.comp grid_depth), then
// integrates the piece in closed form between them (slab.glsl), as it does with a directional
// light's buffer. The mean rather than the depth itself: near a light inside the medium the
// depth is a cone, sigma r, whose apex no trilinear interpolation follows, while the mean
// tends smoothly to the extinction at the light; next to a lit face it is the medium's there.
// A light inside the volume needs nothing more: each node's path ends at the light.
// Half-angle slicing has no single light direction to sweep for such a light (its rays fan
// out from a point, into and out of any slice), so its shadows are taken once per frame here,
// in the volume's frame, rather than slice by slice; the eye pass still runs the slices.
// The paths are marched with the midpoint rule in steps of the grid's node spacing, never below
// half the smallest voxel: exact for a constant medium, and otherwise an error that shrinks
// with the spacing as the grid's interpolation does, both set by the plan's light resolution,
// which the error estimate varies and so measures. (Steps of half a voxel on a grid of voxel
// spacing cost twice as much for an error the interpolation already has.) The cost is nodes
// times steps, N^4 for N nodes a side: the grid follows what the frame needs, not the volume.
#extension GL_GOOGLE_include_directive : require
#include "glsl_prelude.glsl"
#include "frame_params.glsl"
#include "optics.glsl"
#include "camera.glsl"
#include "slab.glsl"
#include "pass_common.glsl"

layout(binding = 4, r32f) uniform writeonly image3D light_grid;

void main() {
  ivec3 node = ivec3(gl_GlobalInvocationID.xy, gl_WorkGroupID.z);
  if (any(greaterThanEqual(node, params.grid_nodes.xyz))) return;
  vec3 x = params.grid_min.xyz + vec3(node) / params.grid_scale.xyz;
  vec3 to = params.light_position.xyz - x;
  float reach = length(to);
  float inv_u = params.box_half.w;
  // A node with no path (at the light, or on the face the light enters by) holds the medium's
  // own extinction: the limit of the mean as the path shrinks.
  float sigma_bar = pen_sigma(tf_lookup(tf_coordinate_at(x)).a, inv_u);
  if (reach > 0.0) {
    vec3 l = to / reach;
    vec2 span = light_chord(x, l);
    float a = max(span.x, 0.0), b = min(span.y, reach);
    vec3 voxel = 2.0 * params.box_half.xyz / vec3(params.volume_dims.xyz);
    vec3 spacing = 1.0 / params.grid_scale.xyz;
    float h_max = max(0.5 * min(min(voxel.x, voxel.y), voxel.z),
                      min(min(spacing.x, spacing.y), spacing.z));
    float depth = 0.0;
    // (e^-100 leaves no light in the least dense channel either: params.extinction.w.)
    int steps = b > a ? int(ceil((b - a) / h_max)) : 0;
    float h = steps > 0 ? (b - a) / float(steps) : 0.0;
    for (int i = 0; i < steps && depth < params.extinction.w; ++i) {
      vec3 xi = x + (a + (float(i) + 0.5) * h) * l;
      float od = tf_lookup(tf_coordinate_at(xi)).a;
      depth += pen_sigma(od, inv_u) * h;
    }
    // (A path whose march stopped at e^-100 keeps the mean of what it crossed: at least as
    // dark as that, the rest of its light being nothing anyway.)
    if (b - a > 1e-6 * h_max) sigma_bar = depth / (b - a);
  }
  imageStore(light_grid, node, vec4(min(sigma_bar, 3.0e38)));
}
