#pragma once
// Counts every operator new of the test binary that links fovea_allocation_counter, so a test can
// prove a per-frame path allocates nothing (STYLE.md, Drake's LimitMalloc). cv::Mat buffers are
// counted too: OpenCV's allocator news a UMatData per buffer.

namespace fovea::test {

/// Allocations so far, on all threads: compare before and after the code under test.
long allocation_count() noexcept;

/// Allocations so far on the calling thread only. For code that runs among other threads which
/// may allocate (Fast DDS's): read it before and after the code, on the thread that runs it.
long thread_allocation_count() noexcept;

}  // namespace fovea::test
