// A shared library without fovea's entry points.
extern "C" int some_unrelated_function() { return 42; }
