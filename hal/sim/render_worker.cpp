#include "hal/sim/render_worker.hpp"

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::sim {

RenderWorker::RenderWorker(SimStereoCamera& camera, std::size_t capacity) : camera_(camera) {
  if (capacity < 1) detail::throw_out_of_range("capacity", 0.0, "(at least 1)");
  jobs_.resize(capacity);
  thread_ = std::thread([this] { run(); });
}

RenderWorker::~RenderWorker() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

std::uint64_t RenderWorker::submit(std::int64_t t_ns, const PerJoint<double>& joints_deg,
                                   StereoFrame& frame) noexcept {
  std::uint64_t number = 0;
  {
    std::lock_guard lock(mutex_);
    if (submitted_ - completed_ >= jobs_.size()) return 0;
    jobs_[submitted_ % jobs_.size()] = {t_ns, joints_deg, &frame};
    number = ++submitted_;
  }
  wake_.notify_one();
  return number;
}

std::uint64_t RenderWorker::completed() const noexcept {
  std::lock_guard lock(mutex_);
  return completed_;
}

void RenderWorker::run() {
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || completed_ < submitted_; });
    if (stop_) return;
    const Job job = jobs_[completed_ % jobs_.size()];
    lock.unlock();
    camera_.render(job.t_ns, job.joints_deg, *job.frame);
    lock.lock();
    ++completed_;
  }
}

}  // namespace fovea::hal::sim
