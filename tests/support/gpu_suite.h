// The fixture of the GPU tests: one Vulkan context (validation layer on) and one renderer per
// test suite, and every validation message a test causes fails that test.
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <cstdio>
#include <string>

#include "compare.h"
#include "penumbra/render/renderer.h"

namespace penumbra::testing {

class GpuSuite : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto context = render::Context::create({.validation = true, .prefer_cpu = false});
    ASSERT_TRUE(context) << context.error().message;
    context_ = std::move(*context).release();
    auto renderer = render::Renderer::create(*context_);
    ASSERT_TRUE(renderer) << renderer.error().message;
    renderer_ = std::move(*renderer).release();
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete context_;
    renderer_ = nullptr;
    context_ = nullptr;
  }
  // The context keeps every message it has seen; each test answers only for its own.
  void SetUp() override { messages_before_ = context_->validation_messages().size(); }
  void TearDown() override {
    const auto messages = context_->validation_messages();
    for (std::size_t i = messages_before_; i < messages.size(); ++i)
      ADD_FAILURE() << "validation " << messages[i];
  }

  // The scene's frame setup (a failure is the test's).
  static scene::FrameSetup setup_of(const protocol::Scene& s, const formats::Volume& volume) {
    auto setup = scene::make_frame_setup(s, volume);
    EXPECT_TRUE(setup) << setup.error().message;
    return setup ? *setup : scene::FrameSetup{};
  }

  // One frame on the suite's renderer, and what it modelled when `stats` is given.
  static image::Frame gpu(const scene::FrameSetup& setup, const formats::Volume& volume,
                          render::FrameStats* stats = nullptr) {
    auto out = renderer_->render(setup, volume);
    EXPECT_TRUE(out) << out.error().message;
    if (!out) return {};
    if (stats) *stats = out->stats;
    return std::move(out->frame);
  }

  // The error of a frame against another, printed on one line with what the frame modelled
  // when `stats` is given.
  static FrameError report(const std::string& what, const image::Frame& test,
                           const image::Frame& against, const render::FrameStats* stats = nullptr) {
    auto e = compare(test, against);
    std::printf("    %-52s rel_rmse %.3e max_abs %.3e alpha %.2e", what.c_str(), e.relative_rmse,
                e.max_abs, e.alpha_max_abs);
    if (stats)
      std::printf("  slices %d light %d%s predicted %.2e", stats->plan.slices,
                  stats->plan.light_resolution,
                  stats->thin_light ? " thin" : (stats->light_events ? " events" : " no-events"),
                  stats->predicted_error);
    std::printf("\n");
    return e;
  }

  static inline render::Context* context_ = nullptr;
  static inline render::Renderer* renderer_ = nullptr;

 private:
  std::size_t messages_before_ = 0;
};

}  // namespace penumbra::testing
