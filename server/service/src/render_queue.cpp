#include "render_queue.h"

#include <algorithm>
#include <functional>
#include <utility>

namespace penumbra::service {

RenderQueue::RenderQueue(render::Renderer& renderer, store::VolumeStore& store, Metrics& metrics,
                         int length)
    : renderer_(renderer), store_(store), metrics_(metrics), length_(length) {
  worker_ = std::thread([this] { run_worker(); });
  reader_ = std::thread([this] { run_reader(); });
}

RenderQueue::~RenderQueue() { stop(); }

void RenderQueue::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ && !worker_.joinable()) return;
    stopping_ = true;
    stop_reads_ = true;
    for (auto& job : queue_)
      job->promise.set_value(Error{"shutting_down", "the daemon is shutting down", ""});
    queue_.clear();
  }
  queue_cv_.notify_all();
  read_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  if (reader_.joinable()) reader_.join();
}

bool RenderQueue::push_plan(const std::shared_ptr<Job>& plan) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ || int(queue_.size()) + 1 >= length_) return false;
    queue_.push_back(plan);
  }
  queue_cv_.notify_one();
  return true;
}

Status RenderQueue::push_frame(const std::shared_ptr<Job>& frame, const Job* own_plan) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return Error{"shutting_down", "the daemon is shutting down", ""};
    if (const std::string& key = frame->supersede_key; !key.empty()) {
      for (auto it = queue_.begin(); it != queue_.end();) {
        // And the plans of older frames of it (this frame's own plan is kept).
        if ((*it)->supersede_key == key ||
            (it->get() != own_plan && (*it)->supersede_key == key + "|plan")) {
          if (!(*it)->is_plan()) ++metrics_.superseded;  // frames, not plans
          (*it)->promise.set_value(
              Error{"superseded", "a newer frame of this scene was requested", ""});
          it = queue_.erase(it);
        } else {
          ++it;
        }
      }
    }
    if (int(queue_.size()) >= length_) {
      ++metrics_.rejected_queue_full;
      return Error{
          "queue_full",
          "the render queue is full (" + std::to_string(length_) + " frames); retry shortly", ""};
    }
    queue_.push_back(frame);
  }
  queue_cv_.notify_one();
  return Ok{};
}

int RenderQueue::depth() const {
  std::lock_guard lock(mutex_);
  return int(queue_.size());
}

// Prefetches only what a shutdown or a waiting frame can wait for: a store file up to this
// size (32 MiB reads in ~0.25 s here; a 1 GiB volume's frames are read when shown).
constexpr std::uint64_t kMaxPrefetchBytes = std::uint64_t(256) << 20;

bool RenderQueue::small_enough(const std::string& id) const {
  const auto info = store_.info(id);
  return info && info->file_bytes <= kMaxPrefetchBytes;
}

void RenderQueue::run_reader() {
  for (;;) {
    std::string id;
    bool full = false, copy = false;
    {
      std::unique_lock lock(mutex_);
      read_cv_.wait(lock, [&] {
        return stopping_ || !to_read_.empty() || !full_wanted_.empty() || !to_copy_.empty();
      });
      if (stopping_) return;
      full = !full_wanted_.empty();
      if (full) {
        id = std::exchange(full_wanted_, {});
        full_reading_ = id;
      } else if (!to_copy_.empty()) {
        copy = true;
        id = std::move(to_copy_.front());
        to_copy_.pop_front();
      } else {
        id = std::move(to_read_.front());
        to_read_.pop_front();
      }
    }
    if (copy) {
      // From the host cache, where the frame that asked for it has just put the volume.
      if (store_.ensure_preview(id)) ++metrics_.copies_written;
      continue;
    }
    if (!full) {
      if (small_enough(id)) (void)store_.get(id);  // into the host cache; errors: when shown
      continue;
    }
    // Any size: a shutdown stops the read between chunks.
    auto volume = store_.get(id, [this] { return stop_reads_.load(); });
    {
      std::lock_guard lock(mutex_);
      full_reading_.clear();
      if (volume) full_ready_ = *volume;  // else its full frames will name the error
    }
    if (volume) queue_cv_.notify_one();
  }
}

void RenderQueue::want_copy(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ || std::find(to_copy_.begin(), to_copy_.end(), id) != to_copy_.end()) return;
    to_copy_.push_back(id);
  }
  read_cv_.notify_one();
}

void RenderQueue::want_full(const std::string& id) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ || full_reading_ == id || (full_ready_ && full_ready_->id == id)) return;
    full_wanted_ = id;
  }
  read_cv_.notify_one();
}

void RenderQueue::read_ahead(const std::vector<std::string>& ids) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    to_read_.assign(ids.begin(), ids.end());
  }
  read_cv_.notify_one();
}

// Uploads full_ready_ while no frame waits; a frame that arrives stops it within a slab
// (render::RendererOptions::upload_slab_bytes), and it starts again once the device is idle.
void RenderQueue::upload_full(std::shared_ptr<const formats::Volume> volume) {
  const std::function<bool()> frame_waits = [this] {
    std::lock_guard lock(mutex_);
    return stopping_ || !queue_.empty();
  };
  double upload_ms = 0.0;
  const bool done = renderer_.prefetch(*volume, &upload_ms, frame_waits, /*evict=*/true);
  std::lock_guard lock(mutex_);
  // Kept for the next idle moment only where a frame stopped it (not a failure to fit).
  const bool stopped_by_frame = !done && (stopping_ || !queue_.empty());
  if (!stopped_by_frame && full_ready_ == volume) full_ready_.reset();
  if (done && upload_ms > 0.0) ++metrics_.volumes_prefetched;
}

void RenderQueue::run_worker() {
  for (;;) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock lock(mutex_);
      queue_cv_.wait(lock, [&] { return stopping_ || !queue_.empty() || full_ready_; });
      if (queue_.empty() && stopping_) return;  // stopping and drained
      if (queue_.empty()) {  // idle: the full volume behind a preview copy's frames
        auto full = full_ready_;
        lock.unlock();
        upload_full(std::move(full));
        continue;
      }
      job = queue_.front();
      queue_.pop_front();
    }
    if (job->is_plan()) {
      plan_on_copy(*job);
      continue;
    }
    // Its request already gave up (and counted its deadline_exceeded), or gives up now.
    if (job->abandoned || Clock::now() > job->deadline) {
      ++metrics_.frames_abandoned;
      job->promise.set_value(
          Error{"deadline_exceeded", "the frame waited past its deadline in the render queue", ""});
      continue;
    }
    job->started = Clock::now();
    const std::function<bool()> cancelled = [&job] {
      return job->abandoned || Clock::now() > job->deadline;
    };
    rendering_ = true;
    auto output = renderer_.render(job->setup, *job->volume, cancelled);
    rendering_ = false;
    if (!output && output.error().code == "cancelled") ++metrics_.frames_abandoned;
    job->promise.set_value(std::move(output));
    prefetch(job->prefetch);
  }
}

void RenderQueue::plan_on_copy(Job& job) {
  const std::function<bool()> cancelled = [&job] {
    return job.abandoned || Clock::now() > job.deadline;
  };
  if (cancelled()) {
    job.promise.set_value(Error{"cancelled", "the frame's request ended", ""});
    return;
  }
  rendering_ = true;
  auto planned =
      renderer_.plan_on_copy(job.setup, *job.volume, job.plan_for_id, job.plan_for_dims, cancelled);
  rendering_ = false;
  if (planned && planned->estimate_ms > 0.0) ++metrics_.estimates_on_copy;
  // Nobody waits for it: a failure leaves the frame to estimate on the full volume.
  job.promise.set_value(planned ? Result<render::RenderOutput>(render::RenderOutput{{}, *planned})
                                : Result<render::RenderOutput>(planned.error()));
}

// A series' next frames, read (into the host cache) and uploaded while no frame waits, or
// where the frame that waits first is that one (it needs it: playback that asks for the next
// frame as soon as it has one). A frame that arrives meanwhile waits for one upload at most.
void RenderQueue::prefetch(const std::vector<std::string>& ids) {
  for (const std::string& id : ids) {
    {
      std::lock_guard lock(mutex_);
      if (stopping_ || (!queue_.empty() && queue_.front()->volume->id != id)) return;
    }
    if (!small_enough(id)) continue;
    auto volume = store_.get(id);
    if (!volume) continue;  // its frame will name the error
    double upload_ms = 0.0;
    if (renderer_.prefetch(**volume, &upload_ms) && upload_ms > 0.0) ++metrics_.volumes_prefetched;
  }
}

}  // namespace penumbra::service
