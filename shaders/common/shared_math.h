// C++ side of the GLSL/C++ shared math. The .glsl files under shaders/common contain only
// functions written in the common subset of GLSL and C++ (with glm); this header includes them
// twice, once for float (what the GPU computes) and once for double (the CPU reference).
#pragma once

#include <glm/glm.hpp>

namespace penumbra::shared {

#define PEN_OUT(T) T&
#define PEN_INOUT(T) T&
// The shared files hold plain (GLSL) function definitions; an unnamed namespace gives them
// internal linkage so every C++ translation unit may include them. Not every TU uses every one.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"

namespace f32 {
namespace {
using namespace glm;
using REAL = float;
using REAL2 = glm::vec2;
using REAL3 = glm::vec3;
#include "camera.glsl"
#include "labels.glsl"
#include "optics.glsl"
#include "phase.glsl"
#include "phase_table.glsl"
#include "point_light.glsl"
#include "slab.glsl"
#include "surface.glsl"
// After phase.glsl, which it uses.
#include "multiple.glsl"
}  // namespace
}  // namespace f32

namespace f64 {
namespace {
using namespace glm;
using REAL = double;
using REAL2 = glm::dvec2;
using REAL3 = glm::dvec3;
#include "camera.glsl"
#include "labels.glsl"
#include "optics.glsl"
#include "phase.glsl"
#include "phase_table.glsl"
#include "point_light.glsl"
#include "slab.glsl"
#include "surface.glsl"
// After phase.glsl, which it uses.
#include "multiple.glsl"
}  // namespace
}  // namespace f64

#pragma GCC diagnostic pop
#undef PEN_OUT
#undef PEN_INOUT

}  // namespace penumbra::shared
