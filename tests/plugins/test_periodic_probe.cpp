// A periodic component that counts its steps and records graph time, to check pacing, and the nice
// value of the thread its steps run on (<component nice>).
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "fovea/component.hpp"

namespace fovea::test {

class PeriodicProbe : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Test probe: counts periodic steps and records graph time");
    d.param<double>("rate_hz").default_value(10).unit("Hz").range(0.1, 10000).doc("step rate in graph time");
    d.periodic("rate_hz");
  }
  void configure(Context& ctx) override {
    steps_ = ctx.metric("probe_steps");
    last_ = ctx.metric("probe_last_graph_time_s");
    nice_ = ctx.metric("probe_thread_nice");
  }
  void step(const Trigger& t) override {
    steps_.set(static_cast<double>(++n_));
    last_.set(static_cast<double>(t.now_ns) / 1e9);
    // The first step's: a stop puts the thread back at the process's nice value before it ends,
    // and a last step may run after that (pipeline_test read 0 for 7 once in a fresh clone's run).
    if (n_ == 1) nice_.set(::getpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid))));
  }

 private:
  Metric steps_, last_, nice_;
  long n_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::PeriodicProbe, "test_periodic_probe")
