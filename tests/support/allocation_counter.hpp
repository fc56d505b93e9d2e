#pragma once
// Counts every operator new of the test binary that links fovea_allocation_counter, so a test can
// prove a per-frame path allocates nothing (STYLE.md, Drake's LimitMalloc). cv::Mat buffers are
// counted too: OpenCV's allocator news a UMatData per buffer.

namespace fovea::test {

/// Allocations so far: compare before and after the code under test.
long allocation_count() noexcept;

}  // namespace fovea::test
