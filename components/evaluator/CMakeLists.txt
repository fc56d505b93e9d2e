fovea_add_core(evaluator SOURCES evaluator.cpp suite.cpp
  LIBS fovea_hal_sim_core fovea_plot_core nlohmann_json::nlohmann_json)
fovea_add_plugin(evaluator SOURCES evaluator_component.cpp LIBS fovea_evaluator_core)
fovea_add_gtest(evaluator_test SOURCES evaluator_test.cpp suite_test.cpp LIBS fovea_evaluator_core
  LABELS control)
