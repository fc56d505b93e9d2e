#pragma once
// Invariant checks. FOVEA_ENFORCE is always on and aborts with a message: it guards invariants whose
// violation means a bug, never user input (user input gets an error naming the file, line and field).
// FOVEA_ASSERT is a cheap debug check compiled out of release builds.

#include <cstdio>
#include <cstdlib>

#define FOVEA_ENFORCE(cond, msg)                                                              \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      std::fprintf(stderr, "fovea: invariant violated at %s:%d: %s (%s)\n", __FILE__, __LINE__, \
                   msg, #cond);                                                               \
      std::abort();                                                                           \
    }                                                                                         \
  } while (0)

#ifdef NDEBUG
#define FOVEA_ASSERT(cond) ((void)0)
#else
#define FOVEA_ASSERT(cond) FOVEA_ENFORCE(cond, "debug assertion")
#endif
