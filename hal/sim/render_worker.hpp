#pragma once
// A simulated camera's exposure and readout on a thread of their own. On the system clock a real
// camera exposes, reads out and hands the frame to its driver while the driver's thread goes on
// publishing joint states, applying commands and delivering the frames before it. Rendering a
// 640x480 pair takes 20 ms or more on one core: done on the head's step thread, every delivery
// due during a render (frame k's, 40 ms after its exposure, falls 7 ms into frame k+1's render at
// 30 Hz) and every command waited for it, and the camera delivered 53-71 ms late, not 40.

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

#include "hal/sim/sim_stereo_camera.hpp"

namespace fovea::hal::sim {

class RenderWorker {
 public:
  /// `camera` must outlive the worker; while the worker runs, only it renders with `camera`.
  /// `capacity`: how many renders may wait at once (>= 1).
  RenderWorker(SimStereoCamera& camera, std::size_t capacity);
  /// Finishes the render in progress, drops those still waiting, and joins the thread.
  ~RenderWorker();
  RenderWorker(const RenderWorker&) = delete;
  RenderWorker& operator=(const RenderWorker&) = delete;

  /// Queues the render of scenario time `t_ns` seen with `joints_deg` (read at the exposure) into
  /// `frame`, which the caller leaves alone until completed() passes the returned number. Renders
  /// run in the order submitted. Returns 0, and renders nothing, when `capacity` renders wait
  /// already (the caller drops the frame). No allocation.
  std::uint64_t submit(std::int64_t t_ns, const PerJoint<double>& joints_deg,
                       StereoFrame& frame) noexcept;

  /// How many renders are done: the one numbered n (from 1) is in its frame once completed() >= n.
  std::uint64_t completed() const noexcept;

 private:
  struct Job {
    std::int64_t t_ns = 0;
    PerJoint<double> joints_deg{};
    StereoFrame* frame = nullptr;
  };
  void run();

  SimStereoCamera& camera_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<Job> jobs_;  // a ring of `capacity`
  std::uint64_t submitted_ = 0, completed_ = 0;
  bool stop_ = false;
  std::thread thread_;  // last: started once the rest exists
};

}  // namespace fovea::hal::sim
