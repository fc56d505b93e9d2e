# One folder per component: a pure core, a thin component adapter, tests, benchmark and README.
add_subdirectory(logpolar)
add_subdirectory(disparity)
add_subdirectory(vergence)
add_subdirectory(zdf)
add_subdirectory(centroid)
add_subdirectory(lowpass)
add_subdirectory(optical_flow)
add_subdirectory(tracker)
