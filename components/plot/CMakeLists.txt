fovea_add_core(plot SOURCES plot.cpp LIBS ${OpenCV_LIBS})
