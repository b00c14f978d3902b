// The frame's plan (issue 15): the error estimate's previews rendered through dispatch(), the
// choices they decide (pre-integration or the midpoint rule, light events, thin light), and
// the estimates kept per scene; with a plan made on a volume's low-resolution copy while the
// volume is read (issue 17, Renderer::plan_on_copy), verified on the volume's own previews.
#include "renderer_impl.h"

namespace penumbra::render {

Result<RendererImpl::Planned> RendererImpl::plan_frame(const FrameInputs& in,
                                                       const FrameChoice& choice,
                                                       const PlanFor& plan_for) {
  const scene::FrameSetup& setup = in.setup;
  const PreviewWindow window = preview_window(setup, in.clip_lo, in.clip_hi);
  // Where pre-integration was chosen automatically, the midpoint rule may still meet the
  // target with fewer slabs' worth of work: both are estimated and the cheaper kept (a
  // pre-integrated slab costs kPreintegrationCost midpoint slabs); only that one is verified.
  const bool either = choice.preint && options.preintegration == Preintegration::automatic &&
                      !setup.quality.slices && !choice.surfaces;
  // The phase path is not part of the key: a table and the analytic function it samples
  // give the same plan.
  const std::string modes = std::string(options.light_events == LightEvents::on    ? "|events-on"
                                        : options.light_events == LightEvents::off ? "|events-off"
                                                                                   : "") +
                            (options.thin_light == ThinLight::on    ? "|thin-on"
                             : options.thin_light == ThinLight::off ? "|thin-off"
                                                                    : "");
  const std::string key =
      estimate_key(setup, in.vol.id, choice.fp16, choice.preint, choice.skipping, window) +
      (either ? "|or-midpoint" : "") + modes;
  // A plan made on a copy (plan_on_copy) is found by the full volume's id and the scene,
  // without what the key takes from the volume's bricks: the copy's coarser bricks give a
  // larger occupied box (so a larger window), and its averaged values another choice of
  // skipping and pre-integration. The full volume's frame verifies the plan with its own.
  const std::string copy_key = estimate_key(setup, planning_for ? planning_for->id : in.vol.id,
                                            choice.fp16, false, false, PreviewWindow{}) +
                               modes;
  if (planning_for && estimated_scenes.contains(copy_key)) return Planned{};  // nothing to do
  if (auto it = estimates.find(key); it != estimates.end()) {
    Planned cached = it->second;
    cached.estimate.ms = cached.estimate.copy_ms = 0.0;
    return cached;
  }
  FrameStats scratch;
  auto preview_with = [this, &in, window, &scratch](const FrameChoice& c) {
    return [this, &in, c, window, &scratch](const SlicingPlan& plan) {
      return dispatch(in, c, plan, window.width, window.height, scratch, &window);
    };
  };
  // A label map's boundaries are steps that the midpoint rule (the only one with labels)
  // resolves at first order at any spacing: a target the previews cannot reach within this
  // many slices and light texels per voxel is not chased to 640 slices and 1024^2 texels (a
  // 64^3 map of two opaque balls asked for them, 30 s on lavapipe); the frame stops there and
  // says its error is not estimated (Estimate::beyond_cap).
  constexpr double kLabelSamplesPerVoxel = 4.0;
  auto problem_for = [&](const FrameChoice& c) {
    EstimateProblem problem{setup};
    problem.light_on = c.light_on;
    problem.light_free = c.light_on && !setup.quality.light_resolution;
    // Skipping empty bricks halves the eye pass's work per pixel (the shell, bench report).
    problem.eye_cost = c.skipping ? 0.5 : 1.0;
    problem.window = window;
    problem.plan_for = plan_for;
    if (c.labels) {
      // kLabelSamplesPerVoxel slices and light texels per voxel at most
      // (EstimateProblem::max_slices): the model's plan has slices_per_voxel slices per voxel,
      // and light texels one slice apart.
      const SlicingPlan model = plan_for(1.0, 1.0);
      const double per_voxel = std::max(model.slices_per_voxel, 1e-3) / kLabelSamplesPerVoxel;
      problem.max_slices = int(std::ceil(model.slices / per_voxel));
      problem.max_light_resolution = int(std::ceil(model.light_resolution / per_voxel));
    }
    problem.preview = preview_with(c);
    return problem;
  };
  auto estimator = [&](const FrameChoice& c) { return Estimator(problem_for(c)); };
  // The full volume's frame after a plan made on its copy (plan_on_copy, while this volume
  // was read): that plan's choices, verified on this volume's previews as the last round of
  // its own estimate would be (Estimator::resume: the copy's errors are where it starts; it
  // measures at half, one and twice the chosen spacing and texel, chooses again within
  // kRemeasureBelow, and tests early termination anew). The copy's previews see what this
  // frame's see where their pixels are no finer than the copy's voxels; the verification
  // measures what they miss.
  if (auto it = copy_plans.find(copy_key); !planning_for && it != copy_plans.end()) {
    const CopyPlan from_copy = std::move(it->second);
    copy_plans.erase(it);
    if (from_copy.surfaces == choice.surfaces && from_copy.light_on == choice.light_on &&
        from_copy.point == choice.point) {
      FrameChoice c = choice;
      c.preint = from_copy.planned.preint;
      c.light_events = from_copy.planned.light_events;
      c.thin_light = from_copy.planned.thin_light;
      Estimator resumed = Estimator::resume(problem_for(c), from_copy.measured);
      auto verified = resumed.verify();
      if (!verified) return verified.error();
      Planned planned = from_copy.planned;
      planned.estimate = *verified;
      planned.estimate.copy_ms = from_copy.planned.estimate.ms;
      keep_estimate(key, copy_key, planned);
      return planned;
    }
  }
  Estimator integrated = estimator(choice);
  auto first = integrated.first();
  if (!first) return first.error();
  Estimator* kept = &integrated;
  Planned planned{*first, choice.preint};
  FrameChoice kept_choice = choice;
  Estimate kept_first = *first;
  std::optional<Estimator> midpoint;
  double other_ms = 0.0;  // round 0 of the one not kept
  if (either) {
    FrameChoice c = choice;
    c.preint = false;
    midpoint.emplace(estimator(c));
    auto alternative = midpoint->first();
    if (!alternative) return alternative.error();
    const SlicingPlan mine = plan_for(first->spacing_scale, first->light_scale);
    const SlicingPlan other = plan_for(alternative->spacing_scale, alternative->light_scale);
    const double reachable = 1.05 * std::max(first->error, kTargetShare * setup.quality.max_error);
    other_ms = alternative->ms;
    if (other.slices <= kPreintegrationCost * mine.slices && alternative->error <= reachable) {
      kept = &*midpoint;
      planned.preint = false;
      kept_choice.preint = false;
      kept_first = *alternative;
      other_ms = first->ms;
    }
  }
  // Light events (eye_pass.comp) end the pieces where the light's way in changes (through a
  // face of the clip box or through the slab's plane): that makes lit faces exact at any
  // spacing (a constant box at a few slices). Where the medium at the faces the light enters
  // is thin (a cloud that fades out before its box) they change little and cost a tenth of
  // the eye pass on lavapipe. Leaving them out errs only on pieces that straddle an event, by
  // at most (sigma - sigma_bar) (f - e) in the light's depth there, which falls with the
  // spacing like the rest of the scheme's error (the estimate measures it). They are left
  // out where the preview at twice the spacing round 0 chose (the coarsest one the
  // verification renders) changes by at most kEventsShare of max_error without them; the
  // verification then measures the frame as it will be rendered. The preview with them is
  // the estimator's own (its verification renders that plan too where they are kept).
  // Thin light (ThinLight) goes further where the whole medium is thin: each piece lit by the
  // light's transmittance at its slab's middle plane, interpolated, without the slab
  // integral's exit distances and exponentials (the midpoint rule the slicer used before
  // issue 15: its error is second order in a slab's optical depth, and it is neither exact at
  // lit faces nor in the opaque limit). It is tested first, on the same preview, and taken
  // where it differs from the integral by at most kThinShare of the scheme's own error there:
  // the two are then about as accurate, and the verification measures the thin frame at the
  // plan it chooses. The demo cloud at 1% takes it (8.2e-3 from the integral at 27 slices,
  // each 4.1e-2 from the reference), 10-13% of its frame.
  double events_ms = 0.0;
  const bool automatic_plan = kept_choice.light_on && !kept_choice.surfaces && !kept_choice.point &&
                              !setup.quality.slices && !window.empty();
  const bool test_thin = automatic_plan && options.thin_light == ThinLight::automatic &&
                         options.light_events != LightEvents::on;
  const bool test_events =
      automatic_plan && kept_choice.light_events && options.light_events == LightEvents::automatic;
  if (test_thin || test_events) {
    const auto t0 = Clock::now();
    const SlicingPlan coarse = plan_for(2.0 * kept_first.spacing_scale, kept_first.light_scale);
    auto on = kept->render_at(2.0 * kept_first.spacing_scale, kept_first.light_scale);
    if (!on) return on.error();
    auto difference = [&](const FrameChoice& c) -> Result<PreviewDifference> {
      auto other = preview_with(c)(coarse);
      if (!other) return other.error();
      return preview_difference(*on, *other);
    };
    const double share = kEventsShare * setup.quality.max_error;
    std::optional<FrameChoice> simpler;
    if (test_thin) {
      // The scheme's own error at that preview (round 0's, at twice its chosen spacing): the
      // thin light is about as accurate where it differs by at most half of it.
      const double light = kept_first.light_error;
      const double slices =
          std::sqrt(std::max(0.0, kept_first.error * kept_first.error - light * light));
      const double coarse_error = std::hypot(slices * std::pow(2.0, kept_first.order), light);
      FrameChoice thin = kept_choice;
      thin.thin_light = true;
      thin.light_events = false;
      auto d = difference(thin);
      if (!d) return d.error();
      if (d->radiance <= std::max(share, kThinShare * coarse_error) && d->alpha <= share)
        simpler = thin;
    }
    if (!simpler && test_events) {
      FrameChoice without = kept_choice;
      without.light_events = false;
      auto d = difference(without);
      if (!d) return d.error();
      if (d->radiance <= share && d->alpha <= share) simpler = without;
    }
    if (simpler) {
      kept_choice = *simpler;
      kept->set_preview(preview_with(kept_choice));
    }
    events_ms = ms_since(t0);
  }
  auto verified = kept->verify();
  if (!verified) return verified.error();
  planned.estimate = *verified;
  // Round 0 of both, the events' test and the verification (0: none made).
  planned.estimate.ms += other_ms + events_ms;
  planned.light_events = kept_choice.light_events;
  planned.thin_light = kept_choice.thin_light;
  if (planning_for) {
    // Kept for the full volume's frame where the previews were of the frame's whole plan (not
    // an explicit one, nor a label map's capped first round) and saw the volume.
    if (!setup.quality.slices && !choice.labels && !window.empty()) {
      if (copy_plans.size() >= 16) copy_plans.clear();  // bounded: each is taken once
      copy_plans[copy_key] = {planned, kept->measured(), choice.surfaces, choice.light_on,
                              choice.point};
    }
    return planned;
  }
  keep_estimate(key, copy_key, planned);
  return planned;
}

void RendererImpl::keep_estimate(const std::string& key, const std::string& copy_key,
                                 const Planned& planned) {
  if (estimates.size() >= 256) {  // bounded; a new session re-estimates
    estimates.clear();
    estimated_scenes.clear();
  }
  estimates.emplace(key, planned);
  estimated_scenes.insert(copy_key);
}

}  // namespace penumbra::render
