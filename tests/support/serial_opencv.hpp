#pragma once
// OpenCV run serially for the length of a test: for the tests that count allocations on all threads
// (allocation_counter.hpp).

#include <opencv2/core.hpp>

namespace fovea::test {

/// While it lives, OpenCV runs each of its parallel loops in the calling thread. Its pool threads
/// allocate buffers of their own the first time each takes part in a loop, which under load can
/// fall in a test's measured calls rather than in its warm-up (a fresh clone's ASan run counted 3
/// in finder_test's, with another test beside it). Serial, every allocation the code under test
/// makes is on the test's thread, and counted.
class SerialOpenCv {
 public:
  SerialOpenCv() : threads_(cv::getNumThreads()) { cv::setNumThreads(1); }
  ~SerialOpenCv() { cv::setNumThreads(threads_); }
  SerialOpenCv(const SerialOpenCv&) = delete;
  SerialOpenCv& operator=(const SerialOpenCv&) = delete;

 private:
  int threads_;
};

}  // namespace fovea::test
