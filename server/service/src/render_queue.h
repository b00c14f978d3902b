// The device's one worker and the store's reader, behind the rendering service's request
// path (render_service.cpp): a bounded queue of frames rendered in order, error-estimate plans
// made on a volume's low-resolution copy while the volume is read, a series' next frames read
// and uploaded ahead of playback, and the full volume behind a preview copy's frames uploaded
// while the device is idle. Thread-safe; the threads run from construction to stop().
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "penumbra/render/renderer.h"
#include "penumbra/service/metrics.h"
#include "penumbra/store/volume_store.h"

namespace penumbra::service {

using Clock = std::chrono::steady_clock;

struct Job {
  scene::FrameSetup setup;
  std::shared_ptr<const formats::Volume> volume;
  std::string supersede_key;
  Clock::time_point enqueued, deadline;
  Clock::time_point started;  // set by the worker when the device takes the job
  std::promise<Result<render::RenderOutput>> promise;
  // Its request gave up (deadline, or the client left): not rendered if still queued, and
  // cancelled between device submissions if rendering.
  std::atomic<bool> abandoned{false};
  // volume.series: the frames after this one, uploaded once it is done if the device is idle.
  std::vector<std::string> prefetch;
  // A plan, not a frame: `volume` is a low-resolution copy, and the frame queued after this
  // job, of the full volume of this id and these dims, is planned on it while the full volume
  // is read (Renderer::plan_on_copy). Its request does not wait for it.
  std::string plan_for_id;
  std::array<int, 3> plan_for_dims{};
  bool is_plan() const { return !plan_for_id.empty(); }
};

// Marks a planning job abandoned when its frame's request ends, however it ends: a plan no
// frame will take is not made (a frame that took it has finished it: the queue is in order).
struct AbandonOnExit {
  std::shared_ptr<Job> job;
  ~AbandonOnExit() {
    if (job) job->abandoned = true;
  }
};

class RenderQueue {
 public:
  // `length`: the frames that may wait for the device (ServiceOptions::queue_length).
  RenderQueue(render::Renderer& renderer, store::VolumeStore& store, Metrics& metrics, int length);
  ~RenderQueue();
  RenderQueue(const RenderQueue&) = delete;
  RenderQueue& operator=(const RenderQueue&) = delete;

  // Queued jobs fail with "shutting_down", the one on the device finishes, the threads end.
  void stop();

  // A frame's plan on its volume's copy, queued before the frame where it leaves room for
  // the frame (a plan never makes its frame queue_full); false where it is not queued.
  bool push_plan(const std::shared_ptr<Job>& plan);
  // A frame, after the queued frames of its supersede key, and those frames' plans (not
  // `own_plan`, queued for this frame), fail with "superseded". Errors: "shutting_down",
  // "queue_full".
  Status push_frame(const std::shared_ptr<Job>& frame, const Job* own_plan);

  // The copy a volume stored without one should have (the policy names one now), written by
  // the reader after the frame that found it missing.
  void want_copy(const std::string& id);
  // The full volume behind a preview copy's frame, read and uploaded behind it.
  void want_full(const std::string& id);
  // A series' next frames, read into the store's host cache (the newest request's replace
  // what an older one asked for).
  void read_ahead(const std::vector<std::string>& ids);

  int depth() const;
  bool rendering() const { return rendering_; }  // the worker has a job on the device

 private:
  bool small_enough(const std::string& id) const;
  void run_reader();
  void run_worker();
  void upload_full(std::shared_ptr<const formats::Volume> volume);
  void plan_on_copy(Job& job);
  void prefetch(const std::vector<std::string>& ids);

  render::Renderer& renderer_;
  store::VolumeStore& store_;
  Metrics& metrics_;
  const int length_;

  mutable std::mutex mutex_;
  std::condition_variable queue_cv_;
  std::deque<std::shared_ptr<Job>> queue_;
  bool stopping_ = false;
  std::atomic<bool> rendering_{false};
  // A series' next frames read from the store into its host cache ahead of the worker's
  // uploads (prefetch), on a thread of their own so that reading and rendering overlap: ids
  // to read, newest request's first, under mutex_.
  std::deque<std::string> to_read_;
  std::condition_variable read_cv_;
  // A preview frame shown from a volume's low-resolution copy asks for the full volume: the
  // reader reads it (first, before to_read_), then the worker uploads it while no frame waits,
  // giving way to each frame that arrives. Under mutex_; the newest request's replaces.
  std::string full_wanted_;
  std::shared_ptr<const formats::Volume> full_ready_;
  std::string full_reading_;         // the reader is reading it now
  std::deque<std::string> to_copy_;  // volumes stored without a copy the policy now names
  std::atomic<bool> stop_reads_{false};
  std::thread worker_, reader_;  // last: they start once everything above is made
};

}  // namespace penumbra::service
