/* A second DDS vendor talks to a running fovea graph (issue 11 §4): Eclipse Cyclone DDS, through
 * its C API and types its idlc generated from fovea's IDL (idl/fovea/msg), joins the graph's domain,
 * reads fovea::msg::JointState and fovea::msg::Disparity, checks that their values are plausible,
 * and commands the simulated head with fovea::msg::JointCommand until its JointState shows that it
 * went there (and back).
 *
 *   cyclone_interop DOMAIN [--width PX] [--timeout S]
 *
 * Topics and QoS are the graph's (tests/cyclone/interop.xml): fovea's writers offer reliable,
 * volatile, keep-last; Cyclone's readers default to best effort, so they ask for reliable here to
 * see every sample. On loopback the environment gives Cyclone its peers (CYCLONEDDS_URI, see
 * docs/monitoring.md). Exit 0: every check passed; 1: a check failed (each failure printed);
 * 2: bad arguments or a DDS call failed. */
#include <dds/dds.h>
#include <inttypes.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "control.h"
#include "vision.h"

enum { kBatch = 16 };

/* The simulated head's joint limits (hal/sim/sim_head_motors.cpp default_head_limits). */
static const double kPanLimitDeg = 60.0;
static const double kOtherLimitDeg = 30.0;
/* A commanded joint counts as there within this (its servo settles to the position exactly). */
static const double kArrivedDeg = 0.25;

static int failures = 0;

#define CHECK(cond, ...)                     \
  do {                                       \
    if (!(cond)) {                           \
      ++failures;                            \
      if (failures <= 20) {                  \
        fprintf(stderr, "FAIL: " __VA_ARGS__); \
        fputc('\n', stderr);                 \
      }                                      \
    }                                        \
  } while (0)

static double seconds_since(dds_time_t t0) { return (double)(dds_time() - t0) / 1e9; }

static bool terminated(const char* s, size_t n) { return memchr(s, '\0', n) != NULL; }

/* What has been read so far. */
struct Seen {
  int joint_states;
  int disparities;
  int64_t last_js_stamp, last_disp_stamp;
  uint64_t last_js_seq, last_disp_seq;
  int js_seq_gaps;
  fovea_msg_JointState latest;
  int fixated_disparities; /* confident estimates of a fixated target: |disparity| < 5 px */
  float min_abs_disparity_px;
};

static void check_joint_state(struct Seen* seen, const fovea_msg_JointState* s) {
  const double joints[4] = {s->pan_deg, s->tilt_deg, s->left_vergence_deg, s->right_vergence_deg};
  const double limits[4] = {kPanLimitDeg, kOtherLimitDeg, kOtherLimitDeg, kOtherLimitDeg};
  const char* names[4] = {"pan_deg", "tilt_deg", "left_vergence_deg", "right_vergence_deg"};
  for (int i = 0; i < 4; ++i) {
    CHECK(isfinite(joints[i]) && fabs(joints[i]) <= limits[i] + 1e-9,
          "JointState seq %" PRIu64 ": %s = %g is outside the joint limits [-%g, %g]", s->hdr.seq,
          names[i], joints[i], limits[i], limits[i]);
  }
  CHECK(isfinite(s->pan_deg_s) && isfinite(s->tilt_deg_s) && isfinite(s->left_vergence_deg_s) &&
            isfinite(s->right_vergence_deg_s),
        "JointState seq %" PRIu64 ": a velocity is not finite", s->hdr.seq);
  CHECK(terminated(s->hdr.frame_id, sizeof s->hdr.frame_id),
        "JointState seq %" PRIu64 ": hdr.frame_id is not NUL-terminated", s->hdr.seq);
  if (seen->joint_states > 0) {
    /* The head publishes its joints at each exposure and each delivery (sim_head_component.cpp
     * deliver()); both may fall on one tick of its clock: stamps never go back, they may repeat. */
    CHECK(s->hdr.stamp_ns >= seen->last_js_stamp,
          "JointState seq %" PRIu64 ": stamp_ns %" PRId64 " before the previous %" PRId64,
          s->hdr.seq, s->hdr.stamp_ns, seen->last_js_stamp);
    CHECK(s->hdr.seq > seen->last_js_seq, "JointState: seq %" PRIu64 " after %" PRIu64, s->hdr.seq,
          seen->last_js_seq);
    if (s->hdr.seq > seen->last_js_seq + 1) ++seen->js_seq_gaps;
  }
  seen->last_js_stamp = s->hdr.stamp_ns;
  seen->last_js_seq = s->hdr.seq;
  seen->latest = *s;
  ++seen->joint_states;
}

static void check_disparity(struct Seen* seen, const fovea_msg_Disparity* d, int width_px) {
  CHECK(isfinite(d->disparity_px) && fabsf(d->disparity_px) <= (float)width_px,
        "Disparity seq %" PRIu64 ": disparity_px = %g is not within +-%d px", d->hdr.seq,
        d->disparity_px, width_px);
  CHECK(fabsf(d->normalized - d->disparity_px / (float)width_px) <= 1e-4f,
        "Disparity seq %" PRIu64 ": normalized = %g is not disparity_px / width = %g", d->hdr.seq,
        d->normalized, d->disparity_px / (float)width_px);
  CHECK(d->confidence >= 0.0f && d->confidence <= 1.0f,
        "Disparity seq %" PRIu64 ": confidence = %g is not in [0, 1]", d->hdr.seq, d->confidence);
  CHECK(d->channel_count <= 512, "Disparity seq %" PRIu64 ": channel_count = %" PRIu32 " > 512",
        d->hdr.seq, d->channel_count);
  /* NCC, or 1 - SSD / (var_L + var_R): both within [-1, 1]; NaN where a channel was not scored. */
  for (uint32_t i = 0; i < d->channel_count && i < 512; ++i) {
    const float c = d->curve[i];
    CHECK(isnan(c) || (c >= -1.0001f && c <= 1.0001f),
          "Disparity seq %" PRIu64 ": curve[%" PRIu32 "] = %g is not a similarity in [-1, 1]",
          d->hdr.seq, i, c);
    CHECK(isfinite(d->channel_px[i]) && fabsf(d->channel_px[i]) <= (float)width_px,
          "Disparity seq %" PRIu64 ": channel_px[%" PRIu32 "] = %g", d->hdr.seq, i, d->channel_px[i]);
  }
  if (seen->disparities > 0) {
    CHECK(d->hdr.stamp_ns > seen->last_disp_stamp,
          "Disparity seq %" PRIu64 ": stamp_ns %" PRId64 " not after the previous %" PRId64,
          d->hdr.seq, d->hdr.stamp_ns, seen->last_disp_stamp);
    CHECK(d->hdr.seq > seen->last_disp_seq, "Disparity: seq %" PRIu64 " after %" PRIu64, d->hdr.seq,
          seen->last_disp_seq);
  }
  if (d->confidence > 0.5f && fabsf(d->disparity_px) < 5.0f) ++seen->fixated_disparities;
  if (seen->disparities == 0 || fabsf(d->disparity_px) < seen->min_abs_disparity_px) {
    seen->min_abs_disparity_px = fabsf(d->disparity_px);
  }
  seen->last_disp_stamp = d->hdr.stamp_ns;
  seen->last_disp_seq = d->hdr.seq;
  ++seen->disparities;
}

static void drain(dds_entity_t js_reader, dds_entity_t disp_reader, struct Seen* seen, int width_px) {
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  for (;;) {
    memset(samples, 0, sizeof samples);
    const dds_return_t n = dds_take(js_reader, samples, infos, kBatch, kBatch);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (infos[i].valid_data) check_joint_state(seen, samples[i]);
    }
    dds_return_loan(js_reader, samples, n);
  }
  for (;;) {
    memset(samples, 0, sizeof samples);
    const dds_return_t n = dds_take(disp_reader, samples, infos, kBatch, kBatch);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (infos[i].valid_data) check_disparity(seen, samples[i], width_px);
    }
    dds_return_loan(disp_reader, samples, n);
  }
}

static dds_entity_t reliable_reader(dds_entity_t participant, const dds_topic_descriptor_t* type,
                                    const char* topic_name) {
  const dds_entity_t topic = dds_create_topic(participant, type, topic_name, NULL, NULL);
  if (topic < 0) {
    fprintf(stderr, "cannot create topic %s: %s\n", topic_name, dds_strretcode(topic));
    return topic;
  }
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
  const dds_entity_t reader = dds_create_reader(participant, topic, qos, NULL);
  dds_delete_qos(qos);
  if (reader < 0) fprintf(stderr, "cannot create a reader on %s: %s\n", topic_name, dds_strretcode(reader));
  return reader;
}

/* Commands pan and tilt to (pan, tilt) every 50 ms until a JointState shows both there; true then.
 * The eyes' vergence joints are not in the command (joints = PAN | TILT) and must not move. */
static bool move_head(dds_entity_t writer, dds_entity_t js_reader, dds_entity_t disp_reader,
                      struct Seen* seen, int width_px, double pan, double tilt, double timeout_s,
                      uint64_t* command_seq, double* took_s) {
  const double left0 = seen->latest.left_vergence_deg, right0 = seen->latest.right_vergence_deg;
  const int before = seen->joint_states;
  const dds_time_t t0 = dds_time();
  dds_time_t next_command = t0;
  while (seconds_since(t0) < timeout_s) {
    if (dds_time() >= next_command) {
      fovea_msg_JointCommand c;
      memset(&c, 0, sizeof c);
      c.hdr.stamp_ns = seen->latest.hdr.stamp_ns; /* the state it answers */
      c.hdr.seq = (*command_seq)++;
      snprintf(c.hdr.frame_id, sizeof c.hdr.frame_id, "cyclone");
      c.mode = fovea_msg_MODE_POSITION;
      c.joints = fovea_msg_JOINT_PAN | fovea_msg_JOINT_TILT;
      c.pan = pan;
      c.tilt = tilt;
      const dds_return_t rc = dds_write(writer, &c);
      if (rc != DDS_RETCODE_OK) {
        fprintf(stderr, "dds_write(JointCommand): %s\n", dds_strretcode(rc));
        return false;
      }
      next_command += DDS_MSECS(50);
    }
    drain(js_reader, disp_reader, seen, width_px);
    const fovea_msg_JointState* s = &seen->latest;
    if (seen->joint_states > before && fabs(s->pan_deg - pan) < kArrivedDeg &&
        fabs(s->tilt_deg - tilt) < kArrivedDeg) {
      *took_s = seconds_since(t0);
      CHECK(fabs(s->left_vergence_deg - left0) < 0.5 && fabs(s->right_vergence_deg - right0) < 0.5,
            "vergence moved without being commanded: left %g -> %g, right %g -> %g", left0,
            s->left_vergence_deg, right0, s->right_vergence_deg);
      return true;
    }
    dds_sleepfor(DDS_MSECS(5));
  }
  fprintf(stderr,
          "FAIL: the head did not go to pan %g, tilt %g within %g s: JointState seq %" PRIu64
          " has pan %g, tilt %g (%d states read meanwhile)\n",
          pan, tilt, timeout_s, seen->latest.hdr.seq, seen->latest.pan_deg, seen->latest.tilt_deg,
          seen->joint_states - before);
  ++failures;
  return false;
}

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s DOMAIN [--width PX] [--timeout S]\n", argv[0]);
    return 2;
  }
  char* end = NULL;
  const long domain = strtol(argv[1], &end, 10);
  if (*end != '\0' || domain < 0 || domain > 232) {
    fprintf(stderr, "DOMAIN = '%s' is not a DDS domain id (0 to 232)\n", argv[1]);
    return 2;
  }
  int width_px = 640;
  double timeout_s = 60;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (strcmp(argv[i], "--width") == 0) {
      width_px = atoi(argv[i + 1]);
    } else if (strcmp(argv[i], "--timeout") == 0) {
      timeout_s = atof(argv[i + 1]);
    } else {
      fprintf(stderr, "unknown option '%s'; valid: --width PX, --timeout S\n", argv[i]);
      return 2;
    }
  }
  if (width_px < 16 || timeout_s <= 0) {
    fprintf(stderr, "--width must be at least 16 px and --timeout positive\n");
    return 2;
  }

  const dds_entity_t participant = dds_create_participant((dds_domainid_t)domain, NULL, NULL);
  if (participant < 0) {
    fprintf(stderr, "cannot create a participant on domain %ld: %s\n", domain,
            dds_strretcode(participant));
    return 2;
  }
  const dds_entity_t js_reader =
      reliable_reader(participant, &fovea_msg_JointState_desc, "fovea/head/joint_state");
  const dds_entity_t disp_reader =
      reliable_reader(participant, &fovea_msg_Disparity_desc, "fovea/vision/disparity");
  const dds_entity_t command_topic = dds_create_topic(participant, &fovea_msg_JointCommand_desc,
                                                      "fovea/head/joint_command", NULL, NULL);
  dds_qos_t* wqos = dds_create_qos();
  dds_qset_reliability(wqos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(wqos, DDS_HISTORY_KEEP_LAST, 8);
  const dds_entity_t writer = command_topic < 0 ? command_topic
                                                : dds_create_writer(participant, command_topic, wqos, NULL);
  dds_delete_qos(wqos);
  if (js_reader < 0 || disp_reader < 0 || writer < 0) {
    fprintf(stderr, "cannot create the readers and the writer\n");
    dds_delete(participant);
    return 2;
  }

  /* 1. Read: enough of both to judge, and the fovea reader of the commands matched. */
  struct Seen seen;
  memset(&seen, 0, sizeof seen);
  const dds_time_t t0 = dds_time();
  double first_js_s = -1, first_disp_s = -1, command_matched_s = -1;
  while (seconds_since(t0) < timeout_s) {
    drain(js_reader, disp_reader, &seen, width_px);
    if (first_js_s < 0 && seen.joint_states > 0) first_js_s = seconds_since(t0);
    if (first_disp_s < 0 && seen.disparities > 0) first_disp_s = seconds_since(t0);
    dds_publication_matched_status_t matched;
    if (command_matched_s < 0 && dds_get_publication_matched_status(writer, &matched) == DDS_RETCODE_OK &&
        matched.current_count > 0) {
      command_matched_s = seconds_since(t0);
    }
    if (seen.joint_states >= 30 && seen.disparities >= 10 && command_matched_s >= 0) break;
    dds_sleepfor(DDS_MSECS(10));
  }
  printf("read %d JointState (%d seq gaps) and %d Disparity in %.2f s; first JointState after %.2f s, "
         "first Disparity after %.2f s; JointCommand reader matched after %.2f s\n",
         seen.joint_states, seen.js_seq_gaps, seen.disparities, seconds_since(t0), first_js_s,
         first_disp_s, command_matched_s);
  printf("disparity: %d confident estimates within 5 px of zero (fixated target), smallest |d| %.2f px\n",
         seen.fixated_disparities, seen.min_abs_disparity_px);
  CHECK(seen.joint_states >= 30, "only %d JointState samples in %g s", seen.joint_states, timeout_s);
  CHECK(seen.disparities >= 10, "only %d Disparity samples in %g s", seen.disparities, timeout_s);
  CHECK(command_matched_s >= 0, "no fovea reader of fovea/head/joint_command matched in %g s", timeout_s);
  /* The head starts fixating a textured target (interop.xml): the estimator sees it at zero. */
  CHECK(seen.fixated_disparities > 0,
        "no confident Disparity near 0 px although the head fixates the target (smallest |d| %g px)",
        seen.min_abs_disparity_px);

  /* 2. Command: away from where the head is, then back; its JointState must follow. */
  if (seen.joint_states > 0 && command_matched_s >= 0) {
    const double pan0 = seen.latest.pan_deg, tilt0 = seen.latest.tilt_deg;
    const double pan1 = pan0 > 0 ? pan0 - 10 : pan0 + 10;
    const double tilt1 = tilt0 > 0 ? tilt0 - 5 : tilt0 + 5;
    uint64_t command_seq = 0;
    double took_s = 0;
    if (move_head(writer, js_reader, disp_reader, &seen, width_px, pan1, tilt1, timeout_s / 2,
                  &command_seq, &took_s)) {
      printf("commanded pan %.2f -> %.2f, tilt %.2f -> %.2f: there after %.3f s\n", pan0, pan1, tilt0,
             tilt1, took_s);
      if (move_head(writer, js_reader, disp_reader, &seen, width_px, pan0, tilt0, timeout_s / 2,
                    &command_seq, &took_s)) {
        printf("commanded back to pan %.2f, tilt %.2f: there after %.3f s (%" PRIu64
               " commands written)\n",
               pan0, tilt0, took_s, command_seq);
      }
    }
  }
  drain(js_reader, disp_reader, &seen, width_px);
  dds_delete(participant);
  if (failures > 0) {
    fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  printf("all checks passed (%d JointState, %d Disparity read)\n", seen.joint_states, seen.disparities);
  return 0;
}
