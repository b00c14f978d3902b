// Transfer-function tables for the GPU, built once per frame on the CPU in double precision:
// the sampled table the passes filter linearly, the cumulative integrals pre-integration reads,
// and the brick occupancy that empty-space skipping reads. Pure C++ (no Vulkan): unit-testable.
#pragma once

#include <glm/glm.hpp>
#include <vector>

#include "bricks.h"
#include "penumbra/scene/frame_setup.h"

namespace penumbra::render {

// Entries at evenly spaced values between the first and last control point; 4096 keeps the
// linear-interpolation error of a kink below 1/4096 of the value span.
constexpr int kTfEntries = 4096;

// Optical depth per opacity_unit_distance (bits) above which the pre-integration tables clamp:
// 1e6 bits over a slab of 1e-4 u is still transmittance 2^-100. The sampled table keeps a = 1
// as 3e38 (exactly opaque); the cumulative sums must stay finite in float32.
constexpr double kPreintegrationOdCap = 1.0e6;

struct TfTables {
  double first_value = 0.0, last_value = 1.0;  // values of entries 0 and kTfEntries - 1
  // Per entry: rgb colour, a: optical depth per opacity_unit_distance in bits (-log2(1 - a)).
  std::vector<glm::vec4> color_opacity;
  std::vector<float> anisotropy;  // g per entry
  // Cumulative integrals from entry 0 to entry i over the entry coordinate, with od and od * c
  // piecewise linear between entries (what the linear filter of color_opacity gives), stored
  // as float pairs hi + lo of the double sums so that differences of nearby entries keep
  // float32's relative precision even where the sums are large:
  //   integral_a[i] = (F_hi, F_lo, Gr_hi, Gr_lo), integral_b[i] = (Gg_hi, Gg_lo, Gb_hi, Gb_lo),
  //   F = integral of min(od, cap), G = integral of min(od, cap) * c.
  std::vector<glm::vec4> integral_a, integral_b;
  // With a label map (scene::LabelSetup; pass_common.glsl SPEC_LABELS): each slot's sampled
  // table over the same values, a row of kTfEntries per slot, slot 0 first. The tables above
  // then hold the slots' union (per entry the most opaque slot's), for what bounds the frame
  // (occupancy, the clip box, the plans); frames with labels are not pre-integrated.
  int label_rows = 0;
  std::vector<glm::vec4> label_color_opacity;
  std::vector<float> label_anisotropy;
};

// Over the transfer function's own points.
TfTables build_tf_tables(const scene::TransferFunctionSetup& tf);
// Over [v0, v1] (v1 > v0): the entries' values.
TfTables build_tf_tables(const scene::TransferFunctionSetup& tf, double v0, double v1);
// A label map's tables over labels.lo .. labels.hi (labels.on()).
TfTables build_label_tables(const scene::LabelSetup& labels);

// One byte per brick: 1 where the sampled table can give a non-zero opacity for a value in
// the brick's range (with its one-voxel apron), 0 where every sample is transparent. x fastest.
std::vector<std::uint8_t> brick_occupancy(const BrickGrid& grid, const TfTables& tables);

// Width, in volume value units, of the narrowest transfer-function segment over which the
// opacity changes (infinity for a constant opacity): the feature size pre-integration resolves.
double narrowest_opacity_feature(const scene::TransferFunctionSetup& tf);

// Whether the volume's data range holds the skin of an opaque body under the transfer function
// (eye_pass.comp SPEC_SURFACES; PEN_SKIN_ and PEN_OPAQUE_NEPERS_PER_VOXEL in slab.glsl): the
// medium turns denser than the first inside the range and is as opaque as the second at its
// top (or bottom). dims: the volume's voxels per axis.
bool has_hard_surfaces(const TfTables& tables, const BrickGrid& bricks,
                       const scene::FrameSetup& setup, const glm::ivec3& dims);

}  // namespace penumbra::render
