// C++ view of the structs the shaders read (shaders/common/frame_params.glsl), with the
// layout checked against std140 here rather than trusted.
#pragma once

#include <cstddef>
#include <glm/glm.hpp>

namespace penumbra::render::gpu {
using namespace glm;
#include "frame_params.glsl"

static_assert(sizeof(PenFrameParams) == 42 * 16, "PenFrameParams: every member is one vec4");
static_assert(offsetof(PenFrameParams, slice_count) == 3 * 16);
static_assert(offsetof(PenFrameParams, clip_max) == 18 * 16);
static_assert(offsetof(PenFrameParams, viewport) == 20 * 16);
static_assert(offsetof(PenFrameParams, phase_table) == 21 * 16);
static_assert(offsetof(PenFrameParams, clip_counts) == 24 * 16);
static_assert(offsetof(PenFrameParams, clip_planes) == 25 * 16);
static_assert(offsetof(PenFrameParams, extinction) == 31 * 16);
static_assert(offsetof(PenFrameParams, surface) == 32 * 16);
static_assert(offsetof(PenFrameParams, grid_nodes) == 38 * 16);
static_assert(offsetof(PenFrameParams, multiple) == 39 * 16);
static_assert(sizeof(PenChunk) == 16);
}  // namespace penumbra::render::gpu
