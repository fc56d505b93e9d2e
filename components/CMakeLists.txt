# components
add_subdirectory(logpolar)
add_subdirectory(disparity)
