// The uniform block both compute passes read, declared once for GLSL and C++. Every member is
// a vec4/ivec4 so std140 and the C++ layout agree without padding; render/src/slicer.cpp
// static_asserts the size and offsets.
// Clip planes a scene may set (protocol::kMaxClipPlanes).
const int PEN_MAX_CLIP_PLANES = 6;
// A volume beyond one 3D image of the device (maxImageDimension3D, maxMemoryAllocationSize) is
// held as tiles, at most two along each axis (pass_common.glsl volume_value).
const int PEN_MAX_VOLUME_TILES = 8;

struct PenFrameParams {
  vec4 box_half;          // xyz: half extent of the volume box (world); w: 1 / opacity_unit_distance
  vec4 slice_axis;        // xyz: unit slice normal s (light's side first); w: s of slice 0's plane
  vec4 slice_step;        // x: slice spacing ds along s; y: d_light, the light-ray length between
                          // slices = ds / dot(s, -l); z: early termination's share of a ray's
                          // radiance (what lies behind may add at most z times it); w: the
                          // frame's radiance floor for that share (0: the ray's own radiance)
  ivec4 slice_count;      // x: slice count N of the frame; y, z, w: -
  vec4 light_dir;         // xyz: unit vector toward the light; w: ambient
  vec4 light_radiance;    // rgb: color * intensity; w: -
  vec4 light_u;           // xyz: light-plane axis e1; w: u of the light buffer's first texel edge
  vec4 light_v;           // xyz: light-plane axis e2; w: v of the light buffer's first texel edge
  vec4 light_extent;      // x: 1 / (u extent); y: 1 / (v extent); z: light-buffer side (texels);
                          // w: -
  vec4 camera_position;   // xyz: eye; w: scale (tan(fov_y/2), or half height for orthographic)
  vec4 camera_forward;    // xyz; w: aspect (width / height)
  vec4 camera_right;      // xyz; w: -
  vec4 camera_up;         // xyz; w: -
  vec4 image_size;        // x, y: width, height rendered; z, w: the frame's width, height
  vec4 background;        // premultiplied RGBA added behind the volume (T_eye(end) * background)
  vec4 phase;             // x: constant g; y: bound on a per-sample phase function (early
                          // termination); z: the transmittance a ray must be below before
                          // early termination may stop it (alpha's error); w: -
  vec4 tf_domain;         // x: value at the table's first entry; y, z: value -> table coordinate
                          // scale and offset; w: volume value per sampled texel value
  vec4 clip_min;          // xyz: the part of the box that is not empty under the current
  vec4 clip_max;          //      transfer function (world); rays and slices are clipped to it
  ivec4 volume_dims;      // xyz: voxels per axis; w: voxels per brick side (occupancy grid)
  vec4 viewport;          // xy: the frame pixel at the corner of what is rendered; zw: frame
                          // pixels per rendered pixel (the estimate's previews of a window)
  vec4 phase_table;       // rgb: factor from the RGB table (renormalized) to the scene's
                          // normalization; w: the table's weight in the blend with HG
  vec4 light_clip_min;    // xyz: the box the light is attenuated in: clip_min/max, or with a
  vec4 light_clip_max;    //      scene's clip.shadows "keep" the box before its crop (world)
  ivec4 clip_counts;      // x: clip planes cutting the eye rays; y: those cutting the light's
                          // (0 with clip.shadows "keep"); z, w: -
  vec4 clip_planes[PEN_MAX_CLIP_PLANES];  // xyz: unit normal into the kept part; w: offset,
                                          // the kept half-space is dot(n, x) + w >= 0
  vec4 extinction;        // rgb: each channel's extinction over the densest one's, which the
                          // tables hold (chromatic attenuation; 1 for a grey medium); w: the
                          // light's optical depth (nepers, densest channel) beyond which the
                          // light pass stops attenuating: 100 over the least of rgb
  vec4 surface;           // the gradient surface term (SPEC_SURFACE_TERM): x: weight; y: 1 /
                          // the reference gradient (volume units per world unit); z: specular;
                          // w: shininess
  // A point or spot light (SPEC_POINT; point_light.glsl). Its light's optical depth comes from
  // the light grid (light_grid.comp), a node grid over the light's box.
  vec4 light_position;    // xyz: the light's position (world); w: r_min^2 of its falloff
  vec4 light_spot;        // xyz: the spot's unit axis (the way it shines); w: cos of the cone's
                          // half-angle (-2: no cone)
  vec4 light_cone;        // x: cos of the cone's unfaded part (-2: no cone); y: falloff
                          // (PEN_POINT_INVERSE_SQUARE or 0); z: a bound on falloff * spot over
                          // the eye's clip box (early termination); w: -
  vec4 grid_min;          // xyz: the grid's first node (world); w: -
  vec4 grid_scale;        // xyz: (nodes - 1) / extent per axis (nodes per world unit); w: -
  ivec4 grid_nodes;       // xyz: nodes per axis; w: -
  // Multiple scattering (SPEC_MULTIPLE; multiple.glsl, server/diffusion/diffusion.h).
  vec4 multiple;          // x: the phase function's g; y: a bound on the source per unit of
                          // the scattering colour (early termination); z, w: -
  ivec4 volume_tiles;     // SPEC_TILED: xyz: the first tile's voxels along each axis (without
                          // the one voxel it shares with the next tile); w: tiles (at most 8)
  ivec4 eye_window;       // the rendered pixels [x, z) x [y, w) the eye pass covers: those that
                          // may see the clip box; the rest of the frame is the background
};

// Per-chunk push constants: the light-buffer array holds a bounded number of slices, so a frame
// with more slices runs the two passes once per chunk of slices (in light order).
struct PenChunk {
  ivec4 range;  // x: first slice of the chunk; y: one past its last; z: flags (PEN_FLAG_*); w: -
};

// PenChunk.range.z flags.
const int PEN_FLAG_FIRST_CHUNK = 1;  // eye state starts at (0, T = 1); light buffer at 1
const int PEN_FLAG_LAST_CHUNK = 2;   // add the background and write the final frame

// Specialization constants (constant_id) shared by both passes (12: SPEC_POINT, eye pass).
const int PEN_SPEC_LIGHT = 0;       // PEN_LIGHT_* below
const int PEN_SPEC_PHASE_PATH = 1;  // PEN_PHASE_* below
const int PEN_SPEC_NORMALIZATION = 2;
const int PEN_SPEC_G_SOURCE = 3;
const int PEN_SPEC_PREINTEGRATION = 4;  // 0: midpoint samples, 1: pre-integrated slabs
const int PEN_SPEC_SKIPPING = 5;        // 0: clip box only, 1: empty bricks skipped per ray
const int PEN_SPEC_MULTIPLE = 13;       // eye pass: 1 adds multiple scattering's diffuse light

// The frame's light (PEN_SPEC_LIGHT): off (ambient only), with its shadows (the light pass and
// its buffer), or unshadowed (light.shadows false: T_light = 1, no light pass).
const int PEN_LIGHT_OFF = 0;
const int PEN_LIGHT_SHADOWED = 1;
const int PEN_LIGHT_UNSHADOWED = 2;

// How the phase function is modelled for a frame: the cheapest path that is exact for it.
const int PEN_PHASE_ISOTROPIC = 0;   // constant, folded into the light radiance
const int PEN_PHASE_PER_PIXEL = 1;   // constant g: one evaluation per eye ray (theta is per ray)
const int PEN_PHASE_ANALYTIC = 2;    // g varies per sample: analytic HG per sample
const int PEN_PHASE_TABLE = 3;       // g varies per sample: 2D (theta, g) table lookup
const int PEN_PHASE_MIE = 4;         // RGB table over theta (Mie, imported), per ray, blended
                                     // with HG (per ray, or per sample when g varies)
